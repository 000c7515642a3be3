//! `model.describe`: descriptor images of frames under a model.

use std::sync::Arc;
use std::time::{Duration, Instant};

use descry_graph::seed::{fnv1a, mix};
use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use super::resume::Partial;
use crate::learn::model::Flips;
use crate::model::value::ModelValue;
use crate::types::{DescriptorMap, DescriptorSeq, Frame, FrameSeq, Precision};
use burn::prelude::Device;

op_params! {
    /// Params of `model.describe`.
    pub struct DescribeParams {
        /// Frames per forward pass: memory against speed; on `flex` the descriptors are the same to the
        /// bit for any batch.
        batch: usize = 4,
        /// Backend: flex (built in), tch (libtorch, cargo feature `tch`) or cuda (burn's CUDA backend, cargo feature `cuda`); `descry run --backend` sets it.
        backend: crate::learn::backend::Backend = crate::learn::backend::Backend::Flex,
        /// How the descriptor images are stored: f32, or f16 (half the memory; distances change
        /// in about the fourth significant digit). 640×480×16 takes 19.7 MB a frame as f32.
        precision: Precision = Precision::F32,
        /// Test-time flip averaging: none (one pass, the paper's), horizontal, vertical, or
        /// both (four passes). Each extra pass costs one more forward pass per frame.
        flips: Flips = Flips::None,
        /// Test-time scale: each frame is described resized by this factor (0.25–4; bilinear)
        /// and its descriptor image resized back to the frame's size and renormalised. 1 (the
        /// paper's) describes the frame as it is. Several describe nodes at different scales,
        /// joined by `model.ensemble`, make a multi-scale description.
        scale: f32 = 1.0,
    }
}

/// Applies a descriptor network to frames.
pub struct ModelDescribe;

impl TypedOperator for ModelDescribe {
    type Params = DescribeParams;
    const NAME: &'static str = "model.describe";
    // 2: convolutions through learn::conv; 3: gemm's AVX-512 kernels (different summation
    // orders). Adding `scale` kept 3: at its default the output is the same to the bit.
    const VERSION: u32 = 3;
    // Images saved for `--resume` of this run (removed once the node is done).
    const CACHE_EXCLUDES: &'static [&'static str] = &["resume"];
    const DOC: &'static str = "Runs a descriptor network (inference mode: batch norm uses its running statistics) on \
        every frame, `batch` frames per forward pass, giving one H×W×D descriptor image per frame, stored as \
        float32 or (`precision: f16`) float16. `flips` averages the descriptors of flipped copies of each frame \
        (flipped back) and renormalises them: test-time augmentation, 2 or 4 forward passes a frame. `scale` \
        describes each frame resized by that factor, the descriptor image resized back to the frame's size. \
        A long description saves the images done so far in resume/ every two minutes and when interrupted \
        (Ctrl-C); `descry run --resume RUN_DIR` goes on from them with the same images as an uninterrupted run.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("model", ModelValue::TYPE, "the network (from model.fcn or train)"),
            PortSpec::new("frames", FrameSeq::TYPE, "the frames to describe"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("descriptors", DescriptorSeq::TYPE, "one descriptor image per frame")]
    }

    fn check(p: &DescribeParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.batch == 0 {
            issues.push(ParamIssue::at("batch", "`batch` must be at least 1"));
        }
        if !(0.25..=4.0).contains(&p.scale) {
            issues.push(ParamIssue::at(
                "scale",
                format!("`scale` must lie in 0.25–4 (1 describes the frames as they are), got {}", p.scale),
            ));
        }
        if let Err(e) = p.backend.device() {
            issues.push(ParamIssue::at("backend", e));
        }
        issues
    }

    fn run(p: &DescribeParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let model = inputs.get::<ModelValue>("model")?;
        let frames = inputs.get::<FrameSeq>("frames")?;
        let device = p.backend.device().map_err(OpError::failed)?;
        let indices: Vec<usize> = frames.frames.iter().map(|f| f.index).collect();
        let dir = ctx.artifact_path().join("resume");
        let print = || fingerprint(p, model, &frames.frames);
        let (mut partial, done) = Partial::open(dir, print, &indices, ctx.resuming()).map_err(OpError::failed)?;
        if !done.is_empty() {
            tracing::info!(frames = done.len(), of = frames.len(), "resuming from saved descriptor images");
        }
        let bar = ctx.progress(frames.len(), "describing");
        bar.set_position(done.len() as u64);
        let stop = || ctx.check_cancelled().is_err();
        let maps =
            describe_frames(model, &frames.frames, p, &device, (&mut partial, done), SAVE_EVERY, stop, |n| bar.inc(n))?;
        bar.finish_and_clear();
        partial.finish().map_err(OpError::failed)?;
        Ok(Outputs::new().with("descriptors", Value::new(DescriptorSeq { indices, maps })))
    }
}

