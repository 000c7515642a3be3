//! `descry sweep FILE`: the variants of a graph's `sweep:` section, validated before any
//! runs, then run one after the other as `descry run` child processes into one folder each
//! under the sweep directory (resumable: finished variants are skipped, interrupted ones
//! resumed), and a results table comparing them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::Context;
use descry_graph::rundir::write_atomic;
use descry_graph::sweep::{expand, Variant};
use descry_graph::{Diagnostics, Registry, Sources};

use crate::cli::{GraphArgs, SweepArgs};
use crate::{EXIT_FAILED, EXIT_INVALID};

/// The run record (`run.json`) of a variant's run directory, if it has a readable one.
fn record(dir: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).ok()?).ok()
}

fn status_of(dir: &Path) -> Option<String> {
    record(dir)?["status"].as_str().map(str::to_string)
}

/// The `fp_image_over_pairs` means of every node that wrote `metrics.json`, by node id.
fn metrics(dir: &Path) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let Ok(nodes) = std::fs::read_dir(dir.join("nodes")) else { return out };
    let mut nodes: Vec<PathBuf> = nodes.flatten().map(|e| e.path()).collect();
    nodes.sort();
    for node in nodes {
        let Ok(text) = std::fs::read_to_string(node.join("metrics.json")) else { continue };
        let Ok(m) = serde_json::from_str::<serde_json::Value>(&text) else { continue };
        if let Some(v) = m["fp_image_over_pairs"]["mean"].as_f64() {
            out.push((node.file_name().unwrap_or_default().to_string_lossy().into_owned(), v));
        }
    }
    out
}

/// A variant's row: the variant, its run's status, wall seconds and evaluation metrics.
type Row<'a> = (&'a Variant, String, Option<f64>, Vec<(String, f64)>);

/// results.md and results.csv of the sweep: one row per variant, the values that vary,
/// status, wall time and every evaluation's mean false-positive percentile (image), rows
/// sorted by the first evaluation.
fn results(out: &Path, variants: &[Variant]) -> anyhow::Result<()> {
    let rows: Vec<Row> = variants
        .iter()
        .map(|v| {
            let dir = out.join(v.dir_name());
            let rec = record(&dir);
            let status = rec.as_ref().and_then(|r| r["status"].as_str()).unwrap_or("not run").to_string();
            let wall = rec.as_ref().and_then(|r| r["wall_ms"].as_f64()).map(|ms| ms / 1e3);
            (v, status, wall, metrics(&dir))
        })
        .collect();
    let mut columns: Vec<String> = Vec::new();
    for (_, _, _, m) in &rows {
        for (k, _) in m {
            if !columns.contains(k) {
                columns.push(k.clone());
            }
        }
    }
    let mut order: Vec<usize> = (0..rows.len()).collect();
    let key = |i: usize| rows[i].3.first().map_or(f64::INFINITY, |(_, v)| *v);
    order.sort_by(|&a, &b| key(a).total_cmp(&key(b)).then(a.cmp(&b)));
    let keys: Vec<String> =
        variants.first().map(|v| v.values.iter().map(|(k, _)| k.clone()).collect()).unwrap_or_default();
    let mut md = String::from("# Sweep results\n\nFalse-positive percentile (%, over the image, mean over pairs) of each evaluation node; sorted by the first.\n\n| variant |");
    let mut csv = String::from("variant");
    for k in keys.iter().chain(["status".to_string(), "wall_s".to_string()].iter()).chain(columns.iter()) {
        let _ = write!(md, " {k} |");
        let _ = write!(csv, ",{k}");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(keys.len() + 2 + columns.len()));
    md.push('\n');
    csv.push('\n');
    for i in order {
        let (v, status, wall, m) = &rows[i];
        let _ = write!(md, "| {} |", v.dir_name());
        let _ = write!(csv, "{}", v.dir_name());
        let mut cells: Vec<String> = v.values.iter().map(|(_, x)| x.trim_matches('"').to_string()).collect();
        cells.push(status.clone());
        cells.push(wall.map_or(String::new(), |w| format!("{w:.1}")));
        for c in &columns {
            cells.push(m.iter().find(|(k, _)| k == c).map_or(String::new(), |(_, x)| format!("{x:.2}")));
        }
        for c in &cells {
            let _ = write!(md, " {c} |");
            let _ = write!(csv, ",{c}");
        }
        md.push('\n');
        csv.push('\n');
    }
    write_atomic(&out.join("results.md"), md.as_bytes()).context("cannot write results.md")?;
    write_atomic(&out.join("results.csv"), csv.as_bytes()).context("cannot write results.csv")?;
    Ok(())
}

