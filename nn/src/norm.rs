//! Batch norm in training mode that is fast on `flex`, forward and backward.
//!
//! burn computes a training-mode batch norm, on backends that do not supply their own
//! (`flex` and libtorch among them), out of tensor operations: the per-channel mean and
//! variance each through a transposed copy of the input, then subtract, divide, multiply and
//! add, each a full pass over memory; its gradient is a dozen more. On `flex` that made the
//! batch norms of a ResNet-34 FCN cost more than its convolutions' forward passes. Here the
//! forward is two reading passes (mean, then variance about it) and one writing pass, and
//! the backward one reading pass (the two per-channel sums) and one writing pass
//! ([`FastBatchNorm`]). On libtorch both directions are libtorch's native batch-norm
//! kernels (`learn::libtorch`, feature `tch`).
//!
//! Each channel's sums run in one fixed order (blocks of one plane, then planes in order),
//! so results do not depend on the thread count. [`batch_norm`] applies burn's own
//! [`BatchNorm`] module (same parameters, running statistics and checkpoints) and takes the
//! fast path only where burn's module would take its training path.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::NodeId;
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, Backend, Dispatch, Flex};
use burn::nn::BatchNorm;
use burn::prelude::*;
use burn::tensor::DType;
use rayon::prelude::*;

/// Training-mode batch norm whose autodiff rule uses the backend's own methods below.
#[backend_extension(Flex, LibTorch: cfg(feature = "tch"), Cube: cfg(feature = "cuda"), Autodiff)]
pub trait FastBatchNorm: Backend {
    /// Batch norm of `x` (`[batch, channels, ...]`) with the batch's own statistics:
    /// the output, and the per-channel mean and biased variance.
    fn batch_norm_train_fused(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        burns_forward::<Self>(x, gamma, beta, epsilon)
    }

    /// Gradients of [`FastBatchNorm::batch_norm_train_fused`] with respect to `x`, `gamma`
    /// and `beta`, given the gradient of its output and the statistics it returned.
    fn batch_norm_train_grads(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
        output_grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        burns_grads::<Self>(x, gamma, mean, variance, epsilon, output_grad)
    }
}

/// burn's own training-mode batch norm (tensor operations), as a tuple.
fn burns_forward<B: Backend>(
    x: FloatTensor<B>,
    gamma: FloatTensor<B>,
    beta: FloatTensor<B>,
    epsilon: f64,
) -> (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>) {
    let r = B::batch_norm_train(x, gamma, beta, epsilon);
    (r.output, r.mean, r.variance)
}

/// burn's own gradient of it, as a tuple.
fn burns_grads<B: Backend>(
    x: FloatTensor<B>,
    gamma: FloatTensor<B>,
    mean: FloatTensor<B>,
    variance: FloatTensor<B>,
    epsilon: f64,
    output_grad: FloatTensor<B>,
) -> (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>) {
    let r = B::batch_norm_train_backward(x, gamma, mean, variance, epsilon, output_grad);
    (r.x_grad, r.gamma_grad, r.beta_grad)
}

/// Elements summed in `f32` before a block's sum joins the channel's `f64` total.
const BLOCK: usize = 1024;

/// The sums of the `K` terms `f(a[i], b[i])` over the slices, in blocks of eight `f32`
/// lanes, blocks added in `f64`: one fixed order, vectorised.
fn sums<const K: usize>(a: &[f32], b: &[f32], f: impl Fn(f32, f32) -> [f32; K]) -> [f64; K] {
    let mut total = [0.0f64; K];
    for (a, b) in a.chunks(BLOCK).zip(b.chunks(BLOCK)) {
        let mut lanes = [[0.0f32; 8]; K];
        let ((ca, ra), (cb, rb)) = (a.as_chunks::<8>(), b.as_chunks::<8>());
        for (a, b) in ca.iter().zip(cb) {
            for l in 0..8 {
                let v = f(a[l], b[l]);
                for k in 0..K {
                    lanes[k][l] += v[k];
                }
            }
        }
        for k in 0..K {
            let mut s = 0.0f32;
            for l in lanes[k] {
                s += l;
            }
            for (&a, &b) in ra.iter().zip(rb) {
                s += f(a, b)[k];
            }
            total[k] += f64::from(s);
        }
    }
    total
}

/// A `flex` batch norm's operands as contiguous `f32`: `[batch, channels, plane]`.
struct Planes {
    batch: usize,
    channels: usize,
    plane: usize,
}

impl Planes {
    /// The layout of `x`, or `None` where the fused path does not apply (not `f32`, rank < 2).
    fn of(x: &FlexTensor, others: &[&FlexTensor]) -> Option<Planes> {
        let dims = x.layout().shape().to_vec();
        let all_f32 = x.dtype() == DType::F32 && others.iter().all(|t| t.dtype() == DType::F32);
        if dims.len() < 2 || !all_f32 {
            return None;
        }
        Some(Planes { batch: dims[0], channels: dims[1], plane: dims[2..].iter().product() })
    }

