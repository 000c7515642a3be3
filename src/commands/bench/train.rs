//! `descry bench train`: milliseconds per training step (forward + backward + Adam) and peak
//! memory of the descriptor FCN at several sizes, next to the PyTorch reference workload
//! measured in the same run; the contrastive loss's share of a step; and the speed of
//! `sample.pairs`.
//!
//! The workload follows the PyTorch reference script: its network (the `plain` decoder
//! layout, by default; `--decoder batchnorm` measures descry's own), a batch of 2 images (one
//! frame pair), 2000 matches and 8000 non-matches at indices from the same LCG, margin 0.5,
//! Adam with lr 1e-4, fp32.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::Context;
use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::Distribution;
use descry_graph::Registry;
use descry_operators::learn::adam::{Decay, FusedAdam};
use descry_operators::learn::backend::Backend;
use descry_operators::learn::fcn::{Decoder, Encoder, Fcn};
use descry_operators::learn::loss::{ContrastiveLoss, SampleIndices};

/// Settings of the training benchmark.
pub struct TrainBench {
    /// Frame sizes (width, height).
    pub sizes: Vec<(usize, usize)>,
    /// Encoder.
    pub encoder: Encoder,
    /// Decoder layout.
    pub decoder: Decoder,
    /// Timed steps per size.
    pub steps: usize,
    /// Untimed steps first.
    pub warmup: usize,
    /// The PyTorch reference script, when it is to be run.
    pub torch_script: Option<PathBuf>,
    /// Python interpreter for it.
    pub python: String,
    /// Backends to measure.
    pub backends: Vec<Backend>,
    /// Print only the step times as JSON lines (no reference, loss share or sampler).
    pub json: bool,
}

/// The reference's index generator: `(n)` indices below `modulo` from seed `seed`.
fn lcg_indices(n: usize, modulo: usize, seed: u64) -> Vec<i64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 33) % modulo as u64) as i64
        })
        .collect()
}

/// The median of `v` (the upper one of an even count).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Resets the process's peak resident memory (Linux; ignored elsewhere).
fn reset_peak_memory() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Peak resident memory of this process since the last reset, in MiB.
fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Median ms of the parts of a step: forward, backward (with the loss), optimiser.
#[derive(Clone, Copy, Debug, Default)]
struct Parts {
    forward: f64,
    backward: f64,
    optimizer: f64,
}

/// Median and minimum ms of one training step of the FCN at `w`×`h`, and its parts.
fn burn_step(b: &TrainBench, device: &Device, w: usize, h: usize) -> (f64, f64, Parts) {
    let (steps, warmup) = (b.steps, b.warmup);
    let device = device.clone().autodiff();
    let mut net = Fcn::seeded_with(b.encoder, b.decoder, 16, &device, 0).train();
    let mut optimizer = ModuleOptimizer::from(FusedAdam::new(Decay::None));
    let x = Tensor::<4>::random([2, 3, h, w], Distribution::Normal(0.0, 1.0), &device);
    let loss = ContrastiveLoss::default();
    let idx = [indices(w * h)];
    let mut times = Vec::new();
    let (mut fw, mut bw, mut op) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..warmup + steps {
        let t0 = Instant::now();
        let out = net.forward(x.clone());
        // flex runs eagerly: reading one value waits for the forward pass.
        let _ = out.clone().slice([0..1, 0..1, 0..1, 0..1]).into_scalar::<f32>();
        let t1 = Instant::now();
        let [_, d, _, _] = out.dims();
        let a = out.clone().slice([0..1, 0..d, 0..h, 0..w]);
        let b = out.slice([1..2, 0..d, 0..h, 0..w]);
        let terms = loss.forward(&a, &b, &idx);
        let grads = GradientsParams::from_grads(terms.total.clone().backward(), &net);
        let t2 = Instant::now();
        net = optimizer.step(1e-4, net, grads);
        let _ = terms.total.into_scalar::<f32>();
        if i >= warmup {
            let t3 = Instant::now();
            times.push((t3 - t0).as_secs_f64() * 1e3);
            fw.push((t1 - t0).as_secs_f64() * 1e3);
            bw.push((t2 - t1).as_secs_f64() * 1e3);
            op.push((t3 - t2).as_secs_f64() * 1e3);
        }
    }
    let min = times.iter().copied().fold(f64::MAX, f64::min);
    (median(times), min, Parts { forward: median(fw), backward: median(bw), optimizer: median(op) })
}

fn indices(hw: usize) -> SampleIndices {
    SampleIndices {
        match_a: lcg_indices(2000, hw, 1),
        match_b: lcg_indices(2000, hw, 2),
        non_match_a: lcg_indices(8000, hw, 3),
        non_match_b: lcg_indices(8000, hw, 4),
        non_match_background: vec![false; 8000],
    }
}

