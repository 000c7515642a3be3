//! `descry sweep --executor slurm`: the variants still to run become one Slurm job array.
//! Each array task runs its variant's `descry run` line (the one a local sweep would run)
//! into the sweep directory, which the compute nodes must share, and records its exit status
//! in `slurm/<job>_<task>.rc`; the sweep waits for the array with `squeue`, then gathers the
//! results from each variant's `run.json` like a local sweep. Ctrl-C cancels the tasks not
//! yet started and sends SIGINT to the running ones (they save their state and stop, so
//! running the sweep again resumes them); a second Ctrl-C cancels everything at once.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context};
use descry_graph::rundir::write_atomic;
use descry_graph::sweep::Variant;

use super::existing::Existing;
use super::{child, Outcome};
use crate::cli::SweepArgs;

/// Slurm's commands the executor calls.
const TOOLS: [&str; 3] = ["sbatch", "squeue", "scancel"];

/// How often the array's state is asked for.
const POLL: Duration = Duration::from_secs(2);

/// `squeue` failures in a row (one per poll) after which the sweep stops waiting.
const MAX_POLL_FAILURES: usize = 30;

/// Where `name` is on PATH.
fn which(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|dir| dir.join(name)).find(|p| p.is_file())
}

/// Fails, before anything is validated or submitted, when Slurm's commands are not on PATH.
pub fn check_tools() -> anyhow::Result<()> {
    let missing: Vec<&str> = TOOLS.iter().copied().filter(|t| which(t).is_none()).collect();
    if !missing.is_empty() {
        let names: Vec<String> = missing.iter().map(|m| format!("`{m}`")).collect();
        let list = match names.split_last() {
            Some((last, [])) => format!("{last} is"),
            Some((last, rest)) => format!("{} and {last} are", rest.join(", ")),
            None => String::new(),
        };
        bail!(
            "--executor slurm submits the sweep with Slurm's sbatch (waits with squeue, stops with scancel), and \
             {list} not on PATH; nothing was submitted\n  = help: run on a machine with Slurm's client commands \
             (Debian: slurm-client) that can reach the cluster's controller, or drop --executor slurm to run the \
             sweep here"
        );
    }
    Ok(())
}

/// One variant to submit: its index (the array task id), folder name and command line.
struct Task {
    index: usize,
    dir: String,
    line: String,
}

/// The command line, quoted for bash, that runs variant `v` in its array task with the
/// descry executable `exe` (None when the variant finished before).
fn task_line(
    (exe, args): (&Path, &SweepArgs),
    (v, state): (&Variant, &Existing),
    dir: &Path,
    digest: &str,
    style: crate::cli::Output,
) -> Option<String> {
    let mut cmd = child(exe, args, (v, ""), state, dir, args.threads)?;
    // A task's output goes to its log file: no colour codes there.
    cmd.args(crate::cli::Output { color: false, ..style }.child_args());
    cmd.arg("--expect-resolved").arg(digest);
    let words = std::iter::once(cmd.get_program()).chain(cmd.get_args());
    Some(words.map(|w| super::super::shell_quote(&w.to_string_lossy())).collect::<Vec<_>>().join(" "))
}

/// The batch script of the array: a `case` on the task id, each running one variant. With
/// no `--threads`, a task runs with the CPUs Slurm gave it (`--cpus-per-task`).
fn script(tasks: &[Task], rc_dir: &Path, threads_given: bool) -> String {
    let mut text = String::from(
        "#!/bin/bash\n# Written by `descry sweep --executor slurm`: one array task per variant of the sweep.\nset -u\n",
    );
    text.push_str("extra=()\n");
    if !threads_given {
        text.push_str("if [ -n \"${SLURM_CPUS_PER_TASK:-}\" ]; then extra=(--threads \"$SLURM_CPUS_PER_TASK\"); fi\n");
    }
    text.push_str("case \"$SLURM_ARRAY_TASK_ID\" in\n");
    for t in tasks {
        text.push_str(&format!("  {})  # {}\n    {} \"${{extra[@]}}\" ;;\n", t.index, t.dir, t.line));
    }
    text.push_str("  *) echo \"descry sweep: no variant for array task $SLURM_ARRAY_TASK_ID\" >&2; exit 2 ;;\nesac\n");
    let rc = super::super::shell_quote(&rc_dir.display().to_string());
    text.push_str(&format!(
        "rc=$?\nf={rc}/\"${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}\"\nprintf '%s\\n' \"$rc\" > \"$f.tmp\" && mv \"$f.tmp\" \"$f.rc\"\nexit \"$rc\"\n"
    ));
    text
}

/// The sweep directory as an absolute path (array tasks may start elsewhere).
fn absolute(out: &Path) -> anyhow::Result<PathBuf> {
    if out.is_absolute() {
        return Ok(out.to_path_buf());
    }
    Ok(std::env::current_dir().context("cannot read the current directory")?.join(out))
}

