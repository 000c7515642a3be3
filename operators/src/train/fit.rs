//! `train.fit`: minimises a loss over sampled frame pairs with Adam or AdamW on burn
//! (backend `flex` with autodiff), batch by batch, epoch by epoch, with a NaN guard and a
//! loss log.

use std::sync::Mutex;

use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use descry_graph::rundir::write_atomic;
use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};
use serde::{Deserialize, Serialize};

use super::heldout::Heldout;
use super::indices::sample_indices;
use super::state::{self, Progress};
use crate::learn::adam::{Decay, FusedAdam};
use crate::learn::backend::Backend;
use crate::learn::fcn::{images_to_tensor, Decoder, Fcn};
use crate::learn::loss::SampleIndices;
use crate::learn::model::{Architecture, DescriptorModel};
use crate::loss::contrastive::LossValue;
use crate::model::value::ModelValue;
use crate::rng::Rng;
use crate::types::{FrameSeq, MaskSeq, MatchSet, PairSamples, SampleSet};

/// Optimiser.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OptimizerKind {
    /// Adam.
    #[default]
    Adam,
    /// Adam with decoupled weight decay.
    Adamw,
}

/// Learning-rate schedule.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Schedule {
    /// The same rate throughout.
    #[default]
    Constant,
    /// Cosine decay from `lr` to 0 over all steps.
    Cosine,
}

impl Schedule {
    /// The learning rate at `step` of `total` steps, starting from `lr`.
    pub fn rate(self, lr: f64, step: usize, total: usize) -> f64 {
        match self {
            Schedule::Constant => lr,
            Schedule::Cosine => lr * 0.5 * (1.0 + (std::f64::consts::PI * step as f64 / total.max(1) as f64).cos()),
        }
    }
}

op_params! {
    /// Params of `train.fit`.
    pub struct TrainParams {
        /// Passes over all sampled pairs (the paper trains about 10).
        epochs: usize = 10,
        /// Frame pairs per optimiser step.
        batch: usize = 2,
        /// Learning rate.
        lr: f64 = 1e-4,
        /// Optimiser: adam or adamw.
        optimizer: OptimizerKind = OptimizerKind::Adam,
        /// Weight decay (AdamW's decoupled decay, or Adam's L2 penalty).
        weight_decay: f64 = 0.0,
        /// Learning-rate schedule: constant or cosine.
        schedule: Schedule = Schedule::Constant,
        /// Clip the gradient norm to this value.
        grad_clip: Option<f32> = None,
        /// Backend: flex (built in), tch (libtorch, cargo feature `tch`) or cuda (burn's CUDA backend, cargo feature `cuda`); `descry run --backend` sets it.
        backend: Backend = Backend::Flex,
        /// Keep only the newest this many epoch checkpoints (older ones are deleted after the
        /// newer is written); `null` keeps every one. A ResNet-34 checkpoint is about 88 MB.
        keep_checkpoints: Option<usize> = Some(1),
    }
}

/// The optimiser the params ask for (Adam/AdamW with the fused CPU update).
pub fn optimizer(p: &TrainParams) -> ModuleOptimizer {
    let wd = p.weight_decay as f32;
    let decay = match p.optimizer {
        _ if wd == 0.0 => Decay::None,
        OptimizerKind::Adam => Decay::L2(wd),
        OptimizerKind::Adamw => Decay::Decoupled(wd),
    };
    let optimizer = ModuleOptimizer::from(FusedAdam::new(decay));
    match p.grad_clip {
        Some(c) => optimizer.with_grad_clipping(burn::grad_clipping::GradientClippingConfig::Norm(c).init()),
        None => optimizer,
    }
}

/// The architecture as the resume fingerprint names it. The batch-norm decoder is written
/// as it was before the decoder became a choice, so training states saved then still resume.
fn arch_fingerprint(arch: &Architecture) -> String {
    match arch.decoder {
        Decoder::Batchnorm => format!("Architecture {{ encoder: {:?}, dim: {} }}", arch.encoder, arch.dim),
        Decoder::Resize | Decoder::Plain => format!("{arch:?}"),
    }
}

