//! `train.flownet`: trains the FlowNetC-style network on frame pairs with exact flow (any
//! number of rendered videos, list ports), with flips and brightness changes; writes the
//! checkpoint `flow.flownet` loads, the loss log, and the held-out endpoint error before and
//! after training.

use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use descry_graph::{op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue};
use image::GrayImage;

use crate::learn::adam::{Decay, FusedAdam};
use crate::learn::flownet::{grays_to_tensor, multiscale_epe, FlowNet};
use crate::rng::Rng;
use crate::train::fit::Schedule;
use crate::types::{FlowField, FlowSeq, FrameSeq, MaskSeq};
use crate::weights::NetWeights;

op_params! {
    /// Params of `train.flownet`.
    pub struct TrainFlowNetParams {
        /// Passes over all training pairs.
        epochs: usize = 10,
        /// Pairs per optimiser step.
        batch: usize = 4,
        /// Adam learning rate.
        lr: f64 = 1.0e-3,
        /// Learning-rate schedule: constant or cosine (decay to 0 over all steps).
        schedule: Schedule = Schedule::Cosine,
        /// Probability of flipping a pair horizontally (images, flow and validity together).
        flip: f32 = 0.5,
        /// Random brightness change per pair, gains from [1 − x, 1 + x] (the same for both frames, plus a fifth of it independently).
        photometric: f32 = 0.2,
        /// Loss weight of valid background pixels relative to the object's (the object's flow is what the descriptor pipeline samples).
        background_weight: f32 = 0.1,
    }
}

/// Trains the flow network.
pub struct TrainFlowNet;

/// One training pair: grey A, grey B, the flow A → B, where it is valid, and A's object.
struct Pair {
    a: GrayImage,
    b: GrayImage,
    flow: FlowField,
    valid: GrayImage,
    object: GrayImage,
}

/// The sequences of one input group (training, or test), in wiring order.
struct Videos<'a> {
    frames: Vec<&'a FrameSeq>,
    flows: Vec<&'a FlowSeq>,
    valids: Vec<&'a MaskSeq>,
    masks: Vec<&'a MaskSeq>,
}

fn pairs(v: &Videos<'_>, port: &str) -> Result<Vec<Pair>, OpError> {
    let n = v.frames.len();
    if v.flows.len() != n || v.valids.len() != n || v.masks.len() != n {
        return Err(OpError::with_help(
            format!(
                "{n} frame, {} flow, {} validity and {} mask sequences on `{port}`",
                v.flows.len(),
                v.valids.len(),
                v.masks.len()
            ),
            "wire one flow, valid and masks output per frames output, in the same order (source.render gives all four)",
        ));
    }
    let mut out = Vec::new();
    for (k, (((f, fl), va), m)) in v.frames.iter().zip(&v.flows).zip(&v.valids).zip(&v.masks).enumerate() {
        let find = |index: usize| {
            f.frames.iter().find(|fr| fr.index == index).ok_or_else(|| {
                OpError::failed(format!("sequence {k}: the flow names frame {index}, which the frames lack"))
            })
        };
        for (i, field) in fl.fields.iter().enumerate() {
            let (a, b) = (find(fl.from[i])?, find(fl.to[i])?);
            if (field.width, field.height) != a.image.dimensions()
                || va.masks.get(i).map(|m| m.dimensions()) != Some(a.image.dimensions())
            {
                return Err(OpError::failed(format!(
                    "sequence {k}: pair {i}'s flow or validity differs in size from its frames"
                )));
            }
            let object = m.mask_of(a.index).cloned();
            let Some(object) = object.filter(|o| o.dimensions() == a.image.dimensions()) else {
                return Err(OpError::failed(format!("sequence {k}: frame {} has no object mask of its size", a.index)));
            };
            out.push(Pair {
                a: crate::cv::gray(&a.image)?,
                b: crate::cv::gray(&b.image)?,
                flow: field.as_ref().clone(),
                valid: va.masks[i].as_ref().clone(),
                object,
            });
        }
    }
    Ok(out)
}

/// A pair flipped horizontally (dx negated) and/or with changed brightness.
fn augment(p: &Pair, params: &TrainFlowNetParams, rng: &mut Rng) -> Pair {
    let (mut a, mut b, mut flow) = (p.a.clone(), p.b.clone(), p.flow.clone());
    let (mut valid, mut object) = (p.valid.clone(), p.object.clone());
    if rng.unit() < params.flip {
        a = image::imageops::flip_horizontal(&a);
        b = image::imageops::flip_horizontal(&b);
        valid = image::imageops::flip_horizontal(&valid);
        object = image::imageops::flip_horizontal(&object);
        let w = flow.width as usize;
        for row in flow.data.chunks_mut(2 * w) {
            let flipped: Vec<f32> = row.chunks(2).rev().flat_map(|v| [-v[0], v[1]]).collect();
            row.copy_from_slice(&flipped);
        }
    }
    if params.photometric > 0.0 {
        let x = params.photometric;
        let gain = 1.0 + x * (2.0 * rng.unit() - 1.0);
        let (ga, gb) = (gain + 0.2 * x * (2.0 * rng.unit() - 1.0), gain + 0.2 * x * (2.0 * rng.unit() - 1.0));
        for (img, g) in [(&mut a, ga), (&mut b, gb)] {
            for px in img.pixels_mut() {
                px.0[0] = (f32::from(px.0[0]) * g).clamp(0.0, 255.0) as u8;
            }
        }
    }
    Pair { a, b, flow, valid, object }
}

