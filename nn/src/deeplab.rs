//! A DeepLab-v3+-style segmenter of the dominant object: a ResNet-18/34 or MobileNetV2
//! encoder (the descriptor network's, so ImageNet weights in PyTorch layout import the
//! same way — [`super::pretrained::load_encoder`]), atrous
//! spatial pyramid pooling (ASPP: a 1×1 branch, three dilated 3×3 branches and image-level
//! pooling) on the stride-16 features, and the v3+ decoder (ASPP output up-sampled to
//! stride 4, fused with the stride-4 features, up-sampled to the input size). One output
//! channel: the logit of "object" per pixel, for any input size.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::relu;
use burn::tensor::ops::PadMode;

use super::fcn::Encoder;
use super::layers::{resize, ConvBn};
use super::mobilenet::MobileNetV2;
use super::resnet::ResNet;

/// Inputs are padded to a multiple of this (the encoder's deepest stride).
pub const STRIDE: usize = 32;
/// Dilation rates of the ASPP's 3×3 branches (at stride 16).
pub const RATES: [usize; 3] = [2, 4, 6];
/// Channels of the ASPP branches and of the decoder.
const WIDTH: usize = 96;
/// Channels the stride-4 features are reduced to before fusion (as in DeepLab-v3+).
const LOW: usize = 32;

/// A dilated convolution + batch norm ("same" padding).
#[derive(Module, Debug)]
struct AtrousBn {
    conv: Conv2d,
    bn: BatchNorm,
}