/// Runs `descry sweep`.
pub fn sweep(registry: &Registry, args: SweepArgs) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&args.file)
        .with_context(|| format!("cannot read the graph file `{}`", args.file.display()))?;
    let mut diags = Diagnostics::default();
    let variants = expand(&text, &mut diags);
    if diags.has_errors() {
        eprint!("{}", Sources::new(&args.file, text.clone(), Vec::new()).render_all(&diags));
        return Ok(ExitCode::from(EXIT_INVALID));
    }
    // Every variant is validated before anything runs.
    let mut invalid = 0;
    for v in &variants {
        let graph = GraphArgs {
            file: args.file.clone(),
            set: args.set.iter().cloned().chain(v.overrides.iter().cloned()).collect(),
            plugins: args.plugins.clone(),
        };
        if super::load_plan(registry, &graph).is_err() {
            eprintln!("variant {} ({}) is invalid (see above)", v.dir_name(), v.overrides.join(" "));
            invalid += 1;
        }
    }
    if invalid > 0 {
        eprintln!("error: {invalid} of {} variants are invalid; nothing was run", variants.len());
        return Ok(ExitCode::from(EXIT_INVALID));
    }
    let stem = args.file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "graph".into());
    let out = args.out.clone().unwrap_or_else(|| Path::new("runs").join(format!("{stem}-sweep")));
    if args.dry_run {
        println!("{} variants of {} (runs would go to {}):", variants.len(), args.file.display(), out.display());
        for v in &variants {
            let state = status_of(&out.join(v.dir_name())).unwrap_or_else(|| "to run".into());
            println!("  {}  {:<12} {}", v.dir_name(), state, v.overrides.join(" "));
        }
        return Ok(ExitCode::SUCCESS);
    }
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create the sweep directory `{}`", out.display()))?;
    let listing = serde_json::json!({
        "graph_file": args.file,
        "overrides": args.set,
        "variants": variants.iter().map(|v| serde_json::json!({"dir": v.dir_name(), "overrides": v.overrides})).collect::<Vec<_>>(),
    });
    write_atomic(&out.join("sweep.json"), serde_json::to_string_pretty(&listing)?.as_bytes())
        .context("cannot write sweep.json")?;
    // The children get Ctrl-C themselves (same terminal); the sweep waits for them to save.
    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    let exe = std::env::current_exe().context("cannot find the descry executable")?;
    let mut failed = 0;
    for v in &variants {
        let dir = out.join(v.dir_name());
        let mut cmd = Command::new(&exe);
        cmd.arg("run");
        match status_of(&dir).as_deref() {
            Some("succeeded") => {
                println!("{}: done before, skipped", v.dir_name());
                continue;
            }
            Some("interrupted") => {
                println!("{}: resuming", v.dir_name());
                cmd.arg("--resume").arg(&dir);
            }
            _ => {
                println!("{}: {}", v.dir_name(), v.overrides.join(" "));
                cmd.arg(&args.file).arg("--out").arg(&dir).arg("--overwrite");
            }
        }
        for s in args.set.iter().chain(&v.overrides) {
            cmd.arg("--set").arg(s);
        }
        for p in &args.plugins {
            cmd.arg("--plugin").arg(p);
        }
        if let Some(t) = args.threads {
            cmd.arg("--threads").arg(t.to_string());
        }
        if args.no_progress {
            cmd.arg("--no-progress");
        }
        let status = cmd.status().context("cannot start `descry run`")?;
        if interrupted.load(Ordering::SeqCst) || status.code() == Some(130) {
            results(&out, &variants)?;
            eprintln!("interrupted; continue with: descry sweep {} --out {}", args.file.display(), out.display());
            return Ok(ExitCode::from(130));
        }
        if !status.success() {
            eprintln!("{}: failed (its run directory says why); going on", v.dir_name());
            failed += 1;
        }
    }
    results(&out, &variants)?;
    println!("sweep: {} variants, {failed} failed; table: {}", variants.len(), out.join("results.md").display());
    Ok(if failed > 0 { ExitCode::from(EXIT_FAILED) } else { ExitCode::SUCCESS })
}
