//! `model.fcn`: a dense descriptor network (ResNet or MobileNetV2 encoder, transposed-conv
//! decoder with skips, L2-normalised D-channel output), fresh, with a pretrained encoder, or
//! from a checkpoint.

use std::sync::Mutex;

use burn::prelude::*;
use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use crate::learn::checkpoint::{load_described, Asked};
use crate::learn::fcn::{Decoder, Encoder};
use crate::learn::model::{Architecture, DescriptorModel};
use crate::model::value::ModelValue;

op_params! {
    /// Params of `model.fcn`.
    pub struct FcnParams {
        /// Encoder: resnet34 (the paper's; the default), resnet18 or mobilenetv2. With `weights`, the checkpoint's unless given (a checkpoint of another one is refused).
        encoder: Option<Encoder> = None,
        /// Decoder layout: batchnorm (descry's: 3×3 transposed convolutions with batch norm, a 1×1 head, input padded to a multiple of 32), resize (the same with each ×2 step nearest-neighbour up-sampling + a 3×3 convolution: no period-2 checkerboard in the descriptors, 4× those layers' multiply-adds) or plain (the reference benchmark's: 4×4 transposed convolutions with biases, no batch norm, a 3×3 last layer, maps cropped to their skips; trains far worse in short runs, see docs/operators.md).
        /// The default is batchnorm; with `weights`, the checkpoint's unless given.
        decoder: Option<Decoder> = None,
        /// Descriptor channels D (16 by default; the paper's figures use 3 for RGB views). With `weights`, the checkpoint's unless given.
        dim: Option<usize> = None,
        /// Start from these weights: a SafeTensors checkpoint written by `train.fit` (relative to the graph file).
        weights: Option<std::path::PathBuf> = None,
        /// Pretrained encoder weights in PyTorch layout (torchvision ResNet or MobileNetV2, .pth/.pt/.safetensors; scripts/fetch-weights.sh fetches ImageNet MobileNetV2 features); the decoder stays random.
        pretrained: Option<std::path::PathBuf> = None,
    }
}

/// Builds a randomly initialised descriptor network.
pub struct ModelFcn;

impl TypedOperator for ModelFcn {
    type Params = FcnParams;
    const NAME: &'static str = "model.fcn";
    const VERSION: u32 = 1;
    const DOC: &'static str = "A fully convolutional descriptor network on burn: ResNet-18/34 or MobileNetV2 encoder, \
        a decoder of transposed convolutions with skip connections from the encoder's stride-16/8/4/2 features \
        (`decoder`: descry's batch-norm layout with a 1×1 head, the same with resize-convolutions, or the plain \
        reference layout), D channels, \
        L2-normalised per pixel; any input size (padded to a multiple of 32 and cropped back, or, plain, each \
        up-sampled map cropped to its skip). \
        Randomly initialised from the node's seed (the run log says so), with an ImageNet-pretrained encoder in \
        PyTorch layout (`pretrained`), or loaded whole from a checkpoint written by `train.fit` (`weights`).";

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("model", ModelValue::TYPE, "the network (untrained, or with the checkpoint's weights)")]
    }

    fn input_paths(p: &FcnParams) -> Vec<(&'static str, std::path::PathBuf)> {
        [("weights", &p.weights), ("pretrained", &p.pretrained)]
            .into_iter()
            .filter_map(|(k, v)| v.clone().map(|v| (k, v)))
            .collect()
    }

    fn check(p: &FcnParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.dim.is_some_and(|d| !(1..=256).contains(&d)) {
            issues.push(ParamIssue::at("dim", "`dim` must be between 1 and 256 channels"));
        }
        if p.weights.is_some() && p.pretrained.is_some() {
            issues.push(ParamIssue::at(
                "pretrained",
                "give `weights` (a whole network) or `pretrained` (an encoder), not both",
            ));
        }
        issues
    }

    fn uses_seed(_: &FcnParams) -> bool {
        // Initial weights.
        true
    }

    fn run(p: &FcnParams, _inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let device = Device::flex();
        let asked = Asked { encoder: p.encoder, decoder: p.decoder, dim: p.dim };
        let mut arch = asked.or(Architecture { encoder: Encoder::Resnet34, decoder: Decoder::Batchnorm, dim: 16 });
        let mut steps = 0;
        let net = match &p.weights {
            Some(w) => {
                let path = ctx.resolve_path(w);
                let (net, info) = load_described(&path, asked, arch, &device).map_err(|e| {
                    OpError::with_help(e, "leave out `encoder`, `decoder` and `dim` to take the checkpoint's, or give another checkpoint (train.fit writes checkpoints/epoch-NNN.safetensors)")
                })?;
                (arch, steps) = (info.architecture, info.steps);
                tracing::info!(weights = %path.display(), network = %arch.describe(), steps, "descriptor network loaded");
                net
            }
            None => {
                let mut net = arch.network(&device, ctx.seed());
                match &p.pretrained {
                    Some(w) => {
                        let path = ctx.resolve_path(w);
                        let imported = crate::learn::pretrained::load_encoder(&mut net, arch.encoder, &path).map_err(|e| {
                            OpError::with_help(e, "give encoder weights of the same architecture in PyTorch layout (scripts/fetch-weights.sh fetches MobileNetV2's)")
                        })?;
                        tracing::info!(weights = %path.display(), tensors = imported.tensors, ignored = imported.ignored, layout = %imported.layout.name(), "pretrained encoder loaded; decoder randomly initialised");
                    }
                    None => {
                        tracing::info!(
                            encoder = %arch.encoder.name(),
                            decoder = %arch.decoder.name(),
                            dim = arch.dim,
                            "descriptor network randomly initialised (no pretrained weights)"
                        )
                    }
                }
                net
            }
        };
        let model = DescriptorModel { arch, net: Mutex::new(net), steps };
        Ok(Outputs::new().with("model", Value::new(ModelValue(model))))
    }
}
