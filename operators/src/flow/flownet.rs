//! `flow.flownet`: optical flow from the FlowNetC-style network `train.flownet` trained
//! (its `weights` output wired to the `weights` input, or its checkpoint named by the
//! `weights` param), with the options every flow operator has.

use std::path::PathBuf;
use std::sync::Mutex;

use burn::prelude::*;
use descry_graph::{Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator};
use opencv::core::{Mat, Scalar, Vec2f, CV_32FC2};
use opencv::prelude::*;

use crate::cv::MatRef;
use crate::learn::flownet::{grays_to_tensor, FlowNet};
use crate::types::FrameSeq;
use crate::weights::{NetWeights, WeightsSource};

crate::flow_params! {
    /// Params of `flow.flownet`.
    pub struct FlowNetParams {
        /// The checkpoint `train.flownet` wrote (`nodes/<id>/flownet.safetensors`), relative to the graph file; instead, wire its `weights` output to the `weights` input.
        weights: Option<PathBuf> = None,
    }
}

/// Learned flow.
pub struct FlowFlowNet;

impl TypedOperator for FlowFlowNet {
    type Params = FlowNetParams;
    const NAME: &'static str = "flow.flownet";
    // 2: convolutions through learn::conv; 3: gemm's AVX-512 kernels (different summation
    // orders).
    const VERSION: u32 = 3;
    const DOC: &'static str = "Dense optical flow from descry's FlowNetC-style network (siamese features of the grey \
        frames, a correlation layer over ±16 px, a strided encoder, refinement at strides 16/8/4) trained by \
        `train.flownet` on rendered pairs with exact flow: its `weights` output wired to `weights`, or the checkpoint \
        it wrote in the `weights` param. Any frame size; the forward–backward check and masking work as for every \
        flow operator.";

    fn inputs() -> Vec<PortSpec> {
        let mut ports = super::inputs();
        ports.push(NetWeights::input("train.flownet"));
        ports
    }

    fn outputs() -> Vec<PortSpec> {
        super::outputs()
    }

    fn input_paths(p: &FlowNetParams) -> Vec<(&'static str, std::path::PathBuf)> {
        p.weights.iter().map(|w| ("weights", w.clone())).collect()
    }

    fn check(p: &FlowNetParams) -> Vec<ParamIssue> {
        super::check_common(&p.common())
    }

    fn run(p: &FlowNetParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let (w, h) = inputs.get::<FrameSeq>("frames")?.size();
        if w < 16 || h < 16 {
            return Err(OpError::with_help(
                format!("frames of {w}×{h} are too small for the flow network (at least 16×16)"),
                "render or resize the frames larger (frames.resize), or use a classical flow operator",
            ));
        }
        let device = Device::flex();
        let mut net = FlowNet::new(&device);
        let file = p.weights.as_ref().map(|f| ctx.resolve_path(f));
        WeightsSource {
            wired: inputs.optional::<NetWeights>("weights")?,
            file: file.as_deref(),
            network: "flownet",
            trainer: "train.flownet",
            what: "the FlowNet flow network",
        }
        .load_into(&mut net)?;
        // One network; pairs take turns (burn modules are used from one thread at a time).
        let net = Mutex::new(net.valid());
        let method = |a: &MatRef, b: &MatRef| -> opencv::Result<Mat> {
            let (w, h) = (a.cols(), a.rows());
            let x = grays_to_tensor(&[a.data_bytes()?], w as usize, h as usize, &device);
            let y = grays_to_tensor(&[b.data_bytes()?], w as usize, h as usize, &device);
            let flow = net.lock().unwrap_or_else(|e| e.into_inner()).forward(x, y).levels[0].clone();
            let data = flow.into_data().try_into_vec::<f32>().map_err(|e| {
                opencv::Error::new(opencv::core::StsError, format!("cannot read the network's flow: {e:?}"))
            })?;
            let plane = (w * h) as usize;
            let mut out = Mat::new_rows_cols_with_default(h, w, CV_32FC2, Scalar::all(0.0))?;
            for (i, v) in out.data_typed_mut::<Vec2f>()?.iter_mut().enumerate() {
                *v = Vec2f::from([data[i], data[plane + i]]);
            }
            Ok(out)
        };
        super::run(&p.common(), inputs, ctx, &method)
    }
}
