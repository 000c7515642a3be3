//! Flow operators against exact ground truth: a known rigid image motion, and a rendered
//! occlusion for the forward–backward check.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use descry_graph::{Inputs, NodeContext, Outputs, ProgressHub, Value};
use descry_operators::flow::endpoint_error;
use descry_operators::render::math::{Camera, Mat3, Pose};
use descry_operators::render::mesh::{Material, Mesh};
use descry_operators::render::motion::Light;
use descry_operators::render::texture::{background, rich_texture};
use descry_operators::render::Scene;
use descry_operators::types::{FlowField, FlowSeq, Frame, FrameSeq, MaskSeq};
use image::{GrayImage, RgbImage};

/// Runs the built-in operator `name` with `params` on `inputs` (port name → value).
fn run(name: &str, params: serde_json::Value, inputs: &[(&str, Value)]) -> Outputs {
    let registry = descry_operators::builtin_registry();
    let op = registry.get(name).unwrap();
    let bound = op.bind(&params).unwrap_or_else(|e| panic!("{name}: {e:?}"));
    let spec = op.spec();
    let values =
        spec.inputs.iter().map(|p| inputs.iter().find(|(n, _)| *n == p.name).map(|(_, v)| v.clone())).collect();
    let inputs = Inputs::new(&spec.inputs, values);
    let (cancel, hub, dir) = (AtomicBool::new(false), ProgressHub::hidden(), tempfile::tempdir().unwrap());
    let graph_dir = PathBuf::from(".");
    let ctx = NodeContext::new("test", 1, &graph_dir, dir.path().join("n"), &cancel, &hub)
        .with_wanted_outputs(spec.outputs.iter().map(|p| p.name.clone()).collect());
    bound.run(&inputs, &ctx).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn seq(images: Vec<RgbImage>) -> Value {
    let frames =
        images.into_iter().enumerate().map(|(i, im)| Frame { index: i, image: Arc::new(im), split: None }).collect();
    Value::new(FrameSeq { frames, fps: None, info: Default::default() })
}

/// A textured image and the same image moved by a rotation about the centre plus a
/// translation, sampled exactly (bilinear) — with the true flow.
fn rigid_pair() -> (RgbImage, RgbImage, FlowField) {
    let (w, h) = (160u32, 120u32);
    let tex = rich_texture(256, 7);
    let blurred = image::imageops::blur(&tex, 1.2);
    let base = RgbImage::from_fn(w, h, |x, y| *blurred.get_pixel(x + 40, y + 60));
    let (angle, t): (f32, [f32; 2]) = (2.0f32.to_radians(), [2.5, -1.5]);
    let (c, s) = (angle.cos(), angle.sin());
    let centre = [w as f32 / 2.0, h as f32 / 2.0];
    let forward = |p: [f32; 2]| {
        let d = [p[0] - centre[0], p[1] - centre[1]];
        [centre[0] + c * d[0] - s * d[1] + t[0], centre[1] + s * d[0] + c * d[1] + t[1]]
    };
    let inverse = |q: [f32; 2]| {
        let d = [q[0] - t[0] - centre[0], q[1] - t[1] - centre[1]];
        [centre[0] + c * d[0] + s * d[1], centre[1] - s * d[0] + c * d[1]]
    };
    let sample = |p: [f32; 2]| {
        let (x, y) = (p[0].clamp(0.0, w as f32 - 1.001), p[1].clamp(0.0, h as f32 - 1.001));
        let (x0, y0) = (x.floor() as u32, y.floor() as u32);
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let px = |xx, yy| base.get_pixel(xx, yy).0.map(f32::from);
        let (a, b, cc, d) = (px(x0, y0), px(x0 + 1, y0), px(x0, y0 + 1), px(x0 + 1, y0 + 1));
        image::Rgb(std::array::from_fn(|k| {
            ((a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (cc[k] * (1.0 - fx) + d[k] * fx) * fy).round() as u8
        }))
    };
    let moved = RgbImage::from_fn(w, h, |x, y| sample(inverse([x as f32, y as f32])));
    let mut flow = FlowField::zeros(w, h);
    for y in 0..h {
        for x in 0..w {
            let q = forward([x as f32, y as f32]);
            let i = 2 * (y * w + x) as usize;
            flow.data[i] = q[0] - x as f32;
            flow.data[i + 1] = q[1] - y as f32;
        }
    }
    (base, moved, flow)
}

fn interior(w: u32, h: u32, border: u32) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| {
        image::Luma([if x >= border && y >= border && x < w - border && y < h - border { 255 } else { 0 }])
    })
}

