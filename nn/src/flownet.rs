//! A FlowNetC-style optical-flow network, small enough for the CPU. Both frames go through
//! the same (siamese) feature layers to strides 2 and 4; a correlation layer compares every
//! feature vector of A with B's within ±[`MAX_DISPLACEMENT`] cells (±16 px at stride 4),
//! which is what lets a small network find the motion instead of guessing it from stacked
//! pixels; the cost volume and A's own features continue through a strided encoder to
//! stride 16, then FlowNet's refinement — a flow prediction at strides 16, 8, 4 and 2, each
//! up-sampled and concatenated with the features of the next finer stride and the
//! transposed-convolution features; at stride 2 a second, finer cost volume (±6 px) gives
//! the sub-pixel detail — and the stride-2 flow resized to the input. Every
//! prediction is in full-resolution pixels (dx, dy), so coarse ones are compared with the
//! ground truth averaged over blocks, and resizing a prediction needs no rescaling. Any
//! input size.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::AvgPool2dConfig;
use burn::nn::PaddingConfig2d;
use burn::prelude::*;
use burn::tensor::activation::{leaky_relu, relu};
use burn::tensor::ops::PadMode;

use super::layers::{resize, ConvBn, UpBlock};

/// Inputs are padded to a multiple of this (the encoder's deepest stride).
pub const STRIDE: usize = 16;
/// Strides of the coarse predictions, finest first.
pub const LEVEL_STRIDES: [usize; 4] = [2, 4, 8, 16];
/// Loss weight of the predictions at strides 1 (resized), 2, 4, 8 and 16.
pub const SCALE_WEIGHTS: [f32; 5] = [1.0, 0.5, 0.25, 0.125, 0.0625];
/// Largest displacement the correlation layer compares, in stride-4 cells.
pub const MAX_DISPLACEMENT: usize = 4;
/// Largest displacement of the fine (stride-2) correlation, in cells.
pub const FINE_DISPLACEMENT: usize = 3;
/// Channels of the cost volume: one per displacement.
const CORRELATIONS: usize = (2 * MAX_DISPLACEMENT + 1) * (2 * MAX_DISPLACEMENT + 1);
/// Channels of the fine cost volume.
const FINE_CORRELATIONS: usize = (2 * FINE_DISPLACEMENT + 1) * (2 * FINE_DISPLACEMENT + 1);

/// The network.
#[derive(Module, Debug)]
pub struct FlowNet {
    /// Siamese feature layers (strides 2 and 4), shared by both frames.
    features: Vec<ConvBn>,
    /// 1×1 convolution of A's stride-4 features, concatenated with the cost volume.
    redirect: ConvBn,
    /// 1×1 convolution of both frames' stride-2 features to the few channels the fine
    /// correlation compares (A's also join the fine cost volume).
    redirect_fine: ConvBn,
    /// Strided encoder on cost volume + redirected features (strides 8, 8, 16, 16).
    encoder: Vec<ConvBn>,
    predict: Vec<Conv2d>,
    up: Vec<UpBlock>,
}

/// Siamese layers: (channels, kernel, stride).
const FEATURES: [(usize, usize, usize); 2] = [(32, 7, 2), (64, 5, 2)];
/// Channels of the redirected A features.
const REDIRECT: usize = 32;
/// Channels of the redirected stride-2 A features.
const REDIRECT_FINE: usize = 16;
/// Encoder after the correlation: (channels, kernel, stride).
const ENCODER: [(usize, usize, usize); 4] = [(128, 3, 2), (128, 3, 1), (160, 3, 2), (160, 3, 1)];

fn predictor(cin: usize, device: &Device) -> Conv2d {
    Conv2dConfig::new([cin, 2], [3, 3]).with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1)).init(device)
}

/// The cost volume of feature maps `a` and `b` (`[N, C, H, W]` each): channel
/// `(dy + d)·(2d + 1) + (dx + d)` holds, at every cell, the channel mean of
/// `a(x, y) · b(x + dx, y + dy)` (zero outside `b`), for |dx|, |dy| ≤ `d`.
pub fn correlation(a: Tensor<4>, b: Tensor<4>, d: usize) -> Tensor<4> {
    let [n, c, h, w] = a.dims();
    let padded = b.pad((d, d, d, d), PadMode::Constant(0.0));
    let mut maps = Vec::with_capacity((2 * d + 1) * (2 * d + 1));
    for dy in 0..=2 * d {
        for dx in 0..=2 * d {
            let shifted = padded.clone().slice([0..n, 0..c, dy..dy + h, dx..dx + w]);
            maps.push((a.clone() * shifted).mean_dim(1));
        }
    }
    Tensor::cat(maps, 1)
}