/// What a training state is for beyond the params: the network and the data's shape.
struct Data {
    arch: Architecture,
    /// Usable frame pairs (of the first draw).
    pairs: usize,
    /// Sample draws.
    draws: usize,
    /// Image size.
    size: (u32, u32),
}

impl Data {
    /// What a training state belongs to: params, architecture, data size (saved with it).
    fn fingerprint(&self, p: &TrainParams) -> String {
        let draws = match self.draws {
            1 => String::new(),
            k => format!(" × {k} draws"),
        };
        let (w, h) = self.size;
        format!("{p:?}; {}; {} pairs{draws} of {w}×{h}", arch_fingerprint(&self.arch), self.pairs)
    }

    /// May a state saved with `saved` (its fingerprint) at `progress` continue under `p`? Yes
    /// for the same settings, and for an earlier run of them with other `epochs` or `draws`
    /// (carried by `descry run --extend`) when continuing gives what an uninterrupted run
    /// gives: a constant rate (a schedule's rates depend on the epoch count), no more epochs
    /// trained than now asked, and every trained epoch on the draw it would train on now.
    fn check_saved(&self, saved: &str, progress: &Progress, p: &TrainParams) -> Result<(), String> {
        let now = self.fingerprint(p);
        if saved == now {
            return Ok(());
        }
        let other = || format!("it was saved for other settings ({saved}), not the current ones ({now})");
        let (Some(epochs), Some(draws)) = (saved_count(saved, "epochs: ", ","), saved_draws(saved)) else {
            return Err(other());
        };
        let earlier = Data { draws, ..*self };
        if earlier.fingerprint(&TrainParams { epochs, ..p.clone() }) != saved {
            return Err(other());
        }
        if epochs != p.epochs && p.schedule != Schedule::Constant {
            return Err(format!(
                "it was saved for {epochs} epochs and this run has {}: under the {:?} schedule every step's rate depends on the number of epochs, so only a constant rate can be extended",
                p.epochs, p.schedule
            ));
        }
        let trained = progress.epoch + usize::from(progress.batch > 0);
        if trained > p.epochs {
            return Err(format!("it has trained {trained} epochs, more than the {} this run asks for", p.epochs));
        }
        if let Some(e) = (0..trained).find(|e| e % draws != e % self.draws) {
            return Err(format!(
                "its epoch {e} trained on sample draw {} of {draws} and would now train on draw {} of {}: give `sample.pairs` as many draws as before, or as many as epochs before and now",
                e % draws,
                e % self.draws,
                self.draws
            ));
        }
        Ok(())
    }
}

/// The number after `before` up to `after` in a fingerprint.
fn saved_count(fingerprint: &str, before: &str, after: &str) -> Option<usize> {
    let rest = &fingerprint[fingerprint.find(before)? + before.len()..];
    rest[..rest.find(after)?].parse().ok()
}

/// The sample draws a fingerprint names (1 when it names none).
fn saved_draws(fingerprint: &str) -> Option<usize> {
    match saved_count(fingerprint, " pairs × ", " draws of ") {
        Some(k) => Some(k),
        None => fingerprint.contains(" pairs of ").then_some(1),
    }
}

/// Writes loss.csv and its plot, loss.png (with the held-out figures after each epoch as
/// points on a second axis, when there are any).
fn write_loss_log(dir: &std::path::Path, csv: &str, heldout: Option<&Heldout>) -> Result<(), OpError> {
    let path = dir.join("loss.csv");
    write_atomic(&path, csv.as_bytes()).map_err(|e| OpError::io("write", &path, e))?;
    let mut total = Vec::new();
    let mut matches = Vec::new();
    let mut non_matches = Vec::new();
    let mut softmax = Vec::new();
    for line in csv.lines().skip(1) {
        let f: Vec<f64> = line.split(',').skip(1).filter_map(|v| v.parse().ok()).collect();
        if let [step, _, l, m, n, ref rest @ ..] = f[..] {
            total.push((step, l));
            matches.push((step, m));
            non_matches.push((step, n));
            if let [s] = rest {
                softmax.push((step, *s));
            }
        }
    }
    let mut series = vec![
        crate::plot::Series { name: "total".into(), points: total },
        crate::plot::Series { name: "matches".into(), points: matches },
        crate::plot::Series { name: "non-matches".into(), points: non_matches },
    ];
    if !softmax.is_empty() {
        series.push(crate::plot::Series { name: "softmax (unweighted)".into(), points: softmax });
    }
    let chart = crate::plot::LineChart {
        title: "training loss".into(),
        x_label: "step".into(),
        y_label: "loss".into(),
        series,
        right: heldout.map(|h| crate::plot::RightAxis {
            y_label: "held-out: percentile (%) / median error (px)".into(),
            series: h
                .series()
                .into_iter()
                .map(|s| crate::plot::Series { name: format!("held-out {}", s.name), ..s })
                .collect(),
        }),
    };
    chart.write_png(&dir.join("loss.png"), 800, 480).map_err(OpError::failed)
}

