//! `cargo xtask bench conv`: on `flex`, burn's convolution, input
//! gradient and weight gradient (a convolution with batch and channels swapped) against
//! descry's im2col products (`learn::conv`), per ResNet-34 layer shape at the 320×240
//! training size, measured in the same run, with the largest difference between the two.

use burn::backend::ops::{ConvOptions, ModuleOps};
use burn::backend::Flex;
use burn::prelude::*;
use descry_operators::learn::conv::FastConv;

use crate::timing::{compare, random, time};

/// Prints the comparison for the 3×3, stride-1 layers of each ResNet stage (batch 2,
/// 320×256 input) and the decoder's full-size layer: forward, input gradient and weight
/// gradient, each burn's `flex` and descry's.
pub fn print_products() {
    let device = Device::flex();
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
