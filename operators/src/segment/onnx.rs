//! `segment.onnx`: a DeepLab-style or salient-object ONNX model run on the CPU by
//! OpenCV's `dnn` module, with configurable pre- and post-processing.

use std::path::PathBuf;

use descry_graph::{op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator};
use image::{GrayImage, RgbImage};
use opencv::core::Mat;
use opencv::prelude::*;

use super::Cleanup;
use crate::cv::cv_error;
use crate::types::{FrameSeq, MaskSeq};

op_params! {
    /// Params of `segment.onnx`.
    pub struct OnnxParams {
        /// The ONNX model file (relative to the graph file); descry ships none (see docs/operators.md).
        model: PathBuf,
        /// Network input size `[width, height]`; frames are resized to it.
        input_size: [u32; 2] = [320, 320],
        /// Per-channel mean subtracted from RGB values in 0–255 (ImageNet's by default).
        mean: [f32; 3] = [123.675, 116.28, 103.53],
        /// Per-channel standard deviation dividing them (ImageNet's by default).
        std: [f32; 3] = [58.395, 57.12, 57.375],
        /// Multi-class models (DeepLab): the object is where the arg-max class is this id. When absent, `channel` is thresholded instead.
        class_id: Option<usize> = None,
        /// Single-map models (salient object): which output channel holds the object score.
        channel: usize = 0,
        /// Apply a sigmoid to that channel before thresholding (for models that output logits).
        sigmoid: bool = false,
        /// Foreground where the (sigmoid) score exceeds this.
        threshold: f32 = 0.5,
        /// Keep only the largest connected component.
        largest_component: bool = true,
        /// Fill holes inside the object.
        fill_holes: bool = true,
    }
}

/// Segmentation by an ONNX network.
pub struct SegmentOnnx;

impl TypedOperator for SegmentOnnx {
    type Params = OnnxParams;
    const NAME: &'static str = "segment.onnx";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "Segments the dominant object with an ONNX model on the CPU (OpenCV dnn): frames resized to \
        `input_size` and normalised with `mean`/`std` (RGB order, NCHW), then either the arg-max class compared with \
        `class_id` (DeepLab-style) or one score channel thresholded (salient-object models), resized back, and \
        reduced to the largest component with holes filled.";

    fn inputs() -> Vec<PortSpec> {
        super::inputs()
    }

    fn outputs() -> Vec<PortSpec> {
        super::outputs()
    }

    fn input_paths(p: &OnnxParams) -> Vec<(&'static str, std::path::PathBuf)> {
        vec![("model", p.model.clone())]
    }

    fn missing_path_help(param: &str, path: &std::path::Path) -> Option<String> {
        isnet_help(param, path)
    }

    fn check(p: &OnnxParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.input_size[0] < 8 || p.input_size[1] < 8 {
            issues.push(ParamIssue::at("input_size", "the input must be at least 8×8"));
        }
        if p.std.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            issues.push(ParamIssue::at("std", "standard deviations must be positive"));
        }
        if let Some(size) = isnet_size(&p.model).filter(|&s| p.input_size != [s, s]) {
            issues.push(
                ParamIssue::at(
                    "input_size",
                    format!("{} was written for a {size}×{size} input, not {:?}", p.model.display(), p.input_size),
                )
                .with_help(format!(
                    "set `input_size: [{size}, {size}]`, or fetch the model at this size (scripts/fetch-isnet.sh)"
                )),
            );
        }
        issues
    }

    fn run(p: &OnnxParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let frames = inputs.get::<FrameSeq>("frames")?;
        let truth = inputs.optional::<MaskSeq>("truth")?;
        let path = ctx.resolve_path(&p.model);
        if !path.is_file() {
            return Err(OpError::with_help(
                format!("model file `{}` does not exist", path.display()),
                "set `model` to an ONNX segmentation model file (descry ships none; see docs/operators.md)",
            ));
        }
        let mut net = opencv::dnn::read_net_from_onnx(path.to_string_lossy().as_ref()).map_err(|e| {
            OpError::with_help(
                format!("cannot load ONNX model `{}`: {}", path.display(), e.message),
                "is it a valid ONNX file?",
            )
        })?;
        let cleanup = Cleanup::components(p.largest_component, p.fill_holes);
        let bar = ctx.progress(frames.len(), "segmenting");
        let mut masks = Vec::with_capacity(frames.len());
        // One network, frames in order: an OpenCV Net is not shareable between threads.
        for f in &frames.frames {
            ctx.check_cancelled()?;
            let raw = segment_frame(&mut net, &f.image, p)?;
            masks.push(super::clean(&raw, &cleanup)?);
            bar.inc(1);
        }
        bar.finish_and_clear();
        super::finish(masks, frames, truth, ctx)
    }
}

