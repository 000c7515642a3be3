//! `descry compare RUN_A RUN_B`: two runs of one graph with another setting side by side —
//! the figures of the evaluations both hold with their difference, both results tables,
//! both runs' images — written outside either run; and clear errors for what is not a run.

mod common;

const GRAPH: &str = "version: 1\nname: tiny-compare\nnodes:\n  video: {op: source.render, params: {size: [48, 36], frames: 4, seed: 3}}\n  truth: {op: truth.matches, in: {coords: video.coords}, params: {pairs: random, count: 2, queries: 50}}\n  sift: {op: baseline.dense_sift, in: {frames: video.frames, matches: [truth.matches]}}\n  eval: {op: eval.correspondence, in: {descriptors: sift.descriptors, matches: truth.matches, masks: video.masks}, params: {tags: {test: video, method: SIFT, object: drill}}}\n  write: {op: io.write_descriptors, in: {descriptors: sift.descriptors, frames: video.frames, masks: video.masks}, params: {npy: false}}\n  results: {op: report.paper, in: {evals: [eval.eval]}}\n";

#[test]
fn two_runs_side_by_side() {
    let tmp = tempfile::tempdir().unwrap();
    let graph = tmp.path().join("g.yaml");
    std::fs::write(&graph, GRAPH).unwrap();
    let g = graph.to_str().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for (dir, size) in [(&a, "sift.params.size=2"), (&b, "sift.params.size=6")] {
        let out = common::run(&["run", g, "--no-progress", "--out", dir.to_str().unwrap(), "--set", size]);
        assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    }
    let listing = |d: &std::path::Path| {
        let mut v: Vec<_> = walk(d);
        v.sort();
        v
    };
    let (before_a, before_b) = (listing(&a), listing(&b));
    let page = tmp.path().join("cmp.html");
    let out = common::run(&["compare", a.to_str().unwrap(), b.to_str().unwrap(), "--out", page.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    assert_eq!((listing(&a), listing(&b)), (before_a, before_b), "neither run's folder is written to");
    let html = std::fs::read_to_string(&page).unwrap();
    let metric = |d: &std::path::Path| {
        common::read_json(&d.join("nodes/eval/metrics.json"))["figures"]["fp_image"].as_f64().unwrap()
    };
    let (fa, fb) = (metric(&a), metric(&b));
    assert!(
        html.contains(&format!("{fa:.2} / {fb:.2} ({:+.2})", fb - fa)),
        "the figure of A, of B and the difference:\n{html}"
    );
    assert!(html.contains("sift.params.size=2") && html.contains("sift.params.size=6"), "both commands");
    assert_eq!(html.matches("Test 1").count(), 2, "both results tables");
    assert!(
        html.contains("nodes/write/figure.png") && html.matches("data:image/png;base64,").count() >= 2,
        "both runs' figure.png"
    );
    look_in_a_browser(&page, &a.join("nodes/write/figure.png"), tmp.path());

    let out =
        common::run(&["compare", a.to_str().unwrap(), tmp.path().to_str().unwrap(), "--out", page.to_str().unwrap()]);
    assert_ne!(out.status.code(), Some(0));
    assert!(common::text(&out).contains("is not a run directory"), "{}", common::text(&out));
    let out = common::run(&["compare", "no/such/run", b.to_str().unwrap()]);
    assert!(
        common::text(&out).contains("no/such/run") && common::text(&out).contains("is not a folder"),
        "{}",
        common::text(&out)
    );
}

/// In headless Chromium: the page's tables are in its DOM and a screenshot of it shows the
/// embedded image `expected` pixel for pixel.
fn look_in_a_browser(page: &std::path::Path, expected: &std::path::Path, tmp: &std::path::Path) {
    let Some(chromium) = common::browser::chromium() else { return };
    let url = format!("file://{}", page.display());
    let profile = tmp.join("profile");
    let dom = common::browser::dom(&chromium, &profile, &url);
    assert!(dom.matches("<table").count() >= 3, "the figures table and both results tables:\n{dom}");
    let shot = tmp.join("compare.png");
    common::browser::screenshot(&chromium, &profile, &url, &shot, (1400, 6000));
    let shot = image::open(&shot).unwrap().to_rgb8();
    let want = image::open(expected).unwrap().to_rgb8();
    assert!(common::browser::shows(&shot, &want), "the screenshot shows {}", expected.display());
}

fn walk(dir: &std::path::Path) -> Vec<(std::path::PathBuf, u64)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push((p.clone(), std::fs::metadata(&p).unwrap().len()));
        }
    }
    out
}