    /// Samples per channel.
    fn count(&self) -> f64 {
        (self.batch * self.plane) as f64
    }

    /// Per-channel sums of the `K` terms `term(c)(x, y)` over every plane of channel `c`.
    fn channel_sums<const K: usize, F: Fn(f32, f32) -> [f32; K]>(
        &self,
        x: &[f32],
        y: &[f32],
        term: impl Fn(usize) -> F + Sync,
    ) -> Vec<[f64; K]> {
        (0..self.channels)
            .into_par_iter()
            .map(|c| {
                let f = term(c);
                let mut total = [0.0f64; K];
                for n in 0..self.batch {
                    let at = (n * self.channels + c) * self.plane..(n * self.channels + c + 1) * self.plane;
                    let s = sums(&x[at.clone()], &y[at], &f);
                    for k in 0..K {
                        total[k] += s[k];
                    }
                }
                total
            })
            .collect()
    }

    /// `out[i] = map(c)(x[i], y[i])` with `c` the channel of `i`, plane by plane in parallel.
    fn map<F: Fn(f32, f32) -> f32>(&self, x: &[f32], y: &[f32], map: impl Fn(usize) -> F + Sync) -> Vec<f32> {
        let mut out = vec![0.0f32; x.len()];
        let p = self.plane.max(1);
        out.par_chunks_mut(p).zip(x.par_chunks(p)).zip(y.par_chunks(p)).enumerate().for_each(|(i, ((o, x), y))| {
            let f = map(i % self.channels);
            for ((o, &a), &b) in o.iter_mut().zip(x).zip(y) {
                *o = f(a, b);
            }
        });
        out
    }
}

/// A contiguous `f32` `flex` tensor of `shape` holding `data`.
fn flex_tensor(data: Vec<f32>, shape: Vec<usize>) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(data, shape))
}

/// The values of a contiguous copy of `t`.
fn values(t: &FlexTensor) -> Vec<f32> {
    t.to_contiguous().storage::<f32>().to_vec()
}

impl FastBatchNorm for Flex {
    fn batch_norm_train_fused(
        x: FlexTensor,
        gamma: FlexTensor,
        beta: FlexTensor,
        epsilon: f64,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        let Some(p) = Planes::of(&x, &[&gamma, &beta]) else {
            return burns_forward::<Self>(x, gamma, beta, epsilon);
        };
        let shape = x.layout().shape().to_vec();
        let x = x.to_contiguous();
        let xs = x.storage::<f32>();
        let mean: Vec<f32> =
            p.channel_sums(xs, xs, |_| |a, _| [a]).into_iter().map(|[s]| (s / p.count()) as f32).collect();
        let variance: Vec<f32> = p
            .channel_sums(xs, xs, |c| {
                let m = mean[c];
                move |a, _| [(a - m) * (a - m)]
            })
            .into_iter()
            .map(|[s]| (s / p.count()) as f32)
            .collect();
        let (gamma, beta) = (values(&gamma), values(&beta));
        let scale: Vec<f32> =
            (0..p.channels).map(|c| gamma[c] / (f64::from(variance[c]) + epsilon).sqrt() as f32).collect();
        let y = p.map(xs, xs, |c| {
            let (m, s, b) = (mean[c], scale[c], beta[c]);
            move |a, _| (a - m) * s + b
        });
        let c = p.channels;
        (flex_tensor(y, shape), flex_tensor(mean, vec![c]), flex_tensor(variance, vec![c]))
    }

    fn batch_norm_train_grads(
        x: FlexTensor,
        gamma: FlexTensor,
        mean: FlexTensor,
        variance: FlexTensor,
        epsilon: f64,
        output_grad: FlexTensor,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        let Some(p) = Planes::of(&x, &[&gamma, &mean, &variance, &output_grad]) else {
            return burns_grads::<Self>(x, gamma, mean, variance, epsilon, output_grad);
        };
        let shape = x.layout().shape().to_vec();
        let (x, dy) = (x.to_contiguous(), output_grad.to_contiguous());
        let (xs, dys) = (x.storage::<f32>(), dy.storage::<f32>());
        let (gamma, mean, variance) = (values(&gamma), values(&mean), values(&variance));
        let inv_std: Vec<f32> = variance.iter().map(|&v| (1.0 / (f64::from(v) + epsilon).sqrt()) as f32).collect();
        // β's gradient Σdy and γ's Σdy·x̂ (x̂ = (x − mean)·inv_std), in one pass.
        let grads = p.channel_sums(dys, xs, |c| {
            let (m, s) = (mean[c], inv_std[c]);
            move |g, a| [g, g * (a - m) * s]
        });
        let n = p.count();
        let dx = p.map(dys, xs, |c| {
            let [sum_g, sum_gx] = grads[c];
            let (m, s) = (mean[c], inv_std[c]);
            let (mean_g, mean_gx, scale) = ((sum_g / n) as f32, (sum_gx / n) as f32, gamma[c] * s);
            move |g, a| scale * (g - mean_g - (a - m) * s * mean_gx)
        });
        let column = |k: usize| grads.iter().map(|s| s[k] as f32).collect::<Vec<f32>>();
        let c = p.channels;
        (flex_tensor(dx, shape), flex_tensor(column(1), vec![c]), flex_tensor(column(0), vec![c]))
    }
}

