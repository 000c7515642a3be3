//! `descry sweep FILE`: the variants of a graph's `sweep:` section, validated before any
//! runs, then run as `descry run` child processes (`--jobs` at a time) into one folder each
//! under the sweep directory (resumable: finished variants are skipped, interrupted ones
//! resumed), sharing the node cache so unchanged upstream nodes are computed once, and a
//! results table comparing them ([`results`]).

mod children;
mod existing;
mod results;
mod slurm;

use std::path::Path;
use std::process::{Command, ExitCode};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use anyhow::Context;
use descry_graph::cache::plan::plan as cache_plan;
use descry_graph::cache::{Cache, CacheKey, NodeAction};
use descry_graph::rundir::write_atomic;
use descry_graph::sweep::{expand_with, Variant};
use descry_graph::{Diagnostics, Plan, Registry, Sources};

use crate::cli::{Executor, GraphArgs, SweepArgs};
use crate::{EXIT_FAILED, EXIT_INVALID};
use children::Children;
use existing::Existing;

/// What each variant of a dry run would take from the cache: nodes cached now, and nodes
/// an earlier variant of this sweep will store.
fn print_reuse(cache: &Cache, variants: &[Variant], plans: &[Plan], states: &[Existing]) {
    let mut will_store: Vec<(CacheKey, String)> = Vec::new();
    for ((v, plan), state) in variants.iter().zip(plans).zip(states) {
        println!("  {}  {:<12} {}", v.dir_name(), state.label(), v.overrides.join(" "));
        let assumed: Vec<CacheKey> = will_store.iter().map(|(k, _)| *k).collect();
        let actions = cache_plan(plan, cache, &assumed).actions;
        let (mut cached, mut earlier, mut runs, mut idle) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (node, action) in plan.nodes.iter().zip(&actions) {
            match action {
                NodeAction::Load(..) | NodeAction::Skip(..) => {
                    match will_store.iter().find(|(k, _)| Some(k) == action.key()) {
                        Some((_, from)) => earlier.push(format!("{} ({from})", node.id)),
                        None => cached.push(node.id.clone()),
                    }
                }
                NodeAction::RunAndStore(key) => {
                    runs.push(node.id.clone());
                    will_store.push((*key, v.dir_name()));
                }
                NodeAction::Run | NodeAction::Recompute(_) => runs.push(node.id.clone()),
                NodeAction::Idle(_) => idle.push(node.id.clone()),
            }
        }
        let list = |xs: &[String]| if xs.is_empty() { "-".to_string() } else { xs.join(", ") };
        println!("        cached: {}", list(&cached));
        if !earlier.is_empty() {
            println!("        from earlier variants: {}", list(&earlier));
        }
        println!("        runs: {}", list(&runs));
        if !idle.is_empty() {
            println!("        not needed (never stored, made when a node that runs needs it): {}", list(&idle));
        }
    }
}

/// The `descry run` command line of variant `v` (None when it finished before). A variant
/// whose folder holds another graph's run (`--overwrite` given) is run again from scratch.
fn child(
    exe: &Path,
    args: &SweepArgs,
    (v, of): (&Variant, &str),
    state: &Existing,
    dir: &Path,
    threads: Option<usize>,
) -> Option<Command> {
    let mut cmd = Command::new(exe);
    cmd.arg("run");
    let same = match state {
        Existing::Same(status) => Some(status.as_str()),
        Existing::Differs(_) => {
            println!("{}{of}: held another graph's run; replaced (--overwrite)", v.dir_name());
            None
        }
        Existing::Fresh => None,
    };
    match same {
        Some("succeeded") => {
            println!("{}{of}: done before, skipped", v.dir_name());
            return None;
        }
        Some("interrupted") => {
            println!("{}{of}: resuming", v.dir_name());
            cmd.arg(&args.file).arg("--resume").arg(dir);
        }
        _ => {
            println!("{}{of}: {}", v.dir_name(), v.overrides.join(" "));
            cmd.arg(&args.file).arg("--out").arg(dir).arg("--overwrite");
        }
    }
    for p in &args.presets {
        cmd.arg("--preset").arg(p);
    }
    for s in args.set.iter().chain(&v.overrides) {
        cmd.arg("--set").arg(s);
    }
    for p in &args.plugins {
        cmd.arg("--plugin").arg(p);
    }
    if !args.only.is_empty() {
        cmd.arg("--only").arg(args.only.join(","));
    }
    if let Some(t) = threads {
        cmd.arg("--threads").arg(t.to_string());
    }
    // Several children drawing bars at once would garble the terminal.
    if args.no_progress || args.local_jobs() > 1 || args.executor == Executor::Slurm {
        cmd.arg("--no-progress");
    }
    if args.cache.no_cache {
        cmd.arg("--no-cache");
    }
    if let Some(dir) = &args.cache.cache_dir {
        cmd.arg("--cache-dir").arg(dir);
    }
    if let Some(url) = &args.cache.cache_remote {
        cmd.arg("--cache-remote").arg(url);
    }
    Some(cmd)
}

