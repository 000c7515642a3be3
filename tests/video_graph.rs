//! `graphs/video.yaml` on a clip written as MP4 from a rendered video: frames, masks, flow,
//! samples, training, descriptors of every frame, their images, a tracking video, and the
//! check on held-out frames against flow matches. Once with `segment.motion` standing in
//! for the pretrained segmenter (any machine), once with the real one (IS-Net, where
//! `scripts/fetch-isnet.sh` has fetched it; CI does, and sets DESCRY_REQUIRE_MODELS=1 so
//! that a missing model fails instead of skipping).

mod common;

use std::path::{Path, PathBuf};

/// Writes a rendered 20-frame 96×72 clip of `object` in front of `background` to `path` (MP4).
fn write_clip(dir: &Path, path: &Path, object: &str, background: &str) {
    let graph = format!(
        "version: 1\nnodes:\n  video: {{op: source.render, params: {{object: {object}, background: {background}, size: [96, 72], frames: 20, antialias: 1}}}}\n  encode: {{op: io.write_video, in: {{frames: video.frames}}, params: {{path: {}, fps: 5}}}}\n",
        path.display()
    );
    let out = common::run_graph(dir, "clip.yaml", &graph, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
}

/// `graphs/video.yaml` on `clip` into `run` at 96×72, one epoch of a ResNet-18, the first 14
/// frames training; `extra` are further `--set`s.
fn tiny_run(run: &Path, clip: &Path, extra: &[&str]) -> std::process::Output {
    let video = format!("vars.video={}", clip.display());
    let mut args = vec!["run", "graphs/video.yaml", "--no-progress", "--out", run.to_str().unwrap()];
    let tiny = ["vars.size=[96,72]", "vars.epochs=1", "vars.train_end=14", "fcn.params.encoder=resnet18"];
    for s in std::iter::once(video.as_str()).chain(tiny).chain(extra.iter().copied()) {
        args.extend(["--set", s]);
    }
    common::run(&args)
}

#[test]
fn the_video_graph_trains_descriptors_from_a_clip() {
    let tmp = tempfile::tempdir().unwrap();
    let clip = tmp.path().join("clip.mp4");
    write_clip(tmp.path(), &clip, "drill", "office");
    let run = tmp.path().join("run");
    let video = format!("vars.video={}", clip.display());
    let motion = ["segment.op=segment.motion", "segment.in={frames: video.frames}", "segment.params={}"];
    let out = tiny_run(&run, &clip, &motion);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let record = common::read_json(&run.join("run.json"));
    assert_eq!(common::node(&record, "video")["outputs"]["frames"], "20 frames 96×72 at 5 fps");
    assert_eq!(common::node(&record, "describe")["outputs"]["descriptors"], "20 descriptor images 96×72×16 (8.4 MiB)");
    for f in [
        "nodes/write/000019.png",
        "nodes/write/figure.png",
        "nodes/write/beside/000019.png",
        "nodes/write/descriptors.mp4",
        "nodes/track/tracking.mp4",
        "nodes/track/tracking.png",
    ] {
        assert!(run.join(f).exists(), "{f}: {text}");
    }
    // Without the segmenter's model, validation says where it is expected and how to get it.
    let out = common::run(&["validate", "graphs/video.yaml", "--set", &video, "--set", "vars.segmenter=nowhere.onnx"]);
    assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
    assert!(common::text(&out).contains("nowhere.onnx"), "{}", common::text(&out));
    // A missing IS-Net model: the error names the script that fetches it.
    let out = common::run(&[
        "validate",
        "graphs/video.yaml",
        "--set",
        &video,
        "--set",
        "vars.segmenter=isnet-448.onnx",
        "--set",
        "vars.segmenter_input=[448, 448]",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
    assert!(common::text(&out).contains("scripts/fetch-isnet.sh 448"), "{}", common::text(&out));
}

/// IS-Net at a 512×512 input (graphs/video.yaml's default), where scripts/fetch-isnet.sh writes it (DESCRY_MODELS or
/// data/models); `None` (the test is skipped) when it is absent, unless
/// DESCRY_REQUIRE_MODELS=1 asks for it.
fn isnet_model() -> Option<PathBuf> {
    let dir =
        std::env::var_os("DESCRY_MODELS").map(PathBuf::from).unwrap_or_else(|| common::repo().join("data/models"));
    let model = dir.join("isnet-512.onnx");
    if model.is_file() {
        return Some(model);
    }
    let required = std::env::var("DESCRY_REQUIRE_MODELS").is_ok_and(|v| v == "1");
    assert!(!required, "{} is missing: run scripts/fetch-isnet.sh (DESCRY_REQUIRE_MODELS=1 needs it)", model.display());
    eprintln!("skipped: {} is absent (scripts/fetch-isnet.sh fetches it)", model.display());
    None
}

/// The percentage in a mask summary such as "20 masks 96×72, 10.0% set".
fn coverage(summary: &str) -> f64 {
    let pct = summary.rsplit(", ").next().and_then(|s| s.strip_suffix("% set")).unwrap_or_else(|| panic!("{summary}"));
    pct.parse().unwrap_or_else(|_| panic!("{summary}"))
}

#[test]
fn the_video_graph_with_the_pretrained_segmenter() {
    let Some(model) = isnet_model() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let clip = tmp.path().join("clip.mp4");
    write_clip(tmp.path(), &clip, "figure", "plain");
    let run = tmp.path().join("run");
    let segmenter = format!("vars.segmenter={}", model.display());
    let out = tiny_run(&run, &clip, &[segmenter.as_str()]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let record = common::read_json(&run.join("run.json"));
    // The rendered figure covers 12.0 % of these frames; IS-Net finds it (10 % when measured).
    let masks = common::node(&record, "segment")["outputs"]["masks"].as_str().unwrap().to_string();
    assert!(masks.starts_with("20 masks 96×72"), "{masks}");
    let set = coverage(&masks);
    assert!((6.0..=18.0).contains(&set), "IS-Net's masks cover {set} % of the frames, the figure 12 %: {masks}");
    for f in ["nodes/write/figure.png", "nodes/track/tracking.mp4", "nodes/track/track.json", "results.md"] {
        assert!(run.join(f).exists(), "{f}: {text}");
    }
    let results = std::fs::read_to_string(run.join("results.md")).unwrap();
    for row in ["| ours |", "| SIFT |", "## Tracked points", "| ours | the clip | 25 | 19 |"] {
        assert!(results.contains(row), "{row}: {results}");
    }
    assert!(text.contains("cycle error A→B→A median"), "{text}");
}
