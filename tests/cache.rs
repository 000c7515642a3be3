//! The node cache end to end: a sweep computes its shared upstream nodes once, a re-run
//! with a downstream change takes the rest from the cache, a corrupted entry is detected
//! and recomputed (same results), an edited input file invalidates its source, a node that
//! draws nothing is found under another id or graph seed, and `descry cache ls|gc` and
//! `--no-cache` do what they say.

mod common;

use std::path::Path;
use std::process::Output;

const GRAPH: &str = "version: 1\nname: tiny-cache\nnodes:\n  video: {op: source.render, params: {size: [48, 36], frames: 4, seed: 3}}\n  truth: {op: truth.matches, in: {coords: video.coords}, params: {pairs: random, count: 2, queries: 50}}\n  sift: {op: baseline.dense_sift, in: {frames: video.frames, matches: [truth.matches]}, params: {size: 2}}\n  eval: {op: eval.correspondence, in: {descriptors: sift.descriptors, matches: truth.matches, masks: video.masks}}\n";

fn cached(cache: &Path, dir: &Path, args: &[&str]) -> Output {
    common::descry_cached(cache).args(args).current_dir(dir).output().expect("descry starts")
}

/// node id → its `cache` field in run.json.
fn uses(run_dir: &Path) -> Vec<(String, String)> {
    let record = common::read_json(&run_dir.join("run.json"));
    record["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| (n["id"].as_str().unwrap().to_string(), n["cache"].as_str().unwrap_or("-").to_string()))
        .collect()
}

fn use_of(run_dir: &Path, node: &str) -> String {
    uses(run_dir).into_iter().find(|(id, _)| id == node).map(|(_, u)| u).unwrap_or_default()
}

fn metrics(run_dir: &Path) -> serde_json::Value {
    common::read_json(&run_dir.join("nodes/eval/metrics.json"))
}

#[test]
fn a_sweep_computes_shared_upstream_nodes_once() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let graph = tmp.path().join("g.yaml");
    std::fs::write(&graph, format!("{GRAPH}sweep:\n  grid:\n    sift.params.size: [2, 6]\n")).unwrap();
    let g = graph.to_str().unwrap();

    let run = cached(&cache, tmp.path(), &["sweep", g, "--out", "s1", "--no-progress"]);
    assert_eq!(run.status.code(), Some(0), "{}", common::text(&run));
    let s1 = tmp.path().join("s1");
    assert_eq!(use_of(&s1.join("v000"), "video"), "stored");
    assert_eq!(use_of(&s1.join("v000"), "eval"), "-", "evaluations are not cached");
    // The second variant changes only SIFT: rendering and ground truth come from the first.
    assert_eq!(use_of(&s1.join("v001"), "video"), "loaded");
    assert_eq!(use_of(&s1.join("v001"), "truth"), "loaded");
    assert_eq!(use_of(&s1.join("v001"), "sift"), "stored");
    let csv = std::fs::read_to_string(s1.join("results.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains(",cached,"), "{csv}");

    // The same sweep into a new folder: the dry run says everything but eval is cached …
    let dry = cached(&cache, tmp.path(), &["sweep", g, "--out", "s2", "--dry-run"]);
    let text = common::text(&dry);
    assert!(text.contains("cached: video, truth, sift") && text.contains("runs: eval"), "{text}");
    // … and the run takes it from there, with the same numbers.
    let run = cached(&cache, tmp.path(), &["sweep", g, "--out", "s2", "--no-progress"]);
    assert_eq!(run.status.code(), Some(0), "{}", common::text(&run));
    let s2 = tmp.path().join("s2");
    for v in ["v000", "v001"] {
        assert_eq!(use_of(&s2.join(v), "sift"), "loaded", "{v}");
        assert_eq!(use_of(&s2.join(v), "video"), "loaded", "{v}: eval reads its masks");
        assert_eq!(use_of(&s2.join(v), "truth"), "loaded", "{v}");
        assert_eq!(metrics(&s2.join(v)), metrics(&s1.join(v)), "{v}: cached inputs, same results");
    }
    let csv = std::fs::read_to_string(s2.join("results.csv")).unwrap();
    assert!(csv.contains(",3/4,"), "three of four nodes from the cache: {csv}");

    // A dry run of a fresh cache says what an earlier variant will provide.
    let fresh = tmp.path().join("fresh-cache");
    let dry = cached(&fresh, tmp.path(), &["sweep", g, "--out", "s3", "--dry-run"]);
    let text = common::text(&dry);
    assert!(text.contains("from earlier variants: video (v000), truth (v000)"), "{text}");
}

#[test]
fn a_corrupted_entry_is_recomputed_with_the_same_results() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    std::fs::write(tmp.path().join("g.yaml"), GRAPH).unwrap();
    let first = cached(&cache, tmp.path(), &["run", "g.yaml", "--out", "r1", "--no-progress"]);
    assert_eq!(first.status.code(), Some(0), "{}", common::text(&first));

    // Flip bytes in the middle of SIFT's stored descriptors (size unchanged).
    let entry = std::fs::read_dir(cache.join("entries"))
        .unwrap()
        .flat_map(|shard| std::fs::read_dir(shard.unwrap().path()).unwrap())
        .map(|e| e.unwrap().path())
        .find(|dir| {
            std::fs::read_to_string(dir.join("entry.json")).unwrap().contains("\"op\": \"baseline.dense_sift\"")
        })
        .expect("SIFT's entry");
    let bin = entry.join("descriptors.bin");
    let mut bytes = std::fs::read(&bin).unwrap();
    let mid = bytes.len() / 2;
    for b in &mut bytes[mid..mid + 16] {
        *b ^= 0x5a;
    }
    std::fs::write(&bin, bytes).unwrap();

    let second = cached(&cache, tmp.path(), &["run", "g.yaml", "--out", "r2", "--no-progress"]);
    let text = common::text(&second);
    assert_eq!(second.status.code(), Some(0), "{text}");
    assert!(text.contains("the entry of `sift` was corrupt") && text.contains("checksum"), "{text}");
    let r2 = tmp.path().join("r2");
    assert_eq!(use_of(&r2, "sift"), "stored", "recomputed and stored again");
    assert_eq!(metrics(&r2), metrics(&tmp.path().join("r1")));
    let record = common::read_json(&r2.join("run.json"));
    assert_eq!(record["cache_corrupt"][0][0], "sift");

    let third = cached(&cache, tmp.path(), &["run", "g.yaml", "--out", "r3", "--no-progress"]);
    assert_eq!(third.status.code(), Some(0));
    assert_eq!(use_of(&tmp.path().join("r3"), "sift"), "loaded", "the rewritten entry is good");
}

#[test]
fn a_node_that_draws_nothing_is_found_under_another_id_or_graph_seed() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let run = |yaml: &str, out: &str| {
        std::fs::write(tmp.path().join(format!("{out}.yaml")), yaml).unwrap();
        let o = cached(&cache, tmp.path(), &["run", &format!("{out}.yaml"), "--out", out, "--no-progress"]);
        assert_eq!(o.status.code(), Some(0), "{}", common::text(&o));
        tmp.path().join(out)
    };
    let r1 = run(GRAPH, "r1");
    assert_eq!(use_of(&r1, "sift"), "stored");
    // Dense SIFT under a new id: its key has no seed, so it is the same entry.
    let renamed = GRAPH.replace("  sift:", "  dense:").replace("sift.descriptors", "dense.descriptors");
    let r2 = run(&renamed, "r2");
    assert_eq!(use_of(&r2, "dense"), "loaded");
    assert_eq!(metrics(&r2), metrics(&r1), "the same descriptors, the same numbers");
    // Another graph seed: the render has a seed param of its own and stays; the random
    // pairs of truth.matches are drawn from the node's seed, so they and SIFT run again.
    let r3 = run(&GRAPH.replace("name: tiny-cache\n", "name: tiny-cache\nseed: 9\n"), "r3");
    assert_eq!(use_of(&r3, "video"), "loaded");
    assert_eq!(use_of(&r3, "truth"), "stored");
    assert_eq!(use_of(&r3, "sift"), "stored");
}

