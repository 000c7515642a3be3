//! `descry export … --onnx`: the ONNX model OpenCV's dnn module loads computes what
//! `model.describe` computes on the same frames (every encoder and decoder layout, an input
//! size that is not a multiple of 32, batch norms with non-trivial statistics), and what
//! cannot be exported is refused in one sentence.

mod common;

use std::path::Path;

use burn::prelude::Device;
use descry_operators::learn::export;
use descry_operators::learn::fcn::{Decoder, Encoder};
use descry_operators::learn::model::{Architecture, DescriptorModel, Flips};
use opencv::core::{Mat, MatTraitConstManual};
use opencv::prelude::NetTrait;

/// A network's SafeTensors bytes with every batch norm's statistics and affine parameters
/// redrawn (as after training), so that folding them into the convolutions is tested.
fn trained_like(arch: Architecture, seed: u64) -> Vec<u8> {
    let model = DescriptorModel { arch, net: std::sync::Mutex::new(arch.network(&Device::flex(), seed)), steps: 0 };
    let bytes = model.safetensors().unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let mut rng = seed.wrapping_mul(6364136223846793005) | 1;
    let mut draw = move || {
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((rng >> 40) as f32) / ((1u64 << 24) as f32)
    };
    let tensors: Vec<(String, Vec<usize>, Vec<u8>)> = st
        .tensors()
        .into_iter()
        .map(|(name, view)| {
            let mut values: Vec<f32> =
                view.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
            for v in values.iter_mut() {
                if name.ends_with("running_var") || name.ends_with("gamma") {
                    *v = 0.5 + draw();
                } else if name.ends_with("running_mean") || name.ends_with("beta") {
                    *v = draw() - 0.5;
                }
            }
            (name, view.shape().to_vec(), values.iter().flat_map(|v| v.to_le_bytes()).collect())
        })
        .collect();
    let views: Vec<(String, safetensors::tensor::TensorView)> = tensors
        .iter()
        .map(|(n, s, d)| {
            (n.clone(), safetensors::tensor::TensorView::new(safetensors::Dtype::F32, s.clone(), d).unwrap())
        })
        .collect();
    safetensors::serialize(views, None).unwrap()
}

fn frame(w: u32, h: u32, k: u32) -> image::RgbImage {
    image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([((x * 7 + k * 31) % 256) as u8, ((y * 11 + x * 3) % 256) as u8, ((x * y + k * 5) % 256) as u8])
    })
}

/// OpenCV's output for `frames` from the ONNX file, as `[N, D, H, W]` values.
fn opencv_forward(onnx: &Path, frames: &[&image::RgbImage]) -> Vec<f32> {
    let mut net = opencv::dnn::read_net_from_onnx(onnx.to_str().unwrap()).expect("OpenCV loads the exported model");
    let (w, h) = frames[0].dimensions();
    let input = descry_operators::learn::fcn::images_to_tensor(frames, &Device::flex());
    let data = input.into_data().try_into_vec::<f32>().unwrap();
    let blob = Mat::new_nd_with_data(&[frames.len() as i32, 3, h as i32, w as i32], &data).unwrap();
    net.set_input_def(&blob).unwrap();
    let out = net.forward_single_def().expect("OpenCV runs the exported model");
    out.data_typed::<f32>().unwrap().to_vec()
}

