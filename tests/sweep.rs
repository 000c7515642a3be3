//! `descry sweep`: variants from a graph's `sweep:` section, validated before any run, run
//! into one directory each, skipped when done, tabulated.

mod common;

const SWEEP: &str = "version: 1\nname: tiny-sweep\nsweep:\n  grid:\n    sift.params.size: [2, 6]\n  seeds: [1, 2]\nnodes:\n  video: {op: source.render, params: {size: [48, 36], frames: 4, seed: 3}}\n  truth: {op: truth.matches, in: {coords: video.coords}, params: {pairs: random, count: 2, queries: 50}}\n  sift: {op: baseline.dense_sift, in: {frames: video.frames, matches: [truth.matches]}}\n  eval: {op: eval.correspondence, in: {descriptors: sift.descriptors, matches: truth.matches, masks: video.masks}}\n";

/// A fresh folder with `SWEEP` written into it: the folder, the graph file, the sweep's
/// output folder (not created).
fn tiny_sweep() -> (tempfile::TempDir, std::path::PathBuf, std::path::PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let graph = tmp.path().join("sweep.yaml");
    std::fs::write(&graph, SWEEP).unwrap();
    let out = tmp.path().join("sweep");
    (tmp, graph, out)
}

#[test]
fn a_sweep_runs_every_variant_once_and_tabulates_them() {
    let (tmp, graph, out) = tiny_sweep();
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
    assert_eq!(
        lines[0],
        "variant,sift.params.size,seed,status,wall_s,cached,eval fp_image,eval fp_object,eval median_px,eval pck3,\
         eval pck5,eval pck10"
    );
    assert_eq!(lines.len(), 5, "{csv}");
    let column =
        |k: usize| -> Vec<f64> { lines[1..].iter().map(|l| l.split(',').nth(k).unwrap().parse().unwrap()).collect() };
    let fp_object = column(7);
    assert!(fp_object.windows(2).all(|w| w[0] <= w[1]), "sorted by the headline, on the object: {csv}");
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(md.contains("| variant | sift.params.size | seed | status | wall_s | cached | eval fp_object |"), "{md}");
    // Seeds repeat each setting: a table of mean ± std over them, and the chart of those.
    assert!(
        md.contains("## Over seeds") && md.contains("| sift.params.size | seeds | eval fp_object (mean ± std) |"),
        "{md}"
    );
    assert!(md.contains("| 2 | 2/2 |") && md.contains("| 6 | 2/2 |"), "{md}");
    // Every figure of every evaluation, over seeds.
    assert!(
        md.contains("## Figures")
            && md
                .contains("| sift.params.size | evaluation | fp_image | fp_object | median_px | pck3 | pck5 | pck10 |"),
        "{md}"
    );
    assert!(md.contains("| 2 | eval | ") && md.contains(" ± "), "{md}");
    let png = image::open(out.join("results.png")).unwrap();
    assert_eq!(png.width(), 900);
    // `descry report` on the sweep directory: the tables, the chart and the variants.
    let report = common::run(&["report", o]);
    assert_eq!(report.status.code(), Some(0), "{}", common::text(&report));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("descry sweep") && html.contains("Over seeds") && html.contains("data:image/png;base64,"));
    assert!(html.contains("<td>v003</td><td><code>sift.params.size=6 seed=2</code></td><td>succeeded</td>"), "{html}");
    // Each variant gets its page, linked from the sweep's and linking back.
    assert!(html.contains("<a href=\"v003/report.html\">"), "{html}");
    let variant = std::fs::read_to_string(out.join("v003/report.html")).unwrap();
    assert!(variant.contains("descry run") && variant.contains("<a href=\"../report.html\">"), "{variant}");

    // Running again skips what is done; a variant without a finished run is run again.
    std::fs::remove_file(out.join("v002/run.json")).unwrap();
    let again = common::run(&["sweep", g, "--out", o, "--no-progress"]);
    let text = common::text(&again);
    assert_eq!(again.status.code(), Some(0), "{text}");
    assert_eq!(text.matches("done before, skipped").count(), 3, "{text}");
    assert_eq!(common::read_json(&out.join("v002/run.json"))["status"], "succeeded");

    // Two variants at a time: the same table (order, values).
    let parallel = tmp.path().join("parallel");
    let run = common::run(&["sweep", g, "--out", parallel.to_str().unwrap(), "--jobs", "2"]);
    assert_eq!(run.status.code(), Some(0), "{}", common::text(&run));
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    assert_eq!(common::read_json(&parallel.join("v001/run.json"))["threads"], (cores / 2).max(1), "cores / jobs each");
    let metrics = |csv: &str| -> Vec<(String, String)> {
        csv.lines()
            .skip(1)
            .map(|l| (l.split(',').next().unwrap().into(), l.rsplit(',').next().unwrap().into()))
            .collect()
    };
    let again = std::fs::read_to_string(parallel.join("results.csv")).unwrap();
    assert_eq!(metrics(&again), metrics(&std::fs::read_to_string(out.join("results.csv")).unwrap()));

    // Another headline: the tables lead with it and sort by it (PCK: higher first).
    let pck = common::run(&["sweep", g, "--out", o, "--no-progress", "--metric", "pck10"]);
    assert_eq!(pck.status.code(), Some(0), "{}", common::text(&pck));
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(md.contains("Each correspondence evaluation's `pck10`") && md.contains("| eval pck10 |"), "{md}");
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let pck10: Vec<f64> = csv.lines().skip(1).map(|l| l.rsplit(',').next().unwrap().parse().unwrap()).collect();
    assert!(pck10.windows(2).all(|w| w[0] >= w[1]), "best first: {csv}");
    let typo = common::run(&["sweep", g, "--out", o, "--metric", "pck7"]);
    assert_eq!(typo.status.code(), Some(1));
    assert!(common::text(&typo).contains("unknown --metric `pck7`: give one of fp_image"), "{}", common::text(&typo));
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