#[test]
fn an_edited_input_file_invalidates_its_source() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let frames = common::moving_shapes(3, 40, 30);
    common::write_frames(&tmp.path().join("frames"), &frames);
    let yaml = "version: 1\nnodes:\n  video: {op: source.images, params: {dir: frames}}\n  flow: {op: flow.farneback, in: {frames: video.frames}}\n  out: {op: io.write_images, in: {frames: video.frames}, params: {dir: out, overwrite: true}}\n";
    std::fs::write(tmp.path().join("g.yaml"), yaml).unwrap();
    let run = |out: &str| {
        let o = cached(&cache, tmp.path(), &["run", "g.yaml", "--out", out, "--no-progress"]);
        assert_eq!(o.status.code(), Some(0), "{}", common::text(&o));
        tmp.path().join(out)
    };
    assert_eq!(use_of(&run("r1"), "video"), "stored");
    let r2 = run("r2");
    assert_eq!(use_of(&r2, "video"), "loaded", "the writer still runs and needs the frames");
    assert_eq!(use_of(&r2, "flow"), "skipped", "nothing that runs needs the flow");
    // The same names, one image changed: the source and everything after it run again.
    let mut edited = frames[1].clone();
    edited.put_pixel(5, 5, image::Rgb([1, 2, 3]));
    edited.save(tmp.path().join("frames/000001.png")).unwrap();
    let r3 = run("r3");
    assert_eq!(use_of(&r3, "video"), "stored");
    assert_eq!(use_of(&r3, "flow"), "stored");
}