/// Median ms of the loss alone (forward + backward) on descriptors of `w`×`h`.
fn loss_step(w: usize, h: usize, steps: usize) -> f64 {
    let device = Device::flex().autodiff();
    let loss = ContrastiveLoss::default();
    let idx = [indices(w * h)];
    let times = (0..steps + 1)
        .map(|_| {
            let a = Tensor::<4>::random([1, 16, h, w], Distribution::Normal(0.0, 1.0), &device).require_grad();
            let b = Tensor::<4>::random([1, 16, h, w], Distribution::Normal(0.0, 1.0), &device).require_grad();
            let t0 = Instant::now();
            let terms = loss.forward(&a, &b, &idx);
            let grads = terms.total.clone().backward();
            let _ = (a.grad(&grads), b.grad(&grads), terms.total.into_scalar::<f32>());
            t0.elapsed().as_secs_f64() * 1e3
        })
        .skip(1)
        .collect();
    median(times)
}

/// The reference's step time at `w`×`h`, or why it did not run.
struct TorchStep {
    /// Median ms per step.
    median: f64,
    /// Fastest step, ms.
    min: f64,
    /// Peak memory, MiB.
    peak: f64,
}

/// Runs the reference at `w`×`h`.
fn torch_step(b: &TrainBench, script: &Path, w: usize, h: usize, threads: usize) -> Result<TorchStep, String> {
    let depth = match b.encoder {
        Encoder::Resnet18 => "18",
        Encoder::Resnet34 => "34",
        Encoder::Mobilenetv2 => return Err("the reference has ResNet encoders only".into()),
    };
    // Run the script unchanged, then print the interpreter's peak memory on stderr.
    let wrapper = "import resource, runpy, sys\nscript = sys.argv[1]\nsys.argv = sys.argv[1:]\n\
        runpy.run_path(script, run_name='__main__')\n\
        print('peak_kib', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n";
    let out = Command::new(&b.python)
        .args(["-c", wrapper])
        .arg(script)
        .args(["--depth", depth, "--height", &h.to_string(), "--width", &w.to_string()])
        .args(["--threads", &threads.to_string(), "--steps", &b.steps.to_string(), "--warmup", &b.warmup.to_string()])
        .output()
        .map_err(|e| format!("cannot start `{}`: {e}", b.python))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        let last = stderr.lines().last().unwrap_or("").to_string();
        return Err(format!("reference failed ({last}); `pip install torch numpy` makes it available"));
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = super::last_json_line(&stdout).ok_or("the reference printed no JSON line")?;
    let v: serde_json::Value = serde_json::from_str(line).map_err(|e| format!("unreadable reference output: {e}"))?;
    let median = v["median_ms"].as_f64().ok_or("the reference printed no median_ms")?;
    let min = v["min_ms"].as_f64().unwrap_or(median);
    let peak = stderr
        .lines()
        .find_map(|l| l.strip_prefix("peak_kib ").and_then(|k| k.trim().parse::<f64>().ok()))
        .map(|k| k / 1024.0)
        .unwrap_or(f64::NAN);
    Ok(TorchStep { median, min, peak })
}