/// Warns of nodes a sweep reseeds (`seeds: {nodes: [...]}`) whose operator draws nothing
/// from its seed: every seed gives them the same result.
fn warn_seedless(variant: &Variant, plan: &Plan) {
    for o in &variant.overrides {
        let Some(id) = o.split_once('=').and_then(|(key, _)| key.strip_suffix(".seed")) else { continue };
        if let Some(node) = plan.nodes.iter().find(|n| n.id == id) {
            if !node.bound.uses_seed() {
                eprintln!(
                    "warning: the sweep's seeds name `{id}` ({}), which draws nothing from its seed: every seed gives it the same result (computed once, then loaded from the node cache); name the nodes that draw (samplers, networks, trainers)",
                    node.op.spec().name
                );
            }
        }
    }
}

/// Every variant validated into its plan (`Err`: the exit code, diagnostics printed).
fn plans(registry: &Registry, args: &SweepArgs, variants: &[Variant], color: bool) -> Result<Vec<Plan>, ExitCode> {
    let mut invalid = 0;
    let mut plans = Vec::new();
    for v in variants {
        let graph = GraphArgs {
            file: args.file.clone(),
            presets: args.presets.clone(),
            set: args.set.iter().cloned().chain(v.overrides.iter().cloned()).collect(),
            plugins: args.plugins.clone(),
        };
        let restricted = super::load_plan(registry, &graph, super::Load::running(color))
            .map(|plan| descry_graph::subset::restrict(plan, &args.only));
        match restricted {
            Ok(Ok(plan)) => plans.push(plan),
            // The same patterns fail on every variant: say so once.
            Ok(Err(e)) => {
                eprintln!("error: {e}");
                return Err(ExitCode::from(EXIT_INVALID));
            }
            Err(_) => {
                eprintln!("variant {} ({}) is invalid (see above)", v.dir_name(), v.overrides.join(" "));
                invalid += 1;
            }
        }
    }
    if invalid > 0 {
        eprintln!("error: {invalid} of {} variants are invalid; nothing was run", variants.len());
        return Err(ExitCode::from(EXIT_INVALID));
    }
    Ok(plans)
}

/// The sweep's command line, quoted for a shell, that continues it exactly.
fn continue_command(args: &SweepArgs, out: &Path) -> String {
    let mut words: Vec<String> = vec!["descry".into(), "sweep".into(), args.file.display().to_string()];
    let mut flag = |name: &str, value: String| words.extend([name.to_string(), value]);
    args.presets.iter().for_each(|p| flag("--preset", p.clone()));
    args.set.iter().for_each(|s| flag("--set", s.clone()));
    args.sweep.iter().for_each(|s| flag("--sweep", s.clone()));
    args.plugins.iter().for_each(|p| flag("--plugin", p.display().to_string()));
    if !args.only.is_empty() {
        flag("--only", args.only.join(","));
    }
    if let Some(jobs) = args.jobs {
        flag("--jobs", jobs.to_string());
    }
    if args.executor == Executor::Slurm {
        flag("--executor", "slurm".into());
    }
    if let Some(t) = args.threads {
        flag("--threads", t.to_string());
    }
    if let Some(dir) = &args.cache.cache_dir {
        flag("--cache-dir", dir.display().to_string());
    }
    if let Some(url) = &args.cache.cache_remote {
        flag("--cache-remote", url.clone());
    }
    flag("--out", out.display().to_string());
    if args.cache.no_cache {
        words.push("--no-cache".into());
    }
    if args.no_progress {
        words.push("--no-progress".into());
    }
    if let Some(m) = &args.metric {
        words.extend(["--metric".to_string(), m.clone()]);
    }
    words.extend(args.sbatch_args.iter().map(|a| format!("--sbatch-arg={a}")));
    words.iter().map(|w| super::shell_quote(w)).collect::<Vec<_>>().join(" ")
}

