//! Shared helpers of the end-to-end tests: the built CLI and procedural frames.

#![allow(dead_code)]

pub mod browser;
pub mod onnx;
pub mod plugins;
pub mod s3;
pub mod slurm;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `descry` binary built by cargo for these tests, with the node cache off (tests of
/// the cache give it a folder of their own with [`descry_cached`]).
pub fn descry() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_descry"));
    cmd.env("DESCRY_NO_CACHE", "1");
    cmd
}

/// The `descry` binary with its node cache in `cache` (through `DESCRY_CACHE_DIR`).
pub fn descry_cached(cache: &Path) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_descry"));
    cmd.env_remove("DESCRY_NO_CACHE").env("DESCRY_CACHE_DIR", cache);
    cmd
}

/// Runs `descry` with `args` from the repository root.
pub fn run(args: &[&str]) -> Output {
    descry().args(args).current_dir(repo()).output().expect("descry starts")
}

/// Where setup.sh installs test tools (moto's venv, the `cuda` build's LLVM):
/// `DESCRY_TOOLS`, or `~/.cache/descry/tools`.
pub fn tools_dir() -> PathBuf {
    std::env::var_os("DESCRY_TOOLS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache/descry/tools"))
}

/// Removes from `cmd`'s environment the variables cargo sets for a test (`CARGO_PKG_NAME`,
/// `CARGO_MANIFEST_DIR` and the like), keeping a user's own (`CARGO_HOME`,
/// `CARGO_TERM_COLOR`), so that a cargo build the test starts sees what a plain one does:
/// build scripts that watch those variables (ring's watches `CARGO_PKG_NAME`) would
/// otherwise rebuild what a plain build has built.
pub fn without_cargo_test_env(cmd: &mut std::process::Command) {
    const PREFIXES: [&str; 4] = ["CARGO_PKG_", "CARGO_BIN_", "CARGO_MANIFEST_", "CARGO_CRATE_"];
    const NAMES: [&str; 5] =
        ["CARGO", "CARGO_PRIMARY_PACKAGE", "CARGO_TARGET_TMPDIR", "CARGO_RUSTC_CURRENT_DIR", "CARGO_MAKEFLAGS"];
    let set_by_cargo = |name: &str| PREFIXES.iter().any(|p| name.starts_with(p)) || NAMES.contains(&name);
    for (name, _) in std::env::vars_os() {
        if name.to_str().is_some_and(set_by_cargo) {
            cmd.env_remove(&name);
        }
    }
}

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Renders the `paper` preset (drill and figure, office and clutter) into `out` with
/// `frames` frames of `size` (`WIDTHxHEIGHT`), without anti-aliasing; panics on failure.
pub fn render_paper(out: &Path, frames: &str, size: &str) {
    let out_s = out.to_str().unwrap();
    let args = ["render", "--preset", "paper", "--frames", frames, "--size", size, "--antialias", "1", "--no-progress"];
    let rendered = run(&[&args[..], &["--out", out_s]].concat());
    assert_eq!(rendered.status.code(), Some(0), "{}", text(&rendered));
}

/// stdout + stderr as text.
pub fn text(out: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

/// `n` frames of a procedural scene: a gradient background, a red square moving
/// diagonally and a blue disc moving sideways. Deterministic, no assets.
pub fn moving_shapes(n: usize, w: u32, h: u32) -> Vec<image::RgbImage> {
    (0..n)
        .map(|t| {
            let t = t as f32;
            let (sx, sy) = (4.0 + 3.0 * t, 4.0 + 2.0 * t);
            let side = w.min(h) as f32 / 4.0;
            let (cx, cy, r) = (w as f32 * 0.75 - 2.5 * t, h as f32 * 0.6, h as f32 / 6.0);
            image::RgbImage::from_fn(w, h, |x, y| {
                let (xf, yf) = (x as f32, y as f32);
                if xf >= sx && xf < sx + side && yf >= sy && yf < sy + side {
                    image::Rgb([220, 40, 30])
                } else if (xf - cx).powi(2) + (yf - cy).powi(2) <= r * r {
                    image::Rgb([30, 60, 210])
                } else {
                    image::Rgb([(x * 255 / w) as u8, (y * 255 / h) as u8, 120])
                }
            })
        })
        .collect()
}

/// Writes frames as `000000.png` … into `dir`.
pub fn write_frames(dir: &Path, frames: &[image::RgbImage]) {
    std::fs::create_dir_all(dir).unwrap();
    for (i, f) in frames.iter().enumerate() {
        f.save(dir.join(format!("{i:06}.png"))).unwrap();
    }
}

/// Reads a JSON file.
pub fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The entry of node `id` in a run record (`run.json`'s `nodes`).
pub fn node<'a>(record: &'a serde_json::Value, id: &str) -> &'a serde_json::Value {
    record["nodes"].as_array().unwrap().iter().find(|n| n["id"] == id).unwrap()
}

/// Writes `yaml` to `dir/name`, runs it (`--out dir/name.run`, `--overwrite`) with the
/// given `--set` overrides, and returns the process output.
pub fn run_graph(dir: &Path, name: &str, yaml: &str, sets: &[&str]) -> Output {
    let graph = dir.join(name);
    std::fs::write(&graph, yaml).unwrap();
    let out = dir.join(format!("{name}.run"));
    let mut args = vec!["run", graph.to_str().unwrap(), "--no-progress", "--overwrite", "--out", out.to_str().unwrap()];
    for s in sets {
        args.push("--set");
        args.push(s);
    }
    run(&args)
}
