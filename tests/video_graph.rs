//! `graphs/video.yaml` on a clip written as MP4 from a rendered video: frames, masks (here
//! `segment.motion` stands in for the pretrained segmenter, which a fresh machine has not
//! fetched), flow, samples, training, descriptors of every frame, their images, a tracking
//! video, and the check on held-out frames against flow matches.

mod common;

/// Writes a rendered 20-frame clip of the drill to `path` (MP4).
fn write_clip(dir: &std::path::Path, path: &std::path::Path) {
    let graph = format!(
        "version: 1\nnodes:\n  video: {{op: source.render, params: {{object: drill, background: office, size: [96, 72], frames: 20, antialias: 1}}}}\n  encode: {{op: io.write_video, in: {{frames: video.frames}}, params: {{path: {}, fps: 5}}}}\n",
        path.display()
    );
    let out = common::run_graph(dir, "clip.yaml", &graph, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
}

#[test]
fn the_video_graph_trains_descriptors_from_a_clip() {
    let tmp = tempfile::tempdir().unwrap();
    let clip = tmp.path().join("clip.mp4");
    write_clip(tmp.path(), &clip);
    let run = tmp.path().join("run");
    let video = format!("vars.video={}", clip.display());
    let sets = [
        video.as_str(),
        "vars.size=[96,72]",
        "vars.epochs=1",
        "vars.train_end=14",
        "fcn.params.encoder=resnet18",
        "segment.op=segment.motion",
        "segment.in={frames: video.frames}",
        "segment.params={}",
    ];
    let mut args = vec!["run", "graphs/video.yaml", "--no-progress", "--out", run.to_str().unwrap()];
    for s in sets {
        args.extend(["--set", s]);
    }
    let out = common::run(&args);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let record = common::read_json(&run.join("run.json"));
    assert_eq!(common::node(&record, "video")["outputs"]["frames"], "20 frames 96×72 at 5 fps");
    assert_eq!(common::node(&record, "describe")["outputs"]["descriptors"], "20 descriptor images 96×72×16 (8.4 MiB)");
    for f in
        ["nodes/write/000019.png", "nodes/write/figure.png", "nodes/track/tracking.mp4", "nodes/track/tracking.png"]
    {
        assert!(run.join(f).exists(), "{f}: {text}");
    }
    // Without the segmenter's model, validation says where it is expected and how to get it.
    let out = common::run(&["validate", "graphs/video.yaml", "--set", &video, "--set", "vars.segmenter=nowhere.onnx"]);
    assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
    assert!(common::text(&out).contains("nowhere.onnx"), "{}", common::text(&out));
}
