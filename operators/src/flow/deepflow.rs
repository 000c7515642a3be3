//! `flow.deepflow`: DeepFlow (Weinzaepfel et al. 2013; OpenCV contrib `optflow`).

use descry_graph::{Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator};
use opencv::core::Mat;

use crate::cv::MatRef;
use opencv::prelude::*;

crate::flow_params! {
    /// Params of `flow.deepflow` (OpenCV's `createOptFlow_DeepFlow`, with its defaults;
    /// OpenCV exposes no further settings through this constructor).
    pub struct DeepFlowParams {}
}

/// DeepFlow.
pub struct FlowDeepFlow;

impl TypedOperator for FlowDeepFlow {
    type Params = DeepFlowParams;
    const NAME: &'static str = "flow.deepflow";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Dense optical flow by DeepFlow (OpenCV contrib optflow): variational refinement with \
        descriptor matching, robust to large displacements, slowest of the family; pairs in parallel.";

    fn inputs() -> Vec<PortSpec> {
        super::inputs()
    }

    fn outputs() -> Vec<PortSpec> {
        super::outputs()
    }

    fn check(p: &DeepFlowParams) -> Vec<ParamIssue> {
        super::check_common(&p.common())
    }

    fn run(p: &DeepFlowParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let method = |a: &MatRef, b: &MatRef| {
            let mut deep = opencv::optflow::create_opt_flow_deep_flow()?;
            let mut flow = Mat::default();
            deep.calc(a, b, &mut flow)?;
            Ok(flow)
        };
        super::run(&p.common(), inputs, ctx, &method)
    }
}