fn segment_frame(net: &mut opencv::dnn::Net, img: &RgbImage, p: &OnnxParams) -> Result<GrayImage, OpError> {
    let [w, h] = p.input_size;
    let resized = image::imageops::resize(img, w, h, image::imageops::FilterType::Triangle);
    let plane = (w * h) as usize;
    let mut blob = vec![0.0f32; 3 * plane];
    for (i, px) in resized.pixels().enumerate() {
        for c in 0..3 {
            blob[c * plane + i] = (f32::from(px.0[c]) - p.mean[c]) / p.std[c];
        }
    }
    let input =
        Mat::new_nd_with_data(&[1, 3, h as i32, w as i32], &blob).map_err(|e| cv_error("build the input blob", e))?;
    net.set_input_def(&input).map_err(|e| cv_error("set the network input", e))?;
    let out = net.forward_single_def().map_err(|e| {
        OpError::with_help(
            format!("the ONNX model failed on a frame: {}", e.message),
            "check `input_size`: a model exported for a fixed input (as scripts/fetch-isnet.sh writes them) runs \
                 only at that size",
        )
    })?;
    let dims = out.mat_size();
    let dims: Vec<i32> = dims.iter().copied().collect();
    let (c, oh, ow) = match dims.as_slice() {
        [1, c, oh, ow] => (*c as usize, *oh as u32, *ow as u32),
        [c, oh, ow] => (*c as usize, *oh as u32, *ow as u32),
        [oh, ow] => (1, *oh as u32, *ow as u32),
        other => return Err(OpError::failed(format!("the model's output has shape {other:?}; expected [1, C, H, W]"))),
    };
    let data: &[f32] = out.data_typed().map_err(|e| cv_error("read the network output (float32 expected)", e))?;
    let plane = (oh * ow) as usize;
    let small = match p.class_id {
        Some(id) => {
            if id >= c {
                return Err(OpError::failed(format!("`class_id` {id} is out of range: the model has {c} classes")));
            }
            GrayImage::from_fn(ow, oh, |x, y| {
                let i = (y * ow + x) as usize;
                let best = (0..c).max_by(|&a, &b| data[a * plane + i].total_cmp(&data[b * plane + i])).unwrap_or(0);
                image::Luma([if best == id { 255 } else { 0 }])
            })
        }
        None => {
            if p.channel >= c {
                return Err(OpError::failed(format!(
                    "`channel` {} is out of range: the model outputs {c} channels",
                    p.channel
                )));
            }
            GrayImage::from_fn(ow, oh, |x, y| {
                let v = data[p.channel * plane + (y * ow + x) as usize];
                let v = if p.sigmoid { 1.0 / (1.0 + (-v).exp()) } else { v };
                image::Luma([(v.clamp(0.0, 1.0) * 255.0).round() as u8])
            })
        }
    };
    let (fw, fh) = img.dimensions();
    let filter =
        if p.class_id.is_some() { image::imageops::FilterType::Nearest } else { image::imageops::FilterType::Triangle };
    let full = image::imageops::resize(&small, fw, fh, filter);
    let cut = if p.class_id.is_some() { 127.0 } else { p.threshold * 255.0 };
    Ok(GrayImage::from_fn(fw, fh, |x, y| {
        image::Luma([if f32::from(full.get_pixel(x, y).0[0]) > cut { 255 } else { 0 }])
    }))
}

/// The input size in a model name `isnet-SIZE.onnx` (as scripts/fetch-isnet.sh names them).
fn isnet_size(path: &std::path::Path) -> Option<u32> {
    let name = path.file_name()?.to_str()?;
    let size = name.strip_prefix("isnet-")?.strip_suffix(".onnx")?;
    size.bytes().all(|b| b.is_ascii_digit()).then(|| size.parse().ok()).flatten()
}

/// For a missing `isnet-SIZE.onnx`: the script that writes it.
fn isnet_help(param: &str, path: &std::path::Path) -> Option<String> {
    let name = path.file_name()?.to_str()?;
    let size = isnet_size(path)?;
    (param == "model").then(|| {
        format!(
            "`scripts/fetch-isnet.sh {size}` fetches IS-Net and writes it as data/models/{name} (DESCRY_MODELS=DIR: \
             elsewhere)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_isnet_model_names_the_script_that_fetches_it() {
        let help = isnet_help("model", std::path::Path::new("../data/models/isnet-512.onnx")).unwrap();
        assert!(help.starts_with("`scripts/fetch-isnet.sh 512`"), "{help}");
        assert_eq!(isnet_help("model", std::path::Path::new("deeplab.onnx")), None);
        assert_eq!(isnet_help("model", std::path::Path::new("isnet-big.onnx")), None);
        assert_eq!(isnet_size(std::path::Path::new("m/isnet-320.onnx")), Some(320));
        let p = OnnxParams { model: "m/isnet-320.onnx".into(), input_size: [512, 512], ..Default::default() };
        let issues = SegmentOnnx::check(&p);
        assert!(issues.iter().any(|i| i.message.contains("320×320")), "{issues:?}");
    }
}
