//! `descry run`, `descry graph` and `descry ops` end to end on the built CLI.

mod common;

use std::path::Path;

fn run_quickstart(out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["run", "graphs/quickstart.yaml", "--no-progress", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    common::run(&args)
}

fn files_under(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for node in std::fs::read_dir(dir).unwrap() {
        let node = node.unwrap().path();
        for f in std::fs::read_dir(&node).unwrap() {
            let f = f.unwrap().path();
            let name = f.strip_prefix(dir).unwrap().display().to_string();
            out.push((name, std::fs::read(&f).unwrap()));
        }
    }
    out.sort();
    out
}

#[test]
fn quickstart_runs_and_records_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = run_quickstart(&tmp.path().join("run"), &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let run = tmp.path().join("run");
    let record = common::read_json(&run.join("run.json"));
    assert_eq!(record["status"], "succeeded");
    assert_eq!(record["graph"], "quickstart");
    let nodes = record["nodes"].as_array().unwrap();
    assert_eq!(nodes.len(), 5);
    for n in nodes {
        assert_eq!(n["status"], "succeeded", "{n}");
        assert!(n["wall_ms"].as_f64().unwrap() >= 0.0);
        assert!(n["finished_ms"].as_f64().unwrap() >= n["started_ms"].as_f64().unwrap());
        assert_eq!(n["op_version"], 1);
    }
    assert_eq!(nodes[1]["params"]["filter"], "lanczos3", "params are recorded with defaults filled in");
    assert_eq!(nodes[1]["outputs"]["frames"], "8 frames 48×36 at 30 fps");
    assert_eq!(nodes[2]["outputs"]["frames"], "4 frames 96×72 at 15 fps");
    let resolved = std::fs::read_to_string(run.join("graph.yaml")).unwrap();
    assert!(resolved.contains("- 48") && !resolved.contains("${vars"), "{resolved}");
    assert!(run.join("log.txt").exists());
    let small = image::open(run.join("nodes/write_small/small_000003.png")).unwrap();
    assert_eq!((small.width(), small.height()), (48, 36));
    assert_eq!(std::fs::read_dir(run.join("nodes/write_every_other")).unwrap().count(), 4);
}

#[test]
fn one_and_two_threads_give_identical_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("t1");
    let b = tmp.path().join("t2");
    assert_eq!(run_quickstart(&a, &["--threads", "1"]).status.code(), Some(0));
    assert_eq!(run_quickstart(&b, &["--threads", "2"]).status.code(), Some(0));
    let fa = files_under(&a.join("nodes"));
    assert_eq!(fa.len(), 12);
    assert_eq!(fa, files_under(&b.join("nodes")));
    let ra = common::read_json(&a.join("run.json"));
    let rb = common::read_json(&b.join("run.json"));
    assert_eq!(ra["threads"], 1);
    assert_eq!(rb["threads"], 2);
    for (x, y) in ra["nodes"].as_array().unwrap().iter().zip(rb["nodes"].as_array().unwrap()) {
        assert_eq!(x["seed"], y["seed"]);
        assert_eq!(x["params"], y["params"]);
    }
}

#[test]
fn a_node_seed_override_reseeds_that_node_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let (plain, seeded) = (tmp.path().join("plain"), tmp.path().join("seeded"));
    assert_eq!(run_quickstart(&plain, &[]).status.code(), Some(0));
    let out = run_quickstart(&seeded, &["--set", "every_other.seed=5"]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let a = common::read_json(&plain.join("run.json"));
    let b = common::read_json(&seeded.join("run.json"));
    let (a, b) = (a["nodes"].as_array().unwrap(), b["nodes"].as_array().unwrap());
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        if x["id"] == "every_other" {
            assert_ne!(x["seed"], y["seed"], "{x} {y}");
        } else {
            assert_eq!(x["seed"], y["seed"], "{x} {y}");
        }
    }
    let bad = run_quickstart(&tmp.path().join("bad"), &["--set", "every_other.seed=-1"]);
    assert_eq!(bad.status.code(), Some(2), "{}", common::text(&bad));
    assert!(common::text(&bad).contains("`seed` must be a non-negative integer, found -1"), "{}", common::text(&bad));
}