/// Each variant's earlier run set against this sweep; `Err` when some differ (or stray
/// variant folders remain) and `--overwrite` was not given. With it, the strays are removed.
/// `resolved` holds each variant's resolved graph as YAML.
fn check_existing(
    args: &SweepArgs,
    out: &Path,
    variants: &[Variant],
    resolved: &[String],
) -> anyhow::Result<Vec<Existing>> {
    let states: Vec<Existing> = variants
        .iter()
        .zip(resolved)
        .map(|(v, yaml)| existing::state(&out.join(v.dir_name()), yaml, &args.only))
        .collect();
    let differing: Vec<(String, String)> = variants
        .iter()
        .zip(&states)
        .filter_map(|(v, s)| match s {
            Existing::Differs(why) => Some((v.dir_name(), why.clone())),
            _ => None,
        })
        .collect();
    let strays = existing::strays(out, variants);
    if differing.is_empty() && strays.is_empty() {
        return Ok(states);
    }
    if !args.overwrite && !args.dry_run {
        anyhow::bail!(existing::refusal(out, &differing, &strays, variants.len()));
    }
    if args.dry_run {
        for s in &strays {
            println!("  {}  not a variant of this sweep (--overwrite removes it)", s.display());
        }
        return Ok(states);
    }
    for s in &strays {
        eprintln!("{}: not a variant of this sweep; removed (--overwrite)", s.display());
        std::fs::remove_dir_all(s).with_context(|| format!("cannot remove `{}`", s.display()))?;
    }
    Ok(states)
}

/// Runs `descry sweep`.
pub fn sweep(registry: &Registry, args: SweepArgs, style: crate::cli::Output) -> anyhow::Result<ExitCode> {
    if args.jobs == Some(0) {
        anyhow::bail!("--jobs must be at least 1");
    }
    if args.executor == Executor::Slurm && !args.dry_run {
        slurm::check_tools()?;
    }
    // A remote cache tier that cannot be used is an error before any variant runs.
    if args.cache.remote().is_some() && !args.dry_run {
        super::cache::open(registry, &args.cache)?;
    }
    // An unknown --metric is refused before anything runs.
    results::headline(args.metric.as_deref(), &[])?;
    let text = std::fs::read_to_string(&args.file)
        .with_context(|| format!("cannot read the graph file `{}`", args.file.display()))?;
    let mut diags = Diagnostics::default();
    let variants = expand_with(&text, &args.sweep, &mut diags);
    if diags.has_errors() {
        eprint!(
            "{}",
            Sources::new(&args.file, text.clone(), args.sweep.clone())
                .with_flag("--sweep")
                .with_color(style.color)
                .render_all(&diags)
        );
        return Ok(ExitCode::from(EXIT_INVALID));
    }
    // Every variant is validated before anything runs.
    let plans = match plans(registry, &args, &variants, style.color) {
        Ok(p) => p,
        Err(code) => return Ok(code),
    };
    if let (Some(v), Some(plan)) = (variants.first(), plans.first()) {
        warn_seedless(v, plan);
    }
    let stem = args.file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "graph".into());
    let out = args.out.clone().unwrap_or_else(|| Path::new("runs").join(format!("{stem}-sweep")));
    // Each variant's resolved graph, serialised once: compared with earlier runs here, and
    // its digest handed to the variant's run.
    let resolved: Vec<String> = plans.iter().map(|p| p.spec.resolved.to_yaml_string()).collect();
    let states = match check_existing(&args, &out, &variants, &resolved) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(EXIT_INVALID));
        }
    };
    if args.dry_run {
        println!("{} variants of {} (runs would go to {}):", variants.len(), args.file.display(), out.display());
        match super::cache::open_local(registry, &args.cache) {
            Some(cache) => print_reuse(&cache, &variants, &plans, &states),
            None => {
                for (v, state) in variants.iter().zip(&states) {
                    println!("  {}  {:<12} {}", v.dir_name(), state.label(), v.overrides.join(" "));
                }
            }
        }
        if args.executor == Executor::Slurm {
            println!("{}", slurm::dry_run_line(&args, &states));
        }
        return Ok(ExitCode::SUCCESS);
    }
    // Each variant runs exactly the graph validated here, or not at all (the file could be
    // edited while the sweep runs).
    let digests: Vec<String> = resolved.iter().map(|yaml| descry_graph::cache::key::text_sha256(yaml)).collect();
    drop(plans);
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create the sweep directory `{}`", out.display()))?;
    let listing = serde_json::json!({
        "graph_file": args.file,
        "presets": args.presets,
        "overrides": args.set,
        "sweep": args.sweep,
        "only": args.only,
        "variants": variants.iter().map(|v| serde_json::json!({"dir": v.dir_name(), "overrides": v.overrides})).collect::<Vec<_>>(),
    });
    write_atomic(&out.join("sweep.json"), serde_json::to_string_pretty(&listing)?.as_bytes())
        .context("cannot write sweep.json")?;
    let outcome = match args.executor {
        Executor::Local => run_variants(&args, &out, (&variants, &digests), &states, style)?,
        Executor::Slurm => slurm::run_variants(&args, &out, (&variants, &digests), &states, style)?,
    };
    let md = results::write(&out, &variants, args.metric.as_deref())?;
    if outcome.stopped {
        eprintln!("interrupted; continue with: {}", continue_command(&args, &out));
        return Ok(ExitCode::from(130));
    }
    print_tables(&md);
    println!(
        "sweep: {} variants, {} failed; table: {}",
        variants.len(),
        outcome.failed.len(),
        out.join("results.md").display()
    );
    Ok(if outcome.failed.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(EXIT_FAILED) })
}

