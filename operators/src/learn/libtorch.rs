//! The `tch` backend's training-mode batch norm by libtorch's own fused kernel (cargo
//! feature `tch`).
//!
//! burn runs a training-mode batch norm on libtorch as a composition of tensor operations
//! (the statistics through transposed copies, then four element-wise passes); libtorch's
//! native kernel computes statistics and output in one call. Its gradient stays burn's:
//! taking it from libtorch's autograd (recomputing the forward on copies that require
//! gradients, then differentiating) and doing the same for the convolutions' gradients
//! (libtorch's native convolution backward) measured no faster per training step on
//! 2 cores — the recomputed forward costs what the native backward saves.
//!
//! The function returns `None` where libtorch refuses the computation, and the caller
//! falls back to burn's composition.

use burn::backend::tensor::FloatTensor;
use burn::backend::LibTorch;

/// A libtorch tensor as a burn one.
fn burn_tensor(t: tch::Tensor) -> FloatTensor<LibTorch> {
    FloatTensor::<LibTorch>::new(t)
}

/// Training-mode batch norm by libtorch's fused kernel: the output, and the batch's mean
/// and biased variance (from the inverse standard deviation the kernel returns).
pub fn batch_norm_train(
    x: &FloatTensor<LibTorch>,
    gamma: &FloatTensor<LibTorch>,
    beta: &FloatTensor<LibTorch>,
    epsilon: f64,
) -> Option<(FloatTensor<LibTorch>, FloatTensor<LibTorch>, FloatTensor<LibTorch>)> {
    let (y, mean, inv_std) = x
        .tensor
        .f_internal_native_batch_norm_legit_no_stats(Some(&gamma.tensor), Some(&beta.tensor), true, 0.0, epsilon)
        .ok()?;
    let variance = inv_std.f_square().ok()?.f_reciprocal().ok()?.f_sub_scalar(epsilon).ok()?;
    Some((burn_tensor(y), burn_tensor(mean), burn_tensor(variance)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::backend::ops::ModuleOps;
    use tch::{Kind, Tensor};

    fn random(shape: &[i64]) -> FloatTensor<LibTorch> {
        burn_tensor(Tensor::randn(shape, (Kind::Float, tch::Device::Cpu)))
    }

    /// Largest absolute difference relative to `b`'s largest magnitude.
    fn difference(a: &FloatTensor<LibTorch>, b: &FloatTensor<LibTorch>) -> f64 {
        let diff = f64::try_from(a.tensor.f_sub(&b.tensor).unwrap().abs().max()).unwrap();
        diff / f64::try_from(b.tensor.abs().max()).unwrap().max(1e-12)
    }

    /// libtorch's kernel answers (no fallback) with burn's output and statistics.
    #[test]
    fn libtorch_batch_norm_equals_burns() {
        let (x, gamma, beta) = (random(&[3, 4, 6, 5]), random(&[4]), random(&[4]));
        let (y, mean, var) = batch_norm_train(&x, &gamma, &beta, 1e-5).expect("libtorch's batch norm");
        let r = LibTorch::batch_norm_train(x, gamma, beta, 1e-5);
        assert!(difference(&y, &r.output) < 1e-5, "output");
        assert!(difference(&mean, &r.mean) < 1e-5, "mean");
        assert!(difference(&var, &r.variance) < 1e-4, "variance");
    }
}