#[test]
fn overrides_change_params_and_swap_operators() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let out = run_quickstart(&run, &["--set", "vars.size=[24, 18]", "--set", "every_other.params.step=4"]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let record = common::read_json(&run.join("run.json"));
    assert_eq!(record["nodes"][1]["outputs"]["frames"], "8 frames 24×18 at 30 fps");
    assert_eq!(record["nodes"][2]["outputs"]["frames"], "2 frames 96×72 at 7.5 fps");
    // Swapping an operator is a one-line change too: a resize in place of the select.
    let swapped = tmp.path().join("swapped");
    let out = run_quickstart(
        &swapped,
        &["--set", "every_other.op=frames.resize", "--set", "every_other.params={size: [10, 10]}"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let record = common::read_json(&swapped.join("run.json"));
    assert_eq!(record["nodes"][2]["op"], "frames.resize");
    assert_eq!(record["nodes"][2]["outputs"]["frames"], "8 frames 10×10 at 30 fps");
}

#[test]
fn a_failing_node_is_named_and_the_run_is_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let out = run_quickstart(&run, &["--set", "frames.params.dir=no/such/folder"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("error: node `frames` (source.images) failed: frame folder"), "{text}");
    assert!(text.contains("no/such/folder` does not exist"), "{text}");
    assert!(text.contains("= help: set `dir` to a folder of frames"), "{text}");
    assert!(!text.contains("panicked"), "{text}");
    let record = common::read_json(&run.join("run.json"));
    assert_eq!(record["status"], "failed");
    assert_eq!(record["nodes"][0]["status"], "failed");
    assert_eq!(record["nodes"][4]["status"], "cancelled");
}

#[test]
fn an_existing_run_is_never_overwritten_silently() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    assert_eq!(run_quickstart(&run, &[]).status.code(), Some(0));
    let again = run_quickstart(&run, &[]);
    let text = common::text(&again);
    assert_eq!(again.status.code(), Some(1));
    assert!(text.contains("already holds a run") && text.contains("--overwrite"), "{text}");
    assert_eq!(run_quickstart(&run, &["--overwrite"]).status.code(), Some(0));
}

#[test]
fn graph_export_prints_mermaid_and_dot() {
    let out = common::run(&["graph", "graphs/quickstart.yaml"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.starts_with("flowchart LR\n"), "{text}");
    assert!(text.contains("frames -->|\"frames → frames : frames\"| small"), "{text}");
    let out = common::run(&["graph", "graphs/quickstart.yaml", "--format", "dot"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.starts_with("digraph \"quickstart\" {"), "{text}");
    assert!(text.contains("\"small\" -> \"write_small\""), "{text}");
}

#[test]
fn ops_list_and_describe() {
    let out = common::run(&["ops", "list"]);
    let text = String::from_utf8_lossy(&out.stdout);
    for name in ["source.images", "frames.resize", "frames.select", "io.write_images"] {
        assert!(text.contains(name), "{text}");
    }
    let out = common::run(&["ops", "describe", "source.images"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("dir: path (required)"), "{text}");
    assert!(text.contains("step: integer ≥ 0 (default 1)"), "{text}");
    assert!(text.contains("frames (frames)"), "{text}");
    let out = common::run(&["ops", "describe", "frames.resize", "--json"]);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["params"][1]["default"], "triangle");
    assert_eq!(json["growable_params"], serde_json::json!([]));
    let out = common::run(&["ops", "describe", "train.fit"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("extend: `epochs` may grow when `descry run --extend RUN_DIR`"), "{text}");
    let out = common::run(&["ops", "describe", "frames.resise"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(common::text(&out).contains("did you mean `frames.resize`?"));
}

#[test]
fn keep_going_runs_what_does_not_read_from_a_failure() {
    // `late` keeps none of the four frames and fails at run time; `write_late` reads from it.
    // With --keep-going, the other branch still writes its frames; the run still fails,
    // and the record and the summary name the failure and what it kept from running.
    let tmp = tempfile::tempdir().unwrap();
    let graph = "version: 1\nnodes:\n  video: {op: source.render, params: {size: [32, 24], frames: 4}}\n  \
        write: {op: io.write_images, in: {frames: video.frames}}\n  \
        late: {op: frames.select, in: {frames: video.frames}, params: {start: 10}}\n  \
        write_late: {op: io.write_images, in: {frames: late.frames}}\n";
    let plain = common::run_graph(tmp.path(), "g.yaml", graph, &[]);
    assert_eq!(plain.status.code(), Some(1), "{}", common::text(&plain));

    let path = tmp.path().join("g.yaml");
    let run = tmp.path().join("kept");
    let kept =
        common::run(&["run", path.to_str().unwrap(), "--keep-going", "--no-progress", "--out", run.to_str().unwrap()]);
    let text = common::text(&kept);
    assert_eq!(kept.status.code(), Some(1), "{text}");
    assert!(run.join("nodes/write/000003.png").exists(), "the other branch wrote its frames: {text}");
    assert!(text.contains("node `late` (frames.select) failed"), "{text}");
    let record = common::read_json(&run.join("run.json"));
    assert_eq!(common::node(&record, "write")["status"], "succeeded");
    assert_eq!(common::node(&record, "write_late")["error"], "not run: it reads from `late`, which failed");
}
