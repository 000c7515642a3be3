//! `frames.resize`: every frame scaled to one size, in parallel over frames.

use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};
use image::imageops::FilterType;
use serde::{Deserialize, Serialize};

use crate::types::{Frame, FrameSeq};

/// Resampling filter (the `image` crate's filters).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResizeFilter {
    /// Nearest neighbour (fast, blocky; right for label images).
    Nearest,
    /// Bilinear.
    #[default]
    Triangle,
    /// Bicubic (Catmull–Rom).
    CatmullRom,
    /// Gaussian.
    Gaussian,
    /// Lanczos with a 3-lobe window (sharpest, slowest).
    Lanczos3,
}

impl From<ResizeFilter> for FilterType {
    fn from(f: ResizeFilter) -> Self {
        match f {
            ResizeFilter::Nearest => FilterType::Nearest,
            ResizeFilter::Triangle => FilterType::Triangle,
            ResizeFilter::CatmullRom => FilterType::CatmullRom,
            ResizeFilter::Gaussian => FilterType::Gaussian,
            ResizeFilter::Lanczos3 => FilterType::Lanczos3,
        }
    }
}

op_params! {
    /// Params of `frames.resize`.
    pub struct ResizeParams {
        /// Output size `[width, height]` in pixels.
        size: [u32; 2],
        /// Resampling filter: nearest, triangle, catmull_rom, gaussian or lanczos3.
        filter: ResizeFilter = ResizeFilter::Triangle,
    }
}

/// Scales every frame to a fixed size.
pub struct FramesResize;

impl TypedOperator for FramesResize {
    type Params = ResizeParams;
    const NAME: &'static str = "frames.resize";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Resizes every frame to `size` (aspect ratio not kept), frames in parallel.";

    fn inputs() -> Vec<PortSpec> {
        vec![PortSpec::new("frames", FrameSeq::TYPE, "the sequence to resize")]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("frames", FrameSeq::TYPE, "the resized frames")]
    }

    fn check(p: &ResizeParams) -> Vec<ParamIssue> {
        if p.size[0] == 0 || p.size[1] == 0 || p.size[0] > 16384 || p.size[1] > 16384 {
            vec![ParamIssue::at("size", format!("size {}×{} is out of range", p.size[0], p.size[1]))
                .with_help("width and height must be between 1 and 16384")]
        } else {
            Vec::new()
        }
    }

    fn run(p: &ResizeParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let seq = inputs.get::<FrameSeq>("frames")?;
        let [w, h] = p.size;
        let filter = FilterType::from(p.filter);
        let frames = ctx.map_items(&seq.frames, "resizing", |_, f| {
            let image = if f.image.dimensions() == (w, h) {
                f.image.clone()
            } else {
                Arc::new(image::imageops::resize(f.image.as_ref(), w, h, filter))
            };
            Ok(Frame { index: f.index, image, split: f.split })
        })?;
        Ok(Outputs::new().with("frames", Value::new(FrameSeq { frames, fps: seq.fps, info: seq.info.clone() })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{run_op, synthetic_frames};

    #[test]
    fn resizes_all_frames() {
        let input = Value::new(synthetic_frames(4, 16, 12, None));
        let p = ResizeParams { size: [8, 6], filter: ResizeFilter::Lanczos3 };
        let out = run_op::<FramesResize>(&p, vec![Some(input)]).unwrap();
        let seq = out.get::<FrameSeq>().unwrap();
        assert_eq!(seq.len(), 4);
        assert_eq!(seq.size(), (8, 6));
    }

    #[test]
    fn zero_size_is_rejected() {
        assert_eq!(FramesResize::check(&ResizeParams { size: [0, 5], ..Default::default() }).len(), 1);
    }
}
