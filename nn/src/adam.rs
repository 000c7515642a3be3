//! Adam and AdamW with a fused update on the CPU backends: one pass over parameter,
//! gradient and both moments instead of the ten tensor operations (each a full pass over
//! memory) of the generic implementation — Adam's step on a ResNet-34 FCN drops from about
//! 0.6 s to a fraction of that on 2 cores. On `flex` the loop is here; on `tch` it runs in
//! libtorch's threads, in place where the step holds the only reference
//! (`learn::libtorch`, feature `tch`; vectorised, AVX2 where the processor has it: 125–160 ms
//! a ResNet-34 step with burn's Adam, 43–52 ms now). The state is burn's own
//! [`AdamState`], so records (resume files) have the same layout, and on other devices the
//! update runs as burn's Adam. The arithmetic is burn's: m ← β₁m + (1−β₁)g, v ← β₂v + (1−β₂)g²,
//! p ← p − lr · m·c / (√v + ε·√(1−β₂ᵗ)) with c = √(1−β₂ᵗ)/(1−β₁ᵗ); Adam's weight decay adds
//! wd·p to g, AdamW's multiplies p by (1 − lr·wd) first.

use burn::optim::{Adam, AdamConfig, AdamState, AdaptiveMomentumState, LearningRate, Optimizer};
use burn::prelude::*;
use rayon::prelude::*;

/// How weight decay is applied.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decay {
    /// None.
    None,
    /// L2 penalty added to the gradient (Adam's `weight_decay`).
    L2(f32),
    /// Decoupled decay of the weights (AdamW).
    Decoupled(f32),
}

/// Adam/AdamW with a fused CPU update.
#[derive(Clone)]
pub struct FusedAdam {
    beta_1: f32,
    beta_2: f32,
    epsilon: f32,
    decay: Decay,
    /// burn's Adam for devices other than `flex` (same state type).
    generic: Adam,
}

impl FusedAdam {
    /// Adam with burn's defaults β₁ = 0.9, β₂ = 0.999, ε = 1e-5.
    pub fn new(decay: Decay) -> Self {
        let (beta_1, beta_2, epsilon) = (0.9, 0.999, 1e-5);
        let generic = AdamConfig::new().with_beta_1(beta_1).with_beta_2(beta_2).with_epsilon(epsilon).build();
        FusedAdam { beta_1, beta_2, epsilon, decay, generic }
    }
}

/// Elements per parallel chunk of the fused loop.
const CHUNK: usize = 1 << 15;

impl Optimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        let device = tensor.device();
        #[cfg(feature = "tch")]
        #[allow(deprecated)]
        if device == Device::libtorch() && tensor.dtype() == burn::tensor::DType::F32 {
            return self.libtorch_step(lr, tensor, grad, state);
        }
        if device != Device::flex() {
            return self.generic_step(lr, tensor, grad, state);
        }
        let (time, m, v) = match state {
            Some(s) => (s.momentum.time + 1, Some(s.momentum.moment_1), Some(s.momentum.moment_2)),
            None => (1, None, None),
        };
        let dims = tensor.dims();
        let n = tensor.shape().num_elements();
        // Consumed, not cloned: a tensor only this step holds gives up its memory without a
        // copy (flex's rule), so the loop writes parameter and moments where they lie.
        let mut p = tensor.into_data();
        let g = grad.into_data();
        let zeros = || TensorData::new(vec![0.0f32; n], dims);
        let mut m = m.map_or_else(zeros, |t| t.into_data());
        let mut v = v.map_or_else(zeros, |t| t.into_data());
        let (b1, b2) = (self.beta_1, self.beta_2);
        let Hyper { factor, eps, lr: rate, l2, keep } = self.hyper(lr, time);
        let make = |data: TensorData| Tensor::<D>::from_data(data, &device);
        match (p.as_mut_slice::<f32>(), g.as_slice::<f32>(), m.as_mut_slice::<f32>(), v.as_mut_slice::<f32>()) {
            (Ok(p), Ok(g), Ok(m), Ok(v)) => {
                p.par_chunks_mut(CHUNK)
                    .zip(g.par_chunks(CHUNK))
                    .zip(m.par_chunks_mut(CHUNK))
                    .zip(v.par_chunks_mut(CHUNK))
                    .for_each(|(((p, g), m), v)| {
                        for (((p, g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                            let gi = g + l2 * *p;
                            let mi = b1 * *m + (1.0 - b1) * gi;
                            let vi = b2 * *v + (1.0 - b2) * gi * gi;
                            *m = mi;
                            *v = vi;
                            *p = *p * keep - rate * (mi * factor / (vi.sqrt() + eps));
                        }
                    });
            }
            // Not f32 (a half-precision network): burn's Adam, on the same values.
            _ => {
                let state = (time > 1).then(|| AdamState::new(AdaptiveMomentumState::new(time - 1, make(m), make(v))));
                return self.generic_step(lr, make(p), make(g), state);
            }
        }
        let momentum = AdaptiveMomentumState::new(time, make(m), make(v));
        (make(p), Some(AdamState::new(momentum)))
    }

    fn to_device<const D: usize>(state: Self::State<D>, device: &Device) -> Self::State<D> {
        <Adam as Optimizer>::to_device(state, device)
    }
}