#[test]
fn opencv_computes_what_describe_computes() {
    let tmp = tempfile::tempdir().unwrap();
    let (w, h) = (72u32, 40u32);
    let frames = [frame(w, h, 0), frame(w, h, 1)];
    let refs: Vec<&image::RgbImage> = frames.iter().collect();
    let cases = [
        (Encoder::Resnet34, Decoder::Batchnorm),
        (Encoder::Resnet18, Decoder::Resize),
        (Encoder::Resnet18, Decoder::Plain),
        (Encoder::Mobilenetv2, Decoder::Batchnorm),
    ];
    for (i, (encoder, decoder)) in cases.into_iter().enumerate() {
        let arch = Architecture { encoder, decoder, dim: 5 };
        let bytes = trained_like(arch, i as u64 + 1);
        let ck = tmp.path().join(format!("net{i}.safetensors"));
        std::fs::write(&ck, &bytes).unwrap();
        let model = DescriptorModel::from_safetensors(arch, 0, bytes).unwrap();
        let ours = model.describe(&refs, 2, &Device::flex(), Flips::None, 1.0).unwrap();
        let (onnx, info) = export::onnx(&ck, w as usize, h as usize).unwrap();
        assert_eq!(info.architecture, arch, "a file without a record: the architecture from its tensors");
        let path = tmp.path().join(format!("net{i}.onnx"));
        std::fs::write(&path, onnx).unwrap();
        let theirs = opencv_forward(&path, &refs);
        let (plane, d) = ((w * h) as usize, arch.dim);
        assert_eq!(theirs.len(), 2 * d * plane, "{}: N×D×H×W", arch.describe());
        let mut worst = 0.0f32;
        for (n, desc) in ours.iter().enumerate() {
            for p in 0..plane {
                for c in 0..d {
                    worst = worst.max((desc.values[p * d + c] - theirs[(n * d + c) * plane + p]).abs());
                }
            }
        }
        eprintln!("{}: OpenCV differs from describe by at most {worst:.1e}", arch.describe());
        assert!(worst <= 1e-4, "{}: OpenCV differs from describe by {worst}", arch.describe());
    }
}

#[test]
fn what_cannot_be_exported_is_refused_in_one_sentence() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("m.onnx");
    let o = out.to_str().unwrap();
    let fails = |args: &[&str], want: &str| {
        let r = common::run(args);
        let text = common::text(&r);
        assert_eq!(r.status.code(), Some(1), "{args:?}: {text}");
        assert!(text.contains(want), "{args:?}: expected `{want}` in\n{text}");
    };
    let missing = tmp.path().join("nothing-here");
    fails(
        &["export", missing.to_str().unwrap(), "--onnx", o],
        "does not exist; give a run directory or a checkpoint file",
    );
    let corrupt = tmp.path().join("corrupt.safetensors");
    std::fs::write(&corrupt, b"twelve bytes").unwrap();
    fails(&["export", corrupt.to_str().unwrap(), "--onnx", o, "--size", "64x48"], "not SafeTensors");
    // A SafeTensors file of something else (a flow network, say).
    let data = [0u8; 16];
    let view = safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![4], &data).unwrap();
    let foreign = tmp.path().join("flownet.safetensors");
    std::fs::write(&foreign, safetensors::serialize([("conv1.weight", view)], None).unwrap()).unwrap();
    fails(&["export", foreign.to_str().unwrap(), "--onnx", o, "--size", "64x48"], "holds no descry descriptor network");
    // A descriptor network without --size or a run to take it from.
    let arch = Architecture { encoder: Encoder::Resnet18, decoder: Decoder::Plain, dim: 3 };
    let net = tmp.path().join("net.safetensors");
    std::fs::write(&net, trained_like(arch, 9)).unwrap();
    fails(&["export", net.to_str().unwrap(), "--onnx", o], "--size WxH");
    // Run directories: no train.fit node; one whose network came from the cache.
    let run = tmp.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    let record = |nodes: serde_json::Value| {
        std::fs::write(run.join("run.json"), serde_json::json!({"nodes": nodes}).to_string()).unwrap()
    };
    record(
        serde_json::json!([{"id": "video", "op": "source.render", "outputs": {"frames": "4 frames 64×48 at 5 fps"}}]),
    );
    fails(&["export", run.to_str().unwrap(), "--onnx", o], "has no train.fit node");
    record(
        serde_json::json!([{"id": "train", "op": "train.fit", "cache": "loaded"}, {"id": "again", "op": "train.fit"}]),
    );
    fails(
        &["export", run.to_str().unwrap(), "--onnx", o],
        "several train.fit nodes (train, again); pick one with --node",
    );
    fails(&["export", run.to_str().unwrap(), "--onnx", o, "--node", "train"], "was loaded from the node cache");
    fails(
        &["export", run.to_str().unwrap(), "--onnx", o, "--node", "nope"],
        "no train.fit node `nope` (its train.fit nodes: train, again)",
    );
    assert!(!out.exists(), "nothing is written when the export fails");
    // And the working case through the command line: a checkpoint in the run's train node.
    let ck = run.join("nodes/train/checkpoints");
    std::fs::create_dir_all(&ck).unwrap();
    std::fs::copy(&net, ck.join("epoch-003.safetensors")).unwrap();
    record(
        serde_json::json!([{"id": "video", "op": "source.render", "outputs": {"frames": "4 frames 64×48 at 5 fps"}}, {"id": "train", "op": "train.fit"}]),
    );
    let r = common::run(&["export", run.to_str().unwrap(), "--onnx", o]);
    let text = common::text(&r);
    assert_eq!(r.status.code(), Some(0), "{text}");
    assert!(text.contains("input image N×3×48×64") && text.contains("epoch-003.safetensors"), "{text}");
    assert!(text.contains("Checked: on a test image OpenCV"), "{text}");
    assert!(out.is_file());
}

