//! The descriptor network ([`crate::fcn::Fcn`]) written out as an ONNX graph, layer by
//! layer as its `forward` runs, from the tensors of its checkpoint. Batch norms (inference
//! mode: running statistics) are folded into the convolution before them.

use std::collections::HashMap;

use super::onnx::{Geometry, Graph, Value, Weight};
use crate::fcn::{Decoder, Encoder, STRIDE};
use crate::model::Architecture;

/// burn's batch-norm epsilon (`BatchNormConfig`'s default, which every layer uses).
const BN_EPSILON: f32 = 1e-5;

/// A checkpoint's tensors by name, as `f32`.
pub struct Tensors(pub HashMap<String, Weight>);

impl Tensors {
    /// Tensor `name`, or an error naming it.
    fn get(&self, name: &str) -> Result<&Weight, String> {
        self.0.get(name).ok_or_else(|| format!("the checkpoint has no tensor `{name}`"))
    }

    /// The convolution `prefix.conv` (or `prefix` itself with `.weight`/`.bias`) with the
    /// batch norm `prefix.bn` folded in when the checkpoint has one: weight and bias.
    /// `out_axis` is the weight's output-channel axis (0 for convolutions, 1 for transposed).
    fn folded(&self, conv: &str, bn: Option<&str>, out_axis: usize) -> Result<(Weight, Weight), String> {
        let mut w = self.get(&format!("{conv}.weight"))?.clone();
        let out = w.dims[out_axis];
        let mut b = match self.0.get(&format!("{conv}.bias")) {
            Some(b) => b.clone(),
            None => Weight { dims: vec![out], values: vec![0.0; out] },
        };
        let Some(bn) = bn else { return Ok((w, b)) };
        let part = |p: &str| self.get(&format!("{bn}.{p}"));
        let (gamma, beta, mean, var) = (part("gamma")?, part("beta")?, part("running_mean")?, part("running_var")?);
        if [gamma, beta, mean, var, &b].iter().any(|t| t.values.len() != out) {
            return Err(format!("the batch norm `{bn}` does not have the {out} channels of `{conv}`"));
        }
        let scale: Vec<f32> = (0..out).map(|o| gamma.values[o] / (var.values[o] + BN_EPSILON).sqrt()).collect();
        // Elements per output channel's run, and runs per outer index, for either axis.
        let inner: usize = w.dims[out_axis + 1..].iter().product();
        for (i, v) in w.values.iter_mut().enumerate() {
            *v *= scale[(i / inner) % out];
        }
        for (o, v) in b.values.iter_mut().enumerate() {
            *v = (*v - mean.values[o]) * scale[o] + beta.values[o];
        }
        Ok((w, b))
    }
}

/// Emits the layers of one network into a [`Graph`].
struct Emit<'a> {
    g: Graph,
    t: &'a Tensors,
}

impl Emit<'_> {
    /// Convolution + batch norm `prefix` (a `ConvBn`), `k`×`k` with "same" padding.
    fn conv_bn(&mut self, x: &Value, prefix: &str, stride: usize, groups: usize) -> Result<Value, String> {
        let (w, b) = self.t.folded(&format!("{prefix}.conv"), Some(&format!("{prefix}.bn")), 0)?;
        let k = w.dims[2];
        Ok(self.g.conv(x, &w, &b, Geometry { k, stride, pad: k / 2, groups }))
    }

    fn resnet(&mut self, x: &Value, blocks: [usize; 4]) -> Result<[Value; 5], String> {
        let s2 = self.conv_bn(x, "resnet.stem", 2, 1)?;
        let s2 = self.g.relu(&s2);
        let mut y = self.g.max_pool(&s2);
        let mut out = vec![s2];
        for (s, &n) in blocks.iter().enumerate() {
            for j in 0..n {
                let p = format!("resnet.stages.{s}.{j}");
                let stride = if j == 0 && s > 0 { 2 } else { 1 };
                let identity = if self.t.0.contains_key(&format!("{p}.shortcut.conv.weight")) {
                    self.conv_bn(&y, &format!("{p}.shortcut"), stride, 1)?
                } else {
                    y.clone()
                };
                let a = self.conv_bn(&y, &format!("{p}.a"), stride, 1)?;
                let a = self.g.relu(&a);
                let b = self.conv_bn(&a, &format!("{p}.b"), 1, 1)?;
                let sum = self.g.add(&b, &identity);
                y = self.g.relu(&sum);
            }
            out.push(y.clone());
        }
        out.try_into().map_err(|_| "a ResNet has four stages".to_string())
    }

    fn mobilenet(&mut self, x: &Value) -> Result<[Value; 5], String> {
        use crate::mobilenet::{SETTINGS, TAPS};
        let stem = self.conv_bn(x, "mobilenet.stem", 2, 1)?;
        let mut y = self.g.relu6(&stem);
        let mut out = Vec::new();
        let mut i = 0;
        for &(t, _, n, s) in &SETTINGS {
            for r in 0..n {
                let p = format!("mobilenet.blocks.{i}");
                let mut h = y.clone();
                if t != 1 {
                    let e = self.conv_bn(&h, &format!("{p}.expand"), 1, 1)?;
                    h = self.g.relu6(&e);
                }
                let d = self.conv_bn(&h, &format!("{p}.depthwise"), if r == 0 { s } else { 1 }, h.c)?;
                let d = self.g.relu6(&d);
                let proj = self.conv_bn(&d, &format!("{p}.project"), 1, 1)?;
                y = if (proj.c, proj.h, proj.w) == (y.c, y.h, y.w) { self.g.add(&proj, &y) } else { proj };
                if TAPS.contains(&i) {
                    out.push(y.clone());
                }
                i += 1;
            }
        }
        let last = self.conv_bn(&y, "mobilenet.last", 1, 1)?;
        out.push(self.g.relu6(&last));
        out.try_into().map_err(|_| "MobileNetV2 has five feature taps".to_string())
    }

    /// Decoder block `i`: up-sampling, batch norm where it has one, ReLU.
    fn up_block(&mut self, x: &Value, i: usize, decoder: Decoder) -> Result<Value, String> {
        let p = format!("decoder.{i}");
        let bn = (decoder != Decoder::Plain).then(|| format!("{p}.bn"));
        let y = if self.t.0.contains_key(&format!("{p}.conv.weight")) {
            let (w, b) = self.t.folded(&format!("{p}.conv"), bn.as_deref(), 0)?;
            let up = self.g.upsample2(x);
            self.g.conv(&up, &w, &b, Geometry { k: 3, stride: 1, pad: 1, groups: 1 })
        } else {
            let (w, b) = self.t.folded(&format!("{p}.up"), bn.as_deref(), 1)?;
            let k = w.dims[2];
            // Blocks 0–4 are ×2 (3×3 with output padding 1, or the plain layout's 4×4); the
            // batch-norm layout's block 5 is ×1 at full size.
            let stride = if i < 5 { 2 } else { 1 };
            let out_pad = if k == 3 { stride - 1 } else { 0 };
            self.g.conv_transpose(x, &w, &b, Geometry { k, stride, pad: 1, groups: 1 }, out_pad)
        };
        Ok(self.g.relu(&y))
    }
}