#[test]
fn cache_ls_gc_and_no_cache() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    std::fs::write(tmp.path().join("g.yaml"), GRAPH).unwrap();
    let off = cached(&cache, tmp.path(), &["run", "g.yaml", "--out", "r0", "--no-progress", "--no-cache"]);
    assert_eq!(off.status.code(), Some(0));
    assert!(uses(&tmp.path().join("r0")).iter().all(|(_, u)| u == "-"), "--no-cache: nothing stored or read");
    assert!(!cache.exists());

    let on = cached(&cache, tmp.path(), &["run", "g.yaml", "--out", "r1", "--no-progress"]);
    assert_eq!(on.status.code(), Some(0));
    let ls = cached(&cache, tmp.path(), &["cache", "ls"]);
    let text = common::text(&ls);
    assert_eq!(ls.status.code(), Some(0), "{text}");
    assert!(text.contains("3 entries"), "{text}");
    assert!(
        text.contains("(limit 20.0 GiB, the default; DESCRY_CACHE_MAX_SIZE sets another"),
        "the limit is stated: {text}"
    );
    for op in ["source.render", "truth.matches", "baseline.dense_sift"] {
        assert!(text.contains(op), "{op} in {text}");
    }
    let gc = cached(&cache, tmp.path(), &["cache", "gc"]);
    assert!(common::text(&gc).contains("removed 0 entries"), "{}", common::text(&gc));
    let gc = cached(&cache, tmp.path(), &["cache", "gc", "--max-size", "1K"]);
    assert!(common::text(&gc).contains("kept 0") || common::text(&gc).contains("kept 1"), "{}", common::text(&gc));
    let gc = cached(&cache, tmp.path(), &["cache", "gc", "--all"]);
    assert!(common::text(&gc).contains("kept 0 (0 B)"), "{}", common::text(&gc));
    let ls = cached(&cache, tmp.path(), &["cache", "ls"]);
    assert!(common::text(&ls).contains("0 entries"));
    let bad = cached(&cache, tmp.path(), &["cache", "gc", "--older-than", "3w"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(common::text(&bad).contains("unknown unit"), "{}", common::text(&bad));
}

#[test]
fn only_runs_the_targets_and_what_they_read_with_the_whole_graphs_cache_keys() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    std::fs::write(tmp.path().join("g.yaml"), GRAPH).unwrap();
    let part = cached(&cache, tmp.path(), &["run", "g.yaml", "--out", "r0", "--no-progress", "--only", "s*t"]);
    assert_eq!(part.status.code(), Some(0), "{}", common::text(&part));
    let ran: Vec<String> = uses(&tmp.path().join("r0")).into_iter().map(|(id, _)| id).collect();
    assert_eq!(ran, ["video", "truth", "sift"], "the target and its upstream nodes, in file order");
    assert!(!tmp.path().join("r0/nodes/eval").exists());
    assert_eq!(common::read_json(&tmp.path().join("r0/run.json"))["only"], serde_json::json!(["s*t"]));

    // The whole graph afterwards finds all three in the cache: the same keys.
    let whole = cached(&cache, tmp.path(), &["run", "g.yaml", "--out", "r1", "--no-progress"]);
    assert_eq!(whole.status.code(), Some(0), "{}", common::text(&whole));
    for node in ["video", "truth", "sift"] {
        assert_eq!(use_of(&tmp.path().join("r1"), node), "loaded", "{node}");
    }
    assert!(metrics(&tmp.path().join("r1")).is_object(), "the evaluation ran on them");

    let typo = cached(&cache, tmp.path(), &["run", "g.yaml", "--out", "r2", "--no-progress", "--only", "evl"]);
    let text = common::text(&typo);
    assert_eq!(typo.status.code(), Some(2), "{text}");
    assert!(
        text.contains("`--only evl` names no node of graph `tiny-cache`") && text.contains("did you mean `eval`?"),
        "{text}"
    );
    assert!(!tmp.path().join("r2").exists(), "nothing is created for a refused run");
}