/// Predictions of one pair batch, finest first: at the input size, and at the
/// [`LEVEL_STRIDES`].
pub struct FlowPyramid {
    /// `[N, 2, H, W]`, `[N, 2, H/2, W/2]` … `[N, 2, H/16, W/16]` (padded sizes for the coarse ones).
    pub levels: [Tensor<4>; 5],
}

impl FlowNet {
    /// A network drawn from seed 0, for weights loaded next (see [`super::fcn::Fcn::new`]).
    pub fn new(device: &Device) -> Self {
        FlowNet::seeded(device, 0)
    }

    /// A randomly initialised network drawn from `seed`, at once, under the seeded lock.
    pub fn seeded(device: &Device, seed: u64) -> Self {
        super::fcn::with_seeded_rng(device, seed, || {
            let net = FlowNet::lazy(device);
            super::fcn::materialize(&net);
            net
        })
    }

    fn lazy(device: &Device) -> Self {
        let chain = |layers: &[(usize, usize, usize)], mut cin: usize| -> Vec<ConvBn> {
            layers
                .iter()
                .map(|&(cout, k, s)| {
                    let c = ConvBn::new(cin, cout, k, s, device);
                    cin = cout;
                    c
                })
                .collect()
        };
        let (s2, s4) = (FINE_CORRELATIONS + REDIRECT_FINE, CORRELATIONS + REDIRECT);
        let (s8, s16) = (ENCODER[1].0, ENCODER[3].0);
        // Stride 8: 64 (up) + encoder + 2 (flow). Stride 4: 32 (up) + cost volume and
        // redirected features + 2 (flow). Stride 2: 16 (up) + fine cost volume and
        // redirected features + 2 (flow).
        FlowNet {
            features: chain(&FEATURES, 3),
            redirect: ConvBn::new(FEATURES[1].0, REDIRECT, 1, 1, device),
            redirect_fine: ConvBn::new(FEATURES[0].0, REDIRECT_FINE, 1, 1, device),
            encoder: chain(&ENCODER, s4),
            predict: vec![
                predictor(s16, device),
                predictor(64 + s8 + 2, device),
                predictor(32 + s4 + 2, device),
                predictor(16 + s2 + 2, device),
            ],
            up: vec![
                UpBlock::new(s16, 64, 2, device),
                UpBlock::new(64 + s8 + 2, 32, 2, device),
                UpBlock::new(32 + s4 + 2, 16, 2, device),
            ],
        }
    }

    /// Flow from `a` to `b` (`[N, 3, H, W]` each, normalised like the descriptor network's
    /// input), at every level.
    pub fn forward(&self, a: Tensor<4>, b: Tensor<4>) -> FlowPyramid {
        let [n, _, h, w] = a.dims();
        let (ph, pw) = (h.div_ceil(STRIDE) * STRIDE, w.div_ceil(STRIDE) * STRIDE);
        let pad = |x: Tensor<4>| if (ph, pw) != (h, w) { x.pad((0, pw - w, 0, ph - h), PadMode::Edge) } else { x };
        // Both frames in one batch through the shared layers.
        let both = relu(self.features[0].forward(Tensor::cat(vec![pad(a), pad(b)], 0)));
        let x = relu(self.features[1].forward(both.clone()));
        let thin = relu(self.redirect_fine.forward(both));
        let [_, c2, h2, w2] = thin.dims();
        let (fa2, fb2) = (thin.clone().slice([0..n, 0..c2, 0..h2, 0..w2]), thin.slice([n..2 * n, 0..c2, 0..h2, 0..w2]));
        let [_, c, h4, w4] = x.dims();
        let fa = x.clone().slice([0..n, 0..c, 0..h4, 0..w4]);
        let fb = x.slice([n..2 * n, 0..c, 0..h4, 0..w4]);
        let cost = leaky_relu(correlation(fa.clone(), fb, MAX_DISPLACEMENT), 0.1);
        let s4 = Tensor::cat(vec![cost, relu(self.redirect.forward(fa))], 1);
        let mut x = s4.clone();
        let mut feats = Vec::with_capacity(ENCODER.len());
        for conv in &self.encoder {
            x = relu(conv.forward(x));
            feats.push(x.clone());
        }
        // feats: [s8, s8, s16, s16].
        let (s8, s16) = (feats[1].clone(), feats[3].clone());
        let f16 = super::conv::conv2d(&self.predict[0], s16.clone());
        let [_, _, h8, w8] = s8.dims();
        let y8 = Tensor::cat(vec![self.up[0].forward(s16), s8, resize(f16.clone(), [h8, w8])], 1);
        let f8 = super::conv::conv2d(&self.predict[1], y8.clone());
        let y4 = Tensor::cat(vec![self.up[1].forward(y8), s4, resize(f8.clone(), [h4, w4])], 1);
        let f4 = super::conv::conv2d(&self.predict[2], y4.clone());
        let fine = leaky_relu(correlation(fa2.clone(), fb2, FINE_DISPLACEMENT), 0.1);
        let s2 = Tensor::cat(vec![fine, fa2], 1);
        let y2 = Tensor::cat(vec![self.up[2].forward(y4), s2, resize(f4.clone(), [h2, w2])], 1);
        let f2 = super::conv::conv2d(&self.predict[3], y2);
        let full = resize(f2.clone(), [ph, pw]).slice([0..n, 0..2, 0..h, 0..w]);
        FlowPyramid { levels: [full, f2, f4, f8, f16] }
    }
}

