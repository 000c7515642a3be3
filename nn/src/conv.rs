//! Convolutions that are fast on `flex`, forward and backward.
//!
//! burn computes a convolution's weight gradient, on backends that do not supply their own
//! (`flex` among them), as another convolution with batch and channel axes swapped and the
//! output gradient as an image-sized kernel: on `flex` 2–3× the forward pass. `flex`'s own
//! forward converts every input to channels-last on one thread and multiplies 512-position
//! tiles. Here all three products of a one-group convolution (forward, input gradient,
//! weight gradient) are one matrix product per tile over an im2col matrix in NCHW
//! ([`super::im2col`]); a transposed convolution is the same three products with roles
//! exchanged (its forward is a convolution's input gradient, its input gradient a
//! convolution's forward).
//!
//! [`conv2d`] and [`conv_transpose2d`] apply burn's `Conv2d` / `ConvTranspose2d` modules
//! (same parameters, same checkpoints) through the backend extension [`FastConv`], whose
//! autodiff rules take all products from the backend's [`FastConv`] methods: `flex`
//! overrides them for one-group `f32` convolutions, libtorch keeps its forward kernels and
//! takes the gradients from its native `convolution_backward` (`learn::libtorch`, feature `tch`), and
//! grouped convolutions on `flex` (MobileNet's depthwise layers) keep burn's rules.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::NodeId;
use burn::backend::flex::FlexTensor;
use burn::backend::ops::conv::{calculate_conv_output_size_asymmetric, calculate_conv_transpose_output_size};
use burn::backend::ops::{ConvOptions, ConvTransposeOptions, ModuleOps};
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, Backend, Dispatch, Flex};
use burn::nn::conv::{Conv2d, ConvTranspose2d};
use burn::nn::PaddingConfig2d;
use burn::prelude::*;
use burn::tensor::DType;

use super::im2col::{self, Geometry};

/// Convolutions without bias whose autodiff rules use the backend's own methods below.
#[backend_extension(Flex, LibTorch: cfg(feature = "tch"), Cube: cfg(feature = "cuda"), Autodiff)]
pub trait FastConv: Backend {
    /// `conv2d` without bias.
    fn conv2d_unbiased(x: FloatTensor<Self>, weight: FloatTensor<Self>, options: ConvOptions<2>) -> FloatTensor<Self> {
        Self::conv2d(x, weight, None, options)
    }

    /// `conv_transpose2d` without bias.
    fn conv_transpose2d_unbiased(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        options: ConvTransposeOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv_transpose2d(x, weight, None, options)
    }

    /// The gradient of `conv2d`'s input given the gradient of its output.
    fn conv2d_input_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv2d_x_backward(x, weight, output_grad, options)
    }

    /// The gradient of `conv2d`'s weight given the gradient of its output.
    fn conv2d_weight_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv2d_weight_backward(x, weight, output_grad, options)
    }

    /// The gradient of `conv_transpose2d`'s input given the gradient of its output.
    fn conv_transpose2d_input_grad(
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvTransposeOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv_transpose2d_x_backward(weight, output_grad, options)
    }

    /// The gradient of `conv_transpose2d`'s weight given the gradient of its output.
    fn conv_transpose2d_weight_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvTransposeOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv_transpose2d_weight_backward(x, weight, output_grad, options)
    }
}

/// Shape of a rank-4 `flex` tensor.
fn dims(t: &FlexTensor) -> [usize; 4] {
    t.layout().shape().dims::<4>()
}

/// Whether the products here apply: one group, every operand `f32`.
fn handled(groups: usize, tensors: &[&FlexTensor]) -> bool {
    groups == 1 && tensors.iter().all(|t| t.dtype() == DType::F32 && t.layout().shape().num_dims() == 4)
}

/// A contiguous `f32` tensor of `shape` holding `data`.
fn flex_tensor(data: Vec<f32>, shape: [usize; 4]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(data, shape))
}

/// The geometry of a convolution with `weight` (`[_, _, kh, kw]`).
fn conv_geometry(weight: &FlexTensor, stride: [usize; 2], pad: [usize; 2], dilation: [usize; 2]) -> Geometry {
    let k = dims(weight);
    Geometry { kernel: [k[2], k[3]], stride, pad, dilation }
}

/// Output size of the convolution of an `h`×`w` input (padding `pad_end` after), by
/// burn's formula.
fn conv_output([h, w]: [usize; 2], g: &Geometry, pad_end: [usize; 2]) -> [usize; 2] {
    let size = |d: usize, n: usize| {
        calculate_conv_output_size_asymmetric(g.kernel[d], g.stride[d], (g.pad[d], pad_end[d]), g.dilation[d], n)
    };
    [size(0, h), size(1, w)]
}

