//! The vision operators end to end: swapping flow and segmentation operators by editing
//! `op:` only, a video round trip, and clear errors for bad inputs.

mod common;

use std::path::Path;

const PIPELINE: &str = "version: 1
nodes:
  video: {op: source.render, params: {object: figure, size: [64, 48], frames: 4}}
  segment: {op: segment.motion, in: {frames: video.frames, truth: video.masks}}
  flow: {op: flow.farneback, in: {frames: video.frames, masks: segment.masks}}
  write: {op: io.write_masks, in: {masks: flow.valid}}
";

#[test]
fn flow_and_segmentation_operators_swap_by_editing_op_only() {
    let tmp = tempfile::tempdir().unwrap();
    let model = tmp.path().join("red.onnx");
    std::fs::write(&model, common::onnx::red_saliency_model(32)).unwrap();
    for flow in ["flow.farneback", "flow.dis", "flow.tvl1", "flow.deepflow"] {
        let out = common::run_graph(tmp.path(), "p.yaml", PIPELINE, &[&format!("flow.op={flow}")]);
        let text = common::text(&out);
        assert_eq!(out.status.code(), Some(0), "{flow}: {text}");
        assert!(text.contains(flow) && text.contains("3 flow fields 64×48"), "{flow}: {text}");
    }
    let onnx_params = format!(
        "segment.params={{model: {}, input_size: [32, 32], mean: [0, 0, 0], std: [255, 255, 255]}}",
        model.display()
    );
    for (seg, extra) in
        [("segment.truth", None), ("segment.motion", None), ("segment.onnx", Some(onnx_params.as_str()))]
    {
        let op = format!("segment.op={seg}");
        let mut sets = vec![op.as_str()];
        sets.extend(extra);
        let out = common::run_graph(tmp.path(), "p.yaml", PIPELINE, &sets);
        let text = common::text(&out);
        assert_eq!(out.status.code(), Some(0), "{seg}: {text}");
        assert!(text.contains("4 masks 64×48"), "{seg}: {text}");
    }
}

#[test]
fn onnx_segmenter_finds_the_red_object() {
    let tmp = tempfile::tempdir().unwrap();
    let frames = tmp.path().join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    for i in 0..3u32 {
        let img = image::RgbImage::from_fn(80, 60, |x, y| {
            if (20 + 5 * i..50 + 5 * i).contains(&x) && (15..45).contains(&y) {
                image::Rgb([230, 30, 30])
            } else {
                image::Rgb([128, 128, 128])
            }
        });
        img.save(frames.join(format!("{i:06}.png"))).unwrap();
    }
    let model = tmp.path().join("red.onnx");
    std::fs::write(&model, common::onnx::red_saliency_model(40)).unwrap();
    let yaml = format!(
        "version: 1\nnodes:\n  frames: {{op: source.images, params: {{dir: {}}}}}\n  seg: {{op: segment.onnx, in: {{frames: frames.frames}}, params: {{model: {}, input_size: [40, 40], mean: [0, 0, 0], std: [255, 255, 255]}}}}\n  out: {{op: io.write_masks, in: {{masks: seg.masks}}}}\n",
        frames.display(),
        model.display()
    );
    let out = common::run_graph(tmp.path(), "onnx.yaml", &yaml, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let mask = image::open(tmp.path().join("onnx.yaml.run/nodes/out/000001.png")).unwrap().to_luma8();
    let wrong = mask.enumerate_pixels().filter(|(x, y, p)| {
        let inside = (25..55).contains(x) && (15..45).contains(y);
        (p.0[0] > 127) != inside
    });
    let wrong = wrong.count();
    assert!(wrong < 120, "{wrong} pixels disagree with the red square (of 900)");

    let bad = tmp.path().join("bad.onnx");
    std::fs::write(&bad, b"not a protobuf").unwrap();
    let out = common::run_graph(
        tmp.path(),
        "bad.yaml",
        &yaml.replace(&model.display().to_string(), &bad.display().to_string()),
        &[],
    );
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1));
    assert!(text.contains("cannot load ONNX model") && text.contains("bad.onnx"), "{text}");
}