/// The variants run so far in this invocation, for "variant 3/8, about 12 min left".
#[derive(Default)]
struct Tally {
    /// Seconds of the variants that ran, divided by the jobs running side by side.
    runs: Mutex<Vec<f64>>,
}

impl Tally {
    fn finished(&self, took: std::time::Duration, jobs: usize) {
        self.runs.lock().unwrap_or_else(|e| e.into_inner()).push(took.as_secs_f64() / jobs.max(1) as f64);
    }

    /// ` (variant i+1/n, about T left)`: T from the mean time of the variants run so far.
    fn label(&self, i: usize, n: usize) -> String {
        let runs = self.runs.lock().unwrap_or_else(|e| e.into_inner());
        let left = n - i;
        match runs.len() {
            0 => format!(" (variant {}/{n})", i + 1),
            k => {
                let mean = runs.iter().sum::<f64>() / k as f64;
                let eta = super::summary::duration(mean * left as f64 * 1e3);
                format!(" (variant {}/{n}, about {eta} left)", i + 1)
            }
        }
    }
}

/// The tables of `results.md`'s text (its rows and section headings), for the end of a sweep.
fn print_tables(md: &str) {
    for line in md.lines().filter(|l| l.starts_with('|') || l.starts_with("## ")) {
        println!("{line}");
    }
}

/// How the variants' runs ended.
struct Outcome {
    /// Interrupted (Ctrl-C, or a child that exited at once on a second one).
    stopped: bool,
    /// The folders of the variants that failed.
    failed: Vec<String>,
}

/// Runs the variants `--jobs` at a time until all are done or the sweep is interrupted.
fn run_variants(
    args: &SweepArgs,
    out: &Path,
    (variants, digests): (&[Variant], &[String]),
    states: &[Existing],
    style: crate::cli::Output,
) -> anyhow::Result<Outcome> {
    let children = Children::install();
    let exe = std::env::current_exe().context("cannot find the descry executable")?;
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let jobs = args.local_jobs();
    let threads = args.threads.or_else(|| (jobs > 1).then(|| (cores / jobs).max(1)));
    let next = Mutex::new(0usize);
    let failed = Mutex::new(Vec::<String>::new());
    let stopped = AtomicBool::new(false);
    let spawn_error: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    let tally = Tally::default();
    std::thread::scope(|s| {
        for _ in 0..jobs.min(variants.len().max(1)) {
            s.spawn(|| loop {
                if stopped.load(Ordering::SeqCst) || children.interrupted() {
                    return;
                }
                let i = {
                    let mut n = next.lock().unwrap_or_else(|e| e.into_inner());
                    let i = *n;
                    *n += 1;
                    i
                };
                let (Some(v), Some(state)) = (variants.get(i), states.get(i)) else { return };
                let dir = out.join(v.dir_name());
                let of = tally.label(i, variants.len());
                let Some(mut cmd) = child(&exe, args, (v, &of), state, &dir, threads) else { continue };
                cmd.args(style.child_args());
                if let Some(d) = digests.get(i) {
                    cmd.arg("--expect-resolved").arg(d);
                }
                let started = std::time::Instant::now();
                let result = children.run(&mut cmd);
                tally.finished(started.elapsed(), jobs);
                match result {
                    Ok(status) if status.code() == Some(130) => stopped.store(true, Ordering::SeqCst),
                    Ok(_) if children.interrupted() => {}
                    Ok(status) if !status.success() => {
                        eprintln!(
                            "{}: failed (see above, and its run directory when it has one); going on",
                            v.dir_name()
                        );
                        failed.lock().unwrap_or_else(|e| e.into_inner()).push(v.dir_name());
                    }
                    Ok(_) => {}
                    Err(e) => {
                        *spawn_error.lock().unwrap_or_else(|e| e.into_inner()) =
                            Some(anyhow::Error::new(e).context("cannot start `descry run`"));
                        stopped.store(true, Ordering::SeqCst);
                    }
                }
            });
        }
    });
    if let Some(e) = spawn_error.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    Ok(Outcome {
        stopped: children.interrupted() || stopped.load(Ordering::SeqCst),
        failed: failed.into_inner().unwrap_or_else(|e| e.into_inner()),
    })
}
