//! `descry view RUN_DIR` in a real browser: headless Chromium opens the page with a query
//! pixel in its URL; the best match it shows is the brute-force nearest neighbour of that
//! pixel's descriptor in B (computed here from the run's `.npy` files), the ground-truth
//! match is the coordinate maps', and B's best match maps back to A's nearest neighbour.
//! And clear errors: a folder that is no run, a run without raw descriptors, a frame out
//! of range.

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Stdio};

/// A tiny rendered dataset described by an untrained network (float values that float16
/// cannot hold exactly), written with `.npy`.
const GRAPH: &str = "version: 1\nname: tiny-view\nnodes:\n  video: {op: source.dataset, params: {dir: DATA}}\n  fcn: {op: model.fcn, seed: 2, params: {encoder: resnet18, dim: 6}}\n  describe: {op: model.describe, in: {model: fcn.model, frames: video.frames}}\n  write: {op: io.write_descriptors, in: {descriptors: describe.descriptors, frames: video.frames, masks: video.masks}, params: {npy: NPY}}\n";

struct Server(Child, String);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn serve(run: &Path) -> Server {
    let mut child = common::descry()
        .args(["view", run.to_str().unwrap(), "--port", "0"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("descry view starts");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let url =
        line.split_whitespace().find(|w| w.starts_with("http://")).unwrap_or_else(|| panic!("no address in `{line}`"));
    Server(child, url.to_string())
}

fn npy(run: &Path, i: usize) -> (usize, usize, usize, Vec<f32>) {
    let a = descry_operators::dataset::npy::read(&run.join(format!("nodes/write/{i:06}.npy"))).unwrap();
    (a.shape[0], a.shape[1], a.shape[2], a.data)
}

/// The nearest descriptor of B to A's pixel `p` (first in row order among equals).
fn brute_force(a: &[f32], b: &[f32], (w, d): (usize, usize), p: [u32; 2]) -> [u32; 2] {
    let q = &a[(p[1] as usize * w + p[0] as usize) * d..][..d];
    let best = (0..b.len() / d)
        .min_by(|&i, &j| {
            let dist =
                |k: usize| b[k * d..(k + 1) * d].iter().zip(q).map(|(x, y)| f64::from(x - y).powi(2)).sum::<f64>();
            dist(i).total_cmp(&dist(j))
        })
        .unwrap();
    [(best % w) as u32, (best / w) as u32]
}

fn make_run(tmp: &Path, npy: bool) -> std::path::PathBuf {
    let data = tmp.join("data");
    if !data.exists() {
        common::render_paper(&data, "4", "64x48");
    }
    let graph = tmp.join(format!("g-{npy}.yaml"));
    let text = GRAPH.replace("DATA", data.join("drill-office").to_str().unwrap()).replace("NPY", &npy.to_string());
    std::fs::write(&graph, text).unwrap();
    let run = tmp.join(format!("run-{npy}"));
    let out = common::run(&["run", graph.to_str().unwrap(), "--no-progress", "--out", run.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    run
}

#[test]
fn a_click_shows_descrys_nearest_neighbour_and_the_true_match() {
    let Some(chromium) = common::browser::chromium() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let run = make_run(tmp.path(), true);
    let server = serve(&run);
    let (h, w, d, a) = npy(&run, 0);
    let (_, _, _, b) = npy(&run, 2);
    let ds = descry_operators::dataset::Dataset::open(&tmp.path().join("data/drill-office")).unwrap();
    let (ca, cb) = (ds.coords(0).unwrap(), ds.coords(2).unwrap());
    // Pixels on the drill (where its mask is set) and one in the background.
    let mask = ds.mask(descry_operators::dataset::Layer::Masks, 0).unwrap();
    let on: Vec<[u32; 2]> = mask.enumerate_pixels().filter(|p| p.2 .0[0] > 0).map(|p| [p.0, p.1]).collect();
    assert!(on.len() > 20, "the drill is in frame 0");
    let mut seen_truth = 0;
    for p in [on[0], on[on.len() / 2], on[on.len() - 1], [1, h as u32 - 2]] {
        let url = format!("{}?video=write&a=0&b=2&x={}&y={}", server.1, p[0], p[1]);
        let dom = common::browser::dom(&chromium, &tmp.path().join("profile"), &url);
        let text =
            common::browser::element_text(&dom, "pre", "result").unwrap_or_else(|| panic!("no result in\n{dom}"));
        let r: serde_json::Value = serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}: {text}"));
        let xy = |v: &serde_json::Value| [v[0].as_u64().unwrap() as u32, v[1].as_u64().unwrap() as u32];
        let best = brute_force(&a, &b, (w, d), p);
        assert_eq!(xy(&r["best"]), best, "the page's best match for {p:?} is descry's nearest neighbour");
        assert_eq!(xy(&r["heatmap_best"]), best, "the float16 heatmap peaks there too");
        assert_eq!(xy(&r["back"]), brute_force(&b, &a, (w, d), best), "B's best match maps back by nearest neighbour");
        let truth = descry_operators::truth::correspondences(&ca, &cb, &[p], 1.5)[0];
        assert_eq!(r["truth"].as_array().map(|_| xy(&r["truth"])), truth, "the ground truth of the coordinate maps");
        seen_truth += usize::from(truth.is_some());
        let err = r["float16_error"].as_f64().unwrap();
        assert!(err > 0.0 && err < 1e-3, "the float16 rounding is stated: {err}");
    }
    assert!(seen_truth >= 2, "on-object points have a true match in B");
    // A frame out of range: the page says so.
    let dom = common::browser::dom(&chromium, &tmp.path().join("profile"), &format!("{}?a=9", server.1));
    let error = common::browser::element_text(&dom, "div", "error").unwrap_or_default();
    assert!(error.contains("frame 9 is out of range"), "{dom}");
}

#[test]
fn what_cannot_be_viewed_is_refused_clearly() {
    let tmp = tempfile::tempdir().unwrap();
    let out = common::run(&["view", tmp.path().to_str().unwrap(), "--port", "0"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(common::text(&out).contains("not a run directory"), "{}", common::text(&out));
    let run = make_run(tmp.path(), false);
    let out = common::run(&["view", run.to_str().unwrap(), "--port", "0"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(common::text(&out).contains("--set write.params.npy=true"), "{}", common::text(&out));
    // The server's own answer to a frame out of range names the frames there are.
    let run = make_run(tmp.path(), true);
    let server = serve(&run);
    let url = format!("{}api/match?v=0&a=0&b=7&x=1&y=1", server.1);
    let body = http_get(&url);
    assert!(body.contains("frame 7 is out of range: node `write` has descriptors of frames 0–3 (4 frames)"), "{body}");
}

/// A rendered video (no dataset folder) whose writer has the coordinate maps wired: the
/// viewer's ground truth comes from the node's own `coords/` copies.
#[test]
fn the_writers_own_coordinate_maps_give_the_ground_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let yaml = "version: 1\nnodes:\n  video: {op: source.render, params: {size: [64, 48], frames: 3, seed: 5}}\n  sift: {op: baseline.dense_sift, in: {frames: video.frames}}\n  write: {op: io.write_descriptors, in: {descriptors: sift.descriptors, frames: video.frames, masks: video.masks, coords: video.coords}}\n";
    let out = common::run_graph(tmp.path(), "g.yaml", yaml, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let run = tmp.path().join("g.yaml.run");
    let read = |i: usize| {
        let a = descry_operators::dataset::npy::read(&run.join(format!("nodes/write/coords/{i:06}.npy"))).unwrap();
        assert_eq!(a.shape, [48, 64, 3]);
        descry_operators::types::CoordMap { width: 64, height: 48, data: a.data }
    };
    let (ca, cb) = (read(0), read(1));
    let on: Vec<[u32; 2]> =
        (0..48u32).flat_map(|y| (0..64u32).map(move |x| [x, y])).filter(|&[x, y]| ca.get(x, y).is_some()).collect();
    let p = on[on.len() / 2];
    let truth = descry_operators::truth::correspondences(&ca, &cb, &[p], 1.5)[0].expect("a visible point");
    let server = serve(&run);
    let body = http_get(&format!("{}api/match?v=0&a=0&b=1&x={}&y={}", server.1, p[0], p[1]));
    let json: serde_json::Value = serde_json::from_str(body.split("\r\n\r\n").nth(1).unwrap()).unwrap();
    assert_eq!(json["truth"], serde_json::json!(truth), "{body}");
}

/// The body of a GET of `url` (http://127.0.0.1:PORT/…).
fn http_get(url: &str) -> String {
    use std::io::{Read, Write};
    let rest = url.strip_prefix("http://").unwrap();
    let (host, path) = rest.split_once('/').unwrap();
    let mut s = std::net::TcpStream::connect(host).unwrap();
    write!(s, "GET /{path} HTTP/1.1\r\nHost: {host}\r\n\r\n").unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    text
}
