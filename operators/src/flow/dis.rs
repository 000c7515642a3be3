//! `flow.dis`: Dense Inverse Search (Kroeger et al. 2016, OpenCV), fast with presets.

use descry_graph::{Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator};
use opencv::core::Mat;

use crate::cv::MatRef;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

/// DIS presets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DisPreset {
    /// Fastest, least accurate.
    Ultrafast,
    /// Fast.
    Fast,
    /// Most accurate preset.
    #[default]
    Medium,
}

crate::flow_params! {
    /// Params of `flow.dis` (OpenCV's `DISOpticalFlow`).
    pub struct DisParams {
        /// Preset: ultrafast, fast or medium.
        preset: DisPreset = DisPreset::Medium,
        /// Override: finest pyramid level used (0 = full resolution).
        finest_scale: Option<i32> = None,
        /// Override: patch size in pixels.
        patch_size: Option<i32> = None,
        /// Override: stride between patches in pixels.
        patch_stride: Option<i32> = None,
        /// Override: gradient-descent iterations per patch.
        gradient_descent_iterations: Option<i32> = None,
        /// Override: variational refinement iterations (0 turns refinement off).
        variational_refinement_iterations: Option<i32> = None,
    }
}

/// DIS flow.
pub struct FlowDis;

impl TypedOperator for FlowDis {
    type Params = DisParams;
    const NAME: &'static str = "flow.dis";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "Dense optical flow by Dense Inverse Search (OpenCV DISOpticalFlow) with its presets and \
        optional overrides; much faster than Farnebäck at similar accuracy; pairs in parallel.";

    fn inputs() -> Vec<PortSpec> {
        super::inputs()
    }

    fn outputs() -> Vec<PortSpec> {
        super::outputs()
    }

    fn check(p: &DisParams) -> Vec<ParamIssue> {
        let mut issues = super::check_common(&p.common());
        for (name, v, min) in [
            ("finest_scale", p.finest_scale, 0),
            ("patch_size", p.patch_size, 2),
            ("patch_stride", p.patch_stride, 1),
            ("gradient_descent_iterations", p.gradient_descent_iterations, 1),
            ("variational_refinement_iterations", p.variational_refinement_iterations, 0),
        ] {
            if v.is_some_and(|v| v < min) {
                issues.push(ParamIssue::at(name, format!("`{name}` must be at least {min}")));
            }
        }
        if let (Some(size), Some(stride)) = (p.patch_size, p.patch_stride) {
            if stride > size {
                issues.push(ParamIssue::at("patch_stride", "`patch_stride` must not exceed `patch_size`"));
            }
        }
        issues
    }

    fn run(p: &DisParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let preset = match p.preset {
            DisPreset::Ultrafast => opencv::video::DISOpticalFlow_PRESET_ULTRAFAST,
            DisPreset::Fast => opencv::video::DISOpticalFlow_PRESET_FAST,
            DisPreset::Medium => opencv::video::DISOpticalFlow_PRESET_MEDIUM,
        };
        let method = |a: &MatRef, b: &MatRef| {
            // One instance per call: DIS objects keep state and are not shared across threads.
            let mut dis = opencv::video::DISOpticalFlow::create(preset)?;
            if let Some(v) = p.finest_scale {
                dis.set_finest_scale(v)?;
            }
            if let Some(v) = p.patch_size {
                dis.set_patch_size(v)?;
            }
            if let Some(v) = p.patch_stride {
                dis.set_patch_stride(v)?;
            }
            if let Some(v) = p.gradient_descent_iterations {
                dis.set_gradient_descent_iterations(v)?;
            }
            if let Some(v) = p.variational_refinement_iterations {
                dis.set_variational_refinement_iterations(v)?;
            }
            let mut flow = Mat::default();
            dis.calc(a, b, &mut flow)?;
            Ok(flow)
        };
        super::run(&p.common(), inputs, ctx, &method)
    }
}