/// Trains a descriptor network.
pub struct Train;

impl TypedOperator for Train {
    type Params = TrainParams;
    const NAME: &'static str = "train.fit";
    // 2: convolutions through learn::conv; 3: batch norms through learn::norm and gemm's
    // AVX-512 kernels (different summation orders).
    const VERSION: u32 = 3;
    // The resume state (network + optimiser moments) only serves `--resume` of this run and
    // `--extend` of it.
    const CACHE_EXCLUDES: &'static [&'static str] = &["resume"];
    // The first epochs do not depend on how many follow (with a constant rate; `run` checks).
    const GROWABLE_PARAMS: &'static [&'static str] = &["epochs"];
    const DOC: &'static str = "Trains the network on the sampled pairs: per step a batch of pairs (order shuffled per \
        epoch from the node's seed; epoch e trains on sample draw e mod `sample.pairs`' `draws`), both images through \
        the network, the loss at the samples, backward, and an \
        Adam/AdamW step (optional cosine schedule and gradient-norm clipping). A non-finite loss stops training with \
        the epoch, step and pairs named (and the last good checkpoint). Writes a SafeTensors checkpoint per epoch \
        (checkpoints/epoch-NNN.safetensors, atomically; `model.fcn`'s `weights` loads one), loss.csv (per step) and \
        loss.png. Interrupted (Ctrl-C), it saves network, optimiser and position in resume/ (also at every epoch end); \
        `descry run --resume RUN_DIR` continues from there with the same result as an uninterrupted run. With \
        `heldout_frames` and `heldout_matches` wired, every epoch ends by scoring those matches with the network so \
        far (eval.correspondence's figures, on the object with `heldout_masks`): heldout.csv, heldout.png and the same points on \
        loss.png's right axis.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("model", ModelValue::TYPE, "the network to train (from model.fcn)"),
            PortSpec::new("samples", SampleSet::TYPE, "matches and non-matches per frame pair (from sample.pairs)"),
            PortSpec::new("loss", LossValue::TYPE, "the loss (from loss.contrastive)"),
            PortSpec::optional("heldout_frames", FrameSeq::TYPE, "frames never trained on, scored after every epoch"),
            PortSpec::optional(
                "heldout_matches",
                MatchSet::TYPE,
                "their ground-truth matches (truth.matches or truth.flow, within one video)",
            ),
            PortSpec::optional("heldout_masks", MaskSeq::TYPE, "their object masks (adds the on-object figures)"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("model", ModelValue::TYPE, "the trained network")]
    }

    fn check(p: &TrainParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.epochs == 0 {
            issues.push(ParamIssue::at("epochs", "train for at least one epoch"));
        }
        if p.batch == 0 {
            issues.push(ParamIssue::at("batch", "`batch` must be at least 1"));
        }
        if p.keep_checkpoints == Some(0) {
            issues
                .push(ParamIssue::at("keep_checkpoints", "keep at least one checkpoint (or `null` to keep every one)"));
        }
        if !(p.lr.is_finite() && p.lr > 0.0) {
            issues.push(ParamIssue::at("lr", "the learning rate must be positive"));
        }
        if !(p.weight_decay.is_finite() && p.weight_decay >= 0.0) {
            issues.push(ParamIssue::at("weight_decay", "weight decay must be ≥ 0"));
        }
        if matches!(p.grad_clip, Some(c) if !(c.is_finite() && c > 0.0)) {
            issues.push(ParamIssue::at("grad_clip", "the clipping norm must be positive"));
        }
        if let Err(e) = p.backend.device() {
            issues.push(ParamIssue::at("backend", e));
        }
        issues
    }

    fn uses_seed(_: &TrainParams) -> bool {
        // Shuffle and flips.
        true
    }

    fn run(p: &TrainParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let model = inputs.get::<ModelValue>("model")?;
        let samples = inputs.get::<SampleSet>("samples")?;
        let loss = inputs.get::<LossValue>("loss")?.0;
        let (usable_of, size) = usable_pairs(samples)?;
        if samples.draws > p.epochs {
            tracing::warn!(
                draws = samples.draws,
                epochs = p.epochs,
                "more sample draws than epochs: the draws after the last epoch's are never trained on"
            );
        }
        let (mut trainer, mut net) = Trainer::resume_or_start(p, model, samples.draws, &usable_of, size, &loss, ctx)?;
        trainer.heldout = Heldout::from_inputs(inputs)?;
        if let Some(h) = trainer.heldout.as_mut() {
            h.restore(&trainer.state_dir, &trainer.artifacts, trainer.progress.epoch).map_err(OpError::failed)?;
        }
        let bar = ctx.progress(trainer.total, "training");
        bar.set_position(trainer.progress.step as u64);
        // The shuffle of every epoch comes from one stream; a resumed run replays the
        // epochs it skips so later epochs see the same orders.
        let mut rng = Rng::new(ctx.seed());
        for epoch in 0..p.epochs {
            let mut order = trainer.usable(epoch).clone();
            rng.shuffle(&mut order);
            if trainer.progress.done || epoch < trainer.progress.epoch {
                continue;
            }
            for (index, pairs) in order.chunks(p.batch).enumerate() {
                if epoch == trainer.progress.epoch && index < trainer.progress.batch {
                    continue;
                }
                if ctx.check_cancelled().is_err() {
                    trainer.save(&net)?;
                    tracing::info!(
                        epoch,
                        step = trainer.progress.step,
                        "interrupted; training state saved to resume from"
                    );
                    return Err(OpError::Cancelled);
                }
                let (stepped, value) = trainer.step(net, epoch, index, pairs)?;
                net = stepped;
                bar.set_message(format!("epoch {epoch} loss {value:.4}"));
                bar.inc(1);
            }
            trainer.end_epoch(epoch, &net)?;
        }
        bar.finish_and_clear();
        write_loss_log(&trainer.artifacts, &trainer.progress.csv, trainer.heldout.as_ref())?;
        let steps = model.steps + trainer.progress.step;
        let trained = DescriptorModel { arch: model.arch, net: Mutex::new(net.valid()), steps };
        Ok(Outputs::new().with("model", Value::new(ModelValue(trained))))
    }
}