/// Runs the benchmark and prints its tables.
pub fn run(registry: &Registry, b: &TrainBench) -> anyhow::Result<()> {
    if b.json {
        json_lines(b);
        return Ok(());
    }
    let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    println!(
        "training step of the {:?} FCN, {} decoder (16 channels, batch 2 = one pair, 2000 matches + 8000 \
         non-matches, Adam), {threads} threads; median of {} steps after {} warm-up:",
        b.encoder,
        b.decoder.name(),
        b.steps,
        b.warmup
    );
    match b.decoder {
        Decoder::Plain => println!("  (plain: the reference script's layout, so both sides run one workload)"),
        Decoder::Batchnorm => println!(
            "  (batchnorm: descry's default layout, more work than the reference's; inputs padded to a multiple \
             of 32: 240 rows run as 256, 120 as 128)"
        ),
        Decoder::Resize => println!(
            "  (resize: descry's layout with nearest-neighbour x2 + 3x3 convolutions instead of transposed ones; \
             inputs padded to a multiple of 32)"
        ),
    }
    println!(
        "  (vs torch: ratio of medians; min: ratio of the fastest steps, less moved by other load on the machine)"
    );
    println!(
        "  {:>9}  {:>7}  {:>10}  {:>9}  {:>10}  {:>13}  {:>12}  {:>11}  {:>10}  {:>8}",
        "size",
        "backend",
        "ms/step",
        "min ms",
        "peak",
        "torch ms/step",
        "torch min ms",
        "torch peak",
        "vs torch",
        "min"
    );
    for &(w, h) in &b.sizes {
        let torch = b.torch_script.as_deref().map(|s| torch_step(b, s, w, h, threads));
        let (tms, tmin, tpeak) = match &torch {
            Some(Ok(t)) => (format!("{:.1}", t.median), format!("{:.1}", t.min), format!("{:.0} MiB", t.peak)),
            _ => ("-".into(), "-".into(), "-".into()),
        };
        let mut flex_ms = None;
        for &backend in &b.backends {
            let device = match backend.device() {
                Ok(d) => d,
                Err(e) => {
                    println!("  {:>9}  {:>7}  not available: {e}", format!("{w}×{h}"), backend.name());
                    continue;
                }
            };
            reset_peak_memory();
            let (ms, min, parts) = burn_step(b, &device, w, h);
            if backend == Backend::Flex {
                flex_ms = Some(ms);
            }
            let peak = peak_memory_mib().map(|m| format!("{m:.0} MiB")).unwrap_or_else(|| "-".into());
            let (ratio, min_ratio) = match &torch {
                Some(Ok(t)) => (format!("{:.2}×", ms / t.median), format!("{:.2}×", min / t.min)),
                _ => ("-".into(), "-".into()),
            };
            println!(
                "  {:>9}  {:>7}  {ms:>10.1}  {min:>9.1}  {peak:>10}  {tms:>13}  {tmin:>12}  {tpeak:>11}  {ratio:>10}  {min_ratio:>8}",
                format!("{w}×{h}"),
                backend.name()
            );
            println!(
                "             parts: forward {:.0} ms, loss + backward {:.0} ms, Adam {:.0} ms",
                parts.forward, parts.backward, parts.optimizer
            );
        }
        if let Some(Err(e)) = torch {
            println!("             PyTorch reference: {e}");
        }
        let loss_ms = loss_step(w, h, b.steps);
        match flex_ms {
            Some(ms) => println!(
                "             loss.contrastive forward + backward (flex): {loss_ms:.1} ms = {:.1} % of a flex step",
                100.0 * loss_ms / ms
            ),
            None => println!("             loss.contrastive forward + backward (flex): {loss_ms:.1} ms"),
        }
    }
    if b.torch_script.is_none() {
        println!("  (no PyTorch reference: pass --torch-script PATH to the reference script)");
    }
    if b.backends.contains(&Backend::Flex) {
        println!("  (the per-layer convolution and batch-norm tables: cargo xtask bench conv, cargo xtask bench norm)");
    }
    sampler(registry)
}

/// The step times alone, one JSON line per size and backend: `size`, `backend`, `median_ms`,
/// `min_ms`, `peak_mib` (null where unknown), or `error` for a backend this build lacks.
fn json_lines(b: &TrainBench) {
    for &(w, h) in &b.sizes {
        for &backend in &b.backends {
            let line = match backend.device() {
                Ok(device) => {
                    reset_peak_memory();
                    let (ms, min, _) = burn_step(b, &device, w, h);
                    serde_json::json!({
                        "size": [w, h], "backend": backend.name(), "median_ms": ms, "min_ms": min,
                        "peak_mib": peak_memory_mib(),
                    })
                }
                Err(e) => serde_json::json!({"size": [w, h], "backend": backend.name(), "error": e}),
            };
            println!("{line}");
        }
    }
}

/// Samples per second of `sample.pairs` with its defaults on a rendered 320×240 video.
fn sampler(registry: &Registry) -> anyhow::Result<()> {
    let yaml = "version: 1\nnodes:\n  video: {op: source.render, params: {size: [320, 240], frames: 9, seed: 3}}\n  \
        sample: {op: sample.pairs, in: {frames: video.frames, masks: video.masks, flow: video.flow, valid: video.valid}}\n";
    let report = super::run_graph(registry, yaml, 2).context("the sampler benchmark graph failed")?;
    let node = report.nodes.iter().find(|n| n.id == "sample").context("no sample node")?;
    let summary = node.outputs.get("samples").cloned().unwrap_or_default();
    let count = |label: &str| -> f64 {
        summary
            .split(", ")
            .find_map(|part| {
                let mut words = part.split_whitespace();
                let n = words.next()?.parse().ok()?;
                (words.next() == Some(label)).then_some(n)
            })
            .unwrap_or(f64::NAN)
    };
    let (m, n) = (count("matches"), count("non-matches"));
    let secs = node.wall_ms.unwrap_or(f64::NAN) / 1e3;
    println!();
    println!(
        "sample.pairs (defaults, 8 pairs at 320×240, 2 threads): {m} matches + {n} non-matches in {:.1} ms = {:.2} M samples/s",
        secs * 1e3,
        (m + n) / secs / 1e6
    );
    Ok(())
}
