//! The `descry` command-line tool: a thin layer over `descry-graph` (the framework) and
//! `descry-operators` (the built-ins). It parses arguments, prints diagnostics and reports;
//! all real work happens in the library crates.

mod cli;
mod commands;
mod logging;

use std::process::ExitCode;

use clap::Parser;

/// Exit code for a graph that failed validation (also used by clap for usage errors).
pub const EXIT_INVALID: u8 = 2;
/// Exit code for a run in which a node failed, or any other runtime error.
pub const EXIT_FAILED: u8 = 1;

/// Output piped into a command that stops reading early (`descry cache ls | head`) ends
/// descry quietly, as it does other command-line tools, instead of a panic in `println!`
/// (Rust ignores SIGPIPE by default; this restores the default action).
#[cfg(unix)]
fn quiet_broken_pipe() {
    // SAFETY: called first thing in `main`, before any other thread exists; setting a
    // signal's disposition to its default has no other effect.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn quiet_broken_pipe() {}

fn main() -> ExitCode {
    quiet_broken_pipe();
    let cli = cli::Cli::parse();
    let output = {
        use std::io::IsTerminal;
        cli::Output::new(&cli, std::io::stderr().is_terminal(), std::env::var_os("NO_COLOR").as_deref())
    };
    match commands::dispatch(cli, output) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(EXIT_FAILED)
        }
    }
}
