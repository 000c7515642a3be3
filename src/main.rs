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

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    match commands::dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(EXIT_FAILED)
        }
    }
}