/// Per sample draw, the pairs with at least one match, and the one image size they share;
/// an error when a draw has none, or when sizes differ (they could not be batched).
#[allow(clippy::type_complexity)]
fn usable_pairs(samples: &SampleSet) -> Result<(Vec<Vec<&PairSamples>>, (u32, u32)), OpError> {
    let usable_of: Vec<Vec<&PairSamples>> =
        (0..samples.draws.max(1)).map(|d| samples.draw(d).iter().filter(|s| s.stats.matches > 0).collect()).collect();
    if let Some(d) = usable_of.iter().position(Vec::is_empty) {
        let which = if samples.draws > 1 { format!(" in sample draw {d}") } else { String::new() };
        return Err(OpError::with_help(
            format!("no frame pair has any match to train on{which}"),
            "check the segmentation and the flow (sample.pairs' summary says what it rejected)",
        ));
    }
    let (w, h) = usable_of[0][0].image_a.dimensions();
    if let Some(s) = samples.pairs.iter().find(|s| s.image_a.dimensions() != (w, h) || s.image_b.dimensions() != (w, h))
    {
        return Err(OpError::failed(format!(
            "all sampled images must have one size to be batched: pair {}→{} is {}×{}, the first is {w}×{h}",
            s.a,
            s.b,
            s.image_b.width(),
            s.image_b.height()
        )));
    }
    Ok((usable_of, (w, h)))
}