impl AtrousBn {
    fn new(cin: usize, cout: usize, k: usize, dilation: usize, device: &Device) -> Self {
        let p = dilation * (k / 2);
        AtrousBn {
            conv: Conv2dConfig::new([cin, cout], [k, k])
                .with_dilation([dilation, dilation])
                .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
                .with_bias(false)
                .init(device),
            bn: BatchNormConfig::new(cout).init(device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        relu(super::norm::batch_norm(&self.bn, super::conv::conv2d(&self.conv, x)))
    }
}

/// Atrous spatial pyramid pooling.
#[derive(Module, Debug)]
struct Aspp {
    branches: Vec<AtrousBn>,
    pool: AtrousBn,
    project: AtrousBn,
}

impl Aspp {
    fn new(cin: usize, device: &Device) -> Self {
        let mut branches = vec![AtrousBn::new(cin, WIDTH, 1, 1, device)];
        branches.extend(RATES.iter().map(|&r| AtrousBn::new(cin, WIDTH, 3, r, device)));
        Aspp {
            branches,
            pool: AtrousBn::new(cin, WIDTH, 1, 1, device),
            project: AtrousBn::new(WIDTH * (RATES.len() + 2), WIDTH, 1, 1, device),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let [n, _, h, w] = x.dims();
        let mut parts: Vec<Tensor<4>> = self.branches.iter().map(|b| b.forward(x.clone())).collect();
        // Image-level features: global average, 1×1 convolution, broadcast back.
        let pooled = self.pool.forward(x.mean_dim(2).mean_dim(3));
        parts.push(pooled.expand([n, WIDTH, h, w]));
        self.project.forward(Tensor::cat(parts, 1))
    }
}

/// The segmenter.
#[derive(Module, Debug)]
pub struct DeepLab {
    resnet: Option<ResNet>,
    mobilenet: Option<MobileNetV2>,
    aspp: Aspp,
    low: ConvBn,
    fuse: Vec<AtrousBn>,
    head: Conv2d,
}

impl DeepLab {
    /// A network drawn from seed 0, for networks whose weights are loaded next (see
    /// [`super::fcn::Fcn::new`] for why nothing is left to lazy initialisation).
    pub fn new(encoder: Encoder, device: &Device) -> Self {
        DeepLab::seeded(encoder, device, 0)
    }

    /// The network with lazily initialised parameters (only under the seeded lock).
    fn lazy(encoder: Encoder, device: &Device) -> Self {
        let (resnet, mobilenet) = super::fcn::build_encoder(encoder, device);
        let f = encoder.features();
        DeepLab {
            resnet,
            mobilenet,
            aspp: Aspp::new(f[3], device),
            low: ConvBn::new(f[1], LOW, 1, 1, device),
            fuse: vec![AtrousBn::new(WIDTH + LOW, WIDTH, 3, 1, device), AtrousBn::new(WIDTH, WIDTH, 3, 1, device)],
            head: Conv2dConfig::new([WIDTH, 1], [1, 1]).init(device),
        }
    }

    /// A randomly initialised network drawn from `seed` (see [`super::fcn::Fcn::seeded`]
    /// for why the draw happens at once, under the lock).
    pub fn seeded(encoder: Encoder, device: &Device, seed: u64) -> Self {
        super::fcn::with_seeded_rng(device, seed, || {
            let net = DeepLab::lazy(encoder, device);
            super::fcn::materialize(&net);
            net
        })
    }

    /// Object logits `[N, 1, H, W]` of images `[N, 3, H, W]` (any H, W).
    pub fn forward(&self, images: Tensor<4>) -> Tensor<4> {
        let [n, _, h, w] = images.dims();
        let (ph, pw) = (h.div_ceil(STRIDE) * STRIDE, w.div_ceil(STRIDE) * STRIDE);
        let x = if (ph, pw) != (h, w) { images.pad((0, pw - w, 0, ph - h), PadMode::Edge) } else { images };
        let [_, s4, _, s16, _] = super::fcn::encode(&self.resnet, &self.mobilenet, x);
        let [_, _, h4, w4] = s4.dims();
        let context = resize(self.aspp.forward(s16), [h4, w4]);
        let low = relu(self.low.forward(s4));
        let mut y = Tensor::cat(vec![context, low], 1);
        for f in &self.fuse {
            y = f.forward(y);
        }
        let logits = resize(super::conv::conv2d(&self.head, y), [ph, pw]);
        logits.slice([0..n, 0..1, 0..h, 0..w])
    }
}

/// Training loss: binary cross-entropy on the logits (numerically stable form) plus the
/// soft Dice loss, which keeps a small object from being drowned by its background.
pub fn segmentation_loss(logits: Tensor<4>, target: Tensor<4>) -> Tensor<1> {
    let bce = (logits.clone().clamp_min(0.0) - logits.clone() * target.clone()
        + (logits.clone().abs().neg().exp() + 1.0).log())
    .mean();
    let p = burn::tensor::activation::sigmoid(logits);
    let inter = (p.clone() * target.clone()).sum();
    let dice = (inter * 2.0 + 1.0) / (p.sum() + target.sum() + 1.0);
    bce + dice.neg() + 1.0
}

/// Masks (255 = object) as a `[N, 1, H, W]` tensor of 0/1.
pub fn masks_to_tensor(masks: &[&image::GrayImage], device: &Device) -> Tensor<4> {
    let (w, h) = masks.first().map(|m| m.dimensions()).unwrap_or((0, 0));
    let data: Vec<f32> = masks.iter().flat_map(|m| m.pixels().map(|p| if p.0[0] > 127 { 1.0 } else { 0.0 })).collect();
    Tensor::<1>::from_floats(data.as_slice(), device).reshape([masks.len(), 1, h as usize, w as usize])
}

/// Masks of `images` (all of one size): 255 where the object probability exceeds `threshold`.
pub fn predict(
    net: &DeepLab,
    images: &[&image::RgbImage],
    threshold: f32,
    device: &Device,
) -> Result<Vec<image::GrayImage>, String> {
    let Some(first) = images.first() else { return Ok(Vec::new()) };
    let (w, h) = first.dimensions();
    let logits = net.forward(super::fcn::images_to_tensor(images, device));
    let p = burn::tensor::activation::sigmoid(logits)
        .into_data()
        .try_into_vec::<f32>()
        .map_err(|e| format!("cannot read the segmenter's output as float32: {e:?}"))?;
    let plane = (w * h) as usize;
    Ok((0..images.len())
        .map(|k| {
            let bytes = p[k * plane..(k + 1) * plane].iter().map(|&v| if v > threshold { 255 } else { 0 }).collect();
            image::GrayImage::from_raw(w, h, bytes).unwrap_or_else(|| image::GrayImage::new(w, h))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adam::{Decay, FusedAdam};
    use crate::fcn::images_to_tensor;
    use burn::optim::{GradientsParams, ModuleOptimizer};

    #[test]
    fn a_pretrained_encoder_imports_into_the_segmenter() {
        use crate::pretrained::{load_encoder, save_encoder, Layout};
        let device = Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mobilenet_v2.safetensors");
        // A descriptor network's MobileNetV2 encoder in torchvision layout stands in for ImageNet weights.
        let source = crate::fcn::Fcn::seeded(Encoder::Mobilenetv2, 3, &device, 8);
        save_encoder(&source, Encoder::Mobilenetv2, Layout::Torchvision, &path).unwrap();
        let mut net = DeepLab::seeded(Encoder::Mobilenetv2, &device, 1);
        let img = image::RgbImage::from_fn(32, 32, |x, y| image::Rgb([x as u8 * 7, y as u8 * 5, 90]));
        let x = || crate::fcn::images_to_tensor(&[&img], &device);
        let encode = |n: &DeepLab| n.mobilenet.as_ref().unwrap().forward(x())[3].clone().into_data();
        let before = encode(&net);
        let imported = load_encoder(&mut net, Encoder::Mobilenetv2, &path).unwrap();
        assert!(imported.tensors > 100, "{imported:?}");
        let after = encode(&net);
        assert_ne!(before, after, "the encoder changed");
        let mut copy = DeepLab::seeded(Encoder::Mobilenetv2, &device, 2);
        load_encoder(&mut copy, Encoder::Mobilenetv2, &path).unwrap();
        assert_eq!(encode(&copy), after, "the imported encoder is the file's, whatever the seed");
        // A ResNet segmenter is refused the MobileNetV2 file.
        let mut resnet = DeepLab::seeded(Encoder::Resnet18, &device, 1);
        assert!(load_encoder(&mut resnet, Encoder::Resnet18, &path).is_err());
    }

    #[test]
    fn any_size_in_one_logit_out_and_training_fits_a_mask() {
        let device = Device::flex();
        let net = DeepLab::seeded(Encoder::Resnet18, &device, 3);
        let img = image::RgbImage::from_fn(45, 37, |x, y| {
            let inside = (x as i32 - 22).pow(2) + (y as i32 - 18).pow(2) < 100;
            if inside {
                image::Rgb([220, 40, 40])
            } else {
                image::Rgb([(x * 5) as u8, 90, (y * 6) as u8])
            }
        });
        let x = images_to_tensor(&[&img], &device);
        assert_eq!(net.forward(x.clone()).dims(), [1, 1, 37, 45], "output the size of the input");
        let same = DeepLab::seeded(Encoder::Resnet18, &device, 3)
            .forward(x.clone())
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        let again = net.forward(x.clone()).into_data().try_into_vec::<f32>().unwrap();
        assert_eq!(same, again, "the same seed, the same network");

        let mask: Vec<f32> = img.pixels().map(|p| if p.0[0] == 220 { 1.0 } else { 0.0 }).collect();
        let ad = device.autodiff();
        let target = Tensor::<1>::from_floats(mask.as_slice(), &ad).reshape([1, 1, 37, 45]);
        let x = x.to_device(&ad);
        let mut net = net.fork(&ad).train();
        let mut optim = ModuleOptimizer::from(FusedAdam::new(Decay::None));
        let first = segmentation_loss(net.forward(x.clone()), target.clone()).into_scalar::<f32>();
        for _ in 0..15 {
            let loss = segmentation_loss(net.forward(x.clone()), target.clone());
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = optim.step(1e-3, net, grads);
        }
        let last = segmentation_loss(net.forward(x), target).into_scalar::<f32>();
        assert!(last < 0.5 * first, "fifteen Adam steps fit one mask: loss {first} → {last}");
    }
}
