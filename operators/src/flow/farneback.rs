//! `flow.farneback`: Gunnar Farnebäck's polynomial-expansion flow (OpenCV), the paper's choice.

use descry_graph::{Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator};
use opencv::core::Mat;

use crate::cv::MatRef;

crate::flow_params! {
    /// Params of `flow.farneback` (OpenCV's `calcOpticalFlowFarneback`).
    pub struct FarnebackParams {
        /// Image scale between pyramid levels (< 1); 0.5 is a classical pyramid.
        pyr_scale: f64 = 0.5,
        /// Number of pyramid levels, including the full-size image.
        levels: i32 = 5,
        /// Averaging window size; larger is more robust to noise, blurrier at motion edges.
        winsize: i32 = 15,
        /// Iterations at each pyramid level.
        iterations: i32 = 3,
        /// Pixel neighbourhood of the polynomial expansion: 5 or 7.
        poly_n: i32 = 5,
        /// Gaussian sigma of the polynomial expansion (1.1 for poly_n 5, 1.5 for 7).
        poly_sigma: f64 = 1.1,
        /// Use a Gaussian instead of a box window (OPTFLOW_FARNEBACK_GAUSSIAN): slower, more accurate.
        gaussian_window: bool = false,
    }
}

/// Farnebäck flow.
pub struct FlowFarneback;

impl TypedOperator for FlowFarneback {
    type Params = FarnebackParams;
    const NAME: &'static str = "flow.farneback";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "Dense optical flow by Farnebäck's polynomial expansion (OpenCV calcOpticalFlowFarneback), \
        with every OpenCV parameter exposed; pairs in parallel.";

    fn inputs() -> Vec<PortSpec> {
        super::inputs()
    }

    fn outputs() -> Vec<PortSpec> {
        super::outputs()
    }

    fn check(p: &FarnebackParams) -> Vec<ParamIssue> {
        let mut issues = super::check_common(&p.common());
        if !(p.pyr_scale > 0.0 && p.pyr_scale < 1.0) {
            issues.push(ParamIssue::at("pyr_scale", "`pyr_scale` must be between 0 and 1 (exclusive)"));
        }
        if p.levels < 1 {
            issues.push(ParamIssue::at("levels", "at least one level"));
        }
        if p.winsize < 3 || p.winsize % 2 == 0 {
            issues.push(ParamIssue::at("winsize", "`winsize` must be odd and at least 3"));
        }
        if p.iterations < 1 {
            issues.push(ParamIssue::at("iterations", "at least one iteration"));
        }
        if p.poly_n != 5 && p.poly_n != 7 {
            issues.push(ParamIssue::at("poly_n", "`poly_n` must be 5 or 7"));
        }
        issues
    }

    fn run(p: &FarnebackParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let flags = if p.gaussian_window { opencv::video::OPTFLOW_FARNEBACK_GAUSSIAN } else { 0 };
        let method = |a: &MatRef, b: &MatRef| {
            let mut flow = Mat::default();
            opencv::video::calc_optical_flow_farneback(
                a,
                b,
                &mut flow,
                p.pyr_scale,
                p.levels,
                p.winsize,
                p.iterations,
                p.poly_n,
                p.poly_sigma,
                flags,
            )?;
            Ok(flow)
        };
        super::run(&p.common(), inputs, ctx, &method)
    }
}