/// Output size of the transposed convolution of an `h`×`w` input, by burn's formula: the
/// input size of the convolution it is the adjoint of.
fn transposed_output([h, w]: [usize; 2], g: &Geometry, padding_out: [usize; 2]) -> [usize; 2] {
    let size = |d: usize, n: usize| {
        calculate_conv_transpose_output_size(g.kernel[d], g.stride[d], g.pad[d], padding_out[d], g.dilation[d], n)
    };
    [size(0, h), size(1, w)]
}

impl FastConv for Flex {
    fn conv2d_unbiased(x: FlexTensor, weight: FlexTensor, options: ConvOptions<2>) -> FlexTensor {
        if !handled(options.groups, &[&x, &weight]) {
            return Self::conv2d(x, weight, None, options);
        }
        let g = conv_geometry(&weight, options.stride, options.padding_begin(), options.dilation);
        let (x, weight) = (x.to_contiguous(), weight.to_contiguous());
        let (xs, co) = (dims(&x), dims(&weight)[0]);
        let out = conv_output([xs[2], xs[3]], &g, options.padding_end());
        let y = im2col::forward(x.storage::<f32>(), xs, weight.storage::<f32>(), co, out, &g);
        flex_tensor(y, [xs[0], co, out[0], out[1]])
    }

    fn conv_transpose2d_unbiased(x: FlexTensor, weight: FlexTensor, options: ConvTransposeOptions<2>) -> FlexTensor {
        if !handled(options.groups, &[&x, &weight]) {
            return Self::conv_transpose2d(x, weight, None, options);
        }
        // The input gradient of the convolution with `weight` ([ci, co, kh, kw] read as a
        // convolution's [co', ci', kh, kw]) whose output is `x`.
        let g = conv_geometry(&weight, options.stride, options.padding, options.dilation);
        let (x, weight) = (x.to_contiguous(), weight.to_contiguous());
        let (xs, cout) = (dims(&x), dims(&weight)[1]);
        let [h, w] = transposed_output([xs[2], xs[3]], &g, options.padding_out);
        let y = im2col::input_grad(x.storage::<f32>(), xs, weight.storage::<f32>(), [cout, h, w], &g);
        flex_tensor(y, [xs[0], cout, h, w])
    }

    fn conv2d_input_grad(
        x: FlexTensor,
        weight: FlexTensor,
        output_grad: FlexTensor,
        options: ConvOptions<2>,
    ) -> FlexTensor {
        if !handled(options.groups, &[&x, &weight, &output_grad]) {
            return Self::conv2d_x_backward(x, weight, output_grad, options);
        }
        let g = conv_geometry(&weight, options.stride, options.padding_begin(), options.dilation);
        let (weight, dy) = (weight.to_contiguous(), output_grad.to_contiguous());
        let xs = dims(&x);
        let dx = im2col::input_grad(dy.storage::<f32>(), dims(&dy), weight.storage::<f32>(), [xs[1], xs[2], xs[3]], &g);
        flex_tensor(dx, xs)
    }

    fn conv2d_weight_grad(
        x: FlexTensor,
        weight: FlexTensor,
        output_grad: FlexTensor,
        options: ConvOptions<2>,
    ) -> FlexTensor {
        if !handled(options.groups, &[&x, &weight, &output_grad]) {
            return Self::conv2d_weight_backward(x, weight, output_grad, options);
        }
        let g = conv_geometry(&weight, options.stride, options.padding_begin(), options.dilation);
        let (x, dy) = (x.to_contiguous(), output_grad.to_contiguous());
        let dw = im2col::weight_grad(x.storage::<f32>(), dims(&x), dy.storage::<f32>(), dims(&dy), &g);
        flex_tensor(dw, dims(&weight))
    }

    fn conv_transpose2d_input_grad(
        weight: FlexTensor,
        output_grad: FlexTensor,
        options: ConvTransposeOptions<2>,
    ) -> FlexTensor {
        if !handled(options.groups, &[&weight, &output_grad]) {
            return Self::conv_transpose2d_x_backward(weight, output_grad, options);
        }
        // The forward convolution of the output gradient with `weight` ([ci, co, kh, kw]
        // read as a convolution's [co', ci', kh, kw]).
        let g = conv_geometry(&weight, options.stride, options.padding, options.dilation);
        let (weight, dy) = (weight.to_contiguous(), output_grad.to_contiguous());
        let (ys, cin) = (dims(&dy), dims(&weight)[0]);
        let out = conv_output([ys[2], ys[3]], &g, options.padding);
        let dx = im2col::forward(dy.storage::<f32>(), ys, weight.storage::<f32>(), cin, out, &g);
        flex_tensor(dx, [ys[0], cin, out[0], out[1]])
    }