/// The scalars of one step: bias correction folded into `factor` and `eps`, learning rate,
/// L2 penalty and the decoupled decay's weight factor.
struct Hyper {
    factor: f32,
    eps: f32,
    lr: f32,
    l2: f32,
    keep: f32,
}

impl FusedAdam {
    /// The scalars of step number `time` (from 1).
    fn hyper(&self, lr: LearningRate, time: usize) -> Hyper {
        let (b1, b2) = (self.beta_1, self.beta_2);
        let bc2 = (1.0 - b2.powi(time as i32)).sqrt();
        let factor = bc2 / (1.0 - b1.powi(time as i32));
        let eps = self.epsilon * bc2;
        let lr = lr as f32;
        let (l2, keep) = match self.decay {
            Decay::None => (0.0, 1.0),
            Decay::L2(wd) => (wd, 1.0),
            Decay::Decoupled(wd) => (0.0, 1.0 - lr * wd),
        };
        Hyper { factor, eps, lr, l2, keep }
    }

    /// The fused update on libtorch (one pass in libtorch's threads, [`super::libtorch`]).
    #[cfg(feature = "tch")]
    fn libtorch_step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<AdamState<D>>,
    ) -> (Tensor<D>, Option<AdamState<D>>) {
        use super::libtorch::TchAdam;
        use burn::backend::Dispatch;
        let (time, m, v) = match state {
            Some(s) => (s.momentum.time + 1, s.momentum.moment_1, s.momentum.moment_2),
            None => (1, tensor.zeros_like(), tensor.zeros_like()),
        };
        let Hyper { factor, eps, lr, l2, keep } = self.hyper(lr, time);
        let h = [self.beta_1, self.beta_2, lr, factor, eps, l2, keep];
        let (p, m, v) = <Dispatch as TchAdam>::adam_update(
            tensor.into_dispatch(),
            grad.into_dispatch(),
            m.into_dispatch(),
            v.into_dispatch(),
            h,
        );
        let momentum = AdaptiveMomentumState::new(time, Tensor::from_dispatch(m), Tensor::from_dispatch(v));
        (Tensor::from_dispatch(p), Some(AdamState::new(momentum)))
    }

    /// The same update through burn's tensor operations.
    fn generic_step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<AdamState<D>>,
    ) -> (Tensor<D>, Option<AdamState<D>>) {
        let (tensor, grad) = match self.decay {
            Decay::None => (tensor, grad),
            Decay::L2(wd) => (tensor.clone(), grad + tensor.mul_scalar(wd)),
            Decay::Decoupled(wd) => (tensor.mul_scalar(1.0 - lr as f32 * wd), grad),
        };
        self.generic.step(lr, tensor, grad, state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four steps of the fused update and of burn's generic one on `device`, for every
    /// kind of decay, agree.
    fn fused_equals_generic(device: &Device) {
        for decay in [Decay::None, Decay::L2(0.01), Decay::Decoupled(0.1)] {
            let opt = FusedAdam::new(decay);
            let mut p = Tensor::<2>::from_floats([[0.5, -1.0, 2.0], [0.0, 3.0, -0.25]], device);
            let mut q = p.clone();
            let (mut sp, mut sq) = (None, None);
            for k in 0..4 {
                let g =
                    Tensor::<2>::from_floats([[0.1, -0.2, 0.3], [1.0, -1.0, 0.5]], device).mul_scalar(k as f32 + 1.0);
                (p, sp) = opt.step(1e-2, p, g.clone(), sp);
                (q, sq) = opt.generic_step(1e-2, q, g, sq);
            }
            let (a, b) = (p.into_data().try_into_vec::<f32>().unwrap(), q.into_data().try_into_vec::<f32>().unwrap());
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() < 1e-6, "{device:?} {decay:?}: {a:?} vs {b:?}");
            }
            assert_eq!(sp.unwrap().momentum.time, 4);
        }
    }

    /// The fused update equals the generic one (burn's Adam) step after step.
    #[test]
    fn fused_update_matches_the_generic_one() {
        fused_equals_generic(&Device::flex());
    }

    /// So does the one-pass update on libtorch.
    #[cfg(feature = "tch")]
    #[test]
    #[allow(deprecated)]
    fn libtorch_update_matches_the_generic_one() {
        fused_equals_generic(&Device::libtorch());
    }
}