/// A training under way: its optimiser and where it stands (the network it trains is
/// passed through each step, so the optimiser updates it in place).
struct Trainer<'a> {
    p: &'a TrainParams,
    loss: &'a crate::learn::loss::ContrastiveLoss,
    usable_of: &'a [Vec<&'a PairSamples>],
    width: u32,
    device: Device,
    artifacts: std::path::PathBuf,
    state_dir: std::path::PathBuf,
    fingerprint: String,
    optimizer: ModuleOptimizer,
    progress: Progress,
    /// Steps of the whole training.
    total: usize,
    /// The network's architecture and the steps it had before (for the checkpoints' record).
    arch: Architecture,
    steps_before: usize,
    /// Held-out matches to score after every epoch.
    heldout: Option<Heldout<'a>>,
}

impl<'a> Trainer<'a> {
    /// Picks up the saved state when the run resumes (refusing one the settings cannot
    /// continue), else starts from the input network with an empty loss log.
    fn resume_or_start(
        p: &'a TrainParams,
        model: &DescriptorModel,
        draws: usize,
        usable_of: &'a [Vec<&'a PairSamples>],
        (w, h): (u32, u32),
        loss: &'a crate::learn::loss::ContrastiveLoss,
        ctx: &NodeContext,
    ) -> Result<(Trainer<'a>, Fcn), OpError> {
        // Training draws no random numbers from the backend (the order of pairs comes from the
        // node's seed; the network arrives initialised), so the backend's generator is not seeded here.
        let device = p.backend.device().map_err(OpError::failed)?.autodiff();
        let artifacts = ctx.artifact_dir()?.to_path_buf();
        let state_dir = state::dir(&artifacts);
        let data = Data { arch: model.arch, pairs: usable_of[0].len(), draws, size: (w, h) };
        let fingerprint = data.fingerprint(p);
        let mut optimizer = optimizer(p);
        let saved = if ctx.resuming() {
            let check = |saved: &str, progress: &Progress| data.check_saved(saved, progress, p);
            state::load(&state_dir, check, model.arch, &Device::flex()).map_err(|e| {
                OpError::with_help(e, "start a new run (without --resume), or delete that state folder to retrain")
            })?
        } else {
            if state_dir.exists() {
                std::fs::remove_dir_all(&state_dir).map_err(|e| OpError::io("remove", &state_dir, e))?;
            }
            None
        };
        let (net, progress) = match saved {
            Some(s) => {
                tracing::info!(epoch = s.progress.epoch, step = s.progress.step, "resuming training from saved state");
                optimizer = optimizer.load_record(s.optimizer);
                // A state carried from a shorter run (`--extend`) goes on to this run's epochs.
                let done = s.progress.epoch >= p.epochs;
                (s.net.fork(&device).train(), Progress { done, ..s.progress })
            }
            None => {
                let start: Fcn = model.net.lock().unwrap_or_else(|e| e.into_inner()).clone();
                let mut csv = String::from("epoch,step,lr,loss,match_loss,non_match_loss");
                csv.push_str(if loss.softmax.is_some() { ",softmax_loss\n" } else { "\n" });
                (start.fork(&device).train(), Progress { csv, ..Progress::default() })
            }
        };
        let usable = |epoch: usize| &usable_of[epoch % usable_of.len()];
        let total: usize = (0..p.epochs).map(|e| usable(e).len().div_ceil(p.batch)).sum();
        let trainer = Trainer {
            p,
            loss,
            usable_of,
            width: w,
            device,
            artifacts,
            state_dir,
            fingerprint,
            optimizer,
            progress,
            total,
            arch: model.arch,
            steps_before: model.steps,
            heldout: None,
        };
        Ok((trainer, net))
    }

    /// The pairs trained on in `epoch` (its sample draw's).
    fn usable(&self, epoch: usize) -> &'a Vec<&'a PairSamples> {
        &self.usable_of[epoch % self.usable_of.len()]
    }

    /// Saves the state to resume from.
    fn save(&self, net: &Fcn) -> Result<(), OpError> {
        state::save(&self.state_dir, &self.fingerprint, &self.progress, &net.valid(), &self.optimizer)
            .map_err(OpError::failed)
    }

    /// One optimiser step of `net` on batch `index` of `epoch`; returns the network after it
    /// and the loss. A loss that is not finite stops the training, naming the batch and the
    /// last good checkpoint.
    fn step(&mut self, net: Fcn, epoch: usize, index: usize, pairs: &[&PairSamples]) -> Result<(Fcn, f32), OpError> {
        let (p, device, w) = (self.p, &self.device, self.width);
        let a = images_to_tensor(&pairs.iter().map(|s| s.image_a.as_ref()).collect::<Vec<_>>(), device);
        let b = images_to_tensor(&pairs.iter().map(|s| s.image_b.as_ref()).collect::<Vec<_>>(), device);
        let idx: Vec<SampleIndices> = pairs.iter().map(|s| sample_indices(s, w)).collect();
        let terms = self.loss.forward(&net.forward(a), &net.forward(b), &idx);
        let value = terms.total.clone().into_scalar::<f32>();
        if !value.is_finite() {
            let names: Vec<String> = pairs.iter().map(|s| format!("{}→{}", s.a, s.b)).collect();
            let kept = match &self.progress.last_checkpoint {
                Some(p) => format!("; the last good weights are in `{}`", p.display()),
                None => String::new(),
            };
            return Err(OpError::with_help(
                format!(
                    "the loss became {value} at epoch {epoch}, step {}, batch of pairs {}{kept}",
                    self.progress.step,
                    names.join(", ")
                ),
                "lower `lr`, set `grad_clip`, or check those frames' samples",
            ));
        }
        let lr = p.schedule.rate(p.lr, self.progress.step, self.total);
        let grads = GradientsParams::from_grads(terms.total.backward(), &net);
        let net = self.optimizer.step(lr, net, grads);
        let (m, n) = (terms.matches.into_scalar::<f32>(), terms.non_matches.into_scalar::<f32>());
        let progress = &mut self.progress;
        progress.csv.push_str(&format!("{epoch},{},{lr:.3e},{value:.6},{m:.6},{n:.6}", progress.step));
        if self.loss.softmax.is_some() {
            progress.csv.push_str(&format!(",{:.6}", terms.softmax.into_scalar::<f32>()));
        }
        progress.csv.push('\n');
        progress.step += 1;
        progress.batch = index + 1;
        Ok((net, value))
    }

    /// Writes `epoch`'s checkpoint (keeping only the newest `keep_checkpoints`), the state to
    /// resume from and the loss log.
    fn end_epoch(&mut self, epoch: usize, net: &Fcn) -> Result<(), OpError> {
        let checkpoints = self.artifacts.join("checkpoints");
        let path = checkpoints.join(format!("epoch-{epoch:03}.safetensors"));
        let valid = net.valid();
        let info = crate::learn::checkpoint::CheckpointInfo {
            architecture: self.arch,
            steps: self.steps_before + self.progress.step,
        };
        let bytes = crate::learn::checkpoint::fcn_bytes(&valid, &info).map_err(OpError::failed)?;
        write_atomic(&path, &bytes).map_err(|e| OpError::io("write", &path, e))?;
        if let Some(keep) = self.p.keep_checkpoints {
            for old in (0..=epoch).rev().skip(keep) {
                let stale = checkpoints.join(format!("epoch-{old:03}.safetensors"));
                if stale.exists() {
                    std::fs::remove_file(&stale).map_err(|e| OpError::io("delete", &stale, e))?;
                }
            }
        }
        if let Some(h) = self.heldout.as_mut() {
            let f = h.score(&valid, self.arch, epoch, self.progress.step)?;
            tracing::info!(
                epoch,
                fp_image = f.fp_image,
                fp_object = f.fp_object.unwrap_or(f64::NAN),
                median_px = f.median_px,
                pck10 = f.pck10,
                "held-out matches"
            );
            h.write(&self.artifacts, &self.state_dir)?;
        }
        let progress = &mut self.progress;
        progress.epoch = epoch + 1;
        progress.batch = 0;
        progress.last_checkpoint = Some(path);
        progress.done = epoch + 1 == self.p.epochs;
        state::save(&self.state_dir, &self.fingerprint, progress, &valid, &self.optimizer).map_err(OpError::failed)?;
        write_loss_log(&self.artifacts, &progress.csv, self.heldout.as_ref())?;
        tracing::info!(epoch, step = progress.step, "epoch done, checkpoint written");
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::fcn::Encoder;

    #[test]
    fn states_saved_before_the_decoder_choice_keep_their_fingerprint() {
        let old = Architecture { encoder: Encoder::Resnet34, decoder: Decoder::Batchnorm, dim: 16 };
        // What `format!("{:?}")` wrote when the architecture had these two fields only.
        assert_eq!(arch_fingerprint(&old), "Architecture { encoder: Resnet34, dim: 16 }");
        let plain = Architecture { decoder: Decoder::Plain, ..old };
        assert_ne!(arch_fingerprint(&plain), arch_fingerprint(&old));
    }

    #[test]
    fn a_shorter_runs_state_continues_where_the_longer_run_would_be() {
        let arch = Architecture { encoder: Encoder::Resnet34, decoder: Decoder::Resize, dim: 16 };
        let p = |epochs: usize| TrainParams {
            epochs,
            lr: 3e-4,
            backend: Backend::Flex,
            keep_checkpoints: Some(1),
            ..Default::default()
        };
        let data = |draws: usize| Data { arch, pairs: 225, draws, size: (640, 480) };
        // A state written before this check existed (a paper-size run's), read as it is.
        let saved = "TrainParams { epochs: 4, batch: 2, lr: 0.0003, optimizer: Adam, weight_decay: 0.0, schedule: \
                     Constant, grad_clip: None, backend: Flex, keep_checkpoints: Some(1) }; Architecture { encoder: \
                     Resnet34, decoder: Resize, dim: 16 }; 225 pairs × 4 draws of 640×480";
        assert_eq!(data(4).fingerprint(&p(4)), saved);
        let done = Progress { epoch: 4, step: 452, done: true, ..Progress::default() };
        assert_eq!(data(4).check_saved(saved, &done, &p(4)), Ok(()));
        assert_eq!(data(6).check_saved(saved, &done, &p(6)), Ok(()), "more epochs, a draw for each");
        assert_eq!(data(4).check_saved(saved, &done, &p(8)), Ok(()), "more epochs cycling the same draws");
        let e = data(3).check_saved(saved, &done, &p(6)).unwrap_err();
        assert!(e.contains("its epoch 3 trained on sample draw 3 of 4 and would now train on draw 0 of 3"), "{e}");
        assert!(
            e.ends_with(": give `sample.pairs` as many draws as before, or as many as epochs before and now"),
            "{e}"
        );
        let e = data(4).check_saved(saved, &done, &p(3)).unwrap_err();
        assert!(e.contains("it has trained 4 epochs, more than the 3"), "{e}");
        let cut = Progress { epoch: 2, batch: 5, step: 231, ..Progress::default() };
        assert_eq!(data(6).check_saved(saved, &cut, &p(3)), Ok(()), "three epochs touched, three asked");
        let cosine = TrainParams { schedule: Schedule::Cosine, ..p(6) };
        let e = data(6).check_saved(&data(4).fingerprint(&TrainParams { epochs: 4, ..cosine.clone() }), &done, &cosine);
        let e = e.unwrap_err();
        assert!(
            e.ends_with(
                "schedule every step's rate depends on the number of epochs, so only a constant rate can be extended"
            ),
            "{e}"
        );
        // Anything else that differs is refused as before.
        for other in [TrainParams { lr: 1e-4, ..p(6) }, TrainParams { batch: 4, ..p(6) }] {
            let e = data(6).check_saved(saved, &done, &other).unwrap_err();
            assert!(e.starts_with("it was saved for other settings (TrainParams { epochs: 4"), "{e}");
        }
        let fewer_pairs = Data { pairs: 224, ..data(6) };
        assert!(fewer_pairs.check_saved(saved, &done, &p(6)).is_err());
        let one_draw = data(1).fingerprint(&p(2));
        assert!(one_draw.ends_with("225 pairs of 640×480"), "{one_draw}");
        let two = Progress { epoch: 2, step: 226, done: true, ..Progress::default() };
        assert_eq!(data(1).check_saved(&one_draw, &two, &p(5)), Ok(()), "one draw, before and now");
        let e = data(2).check_saved(&one_draw, &two, &p(5)).unwrap_err();
        assert!(e.contains("its epoch 1 trained on sample draw 0 of 1 and would now train on draw 1 of 2"), "{e}");
    }
}