/// A sweep stopped with Ctrl-C while a variant trains (SIGINT to the sweep alone: its
/// children run in process groups of their own and get it from the sweep): the variant
/// saves its state, and the command the sweep prints to continue it, followed word for word
/// in a shell, resumes it (and runs the rest) to exactly what a straight run of that
/// variant gives.
#[test]
fn an_interrupted_sweep_resumes_where_it_stopped() {
    use std::os::unix::process::CommandExt;
    let tmp = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(common::repo().join("graphs/train.yaml")).unwrap();
    // Without the file's own seeds: the sweep below is its `--sweep` alone (two variants).
    let (head, rest) = base.split_once("\nsweep:\n").expect("train.yaml has a sweep section");
    let base = format!("{head}\n{}", &rest[rest.find("\nnodes:").expect("nodes after it") + 1..]);
    let graph = tmp.path().join("train-sweep.yaml");
    std::fs::write(&graph, &base).unwrap();
    let sets = [
        "vars.size=[64,48]",
        "video.params.frames=6",
        "fcn.params.encoder=resnet18",
        "fcn.params.dim=8",
        "train.params.epochs=3",
        "sample.params.matches=300",
        "sample.params.non_matches=10",
    ];
    let out = tmp.path().join("sweep");
    let args = |cmd: &str| {
        let mut a: Vec<String> = vec![cmd.into(), graph.display().to_string(), "--no-progress".into()];
        for s in sets {
            a.extend(["--set".into(), s.into()]);
        }
        a
    };
    let mut sweep = args("sweep");
    sweep.extend(["--sweep".into(), "train.params.lr=[1.0e-4, 2.0e-4]".into()]);
    sweep.extend(["--out".into(), out.display().to_string()]);
    let child = common::descry()
        .args(&sweep)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .process_group(0)
        .spawn()
        .unwrap();
    let first = out.join("v000/nodes/train/checkpoints/epoch-000.safetensors");
    let t0 = std::time::Instant::now();
    while !first.exists() {
        assert!(t0.elapsed().as_secs() < 600, "no checkpoint appeared");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    assert!(std::process::Command::new("kill").args(["-INT", &pid]).status().unwrap().success());
    let stopped = child.wait_with_output().unwrap();
    let text = common::text(&stopped);
    assert_eq!(stopped.status.code(), Some(130), "{text}");
    assert_eq!(common::read_json(&out.join("v000/run.json"))["status"], "interrupted");
    assert!(!out.join("v001/run.json").exists(), "the second variant never started");
    // The variant's own `descry run` hint comes first; the sweep's is the one to follow.
    let hint = text.lines().find_map(|l| l.strip_prefix("interrupted; continue with: descry sweep ")).expect(&text);
    let hint = format!("sweep {hint}");
    assert!(hint.contains("--sweep 'train.params.lr=[1.0e-4, 2.0e-4]'"), "{hint}");

    let exe = env!("CARGO_BIN_EXE_descry");
    let again = std::process::Command::new("sh")
        .args(["-c", &format!("exec '{exe}' {hint}")])
        .env("DESCRY_NO_CACHE", "1")
        .output()
        .unwrap();
    let text = common::text(&again);
    assert_eq!(again.status.code(), Some(0), "{text}");
    assert!(text.contains("v000 (variant 1/2): resuming"), "{text}");
    for v in ["v000", "v001"] {
        assert_eq!(common::read_json(&out.join(v).join("run.json"))["status"], "succeeded", "{v}");
    }

    let straight = tmp.path().join("straight");
    let mut run = args("run");
    run.extend(["--set".into(), "train.params.lr=1.0e-4".into(), "--out".into(), straight.display().to_string()]);
    let o = common::descry().args(&run).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", common::text(&o));
    let read = |root: &std::path::Path, f: &str| std::fs::read(root.join(f)).unwrap();
    for f in ["nodes/train/loss.csv", "nodes/train/checkpoints/epoch-002.safetensors"] {
        assert!(
            read(&straight, f) == read(&out.join("v000"), f),
            "{f}: the resumed variant differs from a straight run"
        );
    }
}

#[test]
fn sweep_axes_from_the_command_line() {
    let tmp = tempfile::tempdir().unwrap();
    let graph = tmp.path().join("plain.yaml");
    // The sweep section removed: the command line alone makes the variants.
    std::fs::write(&graph, SWEEP.replace("sweep:\n  grid:\n    sift.params.size: [2, 6]\n  seeds: [1, 2]\n", ""))
        .unwrap();
    let g = graph.to_str().unwrap();
    let dry = common::run(&["sweep", g, "--sweep", "sift.params.size=[2, 4, 8]", "--dry-run"]);
    let text = common::text(&dry);
    assert_eq!(dry.status.code(), Some(0), "{text}");
    assert!(text.contains("3 variants") && text.contains("v002  to run       sift.params.size=8"), "{text}");
    let bad = common::run(&["sweep", g, "--sweep", "sift.params.size=3", "--dry-run"]);
    let text = common::text(&bad);
    assert_eq!(bad.status.code(), Some(2), "{text}");
    assert!(
        text.contains("--sweep sift.params.size=3: error: sweep values of `sift.params.size` must be a non-empty list"),
        "{text}"
    );
}

/// `seeds: {values, nodes}` reseeds only the named nodes: the others keep their draw and
/// their cache entries, so the second seed loads them where graph seeds recompute every
/// node that draws from its seed.
#[test]
fn node_seeds_reseed_only_the_named_nodes() {
    let tmp = tempfile::tempdir().unwrap();
    let no_grid = SWEEP.replace("  grid:\n    sift.params.size: [2, 6]\n", "");
    // The render draws its scene from its node seed (no `seed` param of its own).
    let own_seed = no_grid.clone();
    let no_grid = no_grid.replace("frames: 4, seed: 3}", "frames: 4}");
    let cached_of = |base: &str, seeds: &str, name: &str| -> (Vec<String>, String) {
        let graph = tmp.path().join(format!("{name}.yaml"));
        std::fs::write(&graph, base.replace("seeds: [1, 2]", seeds)).unwrap();
        let out = tmp.path().join(name);
        let run = common::descry_cached(&tmp.path().join(format!("cache-{name}")))
            .args(["sweep", graph.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-progress"])
            .current_dir(common::repo())
            .output()
            .unwrap();
        assert_eq!(run.status.code(), Some(0), "{}", common::text(&run));
        let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].starts_with("variant,seed,status,wall_s,cached,eval fp_image,"), "{csv}");
        // The cached column of each variant, in variant order.
        let mut rows: Vec<(String, String)> = lines[1..]
            .iter()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (f[0].to_string(), f[4].to_string())
            })
            .collect();
        rows.sort();
        (rows.into_iter().map(|(_, c)| c).collect(), std::fs::read_to_string(out.join("v001/graph.yaml")).unwrap())
    };
    let (node, graph) = cached_of(&no_grid, "seeds: {values: [1, 2], nodes: [truth]}", "node-seeds");
    assert_eq!(node, ["0/4", "1/4"], "the render is shared; truth and what reads it are drawn again");
    assert!(graph.contains("seed: 2"), "{graph}");
    let (whole, _) = cached_of(&no_grid, "seeds: [1, 2]", "graph-seeds");
    assert_eq!(whole, ["0/4", "0/4"], "a graph seed reaches every node that draws from its seed");
    let (kept, _) = cached_of(&own_seed, "seeds: [1, 2]", "graph-seeds-own");
    assert_eq!(kept, ["0/4", "1/4"], "a render with a seed param of its own does not draw from the node's");

    // Naming a node that draws nothing is allowed, and warned of.
    let idle = tmp.path().join("idle.yaml");
    std::fs::write(&idle, no_grid.replace("seeds: [1, 2]", "seeds: {values: [1, 2], nodes: [truth, sift]}")).unwrap();
    let out = common::run(&["sweep", idle.to_str().unwrap(), "--dry-run"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(
        text.contains("warning: the sweep's seeds name `sift` (baseline.dense_sift), which draws nothing"),
        "{text}"
    );
    assert!(!text.contains("name `truth`"), "truth.matches draws from its seed: {text}");

    let bad = tmp.path().join("bad.yaml");
    std::fs::write(&bad, no_grid.replace("seeds: [1, 2]", "seeds: {values: [1, 2], nodes: [truht]}")).unwrap();
    let out = common::run(&["sweep", bad.to_str().unwrap(), "--dry-run"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(2), "{text}");
    assert!(text.contains("bad.yaml:4:35") && text.contains("names `truht`, which is not a node"), "{text}");
    assert!(text.contains("did you mean `truth`?"), "{text}");
}

/// The paper graph's own sweep: draws of its training nodes, settings added on the command
/// line varying on the same draws.
#[test]
fn the_paper_graph_sweeps_draws_of_its_training_side() {
    let dry = common::run(&["sweep", "graphs/paper.yaml", "--dry-run"]);
    let text = common::text(&dry);
    assert_eq!(dry.status.code(), Some(0), "{text}");
    let draw = |s: u32| {
        ["drill_sample", "figure_sample", "drill_fcn", "figure_fcn", "drill_train", "figure_train"]
            .map(|n| format!("{n}.seed={s}"))
            .join(" ")
    };
    assert!(text.contains("3 variants") && text.contains(&format!("v002  to run       {}", draw(3))), "{text}");
    let dry =
        common::run(&["sweep", "graphs/paper.yaml", "--sweep", "loss.params.background_weight=[1, 10]", "--dry-run"]);
    let text = common::text(&dry);
    assert_eq!(dry.status.code(), Some(0), "{text}");
    assert!(text.contains("6 variants"), "{text}");
    assert!(text.contains(&format!("v004  to run       loss.params.background_weight=10 {}", draw(2))), "{text}");
}

#[test]
fn only_restricts_every_variant_and_a_bad_pattern_stops_the_sweep_before_it_runs() {
    let (_tmp, graph, out) = tiny_sweep();
    let (g, o) = (graph.to_str().unwrap(), out.to_str().unwrap());
    let bad = common::run(&["sweep", g, "--out", o, "--only", "sfit"]);
    let text = common::text(&bad);
    assert_eq!(bad.status.code(), Some(2), "{text}");
    assert!(text.contains("`--only sfit` names no node of graph `tiny-sweep`") && text.contains("`sift`"), "{text}");
    assert!(!out.exists(), "nothing ran");

    let run = common::run(&["sweep", g, "--out", o, "--no-progress", "--only", "sift"]);
    assert_eq!(run.status.code(), Some(0), "{}", common::text(&run));
    for v in ["v000", "v001", "v002", "v003"] {
        let record = common::read_json(&out.join(v).join("run.json"));
        let ids: Vec<&str> = record["nodes"].as_array().unwrap().iter().map(|n| n["id"].as_str().unwrap()).collect();
        assert_eq!(ids, ["video", "truth", "sift"], "{v}");
        assert_eq!(record["only"], serde_json::json!(["sift"]), "{v}");
    }
}

/// A sweep directory that holds another sweep's runs (other `--sweep` values, another
/// `--set`, fewer variants) is refused before anything is written, with what differs; a
/// variant is skipped only when its resolved graph is the one asked for now, and
/// `--overwrite` replaces the rest.
#[test]
fn a_sweep_over_other_values_is_refused_rather_than_skipped() {
    let tmp = tempfile::tempdir().unwrap();
    let graph = tmp.path().join("plain.yaml");
    std::fs::write(&graph, SWEEP.replace("sweep:\n  grid:\n    sift.params.size: [2, 6]\n  seeds: [1, 2]\n", ""))
        .unwrap();
    let out = tmp.path().join("S");
    let (g, o) = (graph.to_str().unwrap(), out.to_str().unwrap());
    let sweep = |extra: &[&str]| {
        let mut a = vec!["sweep", g, "--out", o, "--no-progress"];
        a.extend_from_slice(extra);
        common::run(&a)
    };
    let first = sweep(&["--sweep", "sift.params.size=[2, 6]"]);
    assert_eq!(first.status.code(), Some(0), "{}", common::text(&first));
    let listing = std::fs::read(out.join("sweep.json")).unwrap();

    for (extra, want) in [
        (vec!["--sweep", "sift.params.size=[3, 5]"], "v000: its graph.yaml differs at line"),
        (vec!["--sweep", "sift.params.size=[2, 6]", "--set", "video.params.frames=5"], "v001: its graph.yaml differs"),
        (vec!["--sweep", "sift.params.size=[2]"], "v001: not a variant of this sweep (it has 1)"),
    ] {
        let again = sweep(&extra);
        let text = common::text(&again);
        assert_eq!(again.status.code(), Some(2), "{extra:?}: {text}");
        assert!(text.contains("holds results of another sweep; nothing was run") && text.contains(want), "{text}");
        assert!(text.contains("another --out") && text.contains("--overwrite"), "{text}");
        assert!(!text.contains("done before, skipped"), "{text}");
        assert_eq!(std::fs::read(out.join("sweep.json")).unwrap(), listing, "{extra:?}: sweep.json kept");
    }
    let graph_of = |v: &str| std::fs::read_to_string(out.join(v).join("graph.yaml")).unwrap();
    assert!(graph_of("v000").contains("size: 2"), "{}", graph_of("v000"));

    // The dry run names the variants that differ.
    let dry = sweep(&["--sweep", "sift.params.size=[3, 6]", "--dry-run"]);
    let text = common::text(&dry);
    assert!(text.contains("v000  differs") && text.contains("v001  succeeded"), "{text}");

    let same = sweep(&["--sweep", "sift.params.size=[2, 6]"]);
    assert_eq!(common::text(&same).matches("done before, skipped").count(), 2, "{}", common::text(&same));

    let replaced = sweep(&["--sweep", "sift.params.size=[3, 6]", "--overwrite"]);
    let text = common::text(&replaced);
    assert_eq!(replaced.status.code(), Some(0), "{text}");
    assert!(text.contains("v000 (variant 1/2): held another graph's run; replaced"), "{text}");
    assert!(text.contains("v001 (variant 2/2, about ") && text.contains("left): done before"), "{text}");
    assert!(text.contains("| v000 | 3 | succeeded |"), "the table is printed at the end: {text}");
    assert!(graph_of("v000").contains("size: 3"), "{}", graph_of("v000"));
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(md.contains("| v000 | 3 |"), "{md}");

    let fewer = sweep(&["--sweep", "sift.params.size=[3]", "--overwrite"]);
    assert_eq!(fewer.status.code(), Some(0), "{}", common::text(&fewer));
    assert!(!out.join("v001").exists(), "the stray variant is removed");
}

#[test]
fn a_variant_whose_graph_changed_after_validation_is_not_run() {
    // The sweep hands each variant the digest of the graph it validated; a file edited in
    // between resolves to another graph, and the run refuses before anything is written.
    let (_tmp, graph, out) = tiny_sweep();
    let run = common::run(&[
        "run",
        graph.to_str().unwrap(),
        "--out",
        out.join("v000").to_str().unwrap(),
        "--expect-resolved",
        "0000",
    ]);
    let text = common::text(&run);
    assert_eq!(run.status.code(), Some(2), "{text}");
    assert!(text.contains("resolves to another graph than when the sweep validated it"), "{text}");
    assert!(!out.join("v000").exists(), "nothing was written");
}

#[test]
fn a_slurm_sweep_without_sbatch_is_refused_before_anything_is_submitted() {
    let (tmp, graph, out) = tiny_sweep();
    let empty = tmp.path().join("bin");
    std::fs::create_dir_all(&empty).unwrap();
    let run = common::descry()
        .args(["sweep", graph.to_str().unwrap(), "--out", out.to_str().unwrap(), "--executor", "slurm"])
        .env("PATH", &empty)
        .output()
        .unwrap();
    let text = common::text(&run);
    assert_eq!(run.status.code(), Some(1), "{text}");
    assert!(text.contains("and `sbatch`, `squeue` and `scancel` are not on PATH; nothing was submitted"), "{text}");
    assert!(text.contains("drop --executor slurm"), "{text}");
    assert!(!out.exists(), "nothing written");

    // A dry run needs no Slurm: it says what would be submitted.
    let dry = common::descry()
        .args(["sweep", graph.to_str().unwrap(), "--out", out.to_str().unwrap(), "--executor", "slurm"])
        .args(["--dry-run", "--jobs", "2", "--sbatch-arg=--partition=cpu"])
        .env("PATH", &empty)
        .output()
        .unwrap();
    let text = common::text(&dry);
    assert_eq!(dry.status.code(), Some(0), "{text}");
    assert!(
        text.contains("would submit one job array of 4 task(s): sbatch --array=0,1,2,3%2 --partition=cpu"),
        "{text}"
    );
}
