//! `descry export SOURCE --onnx FILE`: a trained descriptor network (a run's train.fit
//! checkpoint, or a checkpoint file) written as an ONNX model for one input size, then run
//! once through OpenCV's dnn module against descry's own forward pass.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use burn::prelude::Device;
use descry_graph::rundir::write_atomic;
use descry_operators::learn::export;
use descry_operators::learn::fcn::images_to_tensor;
use descry_operators::learn::model::{Architecture, DescriptorModel, Flips};
use opencv::core::{Mat, MatTraitConstManual};
use opencv::prelude::NetTrait;

use super::report::run_record;

/// What to write: an ONNX model (for one input size: `size`, or the run's frame size) and
/// SafeTensors in PyTorch layout.
pub struct Targets<'a> {
    /// The ONNX file.
    pub onnx: Option<&'a Path>,
    /// The PyTorch-layout SafeTensors file.
    pub torch: Option<&'a Path>,
    /// The ONNX model's input size.
    pub size: Option<[u32; 2]>,
}

/// Writes `source`'s network as `to` asks; returns the lines to print.
pub fn export(source: &Path, to: Targets, node: Option<&str>) -> anyhow::Result<Vec<String>> {
    let (checkpoint, record) = find_checkpoint(source, node)?;
    let mut lines = Vec::new();
    if let Some(onnx) = to.onnx {
        let size = to.size.or_else(|| record.as_ref().and_then(frame_size));
        lines.push(write_onnx(&checkpoint, onnx, size)?);
    }
    if let Some(out) = to.torch {
        make_parent(out)?;
        let info = export::torch(&checkpoint, out).map_err(anyhow::Error::msg)?;
        lines.push(format!(
            "wrote {}: {}, {} training steps, in PyTorch layout (torchvision encoder names); from {}",
            out.display(),
            info.architecture.describe(),
            info.steps,
            checkpoint.display()
        ));
    }
    Ok(lines)
}

fn make_parent(path: &Path) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create `{}`", dir.display()))?;
    }
    Ok(())
}

/// Writes the ONNX model of `checkpoint` to `onnx` and checks it; returns the line to print.
fn write_onnx(checkpoint: &Path, onnx: &Path, size: Option<[u32; 2]>) -> anyhow::Result<String> {
    let Some([w, h]) = size else {
        bail!("give the input size the ONNX model is for with --size WxH (e.g. --size 640x480)");
    };
    let (bytes, info) = export::onnx(checkpoint, w as usize, h as usize).map_err(anyhow::Error::msg)?;
    make_parent(onnx)?;
    write_atomic(onnx, &bytes).with_context(|| format!("cannot write `{}`", onnx.display()))?;
    let worst = check(onnx, checkpoint, info.architecture, [w, h])?;
    Ok(format!(
        "wrote {} ({:.1} MB): {}, {} training steps, input image N×3×{h}×{w} ({}), output descriptors N×{}×{h}×{w}; \
         from {}. Checked: on a test image OpenCV's dnn module computes descry's descriptors to {worst:.1e} \
         (largest absolute difference)",
        onnx.display(),
        bytes.len() as f64 / 1e6,
        info.architecture.describe(),
        info.steps,
        export::NORMALISATION,
        info.architecture.dim,
        checkpoint.display()
    ))
}

