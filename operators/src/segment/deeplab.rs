//! `segment.deeplab`: the dominant object's mask from a DeepLab-style network that
//! `train.deeplab` trained: its `weights` output wired to the `weights` input, or the
//! checkpoint it wrote named by the `weights` param.

use std::path::PathBuf;

use burn::prelude::*;
use descry_graph::{op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator};

use super::Cleanup;
use crate::learn::deeplab::{predict, DeepLab};
use crate::learn::fcn::Encoder;
use crate::types::{FrameSeq, MaskSeq};
use crate::weights::{NetWeights, WeightsSource};

op_params! {
    /// Params of `segment.deeplab`.
    pub struct DeeplabParams {
        /// The checkpoint `train.deeplab` wrote (`nodes/<id>/segmenter.safetensors`), relative to the graph file; instead, wire its `weights` output to the `weights` input.
        weights: Option<PathBuf> = None,
        /// Object where the predicted probability exceeds this.
        threshold: f32 = 0.5,
        /// Frames per forward pass.
        batch: usize = 4,
        /// Keep only the largest connected component.
        largest_component: bool = true,
        /// Fill holes inside the object.
        fill_holes: bool = true,
    }
}

/// Segmentation by a trained DeepLab-style network.
pub struct SegmentDeeplab;

impl TypedOperator for SegmentDeeplab {
    type Params = DeeplabParams;
    const NAME: &'static str = "segment.deeplab";
    // 2: convolutions through learn::conv; 3: gemm's AVX-512 kernels (different summation
    // orders).
    const VERSION: u32 = 3;
    const DOC: &'static str =
        "Segments the dominant object with a DeepLab-v3+-style network (ResNet-18/34 or MobileNetV2 encoder, atrous \
        spatial pyramid pooling, v3+ decoder) trained by `train.deeplab`: per frame the object probability, \
        thresholded, reduced to the largest component with holes filled. Any frame size.";

    fn inputs() -> Vec<PortSpec> {
        let mut ports = super::inputs();
        ports.push(NetWeights::input("train.deeplab"));
        ports
    }

    fn outputs() -> Vec<PortSpec> {
        super::outputs()
    }

    fn input_paths(p: &DeeplabParams) -> Vec<(&'static str, std::path::PathBuf)> {
        p.weights.iter().map(|w| ("weights", w.clone())).collect()
    }

    fn check(p: &DeeplabParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if !(p.threshold > 0.0 && p.threshold < 1.0) {
            issues.push(ParamIssue::at("threshold", "the threshold is a probability strictly between 0 and 1"));
        }
        if p.batch == 0 {
            issues.push(ParamIssue::at("batch", "give at least one frame per batch"));
        }
        issues
    }

    fn run(p: &DeeplabParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let frames = inputs.get::<FrameSeq>("frames")?;
        let truth = inputs.optional::<MaskSeq>("truth")?;
        let (w, h) = frames.size();
        if w < 8 || h < 8 {
            return Err(OpError::failed(format!("frames of {w}×{h} are too small to segment (at least 8×8)")));
        }
        let device = Device::flex();
        let file = p.weights.as_ref().map(|f| ctx.resolve_path(f));
        let source = WeightsSource {
            wired: inputs.optional::<NetWeights>("weights")?,
            file: file.as_deref(),
            network: "deeplab",
            trainer: "train.deeplab",
            what: "the DeepLab segmenter",
        };
        // The checkpoint says which encoder it was trained with: the first that fits.
        let mut net = DeepLab::new(Encoder::Resnet18, &device);
        if let Err(first) = source.load_into(&mut net) {
            let fits = [Encoder::Mobilenetv2, Encoder::Resnet34].into_iter().find_map(|e| {
                let mut other = DeepLab::new(e, &device);
                source.load_into(&mut other).ok().map(|()| other)
            });
            net = fits.ok_or(first)?;
        }
        let net = net.valid();
        let cleanup = Cleanup::components(p.largest_component, p.fill_holes);
        let bar = ctx.progress(frames.len(), "segmenting");
        let mut masks = Vec::with_capacity(frames.len());
        for chunk in frames.frames.chunks(p.batch) {
            ctx.check_cancelled()?;
            let images: Vec<&image::RgbImage> = chunk.iter().map(|f| f.image.as_ref()).collect();
            for raw in predict(&net, &images, p.threshold, &device).map_err(OpError::failed)? {
                masks.push(super::clean(&raw, &cleanup)?);
            }
            bar.inc(chunk.len() as u64);
        }
        bar.finish_and_clear();
        super::finish(masks, frames, truth, ctx)
    }
}
