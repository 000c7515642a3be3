//! libtorch's own kernels for the `tch` backend (cargo feature `tch`), where burn's
//! generic rules cost more than PyTorch's:
//!
//! - the training-mode batch norm's forward by libtorch's fused kernel (burn composes it
//!   from the statistics through transposed copies, then four element-wise passes);
//! - the gradients of convolutions, transposed convolutions and batch norms by libtorch's
//!   `convolution_backward` and `native_batch_norm_backward` — the kernels PyTorch's own
//!   autograd runs — instead of burn's rules (a convolution's weight gradient as a
//!   convolution with an image-sized kernel, a batch norm's gradient as a dozen
//!   operations);
//! - Adam's update in one pass over parameter, gradient and moments ([`TchAdam`]).
//!
//! The `tch` crate exposes neither backward kernel, so `libtorch.cpp` (compiled by the
//! crate's build script against the libtorch that `torch-sys` links) calls them. Every
//! function returns `None` where libtorch refuses the computation (the error is logged at
//! debug level), and the caller falls back to burn's own operations.

use std::ffi::{c_char, c_int, CStr};

use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Backend, LibTorch};
use tch::Tensor as TchTensor;
use torch_sys::C_tensor;

extern "C" {
    fn descry_convolution_backward(
        grad_output: *const C_tensor,
        input: *const C_tensor,
        weight: *const C_tensor,
        stride: *const i64,
        padding: *const i64,
        dilation: *const i64,
        transposed: c_int,
        output_padding: *const i64,
        groups: i64,
        want_input: c_int,
        want_weight: c_int,
        grad_input: *mut *mut C_tensor,
        grad_weight: *mut *mut C_tensor,
        err: *mut c_char,
        err_len: usize,
    ) -> c_int;

    fn descry_batch_norm_backward(
        grad_output: *const C_tensor,
        input: *const C_tensor,
        gamma: *const C_tensor,
        mean: *const C_tensor,
        inv_std: *const C_tensor,
        epsilon: f64,
        grad_input: *mut *mut C_tensor,
        grad_gamma: *mut *mut C_tensor,
        grad_beta: *mut *mut C_tensor,
        err: *mut c_char,
        err_len: usize,
    ) -> c_int;

    fn descry_adam_step(
        param: *const C_tensor,
        grad: *const C_tensor,
        moment_1: *const C_tensor,
        moment_2: *const C_tensor,
        beta_1: f32,
        beta_2: f32,
        lr: f32,
        factor: f32,
        eps: f32,
        l2: f32,
        keep: f32,
        in_place: c_int,
        param_out: *mut *mut C_tensor,
        moment_1_out: *mut *mut C_tensor,
        moment_2_out: *mut *mut C_tensor,
        err: *mut c_char,
        err_len: usize,
    ) -> c_int;
}

/// Room for libtorch's error message.
const ERR_LEN: usize = 512;

/// Runs one shim call with an error buffer: `Some(())` on success, `None` (logged) when
/// libtorch threw.
fn call(what: &str, f: impl FnOnce(*mut c_char, usize) -> c_int) -> Option<()> {
    let mut err = [0 as c_char; ERR_LEN];
    if f(err.as_mut_ptr(), ERR_LEN) == 0 {
        return Some(());
    }
    // SAFETY: the shim writes a NUL-terminated string of at most ERR_LEN bytes.
    let message = unsafe { CStr::from_ptr(err.as_ptr()) }.to_string_lossy();
    tracing::debug!(kernel = what, %message, "libtorch refused; using burn's operations");
    None
}

/// Takes ownership of a tensor the shim allocated (null: none).
fn owned(ptr: *mut C_tensor) -> Option<TchTensor> {
    // SAFETY: a non-null pointer from the shim is a fresh `new at::Tensor` nobody else owns.
    (!ptr.is_null()).then(|| unsafe { TchTensor::from_ptr(ptr) })
}

