//! `descry run`: validate, create the run directory, execute, record `run.json`.

use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::Context;
use descry_graph::rundir::RunDir;
use descry_graph::scheduler::NodeStatus;
use descry_graph::{ProgressHub, Registry, RunOptions, RunReport};
use serde_json::json;

use crate::cli::{Output, RunArgs};
use crate::{logging, EXIT_FAILED, EXIT_INVALID};

/// Runs a graph end to end, talking as `out` says (`-q`: no progress bars, warnings only).
pub fn run(registry: &Registry, mut args: RunArgs, out: Output) -> anyhow::Result<ExitCode> {
    if out.quiet {
        args.no_progress = true;
    }
    if let Some(backend) = &args.backend {
        let extra = backend_overrides(registry, &args.graph, backend);
        args.graph.set.extend(extra);
    }
    let plan = match super::load_plan(registry, &args.graph, super::Load::running(out.color)) {
        Ok(p) => p,
        Err(code) => return Ok(code),
    };
    let plan = match descry_graph::subset::restrict(plan, &args.only) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(EXIT_INVALID));
        }
    };
    let threads = match args.threads {
        Some(0) => anyhow::bail!("--threads must be at least 1"),
        Some(n) => n,
        None => std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
    };
    let resolved = plan.spec.resolved.to_yaml_string();
    if let Some(want) = &args.expect_resolved {
        if descry_graph::cache::key::text_sha256(&resolved) != *want {
            eprintln!(
                "error: `{}` resolves to another graph than when the sweep validated it (was it edited during \
                 the sweep?); this variant was not run\n  = help: run the sweep again: it validates the file as \
                 it is now",
                args.graph.file.display()
            );
            return Ok(ExitCode::from(EXIT_INVALID));
        }
    }
    let extension = match &args.extend {
        Some(old) => Some(super::extend::plan(registry, &args, &plan, old, out.color)?),
        None => None,
    };
    // The cache (its remote tier checked) before the run directory: a remote that cannot
    // be used leaves nothing behind.
    let cache = super::cache::open(registry, &args.cache)?;
    // The record the resumed run left (`null` for a new run).
    let previous = args.resume.as_deref().map_or(serde_json::Value::Null, previous_record);
    let (run_dir, resumed) = prepare_dir(&args, &plan, &resolved, &previous)?;
    let progress = ProgressHub::new(!args.no_progress);
    logging::init(&out.log_filter(&args.log), out.color, progress.multi(), Some(&run_dir.root().join("log.txt")))?;
    let interrupt = Arc::new(AtomicBool::new(false));
    install_interrupt_handler(&interrupt);
    if let (Some(ext), Some(old)) = (&extension, &args.extend) {
        super::extend::carry(ext, old, run_dir.root())?;
    }
    run_dir.write("graph.yaml", resolved.as_bytes())?;
    let mut header = header(&args, &plan, threads, resumed, &previous);
    header["cache"] = json!(cache.as_ref().map(|c| c.root().to_path_buf()));
    write_record(&run_dir, &header, "running", None)?;
    tracing::info!(graph = %plan.spec.name, nodes = plan.nodes.len(), threads, dir = %run_dir.root().display(), "run started");

    let opts = RunOptions {
        threads,
        run_dir: run_dir.root().to_path_buf(),
        progress,
        interrupt: interrupt.clone(),
        // A run extending another resumes from the state carried into it.
        resume: args.resume.is_some() || extension.is_some(),
        keep_going: args.keep_going,
        cache,
    };
    let report = descry_graph::execute(&plan, &opts)?;
    if let Some(cache) = &opts.cache {
        super::cache::trim(registry, cache);
    }
    let interrupted = interrupt.load(Ordering::SeqCst) && report.failures().next().is_none();
    let status = match (report.succeeded(), interrupted) {
        (true, _) => "succeeded",
        (false, true) => "interrupted",
        (false, false) => "failed",
    };
    write_record(&run_dir, &header, status, Some(&report))?;
    Ok(finish(&args, &report, &run_dir, interrupted))
}

/// The run directory: the interrupted run's (`--resume`), or a new one, with how often the
/// run was resumed.
fn prepare_dir(
    args: &RunArgs,
    plan: &descry_graph::Plan,
    resolved: &str,
    previous: &serde_json::Value,
) -> anyhow::Result<(RunDir, u64)> {
    if let Some(dir) = &args.resume {
        return Ok((open_for_resume(dir, resolved)?, previous["resumed"].as_u64().unwrap_or(0) + 1));
    }
    let out = args.out.clone().unwrap_or_else(|| RunDir::default_path(Path::new("runs"), &plan.spec.name));
    if let Some(old) = &args.extend {
        let same = old.canonicalize().ok().is_some_and(|o| out.canonicalize().is_ok_and(|n| n == o));
        if same {
            anyhow::bail!("--extend needs another --out than `{}`: the earlier run stays as it is", old.display());
        }
    }
    // The OS error is part of the message, once; only an occupied folder is something
    // --overwrite can help with.
    let dir = RunDir::create(&out, args.overwrite).map_err(|e| match e {
        descry_graph::rundir::RunDirError::Occupied(_) => {
            anyhow::anyhow!("{e}; pass --overwrite to replace it, or another --out")
        }
        other => anyhow::anyhow!("cannot prepare the run directory: {other}"),
    })?;
    Ok((dir, 0))
}

