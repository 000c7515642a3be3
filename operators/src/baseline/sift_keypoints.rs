//! `baseline.sift_keypoints`: SIFT's own keypoints and descriptors (OpenCV).

use std::collections::HashMap;
use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use super::sift::{detect, SiftSettings};
use crate::cv;
use crate::types::{FrameSeq, KeypointSeq, MaskSeq};

op_params! {
    /// Params of `baseline.sift_keypoints`.
    pub struct SiftKeypointParams {
        /// Keep at most this many of the strongest keypoints per frame (0 = all).
        features: u32 = 0,
        /// Layers per octave of the scale space.
        octave_layers: u32 = 3,
        /// Contrast threshold (lower finds more keypoints in low texture).
        contrast_threshold: f64 = 0.04,
        /// Edge threshold (higher keeps more edge-like keypoints).
        edge_threshold: f64 = 10.0,
        /// Blur of the base image.
        sigma: f64 = 1.6,
    }
}

/// SIFT keypoint detection.
pub struct SiftKeypoints;

impl TypedOperator for SiftKeypoints {
    type Params = SiftKeypointParams;
    const NAME: &'static str = "baseline.sift_keypoints";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Detects SIFT keypoints (OpenCV: scale-space extrema with their own scale and \
        orientation) and their descriptors in every frame, on the object only when masks are wired. The \
        keypoints serve as queries (truth.matches) and as SIFT's own matches (baseline.sift_match): the paper's \
        test at SIFT keypoints. Frames in parallel.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("frames", FrameSeq::TYPE, "the frames"),
            PortSpec::optional("masks", MaskSeq::TYPE, "object masks: detect on the object only"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("keypoints", KeypointSeq::TYPE, "keypoints with SIFT descriptors, per frame")]
    }

    fn check(p: &SiftKeypointParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.octave_layers == 0 {
            issues.push(ParamIssue::at("octave_layers", "`octave_layers` must be at least 1"));
        }
        for (name, v) in [("contrast_threshold", p.contrast_threshold), ("edge_threshold", p.edge_threshold)] {
            if !(v >= 0.0 && v.is_finite()) {
                issues.push(ParamIssue::at(name, format!("`{name}` must be a non-negative number")));
            }
        }
        if !(p.sigma > 0.0 && p.sigma.is_finite()) {
            issues.push(ParamIssue::at("sigma", "`sigma` must be positive"));
        }
        issues
    }

    fn run(p: &SiftKeypointParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let frames = inputs.get::<FrameSeq>("frames")?;
        let masks = inputs.optional::<MaskSeq>("masks")?;
        let by_index: HashMap<usize, usize> =
            masks.map(|m| m.indices.iter().enumerate().map(|(k, &i)| (i, k)).collect()).unwrap_or_default();
        let settings = SiftSettings {
            features: p.features.min(i32::MAX as u32) as i32,
            octave_layers: p.octave_layers.min(64) as i32,
            contrast_threshold: p.contrast_threshold,
            edge_threshold: p.edge_threshold,
            sigma: p.sigma,
        };
        let size = frames.size();
        let lists = ctx.map_items(&frames.frames, "SIFT keypoints", |_, f| {
            let gray = cv::gray(&f.image)?;
            let mask = match masks {
                None => None,
                Some(m) => {
                    let k = by_index.get(&f.index).ok_or_else(|| {
                        OpError::with_help(format!("frame {} has no mask", f.index), "give masks of the same frames")
                    })?;
                    let mask = m.masks[*k].as_ref();
                    if mask.dimensions() != gray.dimensions() {
                        return Err(OpError::failed(format!(
                            "the mask of frame {} is {}×{}, the frame {}×{}",
                            f.index,
                            mask.width(),
                            mask.height(),
                            gray.width(),
                            gray.height()
                        )));
                    }
                    Some(mask)
                }
            };
            Ok(Arc::new(detect(&gray, mask, &settings)?))
        })?;
        let indices = frames.frames.iter().map(|f| f.index).collect();
        Ok(Outputs::new().with("keypoints", Value::new(KeypointSeq { indices, size, frames: lists })))
    }
}