/// Runs the written model with OpenCV's dnn module and the checkpoint with descry on one
/// test image; returns the largest absolute difference, or an error above 1e-3.
fn check(onnx: &Path, checkpoint: &Path, arch: Architecture, [w, h]: [u32; 2]) -> anyhow::Result<f32> {
    let image = image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([(x * 255 / w.max(1)) as u8, (y * 255 / h.max(1)) as u8, ((x * 7 + y * 13) % 256) as u8])
    });
    let bytes = std::fs::read(checkpoint).with_context(|| format!("cannot read `{}`", checkpoint.display()))?;
    let model = DescriptorModel::from_safetensors(arch, 0, bytes).map_err(anyhow::Error::msg)?;
    let ours = model.describe(&[&image], 1, &Device::flex(), Flips::None, 1.0).map_err(anyhow::Error::msg)?;
    let theirs = opencv_describe(onnx, &image)
        .map_err(|e| anyhow::anyhow!("OpenCV cannot run the written model `{}`: {}", onnx.display(), e.message))?;
    let (plane, d) = ((w * h) as usize, arch.dim);
    if theirs.len() != d * plane {
        bail!("OpenCV's output of `{}` has {} values, not {d}×{h}×{w}", onnx.display(), theirs.len());
    }
    let values = &ours[0].values;
    let worst = (0..plane)
        .flat_map(|p| (0..d).map(move |c| (p, c)))
        .map(|(p, c)| (values[p * d + c] - theirs[c * plane + p]).abs())
        .fold(0.0f32, f32::max);
    if worst > 1e-3 || theirs.iter().chain(values).any(|v| !v.is_finite()) {
        bail!(
            "the written model `{}` does not compute descry's descriptors (off by {worst}); please report this",
            onnx.display()
        );
    }
    Ok(worst)
}

/// The ONNX model's output for `image` under OpenCV's dnn module (`D×H×W` values).
fn opencv_describe(onnx: &Path, image: &image::RgbImage) -> opencv::Result<Vec<f32>> {
    let mut net = opencv::dnn::read_net_from_onnx(onnx.to_string_lossy().as_ref())?;
    let (w, h) = image.dimensions();
    let input = images_to_tensor(&[image], &Device::flex()).into_data().try_into_vec::<f32>().unwrap_or_default();
    net.set_input_def(&Mat::new_nd_with_data(&[1, 3, h as i32, w as i32], &input)?)?;
    Ok(net.forward_single_def()?.data_typed::<f32>()?.to_vec())
}

/// The checkpoint to export and, for a run directory, its record.
fn find_checkpoint(source: &Path, node: Option<&str>) -> anyhow::Result<(PathBuf, Option<serde_json::Value>)> {
    if source.is_file() {
        return Ok((source.to_path_buf(), None));
    }
    if !source.is_dir() {
        bail!("`{}` does not exist; give a run directory or a checkpoint file (.safetensors)", source.display());
    }
    let record = run_record(source)?;
    let trains: Vec<&serde_json::Value> =
        record["nodes"].as_array().into_iter().flatten().filter(|n| n["op"] == "train.fit").collect();
    let ids: Vec<&str> = trains.iter().filter_map(|n| n["id"].as_str()).collect();
    let chosen = match (node, ids.as_slice()) {
        (_, []) => bail!("run `{}` has no train.fit node, so no trained network to export", source.display()),
        (Some(want), _) => trains.iter().find(|n| n["id"] == want).with_context(|| {
            format!(
                "run `{}` has no train.fit node `{want}` (its train.fit nodes: {})",
                source.display(),
                ids.join(", ")
            )
        })?,
        (None, [_]) => trains[0],
        (None, _) => {
            bail!("run `{}` has several train.fit nodes ({}); pick one with --node", source.display(), ids.join(", "))
        }
    };
    let id = chosen["id"].as_str().unwrap_or_default();
    let dir = source.join("nodes").join(id).join("checkpoints");
    let latest = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("epoch-") && n.ends_with(".safetensors"))
        })
        .max();
    match latest {
        Some(p) => Ok((p, Some(record))),
        None if chosen["cache"] == "loaded" => bail!(
            "node `{id}` of run `{}` was loaded from the node cache and wrote no checkpoint; export from the run \
             that trained it, or run again with --no-cache",
            source.display()
        ),
        None => bail!("node `{id}` of run `{}` has no checkpoint in `{}`", source.display(), dir.display()),
    }
}

/// The frame size of the run's first frames output ("60 frames 320×240 …"), if any.
fn frame_size(record: &serde_json::Value) -> Option<[u32; 2]> {
    record["nodes"].as_array()?.iter().find_map(|n| {
        let text = n["outputs"].as_object()?.values().find_map(|v| v.as_str().filter(|s| s.contains(" frames ")))?;
        let size = text.split_whitespace().find(|t| t.contains('×'))?;
        let (w, h) = size.split_once('×')?;
        Some([w.parse().ok()?, h.parse().ok()?])
    })
}
