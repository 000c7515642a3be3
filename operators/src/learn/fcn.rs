//! The dense descriptor network: a ResNet encoder (18 or 34 layers), a decoder of six
//! transposed convolutions with skip connections from the encoder stages, and a 1×1 head
//! giving D channels, L2-normalised per pixel. Any input size works: the input is padded
//! to a multiple of 32 (edge replication) and the output cropped back to the input size.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::relu;
use burn::tensor::ops::PadMode;
use serde::{Deserialize, Serialize};

/// The encoder architecture.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoder {
    /// ResNet-18: basic blocks [2, 2, 2, 2].
    Resnet18,
    /// ResNet-34 (the paper's): basic blocks [3, 4, 6, 3].
    #[default]
    Resnet34,
}

impl Encoder {
    /// Basic blocks per stage.
    pub fn blocks(self) -> [usize; 4] {
        match self {
            Encoder::Resnet18 => [2, 2, 2, 2],
            Encoder::Resnet34 => [3, 4, 6, 3],
        }
    }
}

/// The input size must be a multiple of this for the skip connections to line up.
pub const STRIDE: usize = 32;

/// Convolution + batch norm.
#[derive(Module, Debug)]
pub struct ConvBn {
    conv: Conv2d,
    bn: BatchNorm,
}

impl ConvBn {
    fn new(cin: usize, cout: usize, k: usize, stride: usize, device: &Device) -> Self {
        let p = k / 2;
        ConvBn {
            conv: Conv2dConfig::new([cin, cout], [k, k])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
                .with_bias(false)
                .init(device),
            bn: BatchNormConfig::new(cout).init(device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.bn.forward(self.conv.forward(x))
    }
}

/// A ResNet basic block (two 3×3 convolutions and a shortcut).
#[derive(Module, Debug)]
pub struct BasicBlock {
    a: ConvBn,
    b: ConvBn,
    shortcut: Option<ConvBn>,
}

impl BasicBlock {
    fn new(cin: usize, cout: usize, stride: usize, device: &Device) -> Self {
        BasicBlock {
            a: ConvBn::new(cin, cout, 3, stride, device),
            b: ConvBn::new(cout, cout, 3, 1, device),
            shortcut: (stride != 1 || cin != cout).then(|| ConvBn::new(cin, cout, 1, stride, device)),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let identity = match &self.shortcut {
            Some(s) => s.forward(x.clone()),
            None => x.clone(),
        };
        relu(self.b.forward(relu(self.a.forward(x))) + identity)
    }
}

/// One decoder step: a transposed convolution, batch norm and ReLU.
#[derive(Module, Debug)]
pub struct UpBlock {
    up: ConvTranspose2d,
    bn: BatchNorm,
}

impl UpBlock {
    fn new(cin: usize, cout: usize, stride: usize, device: &Device) -> Self {
        let out_pad = stride - 1;
        UpBlock {
            up: ConvTranspose2dConfig::new([cin, cout], [3, 3])
                .with_stride([stride, stride])
                .with_padding([1, 1])
                .with_padding_out([out_pad, out_pad])
                .init(device),
            bn: BatchNormConfig::new(cout).init(device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        relu(self.bn.forward(self.up.forward(x)))
    }
}

/// The descriptor network.
#[derive(Module, Debug)]
pub struct Fcn {
    stem: ConvBn,
    pool: MaxPool2d,
    stages: Vec<Vec<BasicBlock>>,
    decoder: Vec<UpBlock>,
    head: Conv2d,
}

/// Encoder stage widths (ResNet).
const WIDTHS: [usize; 4] = [64, 128, 256, 512];
/// Decoder steps (in, out, stride): five ×2 up-samplings back to full size, then one at full size.
const DECODER: [(usize, usize, usize); 6] =
    [(512, 256, 2), (256, 128, 2), (128, 64, 2), (64, 64, 2), (64, 32, 2), (32, 32, 1)];

impl Fcn {
    /// A randomly initialised network with `dim` output channels.
    pub fn new(encoder: Encoder, dim: usize, device: &Device) -> Self {
        let mut stages = Vec::new();
        let mut cin = 64;
        for (s, (&n, &w)) in encoder.blocks().iter().zip(&WIDTHS).enumerate() {
            let blocks = (0..n)
                .map(|j| BasicBlock::new(if j == 0 { cin } else { w }, w, if j == 0 && s > 0 { 2 } else { 1 }, device))
                .collect();
            stages.push(blocks);
            cin = w;
        }
        Fcn {
            stem: ConvBn::new(3, 64, 7, 2, device),
            pool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            stages,
            decoder: DECODER.iter().map(|&(i, o, s)| UpBlock::new(i, o, s, device)).collect(),
            head: Conv2dConfig::new([32, dim], [1, 1]).init(device),
        }
    }

    /// Descriptors `[N, D, H, W]` of images `[N, 3, H, W]` (any H, W), unit length per pixel.
    pub fn forward(&self, images: Tensor<4>) -> Tensor<4> {
        let [n, _, h, w] = images.dims();
        let (ph, pw) = (h.div_ceil(STRIDE) * STRIDE, w.div_ceil(STRIDE) * STRIDE);
        let x = if (ph, pw) != (h, w) { images.pad((0, pw - w, 0, ph - h), PadMode::Edge) } else { images };
        let s0 = relu(self.stem.forward(x)); // 1/2, 64 channels
        let mut y = self.pool.forward(s0.clone()); // 1/4
        let mut skips = vec![s0];
        for (s, stage) in self.stages.iter().enumerate() {
            for block in stage {
                y = block.forward(y);
            }
            if s < 3 {
                skips.push(y.clone()); // 1/4 (64), 1/8 (128), 1/16 (256)
            }
        }
        for (i, up) in self.decoder.iter().enumerate() {
            y = up.forward(y);
            if i < 4 {
                y = y + skips[3 - i].clone();
            }
        }
        let out = self.head.forward(y);
        let dim = out.dims()[1];
        let out = out.slice([0..n, 0..dim, 0..h, 0..w]);
        let norm = out.clone().powf_scalar(2.0).sum_dim(1).sqrt().clamp_min(1e-8);
        out / norm
    }
}

/// ImageNet normalisation of RGB bytes into a `[N, 3, H, W]` tensor.
pub fn images_to_tensor(images: &[&image::RgbImage], device: &Device) -> Tensor<4> {
    const MEAN: [f32; 3] = [0.485, 0.456, 0.406];
    const STD: [f32; 3] = [0.229, 0.224, 0.225];
    let (w, h) = images.first().map(|i| i.dimensions()).unwrap_or((0, 0));
    let plane = (w * h) as usize;
    let mut data = vec![0.0f32; images.len() * 3 * plane];
    for (n, img) in images.iter().enumerate() {
        for (i, px) in img.pixels().enumerate() {
            for c in 0..3 {
                data[(n * 3 + c) * plane + i] = (f32::from(px.0[c]) / 255.0 - MEAN[c]) / STD[c];
            }
        }
    }
    Tensor::<1>::from_floats(data.as_slice(), device).reshape([images.len(), 3, h as usize, w as usize])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_input_size_gives_unit_descriptors_of_the_same_size() {
        let device = Device::flex();
        let net = Fcn::new(Encoder::Resnet18, 3, &device);
        let img = image::RgbImage::from_fn(37, 29, |x, y| image::Rgb([(x * 7) as u8, (y * 9) as u8, 100]));
        let out = net.forward(images_to_tensor(&[&img, &img], &device));
        assert_eq!(out.dims(), [2, 3, 29, 37]);
        let norms = out.powf_scalar(2.0).sum_dim(1).sqrt().into_data().try_into_vec::<f32>().unwrap();
        assert!(norms.iter().all(|n| (n - 1.0).abs() < 1e-4), "{:?}", &norms[..4]);
    }
}
