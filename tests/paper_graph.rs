//! The paper's four tests (graphs/paper.yaml) end to end at a tiny size: rendering,
//! training, learned and SIFT descriptors through the same metric code, the tables in the
//! paper's layout, figures, tracking video, and `descry report`.

mod common;

const TINY: &[&str] = &[
    "--set",
    "vars.size=[64,48]",
    "--set",
    "vars.frames=8",
    "--set",
    "vars.train_end=4",
    "--set",
    "vars.epochs=1",
    "--set",
    "vars.encoder=resnet18",
    "--set",
    "vars.pairs=2",
    "--set",
    "vars.queries=50",
];

#[test]
fn the_paper_graph_writes_tables_figures_tracking_and_a_report() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let mut args = vec!["run", "graphs/paper.yaml", "--no-progress", "--out", run.to_str().unwrap()];
    args.extend_from_slice(TINY);
    let out = common::run(&args);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");

    let md = std::fs::read_to_string(run.join("results.md")).unwrap();
    for section in ["## Test 1", "## Test 2", "## Test 3", "## Test 4"] {
        assert!(md.contains(section), "{section} missing:\n{md}");
    }
    assert!(md.contains("| Method | drill | figure |"), "{md}");
    assert!(md.contains("same bg, Train-Train | same bg, Train-Test | same bg, Test-Test | different bg, Train-Train"));
    // Every cell of Table 1 is filled, for both methods and both variants (image, object).
    let table_rows: Vec<&str> =
        md.lines().filter(|l| l.starts_with("| ours | drill |") || l.starts_with("| SIFT | drill |")).collect();
    assert!(table_rows.len() >= 4, "{md}");
    for row in table_rows.iter().filter(|r| r.matches('|').count() == 9) {
        assert!(!row.contains("| – |"), "an empty cell: {row}");
    }

    let json = common::read_json(&run.join("results.json"));
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 20, "one row per evaluation");
    let sift_tt = rows
        .iter()
        .find(|r| r["method"] == "SIFT" && r["background"] == "different" && r["split"] == "test-test")
        .unwrap();
    let fp = sift_tt["fp_image"]["mean"].as_f64().unwrap();
    assert!((0.0..=100.0).contains(&fp), "{sift_tt}");
    let keypoints = rows.iter().find(|r| r["method"] == "SIFT" && r["test"] == "keypoints").unwrap();
    assert!(keypoints["fp_image"]["mean"].is_null(), "sparse SIFT has no percentile: {keypoints}");
    assert!(keypoints["queries"].as_u64().unwrap() > 0);

    for fig in ["test1-cumulative.png", "test3-pixelwise.png", "test4-errors.png"] {
        let img = image::open(run.join("figures").join(fig)).unwrap();
        assert_eq!((img.width(), img.height()), (720, 450), "{fig}");
    }
    let figure = image::open(run.join("nodes/drill_figure/figure.png")).unwrap();
    assert_eq!(figure.height(), 2 * 48 + 4, "frames above descriptor images");
    let track = std::fs::metadata(run.join("nodes/drill_track/tracking.mp4")).unwrap();
    assert!(track.len() > 1000, "an encoded video");
    let csv = std::fs::read_to_string(run.join("nodes/drill_track/tracking.csv")).unwrap();
    // 7 other frames of the office video and 8 of the clutter video.
    assert_eq!(csv.lines().count(), 1 + 7 + 8, "{csv}");

    let out = common::run(&["report", run.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let html = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<h2>Test 2 — random frame pairs, train/test × background (paper Table 1)</h2>"));
    assert!(html.contains("<td>SIFT</td>"));
    assert!(html.matches("data:image/png;base64,").count() >= 5, "figures and node images embedded");
    assert!(html.contains("data:video/mp4;base64,"), "the tracking video embedded");
    assert!(!html.contains("src=\"nodes/"), "self-contained: nothing linked");
    assert!(
        html.contains("<h2>Evaluations</h2>") && html.contains("<th class=\"num\">PCK@10 %</th>"),
        "every evaluation node's figures, on the object and in pixels"
    );
}

#[test]
fn report_refuses_a_folder_that_is_no_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = common::run(&["report", tmp.path().to_str().unwrap()]);
    assert_ne!(out.status.code(), Some(0));
    assert!(common::text(&out).contains("is not a run directory (no readable run.json)"), "{}", common::text(&out));
}

