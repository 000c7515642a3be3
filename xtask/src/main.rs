//! `cargo xtask`: descry's developer tasks, kept out of the user's `descry` binary.
//!
//! `cargo xtask bench conv|norm|alloc|load|join` prints the kernel, allocator and cache-load
//! benchmarks: each measures descry's way against a reference in the same run and prints
//! the ratio, never an assertion.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use descry_operators::learn::fcn::{Decoder, Encoder};

mod alloc;
mod conv;
mod join;
mod load;
mod norm;
mod timing;

/// descry's developer tasks.
#[derive(Debug, Parser)]
#[command(name = "cargo xtask", version)]
struct Cli {
    /// The task.
    #[command(subcommand)]
    command: Task,
}

/// The tasks.
#[derive(Debug, Subcommand)]
enum Task {
    /// Developer benchmarks that print figures.
    Bench {
        /// Which benchmark.
        #[command(subcommand)]
        bench: Bench,
    },
}

/// The developer benchmarks.
#[derive(Debug, Subcommand)]
enum Bench {
    /// burn's `flex` convolution products against descry's im2col ones, per ResNet-34 layer
    /// shape at the 320×240 training size: ms, speed-up, largest relative difference.
    Conv,
    /// burn's training-mode batch norm on `flex` against descry's fused one, at the FCN's
    /// activation shapes: ms, speed-up, largest relative difference.
    Norm,
    /// Loading a stored float16 descriptor sequence from the node cache: decoding it from the
    /// entry's file (the cache's way) against reading the whole file first; time and memory.
    Load {
        /// Frames of the sequence.
        #[arg(long, default_value_t = 30)]
        frames: usize,
        /// Frame size WIDTHxHEIGHT.
        #[arg(long, default_value = "640x480", value_parser = parse_size)]
        size: (u32, u32),
        /// Channels per pixel.
        #[arg(long, default_value_t = 64)]
        dim: usize,
        /// Rounds, each loading both ways.
        #[arg(long, default_value_t = 3)]
        rounds: usize,
    },
    /// Reading `model.ensemble`'s joined descriptor images (views of their inputs) against
    /// reading the stored float16 copy they stand for: ms a frame and the ratio.
    Join {
        /// Frames read per measurement.
        #[arg(long, default_value_t = 4)]
        frames: usize,
        /// Frame size WIDTHxHEIGHT.
        #[arg(long, default_value = "640x480", value_parser = parse_size)]
        size: (u32, u32),
        /// Joined inputs.
        #[arg(long, default_value_t = 6)]
        parts: usize,
        /// Channels of each input.
        #[arg(long, default_value_t = 16)]
        dim: usize,
        /// Rounds, each reading both ways.
        #[arg(long, default_value_t = 5)]
        rounds: usize,
    },
    /// glibc's malloc settings and the training step: `descry bench train --json` in child
    /// processes under glibc's defaults and with large buffers kept on the heap
    /// (`MALLOC_MMAP_MAX_=0`, no trimming), in alternating rounds; prints time, page faults
    /// and CPU times of each, and the paired ratios.
    Alloc {
        /// The `descry` executable to run (default: the one beside this program, which
        /// `cargo build --release` puts there).
        #[arg(long)]
        descry: Option<PathBuf>,
        /// Frame size WIDTHxHEIGHT.
        #[arg(long, default_value = "640x480", value_parser = parse_size)]
        size: (u32, u32),
        /// Encoder: resnet18, resnet34 or mobilenetv2.
        #[arg(long, value_parser = Encoder::parse, default_value = "resnet34")]
        encoder: Encoder,
        /// Decoder layout: plain, batchnorm or resize (descry's paper-size one).
        #[arg(long, value_parser = Decoder::parse, default_value = "resize")]
        decoder: Decoder,
        /// Timed steps per child process.
        #[arg(long, default_value_t = 4)]
        steps: usize,
        /// Untimed warm-up steps per child process.
        #[arg(long, default_value_t = 1)]
        warmup: usize,
        /// Rounds; each runs one child per setting, the order alternating between rounds.
        #[arg(long, default_value_t = 3)]
        rounds: usize,
    },
}

/// `WIDTHxHEIGHT` → (width, height).
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once('x').ok_or_else(|| format!("`{s}`: give WIDTHxHEIGHT, e.g. 640x480"))?;
    let side =
        |v: &str| v.parse::<u32>().ok().filter(|&v| v > 0).ok_or_else(|| format!("`{s}`: sides are positive integers"));
    Ok((side(w)?, side(h)?))
}

/// The `descry` executable beside this program's, refused with what to do when it is missing.
fn sibling_descry() -> anyhow::Result<PathBuf> {
    let me = std::env::current_exe()?;
    let exe = me.with_file_name(format!("descry{}", std::env::consts::EXE_SUFFIX));
    anyhow::ensure!(
        exe.is_file(),
        "no `descry` executable beside `{}`: build it with the same profile first (`cargo build --release`), or \
         name one with --descry",
        me.display()
    );
    Ok(exe)
}

fn bench(b: Bench) -> anyhow::Result<()> {
    match b {
        Bench::Conv => conv::print_products(),
        Bench::Norm => norm::print_batch_norm(),
        Bench::Load { frames, size, dim, rounds } => {
            let mut registry = descry_graph::Registry::new();
            descry_operators::register_codecs(&mut registry);
            let b = load::LoadBench { frames: frames.max(1), size, dim: dim.max(1), rounds: rounds.max(1) };
            load::run(&registry, &b)?
        }
        Bench::Join { frames, size, parts, dim, rounds } => join::run(&join::JoinBench {
            frames: frames.max(1),
            size,
            parts: parts.max(1),
            dim: dim.max(1),
            rounds: rounds.max(1),
        })?,
        Bench::Alloc { descry, size, encoder, decoder, steps, warmup, rounds } => alloc::run(&alloc::AllocBench {
            descry: match descry {
                Some(d) => d,
                None => sibling_descry()?,
            },
            size: (size.0 as usize, size.1 as usize),
            encoder,
            decoder,
            steps: steps.max(1),
            warmup,
            rounds: rounds.max(1),
        })?,
    }
    Ok(())
}

fn main() -> ExitCode {
    let Task::Bench { bench: b } = Cli::parse().command;
    match bench(b) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