/// Submits the array; returns its job id.
fn submit(args: &SweepArgs, tasks: &[Task], script_path: &Path, log_dir: &Path) -> anyhow::Result<String> {
    let cwd = std::env::current_dir().context("cannot read the current directory")?;
    let stem = args.file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "graph".into());
    let indices: Vec<String> = tasks.iter().map(|t| t.index.to_string()).collect();
    let mut array = indices.join(",");
    if let Some(n) = args.jobs {
        array.push_str(&format!("%{n}"));
    }
    let mut cmd = Command::new("sbatch");
    cmd.arg("--parsable")
        .arg(format!("--job-name=descry-{stem}"))
        .arg(format!("--array={array}"))
        .arg(format!("--output={}", log_dir.join("%A_%a.log").display()))
        .arg(format!("--chdir={}", cwd.display()))
        .args(&args.sbatch_args)
        .arg(script_path);
    let output = cmd.output().context("cannot start `sbatch`")?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() {
        bail!(
            "sbatch refused the sweep's job array ({}): {}\n  = help: check the --sbatch-arg options and that the \
             controller is reachable (`sinfo`); nothing was submitted",
            output.status,
            stderr.trim()
        );
    }
    let id = stdout.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch printed no job id (stdout `{}`, stderr `{}`)", stdout.trim(), stderr.trim());
    }
    Ok(id)
}

/// The array's tasks still queued or running, by state (`squeue`); `Ok(None)` once the job
/// is gone from the queue.
fn queued(job: &str) -> anyhow::Result<Option<Vec<String>>> {
    let output =
        Command::new("squeue").args(["-h", "-r", "-j", job, "-o", "%T"]).output().context("cannot start `squeue`")?;
    if !output.status.success() {
        let stderr = String::from_utf8_lossy(&output.stderr);
        if stderr.contains("Invalid job id") {
            return Ok(None);
        }
        bail!("squeue failed ({}): {}", output.status, stderr.trim());
    }
    let states: Vec<String> = String::from_utf8_lossy(&output.stdout).lines().map(|l| l.trim().to_string()).collect();
    Ok((!states.is_empty()).then_some(states))
}

/// Runs `scancel` with `flags` on the job, warning when it fails.
fn scancel(job: &str, flags: &[&str]) {
    match Command::new("scancel").args(flags).arg(job).output() {
        Ok(o) if o.status.success() => {}
        Ok(o) => eprintln!("warning: scancel {} {job}: {}", flags.join(" "), String::from_utf8_lossy(&o.stderr).trim()),
        Err(e) => eprintln!("warning: cannot start scancel: {e}"),
    }
}

/// The Ctrl-C count, from a handler of its own (no child processes to pass signals to here).
fn install_interrupts() -> Arc<AtomicUsize> {
    let count = Arc::new(AtomicUsize::new(0));
    let handler = count.clone();
    if let Err(e) = ctrlc::set_handler(move || {
        handler.fetch_add(1, Ordering::SeqCst);
    }) {
        tracing::warn!(error = %e, "cannot install the Ctrl-C handler; an interrupt will not reach the job array");
    }
    count
}

/// Waits until the array has left the queue; returns whether it was interrupted.
fn wait(job: &str, total: usize, interrupts: &AtomicUsize) -> anyhow::Result<bool> {
    let (mut handled, mut failures, mut last) = (0usize, 0usize, String::new());
    loop {
        let seen = interrupts.load(Ordering::SeqCst);
        if seen > handled {
            if handled == 0 {
                eprintln!(
                    "\ninterrupting the sweep: Slurm job {job}'s tasks not started are cancelled, running ones save \
                     their state and stop (Ctrl-C again to cancel them at once)"
                );
                scancel(job, &["--state=PENDING"]);
                scancel(job, &["--signal=INT", "--full"]);
            }
            if seen > 1 {
                scancel(job, &[]);
                return Ok(true);
            }
            handled = seen;
        }
        match queued(job) {
            Ok(None) => return Ok(handled > 0),
            Ok(Some(states)) => {
                failures = 0;
                let running = states.iter().filter(|s| s.as_str() == "RUNNING").count();
                let pending = states.iter().filter(|s| s.as_str() == "PENDING").count();
                let line = format!(
                    "slurm job {job}: {running} running, {pending} pending, {} ended (of {total})",
                    total.saturating_sub(states.len())
                );
                if line != last {
                    println!("{line}");
                    last = line;
                }
            }
            Err(e) => {
                failures += 1;
                if failures >= MAX_POLL_FAILURES {
                    return Err(e.context(format!(
                        "lost touch with Slurm while waiting for job {job}; its tasks may still run: run the sweep \
                         again later to gather their results"
                    )));
                }
            }
        }
        std::thread::sleep(POLL);
    }
}

/// The last lines of a task's log, indented, for a failure's report.
fn log_tail(log: &Path, lines: usize) -> String {
    let Ok(text) = std::fs::read_to_string(log) else { return String::new() };
    let all: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    all[all.len().saturating_sub(lines)..].iter().map(|l| format!("\n    | {l}")).collect()
}

