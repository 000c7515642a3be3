//! `descry bench cache`: what the node cache saves on an ablation. A 3-variant flow sweep
//! runs cold (empty cache) and then again into a new sweep folder with one downstream
//! param changed (the evaluation's query count): upstream nodes — renders, flow, sampling,
//! training, descriptors — come from the cache. Both sweeps run as `descry sweep` child
//! processes, timed from outside, in a temporary folder.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use anyhow::Context;

const GRAPH: &str = "version: 1
name: bench-cache
seed: 4
vars:
  size: [96, 72]
  epochs: 4
sweep:
  grid:
    flow.op: [flow.farneback, flow.dis, flow.tvl1]
nodes:
  video: {op: source.render, params: {object: drill, background: office, size: \"${vars.size}\", frames: 16, light_variation: 1.0}}
  flow: {op: flow.farneback, in: {frames: video.frames, masks: video.masks}}
  sample: {op: sample.pairs, in: {frames: video.frames, masks: video.masks, flow: flow.flow, valid: flow.valid}, params: {matches: 1500, non_matches: 60}}
  fcn: {op: model.fcn, params: {encoder: resnet18, dim: 16}}
  loss: {op: loss.contrastive}
  train: {op: train.fit, in: {model: fcn.model, samples: sample.samples, loss: loss.loss}, params: {epochs: \"${vars.epochs}\", batch: 2, lr: 1.0e-3, keep_checkpoints: 1}}
  test: {op: source.render, params: {object: drill, background: office, size: \"${vars.size}\", frames: 12, light_variation: 1.0, seed: 77}}
  truth: {op: truth.matches, in: {coords: test.coords}, params: {pairs: random, count: 8, queries: 300}}
  describe: {op: model.describe, in: {model: train.model, frames: test.frames}}
  eval: {op: eval.correspondence, in: {descriptors: describe.descriptors, matches: truth.matches, masks: test.masks}}
";

/// Runs one sweep; returns its wall seconds.
fn sweep(dir: &Path, out: &str, sets: &[String]) -> anyhow::Result<f64> {
    let exe = std::env::current_exe().context("cannot find the descry executable")?;
    let mut cmd = Command::new(exe);
    cmd.current_dir(dir).args(["sweep", "graph.yaml", "--out", out, "--no-progress", "--cache-dir", "cache"]);
    for s in sets {
        cmd.arg("--set").arg(s);
    }
    let t = Instant::now();
    let o = cmd.output().context("cannot start `descry sweep`")?;
    if !o.status.success() {
        anyhow::bail!(
            "the sweep failed:\n{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
    }
    Ok(t.elapsed().as_secs_f64())
}

/// (nodes from the cache, nodes) of each variant of a sweep folder.
fn hits(out: &Path) -> Vec<String> {
    (0..3)
        .map(|i| {
            let path = out.join(format!("v{i:03}/run.json"));
            let rec: serde_json::Value =
                std::fs::read_to_string(path).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default();
            let n = rec["nodes"].as_array().map_or(0, |a| a.len());
            format!("{}/{n}", rec["cache_hits"].as_u64().unwrap_or(0))
        })
        .collect()
}

/// Runs the benchmark and prints its table.
pub fn run(epochs: usize, size: [u32; 2]) -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    std::fs::write(tmp.path().join("graph.yaml"), GRAPH)?;
    let sets = vec![format!("vars.size=[{},{}]", size[0], size[1]), format!("vars.epochs={epochs}")];
    println!(
        "3-variant flow sweep (Farnebäck, DIS, TV-L1), {}×{}, {epochs} epochs of ResNet-18 per variant",
        size[0], size[1]
    );
    let cold = sweep(tmp.path(), "cold", &sets)?;
    let mut changed = sets.clone();
    changed.push("truth.params.queries=400".into());
    let rerun = sweep(tmp.path(), "rerun", &changed)?;
    let cache_bytes: u64 = descry_graph::cache::Cache::new(tmp.path().join("cache"), Default::default())
        .list()?
        .iter()
        .map(|e| e.bytes())
        .sum();
    println!("{:<42} {:>9}  nodes from the cache per variant", "sweep", "wall");
    println!("{:<42} {:>8.1}s  {}", "cold (empty cache)", cold, hits(&tmp.path().join("cold")).join(", "));
    println!(
        "{:<42} {:>8.1}s  {}",
        "re-run, truth.params.queries 300 → 400",
        rerun,
        hits(&tmp.path().join("rerun")).join(", ")
    );
    println!(
        "re-run / cold = {:.3} (target ≤ 0.20); cache size {}",
        rerun / cold,
        super::super::cache::size(cache_bytes)
    );
    Ok(())
}
