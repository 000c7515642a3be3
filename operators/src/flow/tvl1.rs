//! `flow.tvl1`: TV-L1 variational flow (Zach, Pock, Bischof 2007; OpenCV contrib `optflow`).

use descry_graph::{Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator};
use opencv::core::Mat;

use crate::cv::MatRef;
use opencv::prelude::*;

crate::flow_params! {
    /// Params of `flow.tvl1` (OpenCV's `DualTVL1OpticalFlow`).
    pub struct Tvl1Params {
        /// Time step of the numerical scheme.
        tau: f64 = 0.25,
        /// Weight of the data term; smaller gives smoother flow.
        lambda: f64 = 0.15,
        /// Coupling of the two variables of the dual scheme.
        theta: f64 = 0.3,
        /// Number of pyramid scales.
        nscales: i32 = 5,
        /// Warpings per scale.
        warps: i32 = 5,
        /// Stopping threshold of the inner loop.
        epsilon: f64 = 0.01,
        /// Inner iterations.
        inner_iterations: i32 = 30,
        /// Outer iterations.
        outer_iterations: i32 = 10,
        /// Pyramid scale step.
        scale_step: f64 = 0.8,
        /// Weight of the illumination-change term (0 = brightness constancy).
        gamma: f64 = 0.0,
        /// Median filter size applied to the flow (1 = off).
        median_filtering: i32 = 5,
    }
}

/// TV-L1 flow.
pub struct FlowTvl1;

impl TypedOperator for FlowTvl1 {
    type Params = Tvl1Params;
    const NAME: &'static str = "flow.tvl1";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "Dense optical flow by the TV-L1 variational method (OpenCV contrib DualTVL1OpticalFlow): \
        accurate, sharp motion boundaries, slow; pairs in parallel.";

    fn inputs() -> Vec<PortSpec> {
        super::inputs()
    }

    fn outputs() -> Vec<PortSpec> {
        super::outputs()
    }

    fn check(p: &Tvl1Params) -> Vec<ParamIssue> {
        let mut issues = super::check_common(&p.common());
        for (name, ok) in [
            ("tau", p.tau > 0.0 && p.tau <= 0.25),
            ("lambda", p.lambda > 0.0),
            ("theta", p.theta > 0.0),
            ("nscales", p.nscales >= 1),
            ("warps", p.warps >= 1),
            ("epsilon", p.epsilon > 0.0),
            ("inner_iterations", p.inner_iterations >= 1),
            ("outer_iterations", p.outer_iterations >= 1),
            ("scale_step", p.scale_step > 0.0 && p.scale_step < 1.0),
            ("gamma", p.gamma >= 0.0),
            ("median_filtering", p.median_filtering >= 1),
        ] {
            if !ok {
                issues.push(ParamIssue::at(
                    name,
                    format!("`{name}` is out of range (tau ≤ 0.25 for stability, scale_step < 1)"),
                ));
            }
        }
        issues
    }

    fn run(p: &Tvl1Params, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let method = |a: &MatRef, b: &MatRef| {
            let mut tvl1 = opencv::optflow::DualTVL1OpticalFlow::create(
                p.tau,
                p.lambda,
                p.theta,
                p.nscales,
                p.warps,
                p.epsilon,
                p.inner_iterations,
                p.outer_iterations,
                p.scale_step,
                p.gamma,
                p.median_filtering,
                false,
            )?;
            let mut flow = Mat::default();
            tvl1.calc(a, b, &mut flow)?;
            Ok(flow)
        };
        super::run(&p.common(), inputs, ctx, &method)
    }
}
