//! Building blocks shared by the encoders and the decoder: convolution + batch norm, and a
//! transposed convolution (+ batch norm) + ReLU.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::relu;

/// Convolution (no bias, "same" padding) + batch norm; the activation is the caller's.
#[derive(Module, Debug)]
pub struct ConvBn {
    conv: Conv2d,
    bn: BatchNorm,
}

impl ConvBn {
    /// A `k`×`k` convolution `cin` → `cout` with `stride`.
    pub fn new(cin: usize, cout: usize, k: usize, stride: usize, device: &Device) -> Self {
        Self::grouped(cin, cout, k, stride, 1, device)
    }

    /// The same with `groups` groups (`groups == cin == cout`: depthwise).
    pub fn grouped(cin: usize, cout: usize, k: usize, stride: usize, groups: usize, device: &Device) -> Self {
        let p = k / 2;
        ConvBn {
            conv: Conv2dConfig::new([cin, cout], [k, k])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
                .with_groups(groups)
                .with_bias(false)
                .init(device),
            bn: BatchNormConfig::new(cout).init(device),
        }
    }

    /// Convolution then batch norm.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        super::norm::batch_norm(&self.bn, super::conv::conv2d(&self.conv, x))
    }
}

/// ReLU clipped at 6 (MobileNet's activation).
pub fn relu6(x: Tensor<4>) -> Tensor<4> {
    x.clamp(0.0, 6.0)
}

/// Transposed convolution (×`stride` up-sampling), batch norm where the decoder has it, ReLU.
#[derive(Module, Debug)]
pub struct UpBlock {
    up: ConvTranspose2d,
    bn: Option<BatchNorm>,
}

impl UpBlock {
    /// A 3×3 transposed convolution `cin` → `cout` followed by batch norm; output size =
    /// input size × `stride`.
    pub fn new(cin: usize, cout: usize, stride: usize, device: &Device) -> Self {
        let out_pad = stride - 1;
        UpBlock {
            up: ConvTranspose2dConfig::new([cin, cout], [3, 3])
                .with_stride([stride, stride])
                .with_padding([1, 1])
                .with_padding_out([out_pad, out_pad])
                .init(device),
            bn: Some(BatchNormConfig::new(cout).init(device)),
        }
    }

    /// A 4×4 transposed convolution `cin` → `cout` with stride 2 and a bias, no batch norm
    /// (the reference layout's up-sampling step); output size = input size × 2.
    pub fn plain(cin: usize, cout: usize, device: &Device) -> Self {
        UpBlock {
            up: ConvTranspose2dConfig::new([cin, cout], [4, 4]).with_stride([2, 2]).with_padding([1, 1]).init(device),
            bn: None,
        }
    }

    /// Up-sample, normalise (where the block has batch norm), ReLU.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = super::conv::conv_transpose2d(&self.up, x);
        relu(match &self.bn {
            Some(bn) => super::norm::batch_norm(bn, y),
            None => y,
        })
    }
}
