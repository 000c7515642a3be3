//! `cargo xtask bench load`: loading one stored value from the node cache. A float16 descriptor
//! sequence is stored through the real cache, then loaded the cache's way (decoding while
//! reading the entry's file) and the way it was loaded before (the whole file read into
//! memory, hashed, then decoded from there), in interleaved rounds: the time of each and how
//! far the process's resident memory rose above what it held before the load.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use descry_graph::cache::{ByteReader, Cache, CacheKey, NodeOutputs};
use descry_graph::{Registry, Value};
use descry_operators::types::{DescriptorMap, DescriptorSeq, DescriptorValues, Precision};

/// The benchmark's settings.
pub struct LoadBench {
    /// Frames of the sequence.
    pub frames: usize,
    /// Frame size.
    pub size: (u32, u32),
    /// Channels per pixel.
    pub dim: usize,
    /// Rounds (each loads both ways).
    pub rounds: usize,
}

/// Resident memory now and its peak since the last reset, bytes (Linux; `None` elsewhere).
fn resident() -> Option<(u64, u64)> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = status.lines().find(|l| l.starts_with(name))?;
        Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? * 1024)
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

/// Resets the peak-resident mark to the present (Linux: `5` into `clear_refs`); false when
/// the system does not allow it.
fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Runs `load` once: (seconds, peak resident bytes above the start, when measurable).
fn measure(load: impl FnOnce() -> anyhow::Result<Value>) -> anyhow::Result<(f64, Option<u64>)> {
    let before = if reset_peak() { resident().map(|(rss, _)| rss) } else { None };
    let start = Instant::now();
    let value = load()?;
    let secs = start.elapsed().as_secs_f64();
    let rise = before.and_then(|b| resident().map(|(_, peak)| peak.saturating_sub(b)));
    drop(value);
    Ok((secs, rise))
}

/// A deterministic unit-length-ish descriptor sequence.
fn sequence(b: &LoadBench) -> DescriptorSeq {
    let (w, h) = b.size;
    let n = w as usize * h as usize * b.dim;
    let maps = (0..b.frames)
        .map(|f| {
            let values: Vec<f32> = (0..n).map(|i| (((i * 31 + f * 17) % 997) as f32 / 997.0) - 0.5).collect();
            Arc::new(DescriptorMap {
                width: w,
                height: h,
                dim: b.dim,
                values: DescriptorValues::from_f32(values, Precision::F16),
            })
        })
        .collect();
    DescriptorSeq { indices: (0..b.frames).collect(), maps }
}

/// `bytes` in MiB, one decimal.
fn mib(bytes: u64) -> String {
    format!("{:.1} MiB", bytes as f64 / (1024.0 * 1024.0))
}

/// Runs the benchmark and prints its table.
pub fn run(registry: &Registry, b: &LoadBench) -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let cache = Cache::new(tmp.path().join("cache"), registry.codecs().clone());
    let key = CacheKey([7; 32]);
    let value = Value::new(sequence(b));
    let outputs = NodeOutputs {
        op: ("model.describe", 0),
        node: ("describe", "bench-load"),
        params: serde_json::json!({}),
        compute_ms: 0.0,
        values: vec![("descriptors", &value)],
        artifacts: Path::new("no-artifacts"),
        excludes: &[],
    };
    let bytes = cache.store(&key, &outputs).context("cannot store the descriptor sequence")?;
    drop(outputs);
    drop(value);
    let entry = cache.lookup(&key).context("the stored entry is not found")?;
    let stored = entry.meta.outputs.get("descriptors").context("the entry has no descriptors")?.clone();
    let file = entry.dir.join(&stored.file);
    let codec = cache.codec("descriptors").context("no codec for descriptors")?.clone();
    let whole_file = || -> anyhow::Result<Value> {
        let raw = std::fs::read(&file)?;
        let mut r = ByteReader::new(&raw);
        let v = codec.decode(&mut r).map_err(|e| anyhow::anyhow!("{e}"))?;
        // A memory reader hashes its whole buffer: the checksum the cache checked first.
        let (hash, left) = r.drain_hash().map_err(|e| anyhow::anyhow!("{e}"))?;
        anyhow::ensure!(left == 0 && descry_graph::cache::key::hex(&hash) == stored.sha256, "the entry does not check");
        Ok(v)
    };
    println!(
        "bench load: {} float16 descriptor images of {}×{}×{} from the node cache ({} entry), {} rounds",
        b.frames,
        b.size.0,
        b.size.1,
        b.dim,
        mib(bytes),
        b.rounds
    );
    println!("{:<6} {:<36} {:>9} {:>14}", "round", "way", "seconds", "memory rise");
    let (mut best_stream, mut best_whole) = (f64::INFINITY, f64::INFINITY);
    let (mut rise_stream, mut rise_whole) = (None::<u64>, None::<u64>);
    for round in 1..=b.rounds {
        // Alternate which way goes first: the page cache and the allocator warm up for both.
        let order: [bool; 2] = if round % 2 == 1 { [true, false] } else { [false, true] };
        for streaming in order {
            let (secs, rise) = if streaming {
                measure(|| cache.load(&entry, "descriptors").map_err(|e| anyhow::anyhow!("{e}")))?
            } else {
                measure(whole_file)?
            };
            let (name, best, peak) = if streaming {
                ("decoding from the file (the cache)", &mut best_stream, &mut rise_stream)
            } else {
                ("whole file first (the cache before)", &mut best_whole, &mut rise_whole)
            };
            *best = best.min(secs);
            if let Some(r) = rise {
                *peak = Some(peak.map_or(r, |p: u64| p.max(r)));
            }
            println!("{round:<6} {name:<36} {secs:>9.3} {:>14}", rise.map_or("n/a".to_string(), mib));
        }
    }
    println!(
        "best of {} rounds: whole file first / decoding from the file = {:.2}× the time; memory rise {} against {}",
        b.rounds,
        best_whole / best_stream,
        rise_whole.map_or("n/a".to_string(), mib),
        rise_stream.map_or("n/a".to_string(), mib)
    );
    Ok(())
}