/// The name table of docs/cli.md (Export), written out independently: descry's name of a
/// ResNet FCN tensor → its name in the `--torch` file.
fn torch_name(name: &str) -> String {
    let bn = |s: &str| s.replace(".gamma", ".weight").replace(".beta", ".bias");
    let name = bn(name);
    if let Some(rest) = name.strip_prefix("resnet.stem.") {
        return rest.replace("conv.", "conv1.").replace("bn.", "bn1.");
    }
    if let Some(rest) = name.strip_prefix("resnet.stages.") {
        let mut parts = rest.splitn(3, '.');
        let (s, j, tail) = (parts.next().unwrap(), parts.next().unwrap(), parts.next().unwrap());
        let layer: usize = s.parse::<usize>().unwrap() + 1;
        let tail = tail
            .replace("a.conv.", "conv1.")
            .replace("a.bn.", "bn1.")
            .replace("b.conv.", "conv2.")
            .replace("b.bn.", "bn2.")
            .replace("shortcut.conv.", "downsample.0.")
            .replace("shortcut.bn.", "downsample.1.");
        return format!("layer{layer}.{j}.{tail}");
    }
    name
}

#[test]
fn torch_export_writes_pytorch_names_and_the_same_values() {
    let tmp = tempfile::tempdir().unwrap();
    let arch = Architecture { encoder: Encoder::Resnet34, decoder: Decoder::Batchnorm, dim: 4 };
    let ck = tmp.path().join("net.safetensors");
    let bytes = trained_like(arch, 4);
    std::fs::write(&ck, &bytes).unwrap();
    let out = tmp.path().join("torch/net.safetensors");
    let r = common::run(&["export", ck.to_str().unwrap(), "--torch", out.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}", common::text(&r));
    let written = std::fs::read(&out).unwrap();
    let (ours, theirs) = (
        safetensors::SafeTensors::deserialize(&bytes).unwrap(),
        safetensors::SafeTensors::deserialize(&written).unwrap(),
    );
    assert_eq!(ours.len(), theirs.len(), "every tensor, nothing more");
    for (name, view) in ours.tensors() {
        let t = theirs.tensor(&torch_name(&name)).unwrap_or_else(|_| panic!("`{name}` as `{}`", torch_name(&name)));
        assert_eq!((t.shape(), t.data()), (view.shape(), view.data()), "{name}");
    }
    for want in [
        "conv1.weight",
        "bn1.running_var",
        "layer3.5.conv2.weight",
        "layer2.0.downsample.1.weight",
        "decoder.5.up.weight",
        "head.bias",
    ] {
        assert!(theirs.tensor(want).is_ok(), "{want}");
    }
    let (_, meta) = safetensors::SafeTensors::read_metadata(&written).unwrap();
    let meta = meta.metadata().clone().unwrap();
    assert_eq!(
        (meta["encoder"].as_str(), meta["decoder"].as_str(), meta["dim"].as_str()),
        ("resnet34", "batchnorm", "4")
    );
}