    fn conv_transpose2d_weight_grad(
        x: FlexTensor,
        weight: FlexTensor,
        output_grad: FlexTensor,
        options: ConvTransposeOptions<2>,
    ) -> FlexTensor {
        if !handled(options.groups, &[&x, &weight, &output_grad]) {
            return Self::conv_transpose2d_weight_backward(x, weight, output_grad, options);
        }
        // The weight gradient of that convolution: input and output gradient exchanged.
        let g = conv_geometry(&weight, options.stride, options.padding, options.dilation);
        let (x, dy) = (x.to_contiguous(), output_grad.to_contiguous());
        let dw = im2col::weight_grad(dy.storage::<f32>(), dims(&dy), x.storage::<f32>(), dims(&x), &g);
        flex_tensor(dw, dims(&weight))
    }
}

/// On CUDA (cubecl) the trait's default methods apply: burn's own convolutions and their
/// gradients, which cubecl runs as GPU kernels.
#[cfg(feature = "cuda")]
impl FastConv for burn::backend::Cube {}

/// libtorch keeps its forward kernels and takes both gradients from its own
/// `convolution_backward` (oneDNN), as PyTorch's autograd does ([`super::libtorch`]);
/// where that refuses (asymmetric padding, say) burn's rules apply.
#[cfg(feature = "tch")]
mod tch_rules {
    use super::*;
    use crate::libtorch::{convolution_grad, ConvGeometry, ConvGrad};
    use burn::backend::LibTorch;

    /// The geometry of a convolution, or `None` for asymmetric padding.
    fn conv(options: &ConvOptions<2>) -> Option<ConvGeometry> {
        let pad = options.padding_begin();
        (pad == options.padding_end()).then(|| ConvGeometry {
            stride: options.stride.map(|v| v as i64),
            padding: pad.map(|v| v as i64),
            dilation: options.dilation.map(|v| v as i64),
            transposed: false,
            output_padding: [0, 0],
            groups: options.groups as i64,
        })
    }

    /// The geometry of a transposed convolution.
    fn transposed(options: &ConvTransposeOptions<2>) -> ConvGeometry {
        ConvGeometry {
            stride: options.stride.map(|v| v as i64),
            padding: options.padding.map(|v| v as i64),
            dilation: options.dilation.map(|v| v as i64),
            transposed: true,
            output_padding: options.padding_out.map(|v| v as i64),
            groups: options.groups as i64,
        }
    }

    impl FastConv for LibTorch {
        fn conv2d_input_grad(
            x: FloatTensor<Self>,
            weight: FloatTensor<Self>,
            output_grad: FloatTensor<Self>,
            options: ConvOptions<2>,
        ) -> FloatTensor<Self> {
            conv(&options)
                .and_then(|g| convolution_grad(&x, &weight, &output_grad, &g, ConvGrad::Input))
                .unwrap_or_else(|| Self::conv2d_x_backward(x, weight, output_grad, options))
        }

        fn conv2d_weight_grad(
            x: FloatTensor<Self>,
            weight: FloatTensor<Self>,
            output_grad: FloatTensor<Self>,
            options: ConvOptions<2>,
        ) -> FloatTensor<Self> {
            conv(&options)
                .and_then(|g| convolution_grad(&x, &weight, &output_grad, &g, ConvGrad::Weight))
                .unwrap_or_else(|| Self::conv2d_weight_backward(x, weight, output_grad, options))
        }

        fn conv_transpose2d_weight_grad(
            x: FloatTensor<Self>,
            weight: FloatTensor<Self>,
            output_grad: FloatTensor<Self>,
            options: ConvTransposeOptions<2>,
        ) -> FloatTensor<Self> {
            convolution_grad(&x, &weight, &output_grad, &transposed(&options), ConvGrad::Weight)
                .unwrap_or_else(|| Self::conv_transpose2d_weight_backward(x, weight, output_grad, options))
        }
    }
}

/// The autodiff rule of [`FastConv::conv2d_unbiased`].
#[derive(Debug)]
struct Conv2dRule;

impl<B: FastConv> Backward<B, 2> for Conv2dRule {
    type State = (NodeId, NodeId, ConvOptions<2>);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, checkpointer: &mut Checkpointer) {
        let [node_x, node_weight] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (x_state, weight_state, options) = ops.state;
        let x = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(x_state);
        let weight = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(weight_state);
        if let Some(node) = node_x {
            let gx = B::conv2d_input_grad(x.clone(), weight.clone(), grad.clone(), options.clone());
            grads.register::<B>(node.id, gx);
        }
        if let Some(node) = node_weight {
            grads.register::<B>(node.id, B::conv2d_weight_grad(x, weight, grad, options));
        }
    }
}