/// The batch as tensors: A, B, flow `[N, 2, H, W]`, and per-pixel loss weights `[N, 1, H,
/// W]`: 0 where the flow is invalid, else 1 on the object and `background` elsewhere.
fn tensors(batch: &[Pair], background: f32, device: &Device) -> [Tensor<4>; 4] {
    let (w, h) = batch[0].a.dimensions();
    let (w, h) = (w as usize, h as usize);
    let a = grays_to_tensor(&batch.iter().map(|p| p.a.as_raw().as_slice()).collect::<Vec<_>>(), w, h, device);
    let b = grays_to_tensor(&batch.iter().map(|p| p.b.as_raw().as_slice()).collect::<Vec<_>>(), w, h, device);
    let mut flow: Vec<f32> = Vec::with_capacity(batch.len() * 2 * w * h);
    for p in batch {
        flow.extend(p.flow.data.iter().step_by(2).copied());
        flow.extend(p.flow.data.iter().skip(1).step_by(2).copied());
    }
    let weight: Vec<f32> = batch
        .iter()
        .flat_map(|p| {
            p.valid.pixels().zip(p.object.pixels()).map(|(v, o)| match (v.0[0] > 127, o.0[0] > 127) {
                (false, _) => 0.0,
                (true, true) => 1.0,
                (true, false) => background,
            })
        })
        .collect();
    let n = batch.len();
    [
        a,
        b,
        Tensor::<1>::from_floats(flow.as_slice(), device).reshape([n, 2, h, w]),
        Tensor::<1>::from_floats(weight.as_slice(), device).reshape([n, 1, h, w]),
    ]
}

/// Endpoint error (px) of the network on the valid object pixels of each pair of `set`,
/// averaged over the pairs that have such pixels (as `eval.flow` averages).
fn mean_epe(net: &FlowNet, set: &[Pair], device: &Device) -> f64 {
    let (mut total, mut n) = (0.0, 0usize);
    for pair in set {
        let [a, b, flow, valid] = tensors(std::slice::from_ref(pair), 0.0, device);
        if valid.clone().sum().into_scalar::<f32>() > 0.0 {
            total += f64::from(multiscale_epe(&net.forward(a, b), flow, valid).1.into_scalar::<f32>());
            n += 1;
        }
    }
    total / n.max(1) as f64
}