/// On CUDA (cubecl) the trait's default methods apply: batch norm composed of burn's
/// operations, fused into GPU kernels by cubecl.
#[cfg(feature = "cuda")]
impl FastBatchNorm for burn::backend::Cube {}

/// libtorch uses its own fused kernel for the forward and its native backward kernel for
/// the gradients ([`super::libtorch`]), falling back to burn's operations where they refuse.
#[cfg(feature = "tch")]
impl FastBatchNorm for burn::backend::LibTorch {
    fn batch_norm_train_fused(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        super::libtorch::batch_norm_train(&x, &gamma, &beta, epsilon)
            .unwrap_or_else(|| burns_forward::<Self>(x, gamma, beta, epsilon))
    }

    fn batch_norm_train_grads(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
        output_grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        super::libtorch::batch_norm_grads(&x, &gamma, &mean, &variance, epsilon, &output_grad)
            .unwrap_or_else(|| burns_grads::<Self>(x, gamma, mean, variance, epsilon, output_grad))
    }
}

/// The autodiff rule of [`FastBatchNorm::batch_norm_train_fused`].
#[derive(Debug)]
struct BatchNormRule;

impl<B: FastBatchNorm> Backward<B, 3> for BatchNormRule {
    /// Input and γ checkpointed; the batch statistics as the forward computed them.
    type State = (NodeId, NodeId, B::FloatTensorPrimitive, B::FloatTensorPrimitive, f64);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, checkpointer: &mut Checkpointer) {
        let [node_x, node_gamma, node_beta] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (x_state, gamma_state, mean, variance, epsilon) = ops.state;
        let x = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(x_state);
        let gamma = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(gamma_state);
        let (gx, gg, gb) = B::batch_norm_train_grads(x, gamma, mean, variance, epsilon, grad);
        for (node, g) in [(node_x, gx), (node_gamma, gg), (node_beta, gb)] {
            if let Some(node) = node {
                grads.register::<B>(node.id, g);
            }
        }
    }
}

impl<B: FastBatchNorm, C: CheckpointStrategy> FastBatchNorm for Autodiff<B, C> {
    fn batch_norm_train_fused(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        match BatchNormRule.prepare::<C>([x.node(), gamma.node(), beta.node()]).compute_bound().stateful() {
            OpsKind::Tracked(mut prep) => {
                let x_state = prep.checkpoint(&x);
                let gamma_state = prep.checkpoint(&gamma);
                let (y, mean, variance) = B::batch_norm_train_fused(
                    x.into_primitive(),
                    gamma.into_primitive(),
                    beta.into_primitive(),
                    epsilon,
                );
                let state = (x_state, gamma_state, mean.clone(), variance.clone(), epsilon);
                (prep.finish(state, y), FloatTensor::<Self>::new(mean), FloatTensor::<Self>::new(variance))
            }
            OpsKind::UnTracked(prep) => {
                let (y, mean, variance) = B::batch_norm_train_fused(
                    x.into_primitive(),
                    gamma.into_primitive(),
                    beta.into_primitive(),
                    epsilon,
                );
                (prep.finish(y), FloatTensor::<Self>::new(mean), FloatTensor::<Self>::new(variance))
            }
        }
    }
}

