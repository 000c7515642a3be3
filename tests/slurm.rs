//! `descry sweep --executor slurm` against a real single-node Slurm cluster (Debian's
//! munged, slurmctld and slurmd on 127.0.0.1, started and stopped by the test): one job
//! array, a variant that fails on purpose reported with its job and task ids and its log,
//! the same results table as a local sweep, and finished variants skipped when run again.

mod common;

use std::path::Path;

/// Four variants; those with `frames: 1` fail at run time (random pairs need two frames).
const SWEEP: &str = "version: 1\nname: slurm-sweep\nsweep:\n  grid:\n    video.params.frames: [4, 1]\n  seeds: [1, 2]\nnodes:\n  video: {op: source.render, params: {size: [48, 36], frames: 4, seed: 3}}\n  truth: {op: truth.matches, in: {coords: video.coords}, params: {pairs: random, count: 2, queries: 50}}\n  sift: {op: baseline.dense_sift, in: {frames: video.frames, matches: [truth.matches]}}\n  eval: {op: eval.correspondence, in: {descriptors: sift.descriptors, matches: truth.matches, masks: video.masks}}\n";

/// results.csv without the columns that differ between runs of the same variants (wall
/// time, whether nodes came from the cache).
fn table(out: &Path) -> Vec<Vec<String>> {
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let rows: Vec<Vec<String>> = csv.lines().map(|l| l.split(',').map(str::to_string).collect()).collect();
    let drop: Vec<usize> = rows[0]
        .iter()
        .enumerate()
        .filter(|(_, h)| ["wall_s", "cached"].contains(&h.as_str()))
        .map(|(i, _)| i)
        .collect();
    rows.into_iter()
        .map(|r| r.into_iter().enumerate().filter(|(i, _)| !drop.contains(i)).map(|(_, c)| c).collect())
        .collect()
}

#[test]
fn a_sweep_runs_as_one_job_array_and_tabulates_like_a_local_one() {
    let Some(cluster) = common::slurm::Cluster::start() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let graph = tmp.path().join("sweep.yaml");
    std::fs::write(&graph, SWEEP).unwrap();
    let (slurm_out, local_out) = (tmp.path().join("on-slurm"), tmp.path().join("local"));
    let sweep = |out: &Path, extra: &[&str]| {
        let mut cmd = common::descry();
        cmd.args(["sweep", graph.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-progress"]).args(extra);
        cmd.env("SLURM_CONF", cluster.conf()).current_dir(tmp.path()).output().unwrap()
    };

    let run = sweep(&slurm_out, &["--executor", "slurm", "--jobs", "2"]);
    let text = common::text(&run);
    assert_eq!(run.status.code(), Some(1), "two variants fail on purpose: {text}");
    let job = text
        .split("submitted Slurm job ")
        .nth(1)
        .and_then(|rest| rest.split(':').next())
        .unwrap_or_else(|| panic!("no job id in: {text}"))
        .to_string();
    assert!(text.contains(&format!("submitted Slurm job {job}: 4 array task(s), at most 2 at a time")), "{text}");
    for (v, task) in [("v002", 2), ("v003", 3)] {
        let log = slurm_out.join("slurm").join(format!("{job}_{task}.log"));
        assert!(
            text.contains(&format!("{v}: failed in Slurm job {job}_{task} (array job {job}, task {task}): exited with status 1; its log: {}", log.display())),
            "{text}"
        );
        assert!(std::fs::read_to_string(&log).unwrap().contains("error"), "the task's log holds its error");
    }
    for v in ["v000", "v001"] {
        assert_eq!(common::read_json(&slurm_out.join(v).join("run.json"))["status"], "succeeded", "{v}: {text}");
    }
    assert!(slurm_out.join("slurm/sweep.sh").is_file());

    // The same sweep here: the same table, but for wall time and cache use.
    let local = sweep(&local_out, &[]);
    assert_eq!(local.status.code(), Some(1), "{}", common::text(&local));
    assert_eq!(table(&slurm_out), table(&local_out));

    // Again: the finished variants are skipped, only the failed ones go to Slurm.
    let again = sweep(&slurm_out, &["--executor", "slurm"]);
    let text = common::text(&again);
    assert!(text.contains("v000: done before, skipped") && text.contains("v001: done before, skipped"), "{text}");
    assert!(text.contains(": 2 array task(s), logs in"), "{text}");
    assert_eq!(table(&slurm_out), table(&local_out));
}