#[test]
fn a_join_is_never_stored_and_is_made_again_from_its_inputs_entries() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let yaml = "version: 1\nnodes:\n  v: {op: source.render, params: {size: [40, 32], frames: 3, seed: 3}}\n  \
        m1: {op: model.fcn, params: {encoder: resnet18, dim: 3}}\n  \
        m2: {op: model.fcn, params: {encoder: resnet18, dim: 5}}\n  \
        d1: {op: model.describe, in: {model: m1.model, frames: v.frames}}\n  \
        d2: {op: model.describe, in: {model: m2.model, frames: v.frames}}\n  \
        j: {op: model.ensemble, in: {descriptors: [d1.descriptors, d2.descriptors]}, params: {precision: f16}}\n  \
        t: {op: truth.matches, in: {coords: v.coords}, params: {pairs: consecutive, queries: 20}}\n  \
        eval: {op: eval.correspondence, in: {descriptors: j.descriptors, matches: t.matches}}\n";
    std::fs::write(tmp.path().join("g.yaml"), yaml).unwrap();
    let run = |out: &str| {
        let o = cached(&cache, tmp.path(), &["run", "g.yaml", "--out", out, "--no-progress"]);
        assert_eq!(o.status.code(), Some(0), "{}", common::text(&o));
        tmp.path().join(out)
    };
    let r1 = run("r1");
    assert_eq!(use_of(&r1, "d1"), "stored");
    assert_eq!(use_of(&r1, "j"), "recomputed");
    let ls = common::text(&cached(&cache, tmp.path(), &["cache", "ls"]));
    assert!(ls.contains("model.describe") && !ls.contains("model.ensemble"), "the join has no entry: {ls}");
    // The evaluation runs again (it is not cached), so the join is made again from the
    // descriptions' entries, to the same numbers.
    let r2 = run("r2");
    assert_eq!(use_of(&r2, "j"), "recomputed");
    assert_eq!(use_of(&r2, "d1"), "loaded");
    assert_eq!(use_of(&r2, "d2"), "loaded");
    assert_eq!(metrics(&r1), metrics(&r2));
    let describe = common::text(&common::run(&["ops", "describe", "model.ensemble"]));
    assert!(describe.contains("never cached (its outputs are views of its inputs"), "{describe}");
}
