//! `model.describe`: descriptor images of frames under a model.

use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use crate::learn::model::{DescriptorModel, Flips};
use crate::types::{DescriptorSeq, FrameSeq, Precision};

op_params! {
    /// Params of `model.describe`.
    pub struct DescribeParams {
        /// Frames per forward pass: memory against speed; on `flex` the descriptors are the same to the
        /// bit for any batch.
        batch: usize = 4,
        /// Backend: flex (built in) or tch (libtorch, cargo feature `tch`); `descry run --backend` sets it.
        backend: crate::learn::backend::Backend = crate::learn::backend::Backend::Flex,
        /// How the descriptor images are stored: f32, or f16 (half the memory; distances change
        /// in about the fourth significant digit). 640×480×16 takes 19.7 MB a frame as f32.
        precision: Precision = Precision::F32,
        /// Test-time flip averaging: none (one pass, the paper's), horizontal, vertical, or
        /// both (four passes). Each extra pass costs one more forward pass per frame.
        flips: Flips = Flips::None,
        /// Test-time scale: each frame is described resized by this factor (0.25–4; bilinear)
        /// and its descriptor image resized back to the frame's size and renormalised. 1 (the
        /// paper's) describes the frame as it is. Several describe nodes at different scales,
        /// joined by `model.ensemble`, make a multi-scale description.
        scale: f32 = 1.0,
    }
}

/// Applies a descriptor network to frames.
pub struct ModelDescribe;

impl TypedOperator for ModelDescribe {
    type Params = DescribeParams;
    const NAME: &'static str = "model.describe";
    // 2: convolutions through learn::conv; 3: gemm's AVX-512 kernels (different summation
    // orders). Adding `scale` kept 3: at its default the output is the same to the bit.
    const VERSION: u32 = 3;
    const DOC: &'static str = "Runs a descriptor network (inference mode: batch norm uses its running statistics) on \
        every frame, `batch` frames per forward pass, giving one H×W×D descriptor image per frame, stored as \
        float32 or (`precision: f16`) float16. `flips` averages the descriptors of flipped copies of each frame \
        (flipped back) and renormalises them: test-time augmentation, 2 or 4 forward passes a frame. `scale` \
        describes each frame resized by that factor, the descriptor image resized back to the frame's size.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("model", DescriptorModel::TYPE, "the network (from model.fcn or train)"),
            PortSpec::new("frames", FrameSeq::TYPE, "the frames to describe"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("descriptors", DescriptorSeq::TYPE, "one descriptor image per frame")]
    }

    fn check(p: &DescribeParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.batch == 0 {
            issues.push(ParamIssue::at("batch", "`batch` must be at least 1"));
        }
        if !(0.25..=4.0).contains(&p.scale) {
            issues.push(ParamIssue::at(
                "scale",
                format!("`scale` must lie in 0.25–4 (1 describes the frames as they are), got {}", p.scale),
            ));
        }
        if let Err(e) = p.backend.device() {
            issues.push(ParamIssue::at("backend", e));
        }
        issues
    }

    fn run(p: &DescribeParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let model = inputs.get::<DescriptorModel>("model")?;
        let frames = inputs.get::<FrameSeq>("frames")?;
        let bar = ctx.progress(frames.len(), "describing");
        let mut maps = Vec::with_capacity(frames.len());
        let device = p.backend.device().map_err(OpError::failed)?;
        for chunk in frames.frames.chunks(p.batch) {
            ctx.check_cancelled()?;
            let images: Vec<&image::RgbImage> = chunk.iter().map(|f| f.image.as_ref()).collect();
            maps.extend(
                model
                    .describe(&images, p.batch, &device, p.flips, p.scale, p.precision)
                    .map_err(OpError::failed)?
                    .into_iter()
                    .map(Arc::new),
            );
            bar.inc(chunk.len() as u64);
        }
        bar.finish_and_clear();
        let indices = frames.frames.iter().map(|f| f.index).collect();
        Ok(Outputs::new().with("descriptors", Value::new(DescriptorSeq { indices, maps })))
    }
}