/// Multi-scale endpoint-error loss with per-pixel weights (`weight` `[N, 1, H, W]`, e.g. 1
/// on the object, less on the background, 0 where the flow is invalid): the weighted mean
/// EPE of the full-size prediction, plus [`SCALE_WEIGHTS`] × the weighted mean EPE of each
/// coarse prediction against the ground truth (and the weights) averaged over its blocks.
/// Returns the loss and, separately, the full-size weighted mean EPE.
pub fn multiscale_epe(pred: &FlowPyramid, truth: Tensor<4>, weight: Tensor<4>) -> (Tensor<1>, Tensor<1>) {
    let epe = |p: Tensor<4>, t: Tensor<4>| (p - t).powf_scalar(2.0).sum_dim(1).add_scalar(1e-8).sqrt();
    let weighted = |e: Tensor<4>, w: Tensor<4>| (e * w.clone()).sum() / w.sum().add_scalar(1e-6);
    let [_, _, h, w] = truth.dims();
    let full = weighted(epe(pred.levels[0].clone(), truth.clone()), weight.clone());
    let mut loss = full.clone().mul_scalar(SCALE_WEIGHTS[0]);
    for (k, &stride) in LEVEL_STRIDES.iter().enumerate() {
        let level = pred.levels[k + 1].clone();
        let [_, _, lh, lw] = level.dims();
        // Ground truth and weights padded like the input, then averaged over stride × stride blocks.
        let (ph, pw) = (lh * stride, lw * stride);
        let pool = |x: Tensor<4>, mode: PadMode| {
            let x = x.pad((0, pw.saturating_sub(w), 0, ph.saturating_sub(h)), mode);
            AvgPool2dConfig::new([stride, stride]).with_strides([stride, stride]).init().forward(x)
        };
        let (t, wt) = (pool(truth.clone(), PadMode::Edge), pool(weight.clone(), PadMode::Constant(0.0)));
        loss = loss + weighted(epe(level, t), wt).mul_scalar(SCALE_WEIGHTS[k + 1]);
    }
    (loss, full)
}

