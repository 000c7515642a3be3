//! One exchange with an exec plugin process, defended against a plugin that misbehaves:
//! - it runs in a process group of its own, and the whole group is killed when the
//!   exchange ends, times out or is cancelled (grandchildren included); on Linux it is
//!   also killed if descry dies;
//! - a plugin that stops reading its input does not take descry down (SIGPIPE is blocked in
//!   the writing thread, so the write fails with EPIPE instead);
//! - the answer's JSON line, its samples and the kept stderr are capped ([`Limits`]), and
//!   the shapes an answer announces are checked before anything is allocated for them;
//! - a plugin that exits without answering is told from one that is slow, even when a
//!   grandchild keeps its stdout open.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};

use descry_plugin::abi::{elem_bytes, ELEM_F32, ELEM_U8};

use super::ExecCommand;

/// How much of a plugin's output descry takes in.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// The answer's JSON line, bytes.
    pub header_bytes: usize,
    /// All samples of one answer, bytes.
    pub answer_bytes: u64,
    /// The tail of stderr that is kept, bytes.
    pub stderr_bytes: usize,
}

impl Limits {
    /// The limits of an answer to a request that sent `payload` bytes of samples: 16 MiB of
    /// JSON, samples of at most 16 times the input (and at least 256 MiB), 64 KiB of stderr.
    pub fn for_payload(payload: u64) -> Limits {
        Limits {
            header_bytes: 16 << 20,
            answer_bytes: payload.saturating_mul(16).max(256 << 20),
            stderr_bytes: 64 << 10,
        }
    }
}

/// How an exchange ended other than with an answer.
#[derive(Debug)]
pub enum ExchangeError {
    /// The run was interrupted; the plugin was killed.
    Cancelled,
    /// Why the plugin gave no usable answer.
    Failed(String),
}

/// An answer: its header and the samples that followed it.
pub struct Answer {
    /// The JSON line.
    pub header: serde_json::Value,
    /// The samples of every output item, in order.
    pub data: Vec<Vec<u8>>,
}

/// Element type, `[width, height, channels]` and byte count of one announced buffer; the
/// byte count is checked for overflow.
pub fn item_bytes(item: &serde_json::Value) -> Result<(u32, [u32; 3], usize), String> {
    let elem = match item["dtype"].as_str() {
        Some("uint8") => ELEM_U8,
        Some("float32") => ELEM_F32,
        other => return Err(format!("dtype {other:?} (expected \"uint8\" or \"float32\")")),
    };
    let shape: Vec<u64> =
        item["shape"].as_array().map(|a| a.iter().filter_map(|v| v.as_u64()).collect()).unwrap_or_default();
    let dims = || -> Option<[u32; 3]> {
        let [h, w, c] = shape[..] else { return None };
        Some([u32::try_from(w).ok()?, u32::try_from(h).ok()?, u32::try_from(c).ok()?])
    };
    let dims = dims();
    let Some([w, h, c]) = dims else {
        return Err(format!("shape {} (expected [height, width, channels], each below 2^32)", item["shape"]));
    };
    let len = (h as usize)
        .checked_mul(w as usize)
        .and_then(|n| n.checked_mul(c as usize))
        .and_then(|n| n.checked_mul(elem_bytes(elem)))
        .ok_or_else(|| format!("shape {} is too large to hold", item["shape"]))?;
    Ok((elem, [w, h, c], len))
}

/// A running plugin process group, killed and reaped when dropped.
struct Process {
    child: Child,
}

impl Process {
    fn spawn(cmd: &ExecCommand) -> Result<Process, String> {
        use std::os::unix::process::CommandExt;
        let (program, args) = cmd.argv.split_first().ok_or("an exec plugin needs a command")?;
        let mut command = Command::new(program);
        command
            .args(args)
            .current_dir(&cmd.dir)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0);
        #[cfg(target_os = "linux")]
        // SAFETY: prctl is async-signal-safe and touches no memory of the parent.
        unsafe {
            command.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                Ok(())
            });
        }
        let child = command.spawn().map_err(|e| format!("cannot start `{}`: {e}", cmd.shown()))?;
        Ok(Process { child })
    }

    /// Kills the whole process group (the plugin and whatever it started).
    fn kill_group(&mut self) {
        if let Ok(pid) = libc::pid_t::try_from(self.child.id()) {
            // SAFETY: kill(2) on the plugin's own process group; it touches no memory.
            unsafe {
                libc::kill(-pid, libc::SIGKILL);
            }
        }
        let _ = self.child.kill();
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        self.kill_group();
        let _ = self.child.wait();
    }
}