#[test]
fn pairs_across_videos_need_the_second_videos_descriptors() {
    let tmp = tempfile::tempdir().unwrap();
    let yaml = "version: 1\nnodes:\n  a: {op: source.render, params: {size: [48, 36], frames: 4, seed: 3}}\n  \
        b: {op: source.render, params: {size: [48, 36], frames: 4, seed: 3, background: clutter}}\n  \
        t: {op: truth.matches, in: {coords: a.coords, coords_b: b.coords}, params: {pairs: consecutive, gap: 0, queries: 20}}\n  \
        s: {op: baseline.dense_sift, in: {frames: a.frames}}\n  \
        e: {op: eval.correspondence, in: {descriptors: s.descriptors, matches: t.matches}}\n";
    let out = common::run_graph(tmp.path(), "across.yaml", yaml, &[]);
    let text = common::text(&out);
    assert_ne!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("the matches pair frames of two videos, but `descriptors_b` is not wired"), "{text}");
    // Wired, it runs: SIFT of the same poses in another background.
    let fixed = yaml.replace(
        "e: {op: eval.correspondence, in: {descriptors: s.descriptors, matches: t.matches}}",
        "s2: {op: baseline.dense_sift, in: {frames: b.frames, matches_b: [t.matches]}}\n  \
         e: {op: eval.correspondence, in: {descriptors: s.descriptors, descriptors_b: s2.descriptors, matches: t.matches}}",
    );
    let out = common::run_graph(tmp.path(), "across2.yaml", &fixed, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
}

#[test]
fn an_ensemble_joins_two_networks_and_refuses_other_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let yaml = "version: 1\nnodes:\n  v: {op: source.render, params: {size: [40, 32], frames: 4, seed: 3}}\n  \
        m1: {op: model.fcn, params: {encoder: resnet18, dim: 3}}\n  \
        m2: {op: model.fcn, params: {encoder: resnet18, dim: 5}}\n  \
        d1: {op: model.describe, in: {model: m1.model, frames: v.frames}}\n  \
        d2: {op: model.describe, in: {model: m2.model, frames: v.frames}, params: {flips: horizontal, scale: 0.75}}\n  \
        j: {op: model.ensemble, in: {descriptors: [d1.descriptors, d2.descriptors]}}\n  \
        t: {op: truth.matches, in: {coords: v.coords}, params: {pairs: consecutive, queries: 20}}\n  \
        e: {op: eval.correspondence, in: {descriptors: j.descriptors, matches: t.matches}}\n";
    let out = common::run_graph(tmp.path(), "ensemble.yaml", yaml, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let record = common::read_json(&tmp.path().join("ensemble.yaml.run/run.json"));
    let node = |id: &str| common::node(&record, id);
    let joined = node("j")["outputs"]["descriptors"].as_str().unwrap().to_string();
    assert!(
        joined.starts_with("4 descriptor images 40×32×8"),
        "3 + 5 channels, the scaled one at the frames' size: {joined}"
    );

    // A scale outside 0.25–4 is refused before anything runs, naming the node and the param.
    let bad = yaml.replace("scale: 0.75", "scale: 0.1");
    let out = common::run_graph(tmp.path(), "bad-scale.yaml", &bad, &[]);
    let text = common::text(&out);
    assert_ne!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("`scale` must lie in 0.25–4") && text.contains("d2"), "{text}");

    // Descriptor images of other frames are refused, naming both inputs' frames.
    let other = yaml.replace(
        "d2: {op: model.describe, in: {model: m2.model, frames: v.frames}",
        "s: {op: frames.select, in: {frames: v.frames}, params: {end: 2}}\n  \
         d2: {op: model.describe, in: {model: m2.model, frames: s.frames}",
    );
    let out = common::run_graph(tmp.path(), "other.yaml", &other, &[]);
    let text = common::text(&out);
    assert_ne!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("input 1 describes frames 0–1 (2), input 0 frames 0–3 (4)"), "{text}");
    assert!(text.contains("model.describe nodes on the same frames input"), "{text}");
}