/// The autodiff rule of [`FastConv::conv_transpose2d_unbiased`].
#[derive(Debug)]
struct ConvTranspose2dRule;

impl<B: FastConv> Backward<B, 2> for ConvTranspose2dRule {
    type State = (NodeId, NodeId, ConvTransposeOptions<2>);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, checkpointer: &mut Checkpointer) {
        let [node_x, node_weight] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (x_state, weight_state, options) = ops.state;
        let x = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(x_state);
        let weight = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(weight_state);
        if let Some(node) = node_x {
            let gx = B::conv_transpose2d_input_grad(weight.clone(), grad.clone(), options.clone());
            grads.register::<B>(node.id, gx);
        }
        if let Some(node) = node_weight {
            grads.register::<B>(node.id, B::conv_transpose2d_weight_grad(x, weight, grad, options));
        }
    }
}

impl<B: FastConv, C: CheckpointStrategy> FastConv for Autodiff<B, C> {
    fn conv2d_unbiased(x: FloatTensor<Self>, weight: FloatTensor<Self>, options: ConvOptions<2>) -> FloatTensor<Self> {
        match Conv2dRule.prepare::<C>([x.node(), weight.node()]).compute_bound().stateful() {
            OpsKind::Tracked(mut prep) => {
                let x_state = prep.checkpoint(&x);
                let weight_state = prep.checkpoint(&weight);
                let out = B::conv2d_unbiased(x.into_primitive(), weight.into_primitive(), options.clone());
                prep.finish((x_state, weight_state, options), out)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(B::conv2d_unbiased(x.into_primitive(), weight.into_primitive(), options))
            }
        }
    }

    fn conv_transpose2d_unbiased(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        options: ConvTransposeOptions<2>,
    ) -> FloatTensor<Self> {
        match ConvTranspose2dRule.prepare::<C>([x.node(), weight.node()]).compute_bound().stateful() {
            OpsKind::Tracked(mut prep) => {
                let x_state = prep.checkpoint(&x);
                let weight_state = prep.checkpoint(&weight);
                let out = B::conv_transpose2d_unbiased(x.into_primitive(), weight.into_primitive(), options.clone());
                prep.finish((x_state, weight_state, options), out)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(B::conv_transpose2d_unbiased(x.into_primitive(), weight.into_primitive(), options))
            }
        }
    }
}

/// Applies `conv` to `x` like `conv.forward(x)`, with the fast weight gradient (one group,
/// valid or explicit padding; anything else goes through burn's own forward).
pub fn conv2d(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let padding = match conv.padding {
        PaddingConfig2d::Valid => [(0, 0), (0, 0)],
        PaddingConfig2d::Explicit(top, left, bottom, right) => [(top, bottom), (left, right)],
        PaddingConfig2d::Same => return conv.forward(x),
    };
    if conv.groups != 1 {
        return conv.forward(x);
    }
    let options = ConvOptions::new_with_padding(conv.stride, padding, conv.dilation, 1);
    let y = <Dispatch as FastConv>::conv2d_unbiased(x.into_dispatch(), conv.weight.val().into_dispatch(), options);
    with_bias(Tensor::from_dispatch(y), conv.bias.as_ref().map(|b| b.val()))
}

/// Applies `up` to `x` like `up.forward(x)`, with the fast weight gradient (one group; a
/// grouped transposed convolution goes through burn's own forward).
pub fn conv_transpose2d(up: &ConvTranspose2d, x: Tensor<4>) -> Tensor<4> {
    if up.groups != 1 {
        return up.forward(x);
    }
    let options = ConvTransposeOptions::new(up.stride, up.padding, up.padding_out, up.dilation, 1);
    let y =
        <Dispatch as FastConv>::conv_transpose2d_unbiased(x.into_dispatch(), up.weight.val().into_dispatch(), options);
    with_bias(Tensor::from_dispatch(y), up.bias.as_ref().map(|b| b.val()))
}

