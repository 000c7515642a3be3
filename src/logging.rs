//! Log setup: tracing to stderr (without tearing progress bars) and to the run's log file.

use std::io::{IsTerminal, Write};
use std::path::Path;
use std::sync::Mutex;

use indicatif::MultiProgress;
use tracing_subscriber::fmt::MakeWriter;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{fmt, EnvFilter, Layer};

/// Seconds since the run started, `  12.3s`: what a person at a terminal wants of a time.
struct Elapsed(std::time::Instant);

impl fmt::time::FormatTime for Elapsed {
    fn format_time(&self, w: &mut fmt::format::Writer<'_>) -> std::fmt::Result {
        write!(w, "{:>6.1}s", self.0.elapsed().as_secs_f64())
    }
}

/// Installs the global subscriber: `filter` applies to both outputs; `color` colours
/// stderr's lines; `log_file` gets a JSON-lines copy (with full UTC timestamps) when given.
/// On a terminal, stderr's lines carry the seconds since the start instead of a timestamp.
pub fn init(filter: &str, color: bool, progress: &MultiProgress, log_file: Option<&Path>) -> anyhow::Result<()> {
    let env = EnvFilter::try_new(filter)
        .map_err(|e| anyhow::anyhow!("bad --log filter `{filter}`: {e} (try `info` or `debug`)"))?;
    let writer = SuspendingStderr(progress.clone());
    let stderr = if std::io::stderr().is_terminal() {
        fmt::layer()
            .with_target(false)
            .with_ansi(color)
            .with_timer(Elapsed(std::time::Instant::now()))
            .with_writer(writer)
            .boxed()
    } else {
        fmt::layer().with_target(false).with_ansi(color).with_writer(writer).boxed()
    };
    let file = match log_file {
        Some(path) => {
            let f = std::fs::File::create(path)
                .map_err(|e| anyhow::anyhow!("cannot create log file `{}`: {e}", path.display()))?;
            // JSON lines: machine-readable, and free of the ANSI codes the stderr layer
            // caches in span fields.
            Some(fmt::layer().json().with_writer(Mutex::new(f)).boxed())
        }
        None => None,
    };
    tracing_subscriber::registry().with(env).with(stderr).with(file).try_init().ok();
    Ok(())
}

/// Writes log lines to stderr with progress bars suspended, so lines and bars don't interleave.
#[derive(Clone)]
struct SuspendingStderr(MultiProgress);

struct LineWriter {
    multi: MultiProgress,
    buf: Vec<u8>,
}

impl Write for LineWriter {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        self.buf.extend_from_slice(data);
        Ok(data.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        if !self.buf.is_empty() {
            let buf = std::mem::take(&mut self.buf);
            self.multi.suspend(|| std::io::stderr().write_all(&buf))?;
        }
        Ok(())
    }
}

impl Drop for LineWriter {
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

impl<'a> MakeWriter<'a> for SuspendingStderr {
    type Writer = LineWriter;
    fn make_writer(&'a self) -> Self::Writer {
        LineWriter { multi: self.0.clone(), buf: Vec::new() }
    }
}