/// Grey frames (one byte per pixel, `w`×`h` each) as the network's `[N, 3, H, W]` input:
/// the grey value in all three channels, normalised like the descriptor network's input.
/// The network sees grey frames, as the classical flow operators do.
pub fn grays_to_tensor(grays: &[&[u8]], w: usize, h: usize, device: &Device) -> Tensor<4> {
    let plane = w * h;
    let mut data = vec![0.0f32; grays.len() * 3 * plane];
    for (n, g) in grays.iter().enumerate() {
        for (i, &v) in g.iter().take(plane).enumerate() {
            let x = (f32::from(v) / 255.0 - 0.45) / 0.225;
            for c in 0..3 {
                data[(n * 3 + c) * plane + i] = x;
            }
        }
    }
    Tensor::<1>::from_floats(data.as_slice(), device).reshape([grays.len(), 3, h, w])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adam::{Decay, FusedAdam};
    use crate::fcn::images_to_tensor;
    use burn::optim::{GradientsParams, ModuleOptimizer};

    #[test]
    fn correlation_compares_each_cell_with_its_displaced_neighbours() {
        let device = Device::flex();
        let (c, h, w, d) = (4usize, 7usize, 9usize, 2usize);
        let a_at = |ch: usize, x: usize, y: usize| ((x * 7 + y * 13 + ch * 5) % 17) as f32 / 17.0 - 0.5;
        let b_at = |ch: usize, x: usize, y: usize| ((x * 3 + y * 11 + ch * 2) % 19) as f32 / 19.0 - 0.4;
        let grid = |f: &dyn Fn(usize, usize, usize) -> f32| -> Vec<f32> {
            (0..c)
                .flat_map(|ch| (0..h).flat_map(move |y| (0..w).map(move |x| (ch, x, y))))
                .map(|(ch, x, y)| f(ch, x, y))
                .collect()
        };
        let a = Tensor::<1>::from_floats(grid(&a_at).as_slice(), &device).reshape([1, c, h, w]);
        let b = Tensor::<1>::from_floats(grid(&b_at).as_slice(), &device).reshape([1, c, h, w]);
        let cost = correlation(a, b, d);
        let k = 2 * d + 1;
        assert_eq!(cost.dims(), [1, k * k, h, w]);
        let data = cost.into_data().try_to_vec::<f32>().unwrap();
        for (x, y) in [(0, 0), (4, 3), (8, 6), (1, 5)] {
            for (dy, dx) in (0..k).flat_map(|dy| (0..k).map(move |dx| (dy, dx))) {
                let (bx, by) = (x as i64 + dx as i64 - d as i64, y as i64 + dy as i64 - d as i64);
                let inside = (0..w as i64).contains(&bx) && (0..h as i64).contains(&by);
                let expect = if inside {
                    (0..c).map(|ch| a_at(ch, x, y) * b_at(ch, bx as usize, by as usize)).sum::<f32>() / c as f32
                } else {
                    0.0
                };
                let got = data[(dy * k + dx) * h * w + y * w + x];
                assert!(
                    (got - expect).abs() < 1e-6,
                    "cell ({x}, {y}), displacement channel {}: {got} vs {expect}",
                    dy * k + dx
                );
            }
        }
    }

    #[test]
    fn predicts_every_level_and_learns_a_shift() {
        let device = Device::flex();
        let texture = |dx: i32, dy: i32| {
            image::RgbImage::from_fn(40, 30, move |x, y| {
                let (u, v) = (x as i32 - dx, y as i32 - dy);
                let s = ((u * 37 + v * 91) ^ (u * v)).rem_euclid(251) as u8;
                image::Rgb([s, s.wrapping_mul(3), 255 - s])
            })
        };
        // B is A moved by (+2, −1) px: the flow A → B is (2, −1) everywhere.
        let (a, b) = (texture(0, 0), texture(2, -1));
        let net = FlowNet::seeded(&device, 4);
        let p = net.forward(images_to_tensor(&[&a], &device), images_to_tensor(&[&b], &device));
        let dims: Vec<[usize; 4]> = p.levels.iter().map(|l| l.dims()).collect();
        assert_eq!(dims, vec![[1, 2, 30, 40], [1, 2, 16, 24], [1, 2, 8, 12], [1, 2, 4, 6], [1, 2, 2, 3]]);

        let ad = device.autodiff();
        let (ta, tb) = (images_to_tensor(&[&a], &ad), images_to_tensor(&[&b], &ad));
        let flow: Vec<f32> = (0..30 * 40).map(|_| 2.0).chain((0..30 * 40).map(|_| -1.0)).collect();
        let truth = Tensor::<1>::from_floats(flow.as_slice(), &ad).reshape([1, 2, 30, 40]);
        let valid = Tensor::<4>::ones([1, 1, 30, 40], &ad);
        let mut net = net.fork(&ad).train();
        let mut optim = ModuleOptimizer::from(FusedAdam::new(Decay::None));
        let first =
            multiscale_epe(&net.forward(ta.clone(), tb.clone()), truth.clone(), valid.clone()).1.into_scalar::<f32>();
        for _ in 0..25 {
            let (loss, _) = multiscale_epe(&net.forward(ta.clone(), tb.clone()), truth.clone(), valid.clone());
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = optim.step(1e-3, net, grads);
        }
        let last = multiscale_epe(&net.forward(ta, tb), truth, valid).1.into_scalar::<f32>();
        assert!(last < 0.5 * first, "25 Adam steps fit one shift: EPE {first} → {last} px");
    }
}