#[test]
fn farneback_and_dis_recover_a_known_rigid_motion() {
    let (a, b, truth) = rigid_pair();
    let mask = interior(160, 120, 16);
    for (op, params, bound) in [
        ("flow.farneback", serde_json::json!({"fb_check": false}), 0.35),
        ("flow.dis", serde_json::json!({"fb_check": false}), 0.35),
        ("flow.tvl1", serde_json::json!({"fb_check": false}), 0.35),
    ] {
        let mut out = run(op, params, &[("frames", seq(vec![a.clone(), b.clone()]))]);
        let flow = out.take("flow").unwrap();
        let est = &flow.get::<FlowSeq>().unwrap().fields[0];
        let epe = endpoint_error(est, &truth, Some(&mask)).unwrap();
        eprintln!("{op}: EPE {epe:.3} px");
        assert!(epe < bound, "{op}: EPE {epe:.3} px ≥ {bound}");
    }
}

#[test]
fn forward_backward_check_flags_occluded_pixels() {
    // A textured card slides 5 px per frame over a textured background: the background it
    // covers in the next frame is occluded there.
    let (w, h) = (160u32, 120u32);
    let camera = Camera::with_fov(w, h, 60.0);
    let mut mesh = Mesh::default();
    let m = mesh.add_material(Material { albedo: [1.0; 3], texture: Some(Arc::new(rich_texture(128, 5))) });
    mesh.add_box([0.0; 3], [0.6, 0.6, 0.01], &Mat3::IDENTITY, m);
    let step = 5.0 * 3.0 / camera.fx;
    let poses = (0..2).map(|i| Pose { r: Mat3::IDENTITY, t: [-0.3 + step * i as f32, 0.0, 3.0] }).collect();
    let scene = Scene {
        mesh,
        camera,
        background: background("clutter", w, h, 3).unwrap(),
        poses,
        lights: vec![Light { direction: [0.0, 0.0, -1.0], intensity: 1.0 }; 2],
        ambient: 1.0,
        antialias: 1,
    };
    let (f0, f1) = (scene.render(0), scene.render(1));
    let (_, gt_valid) = f0.flow.as_ref().unwrap();
    let mut out = run(
        "flow.dis",
        serde_json::json!({"fb_check": true, "fb_threshold": 1.0}),
        &[("frames", seq(vec![f0.rgb, f1.rgb]))],
    );
    let valid = out.take("valid").unwrap();
    let est_valid = &valid.get::<MaskSeq>().unwrap().masks[0];
    let (mut occluded, mut occluded_flagged, mut visible, mut visible_flagged) = (0, 0, 0, 0);
    for y in 8..h - 8 {
        for x in 8..w - 8 {
            let flagged = est_valid.get_pixel(x, y).0[0] == 0;
            if gt_valid.get_pixel(x, y).0[0] == 0 {
                occluded += 1;
                occluded_flagged += usize::from(flagged);
            } else {
                visible += 1;
                visible_flagged += usize::from(flagged);
            }
        }
    }
    let (r_occ, r_vis) = (occluded_flagged as f64 / occluded as f64, visible_flagged as f64 / visible as f64);
    eprintln!("occluded pixels flagged: {r_occ:.2} ({occluded}); visible pixels flagged: {r_vis:.3}");
    assert!(occluded > 200, "the scene has an occluded strip ({occluded} px)");
    assert!(r_occ > 0.35 && r_occ > 10.0 * r_vis, "flagged: occluded {r_occ:.2}, visible {r_vis:.3}");
}

#[test]
fn masked_flow_needs_masks_and_matching_sizes() {
    let (a, b, _) = rigid_pair();
    let registry = descry_operators::builtin_registry();
    let op = registry.get("flow.farneback").unwrap();
    let bound = op.bind(&serde_json::json!({"masked": true})).unwrap();
    let spec = op.spec();
    let (cancel, hub, dir) = (AtomicBool::new(false), ProgressHub::hidden(), tempfile::tempdir().unwrap());
    let graph_dir = PathBuf::from(".");
    let ctx = NodeContext::new("f", 1, &graph_dir, dir.path().join("n"), &cancel, &hub);
    let frames = seq(vec![a, b]);
    let e = bound.run(&Inputs::new(&spec.inputs, vec![Some(frames.clone()), None]), &ctx).unwrap_err().to_string();
    assert!(e.contains("`masked: true` needs the `masks` input"), "{e}");
    let small =
        Value::new(MaskSeq { indices: vec![0, 1], masks: (0..2).map(|_| Arc::new(GrayImage::new(8, 8))).collect() });
    let e = bound.run(&Inputs::new(&spec.inputs, vec![Some(frames), Some(small)]), &ctx).unwrap_err().to_string();
    assert!(e.contains("differ in size"), "{e}");
    assert!(op.bind(&serde_json::json!({"winsize": 16})).is_err(), "even window sizes are refused");
}
