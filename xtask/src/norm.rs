//! `cargo xtask bench norm`: on `flex`, burn's training-mode batch norm
//! (forward and gradients, composed of tensor operations) against descry's fused one
//! (`learn::norm`), at the activation shapes of the ResNet-34 FCN at the 320×240 training
//! size, measured in the same run, with the largest difference between the two.

use burn::backend::flex::FlexTensor;
use burn::backend::ops::ModuleOps;
use burn::backend::Flex;
use burn::prelude::*;
use burn::tensor::Distribution;
use descry_operators::learn::norm::FastBatchNorm;

use crate::timing::{compare, random, time};

/// Prints the comparison for the stem's, each ResNet stage's and the decoder's full-size
/// activation (batch 2, 320×256 input): forward and backward, burn's `flex` and descry's.
pub fn print_batch_norm() {
    let device = Device::flex();
    println!("training-mode batch norm on flex, batch 2, ms (burn's flex / descry's fused; speedup; max relative difference):");
    println!("  {:>18}  {:>24}  {:>24}", "activation", "forward", "backward");
    for &(c, h, w) in &[(64, 128, 160), (64, 64, 80), (128, 32, 40), (256, 16, 20), (512, 8, 10), (32, 256, 320)] {
        let (x, dy) = (random([2, c, h, w], &device), random([2, c, h, w], &device));
        let gamma =
            FlexTensor::from_data(Tensor::<1>::random([c], Distribution::Uniform(0.5, 1.5), &device).into_data());
        let beta = FlexTensor::from_data(Tensor::<1>::random([c], Distribution::Normal(0.0, 1.0), &device).into_data());
        let (burn_fwd, r) = time(3, || Flex::batch_norm_train(x.clone(), gamma.clone(), beta.clone(), 1e-5));
        let (fast_fwd, (y, _, _)) =
            time(3, || <Flex as FastBatchNorm>::batch_norm_train_fused(x.clone(), gamma.clone(), beta.clone(), 1e-5));
        let forward = compare((burn_fwd, r.output), (fast_fwd, y));
        let (mean, var) = (r.mean, r.variance);
        let (burn_bwd, g) = time(3, || {
            Flex::batch_norm_train_backward(x.clone(), gamma.clone(), mean.clone(), var.clone(), 1e-5, dy.clone())
        });
        let (fast_bwd, (gx, _, _)) = time(3, || {
            <Flex as FastBatchNorm>::batch_norm_train_grads(
                x.clone(),
                gamma.clone(),
                mean.clone(),
                var.clone(),
                1e-5,
                dy.clone(),
            )
        });
        let backward = compare((burn_bwd, g.x_grad), (fast_bwd, gx));
        println!("  {:>18}  {forward:>24}  {backward:>24}", format!("{c} ch at {w}×{h}"));
    }
}