/// Blocks SIGPIPE in the calling thread: a write to a plugin that stopped reading then
/// fails with EPIPE rather than ending descry. (The signal left pending on this thread is
/// discarded when it ends.)
fn block_sigpipe() {
    // SAFETY: plain calls on a local signal set; pthread_sigmask changes only this thread.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGPIPE);
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
    }
}

/// Reads all of stderr, keeping its last `keep` bytes.
fn stderr_tail(mut stderr: impl Read, keep: usize) -> String {
    let mut tail: VecDeque<u8> = VecDeque::new();
    let mut buf = vec![0u8; 64 << 10];
    let mut dropped = false;
    while let Ok(n) = stderr.read(&mut buf) {
        if n == 0 {
            break;
        }
        tail.extend(&buf[..n]);
        if tail.len() > keep {
            tail.drain(..tail.len() - keep);
            dropped = true;
        }
    }
    let text = String::from_utf8_lossy(tail.make_contiguous()).into_owned();
    if dropped {
        format!("…{text}")
    } else {
        text
    }
}

/// Reads one answer within `limits`: the JSON line, then every announced buffer.
fn read_answer(stdout: ChildStdout, limits: Limits) -> Result<Answer, String> {
    let mut reader = BufReader::new(stdout);
    let mut line = Vec::new();
    let n = (&mut reader)
        .take(limits.header_bytes as u64 + 1)
        .read_until(b'\n', &mut line)
        .map_err(|e| format!("cannot read its answer: {e}"))?;
    if n == 0 {
        return Err("EOF".into());
    }
    if line.last() != Some(&b'\n') && line.len() > limits.header_bytes {
        return Err(format!(
            "it spoke out of protocol: its answer's JSON line runs past {} MiB without a newline",
            limits.header_bytes >> 20
        ));
    }
    let text = String::from_utf8_lossy(&line);
    let header: serde_json::Value = serde_json::from_str(text.trim_end()).map_err(|_| {
        let shown: String = text.trim_end().chars().take(120).collect();
        format!("it spoke out of protocol: expected one line of JSON, got `{shown}`")
    })?;
    let items: Vec<&serde_json::Value> = match header["outputs"].as_array() {
        Some(ports) => ports.iter().flat_map(|p| p.as_array().into_iter().flatten()).collect(),
        None => Vec::new(),
    };
    let mut lens = Vec::with_capacity(items.len());
    let mut total: u64 = 0;
    for item in &items {
        let (_, _, len) = item_bytes(item).map_err(|e| format!("it spoke out of protocol: {e}"))?;
        total = total.saturating_add(len as u64);
        lens.push(len);
    }
    if total > limits.answer_bytes {
        return Err(format!(
            "its answer announces {total} bytes of samples, more than the {} allowed (16 times its input, at least \
             256 MiB); nothing was allocated for them",
            limits.answer_bytes
        ));
    }
    let mut data = Vec::with_capacity(lens.len());
    for len in lens {
        let mut buf = vec![0u8; len];
        reader.read_exact(&mut buf).map_err(|_| {
            format!("it spoke out of protocol: its answer announced {len} bytes of samples it did not send")
        })?;
        data.push(buf);
    }
    Ok(Answer { header, data })
}

/// The last lines of the kept stderr, each shortened, for an error message.
fn shown_tail(stderr: &str) -> String {
    let lines: Vec<String> =
        stderr
            .lines()
            .rev()
            .take(6)
            .map(|l| {
                if l.chars().count() > 300 {
                    format!("{}…", l.chars().take(300).collect::<String>())
                } else {
                    l.into()
                }
            })
            .collect();
    if lines.is_empty() {
        return String::new();
    }
    let lines: Vec<String> = lines.into_iter().rev().collect();
    format!("; its stderr ends:\n  {}", lines.join("\n  "))
}

/// How long an exited plugin's answer is waited for (a grandchild may hold stdout open).
const AFTER_EXIT: Duration = Duration::from_secs(1);
/// How often cancellation and the process are checked while waiting.
const POLL: Duration = Duration::from_millis(50);