/// The submitted variants that did not succeed, each reported with its job, task and log.
fn gather(job: &str, tasks: &[Task], slurm_dir: &Path, stopped: bool) -> Vec<String> {
    let mut failed = Vec::new();
    for t in tasks {
        let rc_file = slurm_dir.join(format!("{job}_{}.rc", t.index));
        let log = slurm_dir.join(format!("{job}_{}.log", t.index));
        let rc = std::fs::read_to_string(&rc_file).ok().and_then(|s| s.trim().parse::<i32>().ok());
        let why = match rc {
            Some(0) => continue,
            Some(130) if stopped => continue,
            Some(code) => format!("exited with status {code}"),
            None if stopped => continue,
            None => "ended without an exit status (cancelled, out of time, or its node failed)".to_string(),
        };
        eprintln!(
            "{}: failed in Slurm job {job}_{} (array job {job}, task {}): {why}; its log: {}{}",
            t.dir,
            t.index,
            t.index,
            log.display(),
            log_tail(&log, 5)
        );
        failed.push(t.dir.clone());
    }
    failed
}

/// What `--dry-run` says a Slurm sweep would submit.
pub(super) fn dry_run_line(args: &SweepArgs, states: &[Existing]) -> String {
    let todo: Vec<String> = states
        .iter()
        .enumerate()
        .filter(|(_, s)| !matches!(s, Existing::Same(status) if status == "succeeded"))
        .map(|(i, _)| i.to_string())
        .collect();
    if todo.is_empty() {
        return "--executor slurm: every variant is done; nothing would be submitted".into();
    }
    let cap = args.jobs.map(|n| format!("%{n}")).unwrap_or_default();
    let extra: String = args.sbatch_args.iter().map(|a| format!(" {a}")).collect();
    format!(
        "--executor slurm: would submit one job array of {} task(s): sbatch --array={}{cap}{extra} …/slurm/sweep.sh",
        todo.len(),
        todo.join(",")
    )
}

/// Submits the variants not yet done as one job array and waits for it.
pub(super) fn run_variants(
    args: &SweepArgs,
    out: &Path,
    (variants, digests): (&[Variant], &[String]),
    states: &[Existing],
    style: crate::cli::Output,
) -> anyhow::Result<Outcome> {
    let abs = absolute(out)?;
    let exe = std::env::current_exe().context("cannot find the descry executable")?;
    let mut tasks = Vec::new();
    for (i, (v, state)) in variants.iter().zip(states).enumerate() {
        let digest = digests.get(i).map(String::as_str).unwrap_or("");
        if let Some(line) = task_line((&exe, args), (v, state), &abs.join(v.dir_name()), digest, style) {
            tasks.push(Task { index: i, dir: v.dir_name(), line });
        }
    }
    if tasks.is_empty() {
        return Ok(Outcome { stopped: false, failed: Vec::new() });
    }
    let slurm_dir = abs.join("slurm");
    std::fs::create_dir_all(&slurm_dir).with_context(|| format!("cannot create `{}`", slurm_dir.display()))?;
    let script_path = slurm_dir.join("sweep.sh");
    write_atomic(&script_path, script(&tasks, &slurm_dir, args.threads.is_some()).as_bytes())
        .with_context(|| format!("cannot write `{}`", script_path.display()))?;
    let interrupts = install_interrupts();
    let job = submit(args, &tasks, &script_path, &slurm_dir)?;
    println!(
        "submitted Slurm job {job}: {} array task(s){}, logs in {}",
        tasks.len(),
        args.jobs.map(|n| format!(", at most {n} at a time")).unwrap_or_default(),
        slurm_dir.display()
    );
    let stopped = wait(&job, tasks.len(), &interrupts)?;
    let failed = gather(&job, &tasks, &slurm_dir, stopped);
    Ok(Outcome { stopped, failed })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_script_runs_one_variant_per_task_and_records_its_status() {
        let tasks = vec![
            Task { index: 0, dir: "v000".into(), line: "/bin/descry run g.yaml --set 'a=1 2'".into() },
            Task { index: 3, dir: "v003".into(), line: "/bin/descry run g.yaml".into() },
        ];
        let text = script(&tasks, Path::new("/shared/sweep/slurm"), false);
        assert!(text.contains("  0)  # v000\n    /bin/descry run g.yaml --set 'a=1 2' \"${extra[@]}\" ;;"), "{text}");
        assert!(text.contains("  3)  # v003\n"), "{text}");
        assert!(text.contains("extra=(--threads \"$SLURM_CPUS_PER_TASK\")"), "{text}");
        assert!(text.contains("f=/shared/sweep/slurm/\"${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}\""), "{text}");
        let given = script(&tasks, Path::new("/s"), true);
        assert!(!given.contains("SLURM_CPUS_PER_TASK"), "--threads given: {given}");
    }

    #[test]
    fn a_log_tail_keeps_the_last_lines() {
        let tmp = tempfile::tempdir().unwrap();
        let log = tmp.path().join("1_0.log");
        std::fs::write(&log, "a\nb\n\nc\nd\n").unwrap();
        assert_eq!(log_tail(&log, 2), "\n    | c\n    | d");
        assert_eq!(log_tail(&tmp.path().join("none.log"), 2), "");
    }
}