/// How often a description saves the images done so far (and always when interrupted), so
/// that a killed run loses at most this much of it.
const SAVE_EVERY: Duration = Duration::from_secs(120);

/// What saved images belong to: the operator's version, the network, the params and the frames
/// (their indices, sizes and pixels).
fn fingerprint(p: &DescribeParams, model: &ModelValue, frames: &[Frame]) -> Result<String, String> {
    let weights = model.weights_hash()?;
    let pixels = frames.iter().fold(0u64, |h, f| mix(h ^ fnv1a(f.image.as_raw())));
    let sizes: Vec<String> =
        frames.iter().map(|f| format!("{}:{}x{}", f.index, f.image.width(), f.image.height())).collect();
    Ok(format!(
        "{} v{}\n{} trained {} steps, weights {weights:016x}\nparams {}\nframes {}\npixels {pixels:016x}\n",
        ModelDescribe::NAME,
        ModelDescribe::VERSION,
        model.arch.describe(),
        model.steps,
        serde_json::to_string(p).unwrap_or_default(),
        sizes.join(" "),
    ))
}

/// Describes `frames` after the first `done.len()`, whose images `done` holds (saved by
/// `partial`, with which the new ones are saved every `save_every` and when `stop` says so:
/// then the node is cancelled). `advance` counts frames done.
#[allow(clippy::too_many_arguments)]
fn describe_frames(
    model: &ModelValue,
    frames: &[Frame],
    p: &DescribeParams,
    device: &Device,
    (partial, done): (&mut Partial<'_>, Vec<Arc<DescriptorMap>>),
    save_every: Duration,
    stop: impl Fn() -> bool,
    advance: impl Fn(u64),
) -> Result<Vec<Arc<DescriptorMap>>, OpError> {
    let mut maps = done;
    maps.reserve(frames.len().saturating_sub(maps.len()));
    let mut saved_at = Instant::now();
    for chunk in frames[maps.len().min(frames.len())..].chunks(p.batch) {
        if stop() {
            partial.save(&maps).map_err(OpError::failed)?;
            tracing::info!(
                described = maps.len(),
                of = frames.len(),
                "interrupted; descriptor images saved to resume from"
            );
            return Err(OpError::Cancelled);
        }
        let images: Vec<&image::RgbImage> = chunk.iter().map(|f| f.image.as_ref()).collect();
        let described =
            model.describe_images(&images, p.batch, device, p.flips, p.scale, p.precision).map_err(OpError::failed)?;
        for (map, frame) in described.iter().zip(chunk) {
            check_finite(map, frame.index, &format!("{}, {} training steps", model.arch.describe(), model.steps))?;
        }
        maps.extend(described.into_iter().map(Arc::new));
        advance(chunk.len() as u64);
        if saved_at.elapsed() >= save_every && maps.len() < frames.len() {
            partial.save(&maps).map_err(OpError::failed)?;
            saved_at = Instant::now();
        }
    }
    Ok(maps)
}

/// Refuses a descriptor image with a NaN or infinite value: the network's weights hold one
/// (a training that diverged, or a damaged checkpoint), and every figure made from such
/// descriptors would be garbage.
fn check_finite(map: &DescriptorMap, index: usize, network: &str) -> Result<(), OpError> {
    const BLOCK: usize = 1 << 16;
    let n = map.values.len();
    let bad = (0..n.div_ceil(BLOCK)).any(|b| {
        let range = b * BLOCK..((b + 1) * BLOCK).min(n);
        map.values.f32s(range).iter().any(|v| !v.is_finite())
    });
    if bad {
        return Err(OpError::with_help(
            format!("the network ({network}) gives NaN or infinite descriptors for frame {index}"),
            "its weights hold NaN or infinity: the training diverged (lower `lr`) or the checkpoint is damaged",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use burn::module::Module;
    use std::cell::Cell;
    use std::sync::Mutex;

    use super::*;
    use crate::learn::fcn::{Decoder, Encoder};
    use crate::learn::model::{Architecture, DescriptorModel};

    #[test]
    fn nan_descriptors_are_refused() {
        let ok = DescriptorMap::f32(2, 1, 2, vec![0.5, 0.5, 1.0, 0.0]);
        assert!(check_finite(&ok, 3, "net").is_ok());
        let nan = DescriptorMap::f32(2, 1, 2, vec![0.5, f32::NAN, 1.0, 0.0]);
        let e = check_finite(&nan, 3, "net").unwrap_err().to_string();
        assert!(e.contains("gives NaN or infinite descriptors for frame 3"), "{e}");
    }

    #[test]
    fn an_interrupted_description_resumes_to_the_same_images() {
        let device = Device::flex();
        let arch = Architecture { encoder: Encoder::Resnet18, decoder: Decoder::Resize, dim: 4 };
        let model = ModelValue(DescriptorModel { arch, net: Mutex::new(arch.network(&device, 5).valid()), steps: 0 });
        let frames: Vec<Frame> = (0..5u32)
            .map(|k| Frame {
                index: 10 + k as usize,
                image: Arc::new(image::RgbImage::from_fn(24, 16, |x, y| {
                    image::Rgb([(x * 9 + k * 40) as u8, (y * 13) as u8, (x * y + k) as u8])
                })),
                split: None,
            })
            .collect();
        let p = DescribeParams { batch: 2, scale: 1.5, ..DescribeParams::default() };
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("resume");
        let indices: Vec<usize> = frames.iter().map(|f| f.index).collect();
        let print = fingerprint(&p, &model, &frames).unwrap();
        let run = |resuming: bool, save_every: Duration, stop_after: usize| {
            let fp = || Ok(print.clone());
            let (mut partial, done) = Partial::open(dir.clone(), fp, &indices, resuming).unwrap();
            let start = done.len();
            let batches = Cell::new(0);
            let stop = || {
                batches.set(batches.get() + 1);
                batches.get() > stop_after
            };
            let out = describe_frames(&model, &frames, &p, &device, (&mut partial, done), save_every, stop, |_| {});
            (start, out, partial)
        };

        let (_, straight, _) = run(false, Duration::MAX, usize::MAX);
        let straight = straight.unwrap();
        assert_eq!(straight.len(), 5);
        assert_ne!(straight[0], straight[1]);

        // Ctrl-C before the third batch: the first two batches are saved, then resumed.
        let (_, cut, partial) = run(false, Duration::MAX, 2);
        assert!(matches!(cut, Err(OpError::Cancelled)), "the node is cancelled");
        assert_eq!(partial.saved(), 4);
        let (start, resumed, partial) = run(true, Duration::MAX, usize::MAX);
        assert_eq!(start, 4, "the saved frames are not described again");
        assert_eq!(resumed.unwrap(), straight, "the same images, to the bit");
        partial.finish().unwrap();
        assert!(!dir.exists());

        // Saved after every batch, then stopped: the same.
        let (_, cut, partial) = run(false, Duration::ZERO, 1);
        assert!(cut.is_err());
        assert_eq!(partial.saved(), 2);
        drop(partial);
        let (start, resumed, _) = run(true, Duration::ZERO, usize::MAX);
        assert_eq!((start, resumed.unwrap()), (2, straight.clone()));

        // Other params do not take saved images.
        let other = fingerprint(&DescribeParams { scale: 2.0, ..p.clone() }, &model, &frames).unwrap();
        assert_ne!(other, print);
        // Nor does another network of the same architecture and steps.
        let twin = ModelValue(DescriptorModel { arch, net: Mutex::new(arch.network(&device, 6).valid()), steps: 0 });
        assert_ne!(fingerprint(&p, &twin, &frames).unwrap(), print);
        assert_eq!(fingerprint(&p, &model, &frames).unwrap(), print, "the fingerprint is stable");
        assert!(Partial::open(dir.clone(), move || Ok(other.clone()), &indices, true).unwrap().1.is_empty());
    }
}
