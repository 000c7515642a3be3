//! `cargo xtask bench alloc`: does keeping large buffers on glibc's heap speed up training?
//!
//! glibc's malloc serves every request above its mmap threshold (which grows to at most
//! 32 MiB) with a fresh `mmap`, and unmaps it on free. A 640×480 training step allocates
//! hundreds of activation and gradient buffers larger than that, so every step faults each
//! of their pages in anew and the kernel zeroes them. With `MALLOC_MMAP_MAX_=0` and a trim
//! threshold no run reaches, freed buffers stay in the heap for the next step instead.
//!
//! The benchmark runs `descry bench train --json` as child processes, one per setting in
//! each round, the order alternating between rounds so that a drift of the machine's speed
//! does not favour one setting; each child's page faults and CPU times come from the kernel's
//! accounting of waited-for children. glibc reads the `MALLOC_*_` variables at start-up, so
//! the settings cannot be compared inside one process.

use std::process::Command;

use anyhow::{bail, Context};
use descry_operators::learn::fcn::{Decoder, Encoder};

/// Settings of the allocator benchmark.
pub struct AllocBench {
    /// The `descry` executable the children run.
    pub descry: std::path::PathBuf,
    /// Frame size (width, height).
    pub size: (usize, usize),
    /// Encoder.
    pub encoder: Encoder,
    /// Decoder layout.
    pub decoder: Decoder,
    /// Timed steps per child.
    pub steps: usize,
    /// Untimed steps per child first.
    pub warmup: usize,
    /// Rounds (one child per setting each).
    pub rounds: usize,
}

/// The variables of the heap-retaining setting: no mmap for large buffers, no trimming
/// below 64 GiB of free heap, and each heap extension 512 MiB larger than asked for.
const RETAIN: [(&str, &str); 3] =
    [("MALLOC_MMAP_MAX_", "0"), ("MALLOC_TRIM_THRESHOLD_", "68719476736"), ("MALLOC_TOP_PAD_", "536870912")];

/// Variables that would change the allocator of either child; removed from both.
const CLEARED: [&str; 5] =
    ["MALLOC_MMAP_MAX_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_", "MALLOC_MMAP_THRESHOLD_", "GLIBC_TUNABLES"];

/// One child's figures.
struct Child {
    median_ms: f64,
    min_ms: f64,
    peak_mib: Option<f64>,
    minor_faults: i64,
    user_s: f64,
    system_s: f64,
}

/// CPU seconds of a `timeval`.
fn seconds(t: libc::timeval) -> f64 {
    t.tv_sec as f64 + t.tv_usec as f64 / 1e6
}

/// The kernel's totals over this process's waited-for children.
fn children_usage() -> libc::rusage {
    // SAFETY: `getrusage` only writes the struct it is given; all-zero is a valid rusage.
    unsafe {
        let mut usage: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage);
        usage
    }
}

/// Runs one child under `retain` or glibc's defaults and reads its JSON line.
fn child(b: &AllocBench, retain: bool) -> anyhow::Result<Child> {
    let mut command = Command::new(&b.descry);
    command
        .args(["bench", "train", "--json", "--backends", "flex"])
        .args(["--sizes", &format!("{}x{}", b.size.0, b.size.1)])
        .args(["--encoder", b.encoder.name(), "--decoder", b.decoder.name()])
        .args(["--steps", &b.steps.to_string(), "--warmup", &b.warmup.to_string()]);
    for name in CLEARED {
        command.env_remove(name);
    }
    if retain {
        command.envs(RETAIN);
    }
    let before = children_usage();
    let out = command
        .output()
        .with_context(|| format!("cannot run `{}` as the benchmark's child process", b.descry.display()))?;
    let after = children_usage();
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        bail!("the child `descry bench train --json` failed ({}): {}", out.status, stderr.trim());
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().rev().find(|l| l.starts_with('{')).context("the child printed no JSON line")?;
    let v: serde_json::Value = serde_json::from_str(line).context("the child's JSON line is unreadable")?;
    if let Some(e) = v["error"].as_str() {
        bail!("the child could not measure: {e}");
    }
    Ok(Child {
        median_ms: v["median_ms"].as_f64().context("the child printed no median_ms")?,
        min_ms: v["min_ms"].as_f64().context("the child printed no min_ms")?,
        peak_mib: v["peak_mib"].as_f64(),
        minor_faults: after.ru_minflt - before.ru_minflt,
        user_s: seconds(after.ru_utime) - seconds(before.ru_utime),
        system_s: seconds(after.ru_stime) - seconds(before.ru_stime),
    })
}

/// Geometric mean of positive ratios.
fn geometric_mean(ratios: &[f64]) -> f64 {
    (ratios.iter().map(|r| r.ln()).sum::<f64>() / ratios.len() as f64).exp()
}

/// Prints one child's row.
fn row(round: usize, name: &str, c: &Child) {
    let peak = c.peak_mib.map(|m| format!("{m:.0} MiB")).unwrap_or_else(|| "-".into());
    println!(
        "  {round:>5}  {name:>7}  {:>9.1}  {:>8.1}  {peak:>9}  {:>12}  {:>6.1}  {:>6.1}",
        c.median_ms, c.min_ms, c.minor_faults, c.user_s, c.system_s
    );
}

/// Runs the benchmark and prints its table.
pub fn run(b: &AllocBench) -> anyhow::Result<()> {
    if !cfg!(all(target_os = "linux", target_env = "gnu")) {
        bail!("`cargo xtask bench alloc` compares glibc malloc settings; this build does not use glibc");
    }
    let retain = RETAIN.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ");
    println!(
        "glibc malloc settings, training step of the {:?} FCN ({} decoder) at {}×{}, flex; {} rounds of one \
         child process per setting, order alternating; each child: {} timed steps after {} warm-up",
        b.encoder,
        b.decoder.name(),
        b.size.0,
        b.size.1,
        b.rounds,
        b.steps,
        b.warmup
    );
    println!("  default: glibc's own; retain: {retain}");
    println!(
        "  {:>5}  {:>7}  {:>9}  {:>8}  {:>9}  {:>12}  {:>6}  {:>6}",
        "round", "setting", "ms/step", "min ms", "peak", "minor faults", "user s", "sys s"
    );
    let (mut median_ratios, mut min_ratios) = (Vec::new(), Vec::new());
    for round in 1..=b.rounds {
        // Odd rounds run glibc's defaults first, even ones the retaining setting.
        let retain_first = round % 2 == 0;
        let name = |retain: bool| if retain { "retain" } else { "default" };
        let first = child(b, retain_first)?;
        row(round, name(retain_first), &first);
        let second = child(b, !retain_first)?;
        row(round, name(!retain_first), &second);
        let (default, kept) = if retain_first { (&second, &first) } else { (&first, &second) };
        median_ratios.push(kept.median_ms / default.median_ms);
        min_ratios.push(kept.min_ms / default.min_ms);
    }
    let list = |v: &[f64]| v.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>().join(", ");
    println!(
        "  retain / default per round: median {} (geometric mean {:.2}×); fastest step {} ({:.2}×)",
        list(&median_ratios),
        geometric_mean(&median_ratios),
        list(&min_ratios),
        geometric_mean(&min_ratios)
    );
    Ok(())
}
