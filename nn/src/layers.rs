//! Building blocks shared by the encoders and the decoder: convolution + batch norm, an
//! up-sampling step (a transposed convolution, or nearest-neighbour ×2 then a convolution;
//! + batch norm) + ReLU, and bilinear resizing of feature maps.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::relu;
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};

/// `x` (`[N, C, H, W]`) resized bilinearly to `size` (`[H, W]`, pixel centres aligned, not
/// corners): the segmenter's and the flow network's up-sampling of coarse maps.
pub fn resize(x: Tensor<4>, size: [usize; 2]) -> Tensor<4> {
    interpolate(x, InterpolateOptions::new(InterpolateMode::Bilinear).with_align_corners(false).with_output_size(size))
}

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

/// Up-sampling (a transposed convolution with ×`stride`, or nearest-neighbour ×2 then a 3×3
/// convolution: [`UpBlock::resize`]), batch norm where the decoder has it, ReLU. Exactly one
/// of `up` and `conv` is set.
#[derive(Module, Debug)]
pub struct UpBlock {
    up: Option<ConvTranspose2d>,
    conv: Option<Conv2d>,
    bn: Option<BatchNorm>,
}

impl UpBlock {
    /// A 3×3 transposed convolution `cin` → `cout` followed by batch norm; output size =
    /// input size × `stride`.
    pub fn new(cin: usize, cout: usize, stride: usize, device: &Device) -> Self {
        let out_pad = stride - 1;
        UpBlock {
            up: Some(
                ConvTranspose2dConfig::new([cin, cout], [3, 3])
                    .with_stride([stride, stride])
                    .with_padding([1, 1])
                    .with_padding_out([out_pad, out_pad])
                    .init(device),
            ),
            conv: None,
            bn: Some(BatchNormConfig::new(cout).init(device)),
        }
    }

    /// A 4×4 transposed convolution `cin` → `cout` with stride 2 and a bias, no batch norm
    /// (the reference layout's up-sampling step); output size = input size × 2.
    pub fn plain(cin: usize, cout: usize, device: &Device) -> Self {
        UpBlock {
            up: Some(
                ConvTranspose2dConfig::new([cin, cout], [4, 4]).with_stride([2, 2]).with_padding([1, 1]).init(device),
            ),
            conv: None,
            bn: None,
        }
    }

    /// Nearest-neighbour ×2 up-sampling, then a 3×3 convolution `cin` → `cout` (no bias) and
    /// batch norm: a resize-convolution. Every output pixel sees the same number of input
    /// pixels, so unlike a 3×3 transposed convolution with stride 2 (whose outputs alternate
    /// between 1, 2 and 4 contributing inputs) it adds no checkerboard of period 2; it costs
    /// four times the transposed convolution's multiply-adds.
    pub fn resize(cin: usize, cout: usize, device: &Device) -> Self {
        UpBlock {
            up: None,
            conv: Some(
                Conv2dConfig::new([cin, cout], [3, 3])
                    .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                    .with_bias(false)
                    .init(device),
            ),
            bn: Some(BatchNormConfig::new(cout).init(device)),
        }
    }

    /// Up-sample, normalise (where the block has batch norm), ReLU.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = match (&self.up, &self.conv) {
            (Some(up), _) => super::conv::conv_transpose2d(up, x),
            (None, Some(conv)) => super::conv::conv2d(conv, upsample_nearest2(x)),
            (None, None) => unreachable!("every UpBlock constructor sets `up` or `conv`"),
        };
        relu(match &self.bn {
            Some(bn) => super::norm::batch_norm(bn, y),
            None => y,
        })
    }
}

/// Nearest-neighbour ×2 up-sampling of `[N, C, H, W]` to `[N, C, 2H, 2W]` (each value copied
/// into a 2×2 block), from broadcasts and reshapes; its gradient sums each 2×2 block.
fn upsample_nearest2(x: Tensor<4>) -> Tensor<4> {
    let [n, c, h, w] = x.dims();
    let wide = x.reshape([n, c * h, w, 1]).expand([n, c * h, w, 2]).reshape([n, c, h, 2 * w]);
    wide.reshape([n, c * h, 1, 2 * w]).expand([n, c * h, 2, 2 * w]).reshape([n, c, 2 * h, 2 * w])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(t: Tensor<4>) -> Vec<f32> {
        t.into_data().try_into_vec::<f32>().unwrap()
    }

    #[test]
    fn nearest_upsampling_copies_each_value_into_a_2x2_block() {
        let device = Device::flex();
        let x = Tensor::<1>::from_floats([1.0, 2.0, 3.0, 4.0, 5.0, 6.0].as_slice(), &device).reshape([1, 2, 1, 3]);
        let y = upsample_nearest2(x);
        assert_eq!(y.dims(), [1, 2, 2, 6]);
        let want = [1., 1., 2., 2., 3., 3., 1., 1., 2., 2., 3., 3., 4., 4., 5., 5., 6., 6., 4., 4., 5., 5., 6., 6.];
        assert_eq!(values(y), want);
    }

    /// The reason for [`UpBlock::resize`]: on a constant input, a 3×3 transposed
    /// convolution with stride 2 gives a checkerboard (its output pixels sum 1, 2 or 4
    /// kernel taps by their parity), the resize-convolution a constant away from the border.
    #[test]
    fn a_resize_block_has_no_checkerboard_where_a_transposed_one_does() {
        let device = Device::flex();
        let (cin, cout, h, w) = (4, 3, 6, 6);
        let x = Tensor::<4>::ones([1, cin, h, w], &device);
        let net = crate::fcn::with_seeded_rng(&device, 7, || {
            let b = (UpBlock::new(cin, cout, 2, &device), UpBlock::resize(cin, cout, &device));
            crate::fcn::materialize(&b.0);
            crate::fcn::materialize(&b.1);
            b
        });
        // Before the batch norm and ReLU: the up-sampling itself.
        let transposed = values(super::super::conv::conv_transpose2d(net.0.up.as_ref().unwrap(), x.clone()));
        let resized = values(super::super::conv::conv2d(net.1.conv.as_ref().unwrap(), upsample_nearest2(x)));
        let (oh, ow) = (2 * h, 2 * w);
        // Interior pixels of channel 0 (one pixel in from every edge).
        let interior = |v: &[f32]| -> Vec<f32> {
            (1..oh - 1).flat_map(|y| (1..ow - 1).map(move |x| (y, x))).map(|(y, x)| v[y * ow + x]).collect()
        };
        let spread = |v: Vec<f32>| {
            let (lo, hi) = v.iter().fold((f32::MAX, f32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
            hi - lo
        };
        assert!(spread(interior(&transposed)) > 0.05, "the transposed convolution should show its checkerboard");
        assert!(spread(interior(&resized)) < 1e-5, "the resize-convolution should be flat");
    }
}