/// Applies `bn` to `x` like `bn.forward(x)`: in training (an autodiff device and the layer
/// not frozen) through the fused rule above, updating the running statistics exactly as
/// burn's module does; otherwise through burn's own inference path.
pub fn batch_norm<const D: usize>(bn: &BatchNorm, x: Tensor<D>) -> Tensor<D> {
    let device = x.device();
    if !(device.is_autodiff() && bn.training.is_enabled()) || x.dims().get(1) != Some(&bn.gamma.dims()[0]) {
        return bn.forward(x);
    }
    let (y, mean, variance) = <Dispatch as FastBatchNorm>::batch_norm_train_fused(
        x.into_dispatch(),
        bn.gamma.val().into_dispatch(),
        bn.beta.val().into_dispatch(),
        bn.epsilon,
    );
    let (mean, variance) = (Tensor::<1>::from_dispatch(mean), Tensor::<1>::from_dispatch(variance));
    let update = |running: Tensor<1>, batch: Tensor<1>| {
        running.to_device(&device).mul_scalar(1.0 - bn.momentum).add(batch.detach().mul_scalar(bn.momentum)).detach()
    };
    bn.running_mean.update(update(bn.running_mean.value_sync(), mean));
    bn.running_var.update(update(bn.running_var.value_sync(), variance));
    Tensor::from_dispatch(y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::close;
    use burn::nn::BatchNormConfig;
    use burn::tensor::Distribution;

    fn vec_of<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    /// Output, running statistics and gradients of `sum(f(x) · r)` for a fixed `r`.
    fn run(
        f: impl Fn(&BatchNorm, Tensor<4>) -> Tensor<4>,
        bn: &BatchNorm,
        x: &Tensor<4>,
    ) -> (Vec<f32>, Vec<f32>, Vec<f32>, [Vec<f32>; 3]) {
        let x = x.clone().require_grad();
        let y = f(bn, x.clone());
        let dims = y.dims();
        let r: Vec<f32> =
            (0..dims.iter().product::<usize>()).map(|i| ((i * 7919) % 997) as f32 / 498.0 - 1.0).collect();
        let target = Tensor::<1>::from_floats(r.as_slice(), &x.device()).reshape(dims);
        let grads = (y.clone() * target).sum().backward();
        let g = |t: Option<Tensor<1>>| vec_of(t.expect("a gradient"));
        let gx = vec_of(x.grad(&grads).expect("input gradient"));
        let (gg, gb) = (g(bn.gamma.val().grad(&grads)), g(bn.beta.val().grad(&grads)));
        (vec_of(y), vec_of(bn.running_mean.value_sync()), vec_of(bn.running_var.value_sync()), [gx, gg, gb])
    }

    /// Output, running statistics and all three gradients equal burn's, on every backend
    /// this build has, for odd plane sizes and a plane longer than one summation block.
    #[test]
    fn matches_burns_batch_norm() {
        for backend in crate::backend::Backend::available() {
            let device = backend.device().unwrap().autodiff();
            for &(n, c, h, w) in &[(2, 3, 5, 7), (1, 4, 40, 33), (3, 2, 1, 1)] {
                let fresh = || {
                    let bn = BatchNormConfig::new(c).init(&device);
                    let gamma = Tensor::<1>::random([c], Distribution::Uniform(0.5, 1.5), &device);
                    let beta = Tensor::<1>::random([c], Distribution::Normal(0.0, 1.0), &device);
                    (bn, gamma, beta)
                };
                let (mut a, gamma, beta) = fresh();
                a.gamma = a.gamma.map(|_| gamma.clone().require_grad());
                a.beta = a.beta.map(|_| beta.clone().require_grad());
                let mut b = BatchNormConfig::new(c).init(&device);
                b.gamma = b.gamma.map(|_| gamma.require_grad());
                b.beta = b.beta.map(|_| beta.require_grad());
                let x = Tensor::<4>::random([n, c, h, w], Distribution::Normal(0.5, 2.0), &device);
                let ours = run(batch_norm, &a, &x);
                let burns = run(|bn, x| bn.forward(x), &b, &x);
                let what = format!("{backend:?} {n}×{c}×{h}×{w}");
                close(&ours.0, &burns.0, &format!("{what} output"));
                close(&ours.1, &burns.1, &format!("{what} running mean"));
                close(&ours.2, &burns.2, &format!("{what} running variance"));
                for (i, name) in ["input", "gamma", "beta"].iter().enumerate() {
                    close(&ours.3[i], &burns.3[i], &format!("{what} {name} gradient"));
                }
            }
        }
    }

    /// Without autodiff (inference) the module's own path runs: running statistics used,
    /// not updated.
    #[test]
    fn inference_uses_the_running_statistics() {
        let device = Device::flex();
        let bn = BatchNormConfig::new(3).init(&device);
        let x = Tensor::<4>::random([2, 3, 4, 5], Distribution::Normal(3.0, 1.0), &device);
        close(&vec_of(batch_norm(&bn, x.clone())), &vec_of(bn.forward(x)), "inference");
        assert_eq!(vec_of(bn.running_mean.value_sync()), vec![0.0; 3]);
    }

    #[test]
    fn gradients_ignore_the_thread_count() {
        let device = Device::flex().autodiff();
        let bn = BatchNormConfig::new(6).init(&device);
        let x = Tensor::<4>::random([2, 6, 37, 41], Distribution::Normal(0.0, 1.0), &device);
        let go = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let r = run(batch_norm, &bn, &x);
                (r.0, r.3)
            })
        };
        assert_eq!(go(1), go(3), "batch norm changed with the thread count");
    }
}
