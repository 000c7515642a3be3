//! The sweep's `descry run` children and Ctrl-C. Each child runs in a process group of
//! its own, so a terminal's SIGINT reaches only the sweep, which passes each one on to every
//! running child exactly once: the first makes the children save their state and stop, a
//! second makes them exit at once — the same as pressing Ctrl-C at a single `descry run`.

use std::process::{Command, ExitStatus};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// The running children and how often the sweep was interrupted.
#[derive(Default)]
pub struct Children {
    pids: Mutex<Vec<u32>>,
    interrupts: AtomicUsize,
    interrupted: AtomicBool,
}

/// Sends SIGINT to a child's process group.
fn interrupt(pid: u32) {
    let Ok(pid) = libc::pid_t::try_from(pid) else { return };
    // SAFETY: kill(2) with a negative pid signals that process group; it touches no memory.
    unsafe {
        libc::kill(-pid, libc::SIGINT);
    }
}

impl Children {
    /// Installs the Ctrl-C handler that passes each interrupt on to the running children.
    pub fn install() -> Arc<Children> {
        let children = Arc::new(Children::default());
        let handler = children.clone();
        let result = ctrlc::set_handler(move || {
            let n = handler.interrupts.fetch_add(1, Ordering::SeqCst);
            handler.interrupted.store(true, Ordering::SeqCst);
            if n == 0 {
                eprintln!("\ninterrupting the sweep: running variants save their state and stop (Ctrl-C again to stop them at once)");
            }
            for &pid in handler.pids.lock().unwrap_or_else(|e| e.into_inner()).iter() {
                interrupt(pid);
            }
        });
        if let Err(e) = result {
            tracing::warn!(error = %e, "cannot install the Ctrl-C handler; an interrupt will not reach the variants");
        }
        children
    }

    /// Whether Ctrl-C was pressed.
    pub fn interrupted(&self) -> bool {
        self.interrupted.load(Ordering::SeqCst)
    }

    /// Runs `cmd` to its end in a process group of its own, passing interrupts on to it.
    pub fn run(&self, cmd: &mut Command) -> std::io::Result<ExitStatus> {
        use std::os::unix::process::CommandExt;
        let mut child = cmd.process_group(0).spawn()?;
        let pid = child.id();
        self.pids.lock().unwrap_or_else(|e| e.into_inner()).push(pid);
        // An interrupt that came while the child was starting has not reached it.
        if self.interrupted() {
            interrupt(pid);
        }
        let status = child.wait();
        self.pids.lock().unwrap_or_else(|e| e.into_inner()).retain(|&p| p != pid);
        status
    }
}