/// The ONNX model of the network `arch` with `tensors`, for `width`×`height` inputs
/// (normalised as [`crate::fcn::images_to_tensor`] does), with `metadata` entries.
pub fn onnx(
    arch: Architecture,
    tensors: &Tensors,
    width: usize,
    height: usize,
    metadata: &[(&str, String)],
) -> Result<Vec<u8>, String> {
    if width == 0 || height == 0 {
        return Err(format!("cannot export for a {width}×{height} input"));
    }
    let mut e = Emit { g: Graph::default(), t: tensors };
    let input = Graph::input("image", 3, height, width);
    let pad = arch.decoder != Decoder::Plain;
    let (ph, pw) =
        if pad { (height.div_ceil(STRIDE) * STRIDE, width.div_ceil(STRIDE) * STRIDE) } else { (height, width) };
    let x = if (ph, pw) != (height, width) { e.g.pad_edge(&input, ph - height, pw - width) } else { input.clone() };
    let [s2, s4, s8, s16, s32] = match arch.encoder.blocks() {
        Some(blocks) => e.resnet(&x, blocks)?,
        None => e.mobilenet(&x)?,
    };
    let skips = [s16, s8, s4, s2];
    let mut y = s32;
    let layers = if pad { 6 } else { 5 };
    for i in 0..layers {
        y = e.up_block(&y, i, arch.decoder)?;
        y = match skips.get(i) {
            Some(skip) => {
                let c = e.g.crop(&y, skip.h, skip.w);
                e.g.add(&c, skip)
            }
            None => e.g.crop(&y, ph, pw),
        };
    }
    let (w, b) = tensors.folded("head", None, 0)?;
    if w.dims[0] != arch.dim {
        return Err(format!("the checkpoint's head has {} channels, not {}", w.dims[0], arch.dim));
    }
    let k = w.dims[2];
    let head = e.g.conv(&y, &w, &b, Geometry { k, stride: 1, pad: k / 2, groups: 1 });
    let head = e.g.crop(&head, height, width);
    let norm = e.g.l2_normalize(&head);
    let out = e.g.output(&norm, "descriptors");
    Ok(e.g.model(&input, &out, metadata))
}

/// The architecture a checkpoint's tensor names and shapes show (for files without a
/// record), or why they are not a descriptor network's.
pub fn infer(tensors: &Tensors) -> Result<Architecture, String> {
    let has = |n: &str| tensors.0.contains_key(n);
    let encoder = if has("mobilenet.stem.conv.weight") {
        Encoder::Mobilenetv2
    } else if has("resnet.stages.2.5.a.conv.weight") {
        Encoder::Resnet34
    } else if has("resnet.stem.conv.weight") {
        Encoder::Resnet18
    } else {
        return Err("it holds no descry descriptor network (no `resnet.` or `mobilenet.` encoder tensors)".into());
    };
    let decoder = match tensors.0.get("decoder.0.up.weight") {
        _ if has("decoder.0.conv.weight") => Decoder::Resize,
        Some(w) if w.dims.get(2) == Some(&4) => Decoder::Plain,
        Some(_) => Decoder::Batchnorm,
        None => return Err("it holds an encoder but no descriptor decoder (`decoder.0`)".into()),
    };
    let dim = tensors.get("head.weight")?.dims[0];
    Ok(Architecture { encoder, decoder, dim })
}
