//! One module per subcommand; this one dispatches and holds the shared graph loading.

mod bench;
mod graph;
mod ops;
mod render;
mod report;
mod run;

use std::process::ExitCode;

use descry_graph::{Plan, Registry};

use crate::cli::{Cli, Command};
use crate::EXIT_INVALID;

/// Runs the chosen subcommand.
pub fn dispatch(cli: Cli) -> anyhow::Result<ExitCode> {
    let registry = descry_operators::builtin_registry();
    match cli.command {
        Command::Run(args) => run::run(&registry, args),
        Command::Validate(args) => graph::validate(&registry, &args),
        Command::Graph { graph, format } => graph::export(&registry, &graph, format),
        Command::Ops { command } => ops::ops(&registry, command),
        Command::Render(args) => render::render(&registry, args),
        Command::Bench { command } => bench::bench(&registry, command),
        Command::Report { run_dir, out } => {
            let path = report::report(&run_dir, out.as_deref())?;
            println!("report: {}", path.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Loads, resolves and validates a graph, printing every diagnostic to stderr.
/// `Err` carries the exit code to return when the graph is invalid.
pub fn load_plan(registry: &Registry, args: &crate::cli::GraphArgs) -> Result<Plan, ExitCode> {
    let mut loaded = descry_graph::load(&args.file, &args.set);
    let plan = loaded.spec.take().and_then(|spec| descry_graph::validate(spec, registry, &mut loaded.diagnostics));
    if !loaded.diagnostics.0.is_empty() {
        eprint!("{}", loaded.sources.render_all(&loaded.diagnostics));
    }
    match plan {
        Some(plan) if !loaded.diagnostics.has_errors() => Ok(plan),
        _ => Err(ExitCode::from(EXIT_INVALID)),
    }
}
