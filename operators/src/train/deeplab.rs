//! `train.deeplab`: trains the DeepLab-style segmenter on rendered frames with exact masks
//! (any number of videos, list ports), with flip and brightness/contrast augmentation;
//! writes the checkpoint `segment.deeplab` loads, the loss log, and the held-out IoU
//! before and after training.

use std::path::PathBuf;

use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use descry_graph::{op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue};
use image::{GrayImage, RgbImage};

use crate::learn::adam::{Decay, FusedAdam};
use crate::learn::deeplab::{masks_to_tensor, predict, segmentation_loss, DeepLab};
use crate::learn::fcn::{images_to_tensor, Encoder};
use crate::rng::Rng;
use crate::segment::iou;
use crate::types::{FrameSeq, MaskSeq};
use crate::weights::NetWeights;

op_params! {
    /// Params of `train.deeplab`.
    pub struct TrainDeeplabParams {
        /// Passes over all training frames.
        epochs: usize = 10,
        /// Frames per optimiser step.
        batch: usize = 4,
        /// Adam learning rate.
        lr: f64 = 1.0e-3,
        /// Probability of flipping a training frame (and its mask) horizontally.
        flip: f32 = 0.5,
        /// Random brightness and contrast change per frame: gains drawn from [1 − x, 1 + x].
        photometric: f32 = 0.3,
        /// Encoder: resnet18, resnet34 or mobilenetv2.
        encoder: Encoder = Encoder::Resnet18,
        /// ImageNet encoder weights in PyTorch layout (`.pth`/`.pt`/`.safetensors`, relative to the graph file; scripts/fetch-weights.sh fetches MobileNetV2's); without it the encoder starts from random weights.
        pretrained: Option<PathBuf> = None,
    }
}

/// Trains the segmenter.
pub struct TrainDeeplab;

/// One training example: an image and its mask, by reference.
type Example<'a> = (&'a RgbImage, &'a GrayImage);

