//! `descry sweep`: variants from a graph's `sweep:` section, validated before any run, run
//! into one directory each, skipped when done, tabulated.

mod common;

const SWEEP: &str = "version: 1\nname: tiny-sweep\nsweep:\n  grid:\n    sift.params.size: [2, 6]\n  seeds: [1, 2]\nnodes:\n  video: {op: source.render, params: {size: [48, 36], frames: 4, seed: 3}}\n  truth: {op: truth.matches, in: {coords: video.coords}, params: {pairs: random, count: 2, queries: 50}}\n  sift: {op: baseline.dense_sift, in: {frames: video.frames, matches: [truth.matches]}}\n  eval: {op: eval.correspondence, in: {descriptors: sift.descriptors, matches: truth.matches, masks: video.masks}}\n";

#[test]
fn a_sweep_runs_every_variant_once_and_tabulates_them() {
    let tmp = tempfile::tempdir().unwrap();
    let graph = tmp.path().join("sweep.yaml");
    std::fs::write(&graph, SWEEP).unwrap();
    let out = tmp.path().join("sweep");
    let (g, o) = (graph.to_str().unwrap(), out.to_str().unwrap());

    let dry = common::run(&["sweep", g, "--out", o, "--dry-run"]);
    let text = common::text(&dry);
    assert_eq!(dry.status.code(), Some(0), "{text}");
    assert!(text.contains("4 variants") && text.contains("v003  to run       sift.params.size=6 seed=2"), "{text}");
    assert!(!out.exists(), "a dry run writes nothing");

    let run = common::run(&["sweep", g, "--out", o, "--no-progress"]);
    let text = common::text(&run);
    assert_eq!(run.status.code(), Some(0), "{text}");
    for v in ["v000", "v001", "v002", "v003"] {
        let record = common::read_json(&out.join(v).join("run.json"));
        assert_eq!(record["status"], "succeeded", "{v}");
    }
    let record = common::read_json(&out.join("v003/run.json"));
    assert_eq!(record["seed"], 2);
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "variant,sift.params.size,seed,status,wall_s,eval");
    assert_eq!(lines.len(), 5, "{csv}");
    let fp: Vec<f64> = lines[1..].iter().map(|l| l.rsplit(',').next().unwrap().parse().unwrap()).collect();
    assert!(fp.windows(2).all(|w| w[0] <= w[1]), "sorted by the metric: {csv}");
    assert!(std::fs::read_to_string(out.join("results.md")).unwrap().contains("| variant | sift.params.size | seed |"));

    // Running again skips what is done; a variant without a finished run is run again.
    std::fs::remove_file(out.join("v002/run.json")).unwrap();
    let again = common::run(&["sweep", g, "--out", o, "--no-progress"]);
    let text = common::text(&again);
    assert_eq!(again.status.code(), Some(0), "{text}");
    assert_eq!(text.matches("done before, skipped").count(), 3, "{text}");
    assert_eq!(common::read_json(&out.join("v002/run.json"))["status"], "succeeded");
}

#[test]
fn an_invalid_variant_stops_the_sweep_before_anything_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let graph = tmp.path().join("bad.yaml");
    std::fs::write(&graph, SWEEP.replace("[2, 6]", "[2, 0.5]")).unwrap();
    let out = tmp.path().join("sweep");
    let run = common::run(&["sweep", graph.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let text = common::text(&run);
    assert_eq!(run.status.code(), Some(2), "{text}");
    assert!(text.contains("`size` must be a diameter of at least 1 px"), "{text}");
    assert!(text.contains("2 of 4 variants are invalid; nothing was run"), "{text}");
    assert!(!out.exists());
    // A malformed sweep section is located.
    std::fs::write(&graph, SWEEP.replace("seeds: [1, 2]", "seeds: 3")).unwrap();
    let run = common::run(&["sweep", graph.to_str().unwrap(), "--dry-run"]);
    let text = common::text(&run);
    assert_eq!(run.status.code(), Some(2), "{text}");
    assert!(
        text.contains("bad.yaml:6:10") && text.contains("sweep values of `seeds` must be a non-empty list"),
        "{text}"
    );
}