#[test]
fn video_round_trip_keeps_frame_count_and_quality() {
    let tmp = tempfile::tempdir().unwrap();
    let video = tmp.path().join("clip.avi");
    let write = format!(
        "version: 1\nnodes:\n  video: {{op: source.render, params: {{object: drill, background: plain, size: [96, 72], frames: 12, antialias: 2}}}}\n  encode: {{op: io.write_video, in: {{frames: video.frames}}, params: {{path: {}, codec: MJPG, fps: 10, quality: 100}}}}\n  png: {{op: io.write_images, in: {{frames: video.frames}}}}\n",
        video.display()
    );
    let out = common::run_graph(tmp.path(), "w.yaml", &write, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let read = format!(
        "version: 1\nnodes:\n  clip: {{op: source.video, params: {{path: {}}}}}\n  png: {{op: io.write_images, in: {{frames: clip.frames}}}}\n",
        video.display()
    );
    let out = common::run_graph(tmp.path(), "r.yaml", &read, &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("12 frames 96×72 at 10 fps"), "{text}");
    let mut se = 0.0f64;
    let mut n = 0.0f64;
    for i in 0..12 {
        let a = image::open(tmp.path().join(format!("w.yaml.run/nodes/png/{i:06}.png"))).unwrap().to_rgb8();
        let b = image::open(tmp.path().join(format!("r.yaml.run/nodes/png/{i:06}.png"))).unwrap().to_rgb8();
        for (p, q) in a.as_raw().iter().zip(b.as_raw()) {
            se += (f64::from(*p) - f64::from(*q)).powi(2);
            n += 1.0;
        }
    }
    let psnr = 10.0 * (255.0f64.powi(2) / (se / n)).log10();
    assert!(psnr > 30.0, "round-trip PSNR {psnr:.1} dB");

    // Subsampling to a lower frame rate keeps every second frame.
    let out = common::run_graph(tmp.path(), "r.yaml", &read, &["clip.params.fps=5"]);
    assert!(common::text(&out).contains("6 frames 96×72 at 5 fps"), "{}", common::text(&out));
}

#[test]
fn a_truncated_video_gives_the_frames_that_decode() {
    // An AVI cut to 60 % of its bytes: the frames before the cut are kept with a warning
    // naming the frame where decoding stopped; with `strict` the node fails saying so.
    let tmp = tempfile::tempdir().unwrap();
    let video = tmp.path().join("clip.avi");
    let write = format!(
        "version: 1\nnodes:\n  video: {{op: source.render, params: {{object: drill, background: plain, size: [64, 48], frames: 30, antialias: 1}}}}\n  encode: {{op: io.write_video, in: {{frames: video.frames}}, params: {{path: {}, codec: MJPG, fps: 10}}}}\n",
        video.display()
    );
    let out = common::run_graph(tmp.path(), "w.yaml", &write, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let bytes = std::fs::read(&video).unwrap();
    let cut = tmp.path().join("cut.avi");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let read = format!(
        "version: 1\nnodes:\n  clip: {{op: source.video, params: {{path: {}}}}}\n  png: {{op: io.write_images, in: {{frames: clip.frames}}}}\n",
        cut.display()
    );
    let out = common::run_graph(tmp.path(), "r.yaml", &read, &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let stopped = text.lines().find(|l| l.contains("stopped at frame")).unwrap_or_else(|| panic!("a warning: {text}"));
    assert!(
        stopped.contains("the file reports 30 frames") && stopped.contains("the frames before it are kept"),
        "{text}"
    );
    let kept = std::fs::read_dir(tmp.path().join("r.yaml.run/nodes/png")).unwrap().count();
    assert!((5..30).contains(&kept), "{kept} frames kept: {text}");
    let out = common::run_graph(tmp.path(), "r.yaml", &read, &["clip.params.strict=true"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(
        text.contains("node `clip` (source.video) failed: decoding") && text.contains("stopped at frame"),
        "{text}"
    );
}

#[test]
fn bad_video_inputs_give_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let text_file = tmp.path().join("notes.mp4");
    std::fs::write(&text_file, "this is not a video\n").unwrap();
    let empty = tmp.path().join("empty.mp4");
    std::fs::write(&empty, b"").unwrap();
    let graph = |path: &Path| {
        format!("version: 1\nnodes:\n  clip: {{op: source.video, params: {{path: {}}}}}\n  png: {{op: io.write_images, in: {{frames: clip.frames}}}}\n", path.display())
    };
    for (path, expect) in [
        (tmp.path().join("missing.mp4"), "does not exist"),
        (tmp.path().to_path_buf(), "is a folder, not a regular file"),
        (std::path::PathBuf::from("/dev/zero"), "`/dev/zero` is a device, not a regular file"),
        (text_file.clone(), "cannot open"),
        (empty.clone(), "cannot open"),
    ] {
        let out = common::run_graph(tmp.path(), "v.yaml", &graph(&path), &[]);
        let text = common::text(&out);
        assert_eq!(out.status.code(), Some(1), "{text}");
        assert!(
            text.contains("node `clip` (source.video) failed") && text.contains(expect),
            "{}: {text}",
            path.display()
        );
        assert!(!text.contains("panicked"), "{text}");
    }
    let out = common::run_graph(tmp.path(), "bad.yaml", PIPELINE, &["flow.params.winsize=16"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(2), "{text}");
    assert!(text.contains("--set flow.params.winsize=16: error: `winsize` must be odd and at least 3"), "{text}");
}

/// A segmenter given the masks of a whole video as `truth` but only its first half to
/// segment scores the frames it segmented, each against its own frame's truth.
#[test]
fn segmentation_iou_pairs_frames_by_index() {
    let tmp = tempfile::tempdir().unwrap();
    let yaml = "version: 1\nnodes:\n  video: {op: source.render, params: {size: [64, 48], frames: 16, seed: 4}}\n  \
         half: {op: frames.select, in: {frames: video.frames}, params: {start: 2, end: 10}}\n  \
         segment: {op: segment.motion, in: {frames: half.frames, truth: video.masks}}\n";
    let out = common::run_graph(tmp.path(), "g.yaml", yaml, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let iou = common::read_json(&tmp.path().join("g.yaml.run/nodes/segment/iou.json"));
    assert_eq!(iou["per_frame"].as_array().map(Vec::len), Some(8), "{iou}");
    let mean = iou["mean_iou"].as_f64().unwrap();
    assert!(mean > 0.0 && mean <= 1.0, "{iou}");
}
