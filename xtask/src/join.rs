//! `cargo xtask bench join`: reading `model.ensemble`'s joined descriptor images (views of their
//! inputs, interleaved, scaled and rounded as they are read) against reading the stored
//! copy they stand for, the way every evaluation reads a frame (all its values as 32-bit
//! floats). Prints the best time of each per frame and their ratio, measured in one run.

use std::sync::Arc;
use std::time::Instant;

use descry_operators::types::{DescriptorMap, DescriptorValues, JoinedValues, Precision};

/// The benchmark's settings.
pub struct JoinBench {
    /// Frames read per measurement.
    pub frames: usize,
    /// Frame size.
    pub size: (u32, u32),
    /// Joined inputs.
    pub parts: usize,
    /// Channels of each input.
    pub dim: usize,
    /// Rounds (each reads both ways).
    pub rounds: usize,
}

/// Float16 descriptor images of one input, deterministic values.
fn part(b: &JoinBench, index: usize) -> Vec<Arc<DescriptorMap>> {
    let (w, h) = b.size;
    let n = w as usize * h as usize * b.dim;
    (0..b.frames)
        .map(|f| {
            let values: Vec<f32> =
                (0..n).map(|i| (((i * 31 + f * 17 + index * 7) % 997) as f32 / 997.0) - 0.5).collect();
            Arc::new(DescriptorMap {
                width: w,
                height: h,
                dim: b.dim,
                values: DescriptorValues::from_f32(values, Precision::F16),
            })
        })
        .collect()
}

/// Seconds to read every frame's values as 32-bit floats, and a checksum of them (so the
/// reads cannot be optimised away and both ways can be compared).
fn read_all(frames: &[DescriptorValues]) -> (f64, f64) {
    let start = Instant::now();
    let mut sum = 0.0f64;
    for v in frames {
        let values = v.to_f32();
        sum += values.iter().step_by(97).map(|&x| x as f64).sum::<f64>();
    }
    (start.elapsed().as_secs_f64(), sum)
}

/// Runs the benchmark and prints its table.
pub fn run(b: &JoinBench) -> anyhow::Result<()> {
    let parts: Vec<Vec<Arc<DescriptorMap>>> = (0..b.parts).map(|i| part(b, i)).collect();
    let scale = (1.0 / b.parts as f32).sqrt();
    let joined: Vec<DescriptorValues> = (0..b.frames)
        .map(|f| {
            let maps = parts.iter().map(|p| p[f].clone()).collect();
            JoinedValues::new(maps, vec![scale; b.parts], Precision::F16).map(DescriptorValues::Joined)
        })
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let copies: Vec<DescriptorValues> = joined
        .iter()
        .map(|v| match v {
            DescriptorValues::Joined(j) => j.stored(),
            other => other.clone(),
        })
        .collect();
    println!(
        "bench join: {} frames of {} float16 inputs of {}×{}×{} joined ({} channels), {} rounds",
        b.frames,
        b.parts,
        b.size.0,
        b.size.1,
        b.dim,
        b.parts * b.dim,
        b.rounds
    );
    println!("{:<6} {:<34} {:>12}", "round", "way", "ms a frame");
    let (mut best_view, mut best_copy) = (f64::INFINITY, f64::INFINITY);
    let mut sums = (0.0, 0.0);
    for round in 1..=b.rounds {
        let order: [bool; 2] = if round % 2 == 1 { [true, false] } else { [false, true] };
        for view in order {
            let (secs, sum) = read_all(if view { &joined } else { &copies });
            let ms = secs * 1e3 / b.frames as f64;
            let (name, best) = if view {
                sums.0 = sum;
                ("the join, a view (model.ensemble)", &mut best_view)
            } else {
                sums.1 = sum;
                ("its stored float16 copy", &mut best_copy)
            };
            *best = best.min(ms);
            println!("{round:<6} {name:<34} {ms:>12.1}");
        }
    }
    anyhow::ensure!(sums.0 == sums.1, "the view read {} and the copy {}: they differ", sums.0, sums.1);
    println!(
        "best of {} rounds: the view takes {:.2}× the copy's time ({:.1} against {:.1} ms a frame); the same values",
        b.rounds,
        best_view / best_copy,
        best_view,
        best_copy
    );
    Ok(())
}
