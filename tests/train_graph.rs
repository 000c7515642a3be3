//! The learning pipeline end to end at a tiny size: render → segment → flow → sample →
//! FCN → contrastive loss → train → describe → descriptor images.

mod common;

#[test]
fn the_training_graph_runs_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let out = common::run(&[
        "run",
        "graphs/train.yaml",
        "--no-progress",
        "--out",
        run.to_str().unwrap(),
        "--set",
        "vars.size=[64,48]",
        "--set",
        "video.params.frames=4",
        "--set",
        "fcn.params.encoder=resnet18",
        "--set",
        "train.params.epochs=2",
        "--set",
        "sample.params.non_matches=10",
    ]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let record = common::read_json(&run.join("run.json"));
    let node = |id: &str| record["nodes"].as_array().unwrap().iter().find(|n| n["id"] == id).unwrap().clone();
    assert_eq!(node("train")["outputs"]["model"], "Resnet18 FCN, 16 channels, 4 training steps");
    assert_eq!(node("describe")["outputs"]["descriptors"], "4 descriptor images 64×48×16");
    let csv = std::fs::read_to_string(run.join("nodes/train/loss.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "a header and one row per step:\n{csv}");
    for line in csv.lines().skip(1) {
        let loss: f64 = line.split(',').nth(3).unwrap().parse().unwrap();
        assert!(loss.is_finite() && loss >= 0.0, "{line}");
    }
    let png = image::open(run.join("nodes/write/000002.png")).unwrap();
    assert_eq!((png.width(), png.height()), (64, 48));
    let npy = std::fs::read(run.join("nodes/write/000002.npy")).unwrap();
    assert!(String::from_utf8_lossy(&npy[..80]).contains("(48, 64, 16)"));

    // One checkpoint per epoch; model.fcn starts from one, and refuses one of another shape.
    let last = run.join("nodes/train/checkpoints/epoch-001.safetensors");
    assert!(run.join("nodes/train/checkpoints/epoch-000.safetensors").exists() && last.exists());
    let describe = format!(
        "version: 1\nnodes:\n  video: {{op: source.render, params: {{size: [64, 48], frames: 2}}}}\n  fcn: {{op: model.fcn, params: {{encoder: resnet18, weights: {}}}}}\n  describe: {{op: model.describe, in: {{model: fcn.model, frames: video.frames}}}}\n  write: {{op: io.write_descriptors, in: {{descriptors: describe.descriptors}}}}\n",
        last.display()
    );
    let out = common::run_graph(tmp.path(), "reuse.yaml", &describe, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let out = common::run_graph(tmp.path(), "reuse.yaml", &describe, &["fcn.params.dim=8"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("node `fcn` (model.fcn) failed") && text.contains("epoch-001.safetensors"), "{text}");
}
