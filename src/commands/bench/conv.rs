//! The convolution part of `descry bench train`: on `flex`, burn's convolution, input
//! gradient and weight gradient (a convolution with batch and channels swapped) against
//! descry's im2col products (`learn::conv`), per ResNet-34 layer shape at the 320×240
//! training size, measured in the same run, with the largest difference between the two.

use std::time::Instant;

use burn::backend::flex::FlexTensor;
use burn::backend::ops::{ConvOptions, ModuleOps};
use burn::backend::Flex;
use burn::prelude::*;
use burn::tensor::Distribution;
use descry_operators::learn::conv::FastConv;

/// Median ms of `f` over `reps` runs, and its last result.
pub(super) fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut out = f();
    let mut ms = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        out = f();
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    (super::train::median(ms), out)
}

/// A `flex` tensor of `shape` with standard normal values.
pub(super) fn random(shape: [usize; 4], device: &Device) -> FlexTensor {
    FlexTensor::from_data(Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), device).into_data())
}

/// One table cell: burn's and descry's times, the speed-up, and the largest difference of
/// descry's result from burn's relative to burn's largest magnitude.
pub(super) fn compare((burn_ms, a): (f64, FlexTensor), (fast_ms, b): (f64, FlexTensor)) -> String {
    let (a, b) =
        (a.into_data().try_to_vec::<f32>().unwrap_or_default(), b.into_data().try_to_vec::<f32>().unwrap_or_default());
    let diff = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
    let scale = a.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(f32::MIN_POSITIVE);
    format!("{burn_ms:.1} / {fast_ms:.1}  {:.2}× {:.0e}", burn_ms / fast_ms, diff / scale)
}

/// Prints the comparison for the 3×3, stride-1 layers of each ResNet stage (batch 2,
/// 320×256 input) and the decoder's full-size layer: forward, input gradient and weight
/// gradient, each burn's `flex` and descry's.
pub fn print_products() {
    let device = Device::flex();
    println!();
    println!("3×3 convolution on flex, batch 2, ms (burn's flex / descry's im2col products; speedup; max relative difference):");
    println!("  {:>18}  {:>24}  {:>24}  {:>24}", "layer", "forward", "input gradient", "weight gradient");
    for &(c, h, w) in &[(64, 64, 80), (128, 32, 40), (256, 16, 20), (512, 8, 10), (32, 256, 320)] {
        let (x, dy, weight) =
            (random([2, c, h, w], &device), random([2, c, h, w], &device), random([c, c, 3, 3], &device));
        let o = ConvOptions::new([1, 1], [1, 1], [1, 1], 1);
        let forward = compare(
            time(3, || Flex::conv2d(x.clone(), weight.clone(), None, o.clone())),
            time(3, || <Flex as FastConv>::conv2d_unbiased(x.clone(), weight.clone(), o.clone())),
        );
        let input = compare(
            time(3, || Flex::conv2d_x_backward(x.clone(), weight.clone(), dy.clone(), o.clone())),
            time(3, || <Flex as FastConv>::conv2d_input_grad(x.clone(), weight.clone(), dy.clone(), o.clone())),
        );
        let weights = compare(
            time(3, || Flex::conv2d_weight_backward(x.clone(), weight.clone(), dy.clone(), o.clone())),
            time(3, || <Flex as FastConv>::conv2d_weight_grad(x.clone(), weight.clone(), dy.clone(), o.clone())),
        );
        println!("  {:>18}  {forward:>24}  {input:>24}  {weights:>24}", format!("{c} ch at {w}×{h}"));
    }
}