fn examples<'a>(frames: &[&'a FrameSeq], masks: &[&'a MaskSeq], port: &str) -> Result<Vec<Example<'a>>, OpError> {
    if frames.len() != masks.len() {
        return Err(OpError::with_help(
            format!("{} frame sequences but {} mask sequences on `{port}`", frames.len(), masks.len()),
            "wire one masks output per frames output, in the same order",
        ));
    }
    let mut out = Vec::new();
    for (k, (f, m)) in frames.iter().zip(masks).enumerate() {
        for frame in &f.frames {
            let Some(mask) = m.mask_of(frame.index) else {
                return Err(OpError::failed(format!("sequence {k}: frame {} has no mask", frame.index)));
            };
            if mask.dimensions() != frame.image.dimensions() {
                return Err(OpError::failed(format!(
                    "sequence {k}: frame {} is {:?} but its mask {:?}",
                    frame.index,
                    frame.image.dimensions(),
                    mask.dimensions()
                )));
            }
            out.push((frame.image.as_ref(), mask));
        }
    }
    Ok(out)
}

/// Mean IoU of the network's masks on `set`.
fn mean_iou(net: &DeepLab, set: &[Example<'_>], device: &Device) -> Result<f64, OpError> {
    let mut total = 0.0;
    for chunk in set.chunks(4) {
        let images: Vec<&RgbImage> = chunk.iter().map(|e| e.0).collect();
        let masks = predict(net, &images, 0.5, device).map_err(OpError::failed)?;
        total += masks.iter().zip(chunk).map(|(m, e)| iou(m, e.1)).sum::<f64>();
    }
    Ok(total / set.len().max(1) as f64)
}

/// A flipped and/or photometrically changed copy of an example.
fn augment(e: Example<'_>, p: &TrainDeeplabParams, rng: &mut Rng) -> (RgbImage, GrayImage) {
    let (mut img, mut mask) = (e.0.clone(), e.1.clone());
    if rng.unit() < p.flip {
        img = image::imageops::flip_horizontal(&img);
        mask = image::imageops::flip_horizontal(&mask);
    }
    if p.photometric > 0.0 {
        let gain = 1.0 + p.photometric * (2.0 * rng.unit() - 1.0);
        let contrast = 1.0 + p.photometric * (2.0 * rng.unit() - 1.0);
        for px in img.pixels_mut() {
            for c in &mut px.0 {
                let v = (f32::from(*c) - 128.0) * contrast + 128.0;
                *c = (v * gain).clamp(0.0, 255.0) as u8;
            }
        }
    }
    (img, mask)
}

impl TypedOperator for TrainDeeplab {
    type Params = TrainDeeplabParams;
    const NAME: &'static str = "train.deeplab";
    // 2: convolutions through learn::conv; 3: batch norms through learn::norm and gemm's
    // AVX-512 kernels (different summation orders).
    const VERSION: u32 = 3;
    const DOC: &'static str = "Trains a DeepLab-v3+-style segmenter of the dominant object (see `segment.deeplab`) \
        on frames with exact masks — any number of videos, e.g. several rendered objects and backgrounds — with \
        binary cross-entropy + soft Dice, Adam, and random flips and brightness/contrast changes; the encoder \
        (ResNet-18/34, MobileNetV2) may start from ImageNet weights in PyTorch layout (`pretrained`). Writes \
        segmenter.safetensors (atomically) and outputs the network as `weights` (for `segment.deeplab`), loss.csv, and iou.json with the \
        held-out mean IoU before and after training when `test_frames`/`test_masks` are wired. A non-finite loss \
        stops training with the epoch and step named.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::many("frames", FrameSeq::TYPE, "training videos: [a.frames, b.frames, …]"),
            PortSpec::many("masks", MaskSeq::TYPE, "their exact masks, in the same order: [a.masks, b.masks, …]"),
            PortSpec::optional("test_frames", FrameSeq::TYPE, "a held-out video for the IoU report"),
            PortSpec::optional("test_masks", MaskSeq::TYPE, "its exact masks"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional(
            "weights",
            NetWeights::TYPE,
            "the trained network (also written as segmenter.safetensors)",
        )]
    }

    fn input_paths(p: &TrainDeeplabParams) -> Vec<(&'static str, std::path::PathBuf)> {
        p.pretrained.iter().map(|w| ("pretrained", w.clone())).collect()
    }

    fn check(p: &TrainDeeplabParams) -> Vec<ParamIssue> {
        let mut issues = super::check_basics(p.epochs, p.batch, p.lr, p.flip, "frame");
        if !(0.0..1.0).contains(&p.photometric) {
            issues.push(ParamIssue::at("photometric", "a gain range from 0 up to (not including) 1"));
        }
        issues
    }

    fn uses_seed(_: &TrainDeeplabParams) -> bool {
        // Initialisation and shuffle.
        true
    }

    fn run(p: &TrainDeeplabParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let train = examples(&inputs.all::<FrameSeq>("frames")?, &inputs.all::<MaskSeq>("masks")?, "frames/masks")?;
        let test = match (inputs.optional::<FrameSeq>("test_frames")?, inputs.optional::<MaskSeq>("test_masks")?) {
            (Some(f), Some(m)) => Some(examples(&[f], &[m], "test_frames/test_masks")?),
            (None, None) => None,
            _ => return Err(OpError::failed("wire both `test_frames` and `test_masks`, or neither")),
        };
        let Some(first) = train.first() else { return Err(OpError::failed("no training frames")) };
        let size = first.0.dimensions();
        if let Some(e) = train.iter().find(|e| e.0.dimensions() != size) {
            return Err(OpError::with_help(
                format!("training frames differ in size: {:?} and {:?}", size, e.0.dimensions()),
                "render or resize every training video to one size (frames.resize)",
            ));
        }
        let flex = Device::flex();
        let mut net = DeepLab::seeded(p.encoder, &flex, ctx.seed());
        match &p.pretrained {
            Some(w) => {
                let path = ctx.resolve_path(w);
                let imported = crate::learn::pretrained::load_encoder(&mut net, p.encoder, &path).map_err(|e| {
                    OpError::with_help(e, "give encoder weights of the same `encoder` in PyTorch layout (scripts/fetch-weights.sh fetches MobileNetV2's)")
                })?;
                tracing::info!(weights = %path.display(), tensors = imported.tensors, "pretrained encoder loaded; ASPP and decoder randomly initialised");
            }
            None => {
                tracing::info!(encoder = p.encoder.name(), "segmenter randomly initialised (no pretrained weights)")
            }
        }
        let before = match &test {
            Some(t) => Some(mean_iou(&net, t, &flex)?),
            None => None,
        };
        let device = flex.clone().autodiff();
        let mut net = net.fork(&device).train();
        let mut optimizer = ModuleOptimizer::from(FusedAdam::new(Decay::None));
        let mut rng = Rng::new(ctx.seed());
        let steps = train.len().div_ceil(p.batch) * p.epochs;
        let bar = ctx.progress(steps, "training the segmenter");
        let mut csv = String::from("epoch,step,loss\n");
        let mut step = 0usize;
        for epoch in 0..p.epochs {
            let mut order: Vec<usize> = (0..train.len()).collect();
            rng.shuffle(&mut order);
            for batch in order.chunks(p.batch) {
                ctx.check_cancelled()?;
                let pairs: Vec<(RgbImage, GrayImage)> = batch.iter().map(|&i| augment(train[i], p, &mut rng)).collect();
                let images = images_to_tensor(&pairs.iter().map(|e| &e.0).collect::<Vec<_>>(), &device);
                let target = masks_to_tensor(&pairs.iter().map(|e| &e.1).collect::<Vec<_>>(), &device);
                let loss = segmentation_loss(net.forward(images), target);
                let value = loss.clone().into_scalar::<f32>();
                if !value.is_finite() {
                    return Err(OpError::with_help(
                        format!("the segmentation loss is {value} at epoch {epoch}, step {step}"),
                        "lower `lr`, or check the masks (all-empty or all-full masks give no signal)",
                    ));
                }
                let grads = GradientsParams::from_grads(loss.backward(), &net);
                net = optimizer.step(p.lr, net, grads);
                csv.push_str(&format!("{epoch},{step},{value:.6}\n"));
                step += 1;
                bar.set_message(format!("epoch {epoch} loss {value:.4}"));
                bar.inc(1);
            }
        }
        bar.finish_and_clear();
        let trained = net.valid();
        let report = match (&test, before) {
            (Some(t), Some(before)) => {
                let after = mean_iou(&trained, t, &flex)?;
                tracing::info!(
                    untrained = format_args!("{before:.4}"),
                    trained = format_args!("{after:.4}"),
                    "held-out mean IoU"
                );
                Some((
                    "iou.json",
                    serde_json::json!({"untrained_mean_iou": before, "trained_mean_iou": after, "test_frames": t.len()}),
                ))
            }
            _ => None,
        };
        super::finish(ctx, &trained, &csv, report, "segmenter.safetensors", "deeplab")
    }
}