/// A libtorch tensor as a burn one.
fn burn_tensor(t: TchTensor) -> FloatTensor<LibTorch> {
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

/// Gradients of a training-mode batch norm with respect to input, γ and β, given the
/// gradient of its output and the batch mean and biased variance of the forward.
pub fn batch_norm_grads(
    x: &FloatTensor<LibTorch>,
    gamma: &FloatTensor<LibTorch>,
    mean: &FloatTensor<LibTorch>,
    variance: &FloatTensor<LibTorch>,
    epsilon: f64,
    output_grad: &FloatTensor<LibTorch>,
) -> Option<(FloatTensor<LibTorch>, FloatTensor<LibTorch>, FloatTensor<LibTorch>)> {
    let inv_std = variance.tensor.f_add_scalar(epsilon).ok()?.f_rsqrt().ok()?;
    let mut out = [std::ptr::null_mut(); 3];
    let [gx, gg, gb] = &mut out;
    call("native_batch_norm_backward", |err, len| unsafe {
        // SAFETY: every pointer is a live tensor borrowed for the call or an out slot.
        descry_batch_norm_backward(
            output_grad.tensor.as_ptr(),
            x.tensor.as_ptr(),
            gamma.tensor.as_ptr(),
            mean.tensor.as_ptr(),
            inv_std.as_ptr(),
            epsilon,
            gx,
            gg,
            gb,
            err,
            len,
        )
    })?;
    let [gx, gg, gb] = out.map(owned);
    Some((burn_tensor(gx?), burn_tensor(gg?), burn_tensor(gb?)))
}

/// How a 2-d convolution or transposed convolution was applied, in libtorch's terms
/// (symmetric padding).
#[derive(Clone, Copy, Debug)]
pub struct ConvGeometry {
    /// Stride per axis.
    pub stride: [i64; 2],
    /// Padding per axis (both sides).
    pub padding: [i64; 2],
    /// Dilation per axis.
    pub dilation: [i64; 2],
    /// Transposed convolution.
    pub transposed: bool,
    /// Extra output rows/columns of a transposed convolution.
    pub output_padding: [i64; 2],
    /// Groups.
    pub groups: i64,
}

/// Which gradients of a convolution to compute.
#[derive(Clone, Copy, Debug)]
pub enum ConvGrad {
    /// With respect to the input.
    Input,
    /// With respect to the weight.
    Weight,
}

/// One gradient of a convolution without bias (input `x`, weight `weight`) given the
/// gradient of its output: libtorch's `convolution_backward`.
pub fn convolution_grad(
    x: &FloatTensor<LibTorch>,
    weight: &FloatTensor<LibTorch>,
    output_grad: &FloatTensor<LibTorch>,
    geometry: &ConvGeometry,
    which: ConvGrad,
) -> Option<FloatTensor<LibTorch>> {
    let g = geometry;
    let (want_input, want_weight) = match which {
        ConvGrad::Input => (1, 0),
        ConvGrad::Weight => (0, 1),
    };
    let mut out = [std::ptr::null_mut(); 2];
    let [gx, gw] = &mut out;
    call("convolution_backward", |err, len| unsafe {
        // SAFETY: every pointer is a live tensor or array borrowed for the call, or an out slot.
        descry_convolution_backward(
            output_grad.tensor.as_ptr(),
            x.tensor.as_ptr(),
            weight.tensor.as_ptr(),
            g.stride.as_ptr(),
            g.padding.as_ptr(),
            g.dilation.as_ptr(),
            c_int::from(g.transposed),
            g.output_padding.as_ptr(),
            g.groups,
            want_input,
            want_weight,
            gx,
            gw,
            err,
            len,
        )
    })?;
    let [gx, gw] = out.map(owned);
    match which {
        ConvGrad::Input => gx.map(burn_tensor),
        ConvGrad::Weight => gw.map(burn_tensor),
    }
}

/// Adam's update on libtorch tensors in one pass, reached from burn's `Tensor` through the
/// backend dispatch (see [`super::adam`]).
#[backend_extension(LibTorch)]
pub trait TchAdam: Backend {
    /// One step: new parameter, first and second moment from parameter, gradient and the
    /// current moments. `h` is `[β₁, β₂, lr, factor, ε, l2, keep]` as in `libtorch.cpp`.
    fn adam_update(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        moment_1: FloatTensor<Self>,
        moment_2: FloatTensor<Self>,
        h: [f32; 7],
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
}

impl TchAdam for LibTorch {
    fn adam_update(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        moment_1: FloatTensor<Self>,
        moment_2: FloatTensor<Self>,
        h: [f32; 7],
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        // Overwrite parameter and moments where this step holds their only reference (burn's
        // rule for reusing a tensor's memory), else write new tensors: fresh memory costs a
        // page fault per 4 KiB, most of the update's time on a ResNet-34.
        let in_place = [&param, &moment_1, &moment_2].iter().all(|t| t.can_mut() && t.tensor.is_contiguous());
        match adam_kernel(&param, &grad, &moment_1, &moment_2, h, in_place) {
            Some(None) => (param, moment_1, moment_2),
            Some(Some((p, m, v))) => (burn_tensor(p), burn_tensor(m), burn_tensor(v)),
            // The shim only refuses non-f32 or mismatched operands, which burn's Adam never
            // hands over; answer with the same arithmetic in libtorch's operations.
            None => adam_by_operations(&param.tensor, &grad.tensor, &moment_1.tensor, &moment_2.tensor, h),
        }
    }
}

/// The one-pass update: `Some(None)` when done in place, `Some(Some(new tensors))`
/// otherwise, `None` when libtorch refused.
#[allow(clippy::type_complexity)]
fn adam_kernel(
    param: &FloatTensor<LibTorch>,
    grad: &FloatTensor<LibTorch>,
    moment_1: &FloatTensor<LibTorch>,
    moment_2: &FloatTensor<LibTorch>,
    [b1, b2, lr, factor, eps, l2, keep]: [f32; 7],
    in_place: bool,
) -> Option<Option<(TchTensor, TchTensor, TchTensor)>> {
    let mut out = [std::ptr::null_mut(); 3];
    let [po, mo, vo] = &mut out;
    call("adam_step", |err, len| unsafe {
        // SAFETY: every pointer is a live tensor borrowed for the call, or an out slot; in
        // place, the three written tensors are contiguous and referenced by this step only.
        descry_adam_step(
            param.tensor.as_ptr(),
            grad.tensor.as_ptr(),
            moment_1.tensor.as_ptr(),
            moment_2.tensor.as_ptr(),
            b1,
            b2,
            lr,
            factor,
            eps,
            l2,
            keep,
            c_int::from(in_place),
            po,
            mo,
            vo,
            err,
            len,
        )
    })?;
    if in_place {
        return Some(None);
    }
    let [p, m, v] = out.map(owned);
    Some(Some((p?, m?, v?)))
}

/// The update of [`TchAdam::adam_update`] as libtorch tensor operations.
fn adam_by_operations(
    p: &TchTensor,
    g: &TchTensor,
    m: &TchTensor,
    v: &TchTensor,
    [b1, b2, lr, factor, eps, l2, keep]: [f32; 7],
) -> (FloatTensor<LibTorch>, FloatTensor<LibTorch>, FloatTensor<LibTorch>) {
    let (b1, b2, lr, factor, eps, l2, keep) =
        (b1 as f64, b2 as f64, lr as f64, factor as f64, eps as f64, l2 as f64, keep as f64);
    let g = g + p * l2;
    let m = m * b1 + &g * (1.0 - b1);
    let v = v * b2 + &g * &g * (1.0 - b2);
    let p = p * keep - (&m * (lr * factor)) / (v.sqrt() + eps);
    (burn_tensor(p), burn_tensor(m), burn_tensor(v))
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

    /// libtorch's batch-norm backward answers (no fallback) with burn's three gradients.
    #[test]
    fn libtorch_batch_norm_gradients_equal_burns() {
        let (x, gamma, dy) = (random(&[2, 3, 7, 5]), random(&[3]), random(&[2, 3, 7, 5]));
        let (_, mean, var) = batch_norm_train(&x, &gamma, &random(&[3]), 1e-5).unwrap();
        let (gx, gg, gb) = batch_norm_grads(&x, &gamma, &mean, &var, 1e-5, &dy).expect("libtorch's backward");
        let r = LibTorch::batch_norm_train_backward(x, gamma, mean, var, 1e-5, dy);
        assert!(difference(&gx, &r.x_grad) < 1e-4, "input gradient");
        assert!(difference(&gg, &r.gamma_grad) < 1e-4, "gamma gradient");
        assert!(difference(&gb, &r.beta_grad) < 1e-4, "beta gradient");
    }

    /// libtorch's convolution backward answers (no fallback) with burn's gradients, for a
    /// strided convolution and a transposed one with output padding.
    #[test]
    fn libtorch_convolution_gradients_equal_burns() {
        use burn::backend::ops::{ConvOptions, ConvTransposeOptions};
        let (x, w) = (random(&[2, 3, 9, 8]), random(&[4, 3, 3, 3]));
        let options = ConvOptions::new([2, 2], [1, 1], [1, 1], 1);
        let dy = random(&LibTorch::conv2d(x.clone(), w.clone(), None, options.clone()).tensor.size());
        let g = ConvGeometry {
            stride: [2, 2],
            padding: [1, 1],
            dilation: [1, 1],
            transposed: false,
            output_padding: [0, 0],
            groups: 1,
        };
        let gx = convolution_grad(&x, &w, &dy, &g, ConvGrad::Input).expect("input gradient");
        let gw = convolution_grad(&x, &w, &dy, &g, ConvGrad::Weight).expect("weight gradient");
        let bx = LibTorch::conv2d_x_backward(x.clone(), w.clone(), dy.clone(), options.clone());
        let bw = LibTorch::conv2d_weight_backward(x, w, dy, options);
        assert!(difference(&gx, &bx) < 1e-4, "conv input gradient");
        assert!(difference(&gw, &bw) < 1e-4, "conv weight gradient");

        let (x, w) = (random(&[2, 4, 5, 6]), random(&[4, 3, 4, 4]));
        let options = ConvTransposeOptions::new([2, 2], [1, 1], [1, 1], [1, 1], 1);
        let dy = random(&LibTorch::conv_transpose2d(x.clone(), w.clone(), None, options.clone()).tensor.size());
        let g = ConvGeometry { transposed: true, output_padding: [1, 1], ..g };
        let gw = convolution_grad(&x, &w, &dy, &g, ConvGrad::Weight).expect("transposed weight gradient");
        let bw = LibTorch::conv_transpose2d_weight_backward(x, w, dy, options);
        assert!(difference(&gw, &bw) < 1e-4, "transposed weight gradient");
    }

    /// The one-pass Adam update equals the same arithmetic in libtorch's operations.
    #[test]
    fn libtorch_adam_update_equals_the_operations() {
        let (p, g, m) = (random(&[3, 70000]), random(&[3, 70000]), random(&[3, 70000]));
        let v = burn_tensor(random(&[3, 70000]).tensor.abs());
        let h = [0.9, 0.999, 1e-3, 0.7, 1e-6, 0.01, 0.999];
        let (p2, m2, v2) = adam_by_operations(&p.tensor, &g.tensor, &m.tensor, &v.tensor, h);
        // Shared operands (clones): new tensors, the operands untouched.
        let before = p.tensor.copy();
        let (p1, m1, v1) = LibTorch::adam_update(p.clone(), g.clone(), m.clone(), v.clone(), h);
        assert!(difference(&p1, &p2) < 1e-6, "parameter");
        assert!(difference(&m1, &m2) < 1e-6, "first moment");
        assert!(difference(&v1, &v2) < 1e-6, "second moment");
        assert!(difference(&p, &burn_tensor(before)) == 0.0, "a shared parameter was overwritten");
        // Sole owners: overwritten in place, same values.
        let own = |t: &FloatTensor<LibTorch>| burn_tensor(t.tensor.copy());
        let (p3, m3, v3) = (own(&p), own(&m), own(&v));
        let address = p3.tensor.data_ptr();
        let (p3, m3, v3) = LibTorch::adam_update(p3, g, m3, v3, h);
        assert_eq!(p3.tensor.data_ptr(), address, "a sole parameter was copied");
        assert!(difference(&p3, &p2) < 1e-6, "parameter in place");
        assert!(difference(&m3, &m2) < 1e-6, "first moment in place");
        assert!(difference(&v3, &v2) < 1e-6, "second moment in place");
    }
}