/// Runs one exchange: writes `request` (+ `payload`) and reads the answer, within the
/// command's timeout, until `cancelled()` says to stop.
pub fn exchange(
    cmd: &ExecCommand,
    request: &serde_json::Value,
    payload: Vec<Vec<u8>>,
    cancelled: &dyn Fn() -> bool,
) -> Result<Answer, ExchangeError> {
    let limits = Limits::for_payload(payload.iter().map(|p| p.len() as u64).sum());
    let mut process = Process::spawn(cmd).map_err(ExchangeError::Failed)?;
    let missing = |what: &str| ExchangeError::Failed(format!("exec plugin `{}`: no {what} pipe", cmd.shown()));
    let mut stdin = process.child.stdin.take().ok_or_else(|| missing("stdin"))?;
    let stdout = process.child.stdout.take().ok_or_else(|| missing("stdout"))?;
    let stderr = process.child.stderr.take().ok_or_else(|| missing("stderr"))?;
    let line = format!("{request}\n");
    let writer = std::thread::spawn(move || {
        block_sigpipe();
        // A broken pipe means the plugin stopped reading: its answer or exit says why.
        let _ = (|| -> std::io::Result<()> {
            stdin.write_all(line.as_bytes())?;
            for p in payload {
                stdin.write_all(&p)?;
            }
            stdin.flush()
        })();
        // Dropping stdin closes it: the plugin sees the end of its input.
    });
    let err_reader = std::thread::spawn(move || stderr_tail(stderr, limits.stderr_bytes));
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(read_answer(stdout, limits));
    });
    let outcome = wait(&mut process, &rx, cmd.timeout, cancelled);
    let status = match &outcome {
        Waited::Exited(status) => Some(*status),
        Waited::Answer(Err(_)) => wait_briefly(&mut process.child, Duration::from_secs(2)),
        _ => None,
    };
    // Killing the group closes every pipe, so the threads below end.
    drop(process);
    let stderr = err_reader.join().unwrap_or_default();
    let _ = writer.join();
    let shown = cmd.shown();
    let exited = |status: Option<ExitStatus>| {
        let status = status.map(|s| s.to_string()).unwrap_or_else(|| "still running; killed".into());
        format!("it exited ({status}) before answering")
    };
    let why = match outcome {
        Waited::Answer(Ok(answer)) => return Ok(answer),
        Waited::Cancelled => return Err(ExchangeError::Cancelled),
        Waited::TimedOut => {
            return Err(ExchangeError::Failed(format!(
                "exec plugin `{shown}` did not answer within {:?}; it and its children were killed{}",
                cmd.timeout,
                shown_tail(&stderr)
            )))
        }
        Waited::Exited(_) => exited(status),
        Waited::Answer(Err(e)) if e == "EOF" => exited(status),
        Waited::Answer(Err(e)) => e,
    };
    Err(ExchangeError::Failed(format!("exec plugin `{shown}`: {why}{}", shown_tail(&stderr))))
}

/// How waiting for an answer ended.
enum Waited {
    Answer(Result<Answer, String>),
    /// The plugin exited, and no answer came within [`AFTER_EXIT`].
    Exited(ExitStatus),
    TimedOut,
    Cancelled,
}

fn wait(
    process: &mut Process,
    rx: &mpsc::Receiver<Result<Answer, String>>,
    timeout: Duration,
    cancelled: &dyn Fn() -> bool,
) -> Waited {
    let start = Instant::now();
    let mut exited: Option<(Instant, ExitStatus)> = None;
    loop {
        match rx.recv_timeout(POLL) {
            Ok(answer) => return Waited::Answer(answer),
            Err(RecvTimeoutError::Disconnected) => return Waited::Answer(Err("EOF".into())),
            Err(RecvTimeoutError::Timeout) => {}
        }
        if cancelled() {
            return Waited::Cancelled;
        }
        if exited.is_none() {
            if let Ok(Some(status)) = process.child.try_wait() {
                exited = Some((Instant::now(), status));
            }
        }
        if let Some((at, status)) = exited {
            if at.elapsed() > AFTER_EXIT {
                return Waited::Exited(status);
            }
        }
        if start.elapsed() >= timeout {
            return Waited::TimedOut;
        }
    }
}

fn wait_briefly(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn announced_shapes_are_checked_for_overflow() {
        let item = |shape: serde_json::Value| serde_json::json!({"dtype": "float32", "shape": shape});
        assert_eq!(item_bytes(&item(serde_json::json!([2, 3, 4]))).unwrap().2, 96);
        assert!(item_bytes(&item(serde_json::json!([1u64 << 40, 1, 1]))).unwrap_err().contains("below 2^32"));
        let huge = item(serde_json::json!([4_000_000_000u64, 4_000_000_000u64, 4_000_000_000u64]));
        assert!(item_bytes(&huge).unwrap_err().contains("too large"), "{:?}", item_bytes(&huge));
    }

    #[test]
    fn only_the_tail_of_stderr_is_kept() {
        let text: String = (0..10_000).map(|i| format!("line {i}\n")).collect();
        let tail = stderr_tail(text.as_bytes(), 100);
        assert!(tail.len() <= 100 + "…".len() && tail.starts_with('…') && tail.ends_with("line 9999\n"), "{tail}");
        assert_eq!(stderr_tail(&b"short\n"[..], 100), "short\n");
        let long = "x".repeat(1000);
        assert!(shown_tail(&long).ends_with("…"), "a long line is shortened");
    }
}