/// The fields of `run.json` that the run knows before it starts.
fn header(
    args: &RunArgs,
    plan: &descry_graph::Plan,
    threads: usize,
    resumed: u64,
    previous: &serde_json::Value,
) -> serde_json::Value {
    let started_unix = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    json!({
        "format": 1,
        "descry_version": env!("CARGO_PKG_VERSION"),
        "graph": plan.spec.name,
        "graph_file": args.graph.file.canonicalize().unwrap_or(args.graph.file.clone()),
        "presets": args.graph.presets,
        "overrides": args.graph.set,
        "only": args.only,
        "seed": plan.spec.seed,
        "threads": threads,
        "started_unix": started_unix,
        "resumed": resumed,
        // Kept through resumptions of an extended run.
        "extended_from": match &args.extend {
            Some(old) => json!(old),
            None => previous["extended_from"].clone(),
        },
    })
}

/// Prints the table, the failures and, for an interrupted run, the command that continues
/// it; returns the exit code.
fn finish(args: &RunArgs, report: &RunReport, run_dir: &RunDir, interrupted: bool) -> ExitCode {
    print_summary(report);
    println!("run directory: {}", run_dir.root().display());
    for f in report.failures() {
        eprintln!("error: node `{}` ({}) failed: {}", f.id, f.op, f.error.as_deref().unwrap_or("unknown error"));
        if let Some(help) = &f.help {
            eprintln!("  = help: {help}");
        }
    }
    if report.succeeded() {
        return ExitCode::SUCCESS;
    }
    let cancelled = report.nodes.iter().filter(|n| n.status == NodeStatus::Cancelled).count();
    if cancelled > 0 {
        eprintln!("{cancelled} node(s) cancelled; outputs of finished nodes are kept in the run directory");
    }
    if interrupted {
        let q = |w: &str| super::shell_quote(w);
        let presets: String = args.graph.presets.iter().map(|p| format!(" --preset {}", q(p))).collect();
        let sets: String = args.graph.set.iter().map(|s| format!(" --set {}", q(s))).collect();
        let only: String = args.only.iter().map(|n| format!(" --only {}", q(n))).collect();
        eprintln!(
            "interrupted; continue with: descry run {}{presets}{sets}{only} --resume {}",
            q(&args.graph.file.display().to_string()),
            q(&run_dir.root().display().to_string())
        );
    }
    ExitCode::from(EXIT_FAILED)
}

/// `--set <node>.params.backend=<backend>` for every node whose operator has a `backend`
/// param (a graph that does not load gets none: its errors are reported by the real load).
fn backend_overrides(registry: &Registry, graph: &crate::cli::GraphArgs, backend: &str) -> Vec<String> {
    let loaded = descry_graph::load_with(&graph.file, &graph.presets, &graph.set);
    let Some(spec) = loaded.spec else { return Vec::new() };
    spec.nodes
        .iter()
        .filter(|n| registry.get(&n.op).is_some_and(|op| op.spec().params.iter().any(|p| p.name == "backend")))
        .map(|n| format!("{}.params.backend={backend}", n.id))
        .collect()
}

/// Opens the run directory of an interrupted run, refusing one that holds no run or whose
/// graph differs from the one given now.
fn open_for_resume(dir: &Path, resolved: &str) -> anyhow::Result<RunDir> {
    let record = dir.join("run.json");
    if !record.is_file() {
        anyhow::bail!("`{}` holds no run to resume (no run.json); start one with `descry run GRAPH`", dir.display());
    }
    let graph = dir.join("graph.yaml");
    let before = std::fs::read_to_string(&graph).with_context(|| format!("cannot read `{}`", graph.display()))?;
    if before != resolved {
        let line = before
            .lines()
            .zip(resolved.lines())
            .position(|(a, b)| a != b)
            .map(|i| i + 1)
            .unwrap_or_else(|| before.lines().count().min(resolved.lines().count()) + 1);
        anyhow::bail!(
            "the graph differs from the one `{}` was started with (first at line {line} of its graph.yaml); pass the \
             same graph file, presets and --set overrides, or start a new run",
            dir.display()
        );
    }
    Ok(RunDir::open(dir)?)
}

/// The record (`run.json`) a run in `dir` left, or `null` when it cannot be read.
fn previous_record(dir: &Path) -> serde_json::Value {
    std::fs::read_to_string(dir.join("run.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .unwrap_or(serde_json::Value::Null)
}

/// First Ctrl-C: ask nodes to stop (training saves its state); second: exit at once.
fn install_interrupt_handler(flag: &Arc<AtomicBool>) {
    let flag = flag.clone();
    let result = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted again: exiting without waiting for nodes");
            std::process::exit(130);
        }
        eprintln!("\ninterrupting: running nodes stop at their next check (press Ctrl-C again to exit at once)");
    });
    if let Err(e) = result {
        tracing::warn!(error = %e, "cannot install the Ctrl-C handler; an interrupt will not save training state");
    }
}

fn write_record(
    dir: &RunDir,
    header: &serde_json::Value,
    status: &str,
    report: Option<&RunReport>,
) -> anyhow::Result<()> {
    let mut record = header.clone();
    record["status"] = json!(status);
    if let Some(r) = report {
        record["wall_ms"] = json!(r.wall_ms);
        record["nodes"] = serde_json::to_value(&r.nodes)?;
        record["cache_hits"] = json!(r.cache_hits());
        record["cache_corrupt"] = json!(r.cache_corrupt);
    }
    dir.write("run.json", serde_json::to_string_pretty(&record)?.as_bytes())?;
    Ok(())
}

fn print_summary(report: &RunReport) {
    for line in super::summary::lines(report) {
        println!("{line}");
    }
}