impl TypedOperator for TrainFlowNet {
    type Params = TrainFlowNetParams;
    const NAME: &'static str = "train.flownet";
    // 2: convolutions through learn::conv; 3: batch norms through learn::norm and gemm's
    // AVX-512 kernels (different summation orders).
    const VERSION: u32 = 3;
    const DOC: &'static str =
        "Trains the FlowNetC-style network of `flow.flownet` on frame pairs with exact flow — any \
        number of videos, e.g. several rendered objects, backgrounds and motions — with the multi-scale endpoint-error \
        loss over valid pixels (the object weighted above the background), Adam (cosine schedule by default), random \
        flips and brightness changes. Outputs the network as `weights` (wire it to `flow.flownet`'s `weights` input) \
        and writes flownet.safetensors (atomically; for `flow.flownet`'s `weights` param in other graphs), loss.csv, \
        and epe.json with the held-out endpoint error on the object before and after training when the test inputs \
        are wired. A non-finite loss stops training with the epoch and step named.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::many("frames", FrameSeq::TYPE, "training videos: [a.frames, b.frames, …]"),
            PortSpec::many("flow", FlowSeq::TYPE, "their exact flow, in the same order: [a.flow, b.flow, …]"),
            PortSpec::many(
                "valid",
                MaskSeq::TYPE,
                "where that flow is valid, in the same order: [a.valid, b.valid, …]",
            ),
            PortSpec::many("masks", MaskSeq::TYPE, "the object masks, in the same order: [a.masks, b.masks, …]"),
            PortSpec::optional("test_frames", FrameSeq::TYPE, "a held-out video for the endpoint-error report"),
            PortSpec::optional("test_flow", FlowSeq::TYPE, "its exact flow"),
            PortSpec::optional("test_valid", MaskSeq::TYPE, "where that flow is valid"),
            PortSpec::optional("test_masks", MaskSeq::TYPE, "its object masks (the error is measured on the object)"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional(
            "weights",
            NetWeights::TYPE,
            "the trained network (also written as flownet.safetensors)",
        )]
    }

    fn check(p: &TrainFlowNetParams) -> Vec<ParamIssue> {
        let mut issues = super::check_basics(p.epochs, p.batch, p.lr, p.flip, "pair");
        if !(0.0..=1.0).contains(&p.background_weight) {
            issues.push(ParamIssue::at("background_weight", "a weight from 0 to 1"));
        }
        if !(0.0..0.8).contains(&p.photometric) {
            issues.push(ParamIssue::at("photometric", "a gain range from 0 up to 0.8"));
        }
        issues
    }

    fn uses_seed(_: &TrainFlowNetParams) -> bool {
        // Initialisation and shuffle.
        true
    }

    fn run(p: &TrainFlowNetParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let train = pairs(
            &Videos {
                frames: inputs.all::<FrameSeq>("frames")?,
                flows: inputs.all::<FlowSeq>("flow")?,
                valids: inputs.all::<MaskSeq>("valid")?,
                masks: inputs.all::<MaskSeq>("masks")?,
            },
            "frames/flow/valid/masks",
        )?;
        let test = match (
            inputs.optional::<FrameSeq>("test_frames")?,
            inputs.optional::<FlowSeq>("test_flow")?,
            inputs.optional::<MaskSeq>("test_valid")?,
            inputs.optional::<MaskSeq>("test_masks")?,
        ) {
            (Some(f), Some(fl), Some(v), Some(m)) => {
                Some(pairs(&Videos { frames: vec![f], flows: vec![fl], valids: vec![v], masks: vec![m] }, "test_*")?)
            }
            (None, None, None, None) => None,
            _ => {
                return Err(OpError::failed(
                    "wire all of `test_frames`, `test_flow`, `test_valid` and `test_masks`, or none",
                ))
            }
        };
        let Some(first) = train.first() else { return Err(OpError::failed("no training pairs")) };
        let size = first.a.dimensions();
        if train.iter().any(|q| q.a.dimensions() != size) {
            return Err(OpError::with_help(
                "training videos differ in frame size",
                "render or resize every training video to one size (frames.resize)",
            ));
        }
        let flex = Device::flex();
        let net = FlowNet::seeded(&flex, ctx.seed());
        let before = test.as_ref().map(|t| mean_epe(&net, t, &flex));
        let device = flex.clone().autodiff();
        let mut net = net.fork(&device).train();
        let mut optimizer = ModuleOptimizer::from(FusedAdam::new(Decay::None));
        let mut rng = Rng::new(ctx.seed());
        let total = train.len().div_ceil(p.batch) * p.epochs;
        let bar = ctx.progress(total, "training the flow network");
        let mut csv = String::from("epoch,step,loss,epe\n");
        let mut step = 0usize;
        for epoch in 0..p.epochs {
            let mut order: Vec<usize> = (0..train.len()).collect();
            rng.shuffle(&mut order);
            for batch in order.chunks(p.batch) {
                ctx.check_cancelled()?;
                let items: Vec<Pair> = batch.iter().map(|&i| augment(&train[i], p, &mut rng)).collect();
                let [a, b, flow, weight] = tensors(&items, p.background_weight, &device);
                let (loss, epe) = multiscale_epe(&net.forward(a, b), flow, weight);
                let (value, epe) = (loss.clone().into_scalar::<f32>(), epe.into_scalar::<f32>());
                if !value.is_finite() {
                    return Err(OpError::with_help(
                        format!("the flow loss is {value} at epoch {epoch}, step {step}"),
                        "lower `lr`, or check the ground-truth flow",
                    ));
                }
                let lr = p.schedule.rate(p.lr, step, total);
                let grads = GradientsParams::from_grads(loss.backward(), &net);
                net = optimizer.step(lr, net, grads);
                csv.push_str(&format!("{epoch},{step},{value:.6},{epe:.6}\n"));
                step += 1;
                bar.set_message(format!("epoch {epoch} EPE {epe:.3} px"));
                bar.inc(1);
            }
        }
        bar.finish_and_clear();
        let trained = net.valid();
        let report = match (&test, before) {
            (Some(t), Some(before)) => {
                let after = mean_epe(&trained, t, &flex);
                tracing::info!(
                    untrained = format_args!("{before:.3}"),
                    trained = format_args!("{after:.3}"),
                    "held-out endpoint error (px)"
                );
                Some((
                    "epe.json",
                    serde_json::json!({"untrained_epe": before, "trained_epe": after, "test_pairs": t.len()}),
                ))
            }
            _ => None,
        };
        super::finish(ctx, &trained, &csv, report, "flownet.safetensors", "flownet")
    }
}