/// `y` plus a per-channel bias.
fn with_bias(y: Tensor<4>, bias: Option<Tensor<1>>) -> Tensor<4> {
    match bias {
        Some(b) => {
            let c = b.dims()[0];
            y + b.reshape([1, c, 1, 1])
        }
        None => y,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::close;
    use burn::nn::conv::{Conv2dConfig, ConvTranspose2dConfig};
    use burn::tensor::Distribution;

    /// Gradients of `sum(forward(x) · r)` for a fixed pseudo-random `r`.
    fn grads_of(forward: impl Fn(Tensor<4>) -> Tensor<4>, x: &Tensor<4>, weight: &Tensor<4>) -> (Vec<f32>, Vec<f32>) {
        let x = x.clone().require_grad();
        let y = forward(x.clone());
        let dims = y.dims();
        let r: Vec<f32> =
            (0..dims.iter().product::<usize>()).map(|i| ((i * 7919) % 997) as f32 / 498.0 - 1.0).collect();
        let target = Tensor::<1>::from_floats(r.as_slice(), &x.device()).reshape(dims);
        let grads = (y * target).sum().backward();
        let gx = x.grad(&grads).expect("input gradient").into_data().try_to_vec::<f32>().unwrap();
        let gw = weight.grad(&grads).expect("weight gradient").into_data().try_to_vec::<f32>().unwrap();
        (gx, gw)
    }

    /// Every backend this build has, with autodiff.
    fn devices() -> Vec<Device> {
        crate::backend::Backend::available()
            .into_iter()
            .map(|b| b.device().expect("an available backend has a device").autodiff())
            .collect()
    }

    /// The rules here give burn's own gradients, for strides, paddings, dilations, odd
    /// sizes and a 1×1 kernel, on every backend.
    #[test]
    fn conv2d_gradients_match_burns() {
        for device in devices() {
            for &(cin, cout, k, stride, pad, dil, h, w) in &[
                (3, 8, 7, 2, 3, 1, 21, 17),
                (5, 6, 3, 1, 1, 1, 9, 12),
                (4, 7, 3, 2, 1, 2, 13, 10),
                (6, 5, 1, 2, 0, 1, 8, 9),
                (2, 3, 3, 1, 0, 1, 5, 4),
            ] {
                let conv = Conv2dConfig::new([cin, cout], [k, k])
                    .with_stride([stride, stride])
                    .with_dilation([dil, dil])
                    .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
                    .init(&device);
                crate::fcn::materialize(&conv);
                let x = Tensor::<4>::random([2, cin, h, w], Distribution::Normal(0.0, 1.0), &device);
                let (gx0, gw0) = grads_of(|x| conv.forward(x), &x, &conv.weight.val());
                let (gx1, gw1) = grads_of(|x| conv2d(&conv, x), &x, &conv.weight.val());
                let what = format!("{device:?} conv {cin}→{cout} k{k} s{stride} p{pad} d{dil} {h}×{w}");
                close(&gx1, &gx0, &format!("{what} input"));
                close(&gw1, &gw0, &format!("{what} weight"));
            }
        }
    }

    #[test]
    fn conv_transpose2d_gradients_match_burns() {
        for device in devices() {
            for &(cin, cout, stride, out_pad, h, w) in &[(8, 4, 2, 1, 5, 7), (4, 6, 1, 0, 6, 5), (3, 2, 2, 0, 4, 3)] {
                let up = ConvTranspose2dConfig::new([cin, cout], [3, 3])
                    .with_stride([stride, stride])
                    .with_padding([1, 1])
                    .with_padding_out([out_pad, out_pad])
                    .init(&device);
                crate::fcn::materialize(&up);
                let x = Tensor::<4>::random([2, cin, h, w], Distribution::Normal(0.0, 1.0), &device);
                let (gx0, gw0) = grads_of(|x| up.forward(x), &x, &up.weight.val());
                let (gx1, gw1) = grads_of(|x| conv_transpose2d(&up, x), &x, &up.weight.val());
                let what = format!("{device:?} transposed {cin}→{cout} s{stride} {h}×{w}");
                close(&gx1, &gx0, &format!("{what} input"));
                close(&gw1, &gw0, &format!("{what} weight"));
            }
        }
    }

    #[test]
    fn outputs_equal_the_modules_and_gradients_ignore_the_thread_count() {
        let device = Device::flex().autodiff();
        let conv =
            Conv2dConfig::new([16, 24], [3, 3]).with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1)).init(&device);
        let x = Tensor::<4>::random([2, 16, 40, 33], Distribution::Normal(0.0, 1.0), &device);
        let a = conv.forward(x.clone()).into_data().try_to_vec::<f32>().unwrap();
        let b = conv2d(&conv, x.clone()).into_data().try_to_vec::<f32>().unwrap();
        close(&b, &a, "forward");
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| grads_of(|x| conv2d(&conv, x), &x, &conv.weight.val()).1)
        };
        assert_eq!(run(1), run(3), "weight gradient changed with the thread count");
    }
}
