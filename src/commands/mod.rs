//! One module per subcommand; this one dispatches and holds the shared graph loading.

mod bench;
mod cache;
mod extend;
mod graph;
mod ops;
mod render;
mod report;
mod run;
mod sweep;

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
        Command::Ops { command, plugins } => {
            let mut registry = registry;
            for path in &plugins {
                descry_operators::plugin::register(&mut registry, path)?;
            }
            ops::ops(&registry, command)
        }
        Command::Render(args) => render::render(&registry, args),
        Command::Bench { command } => bench::bench(&registry, command),
        Command::Sweep(args) => sweep::sweep(&registry, args),
        Command::Cache { command, cache_dir } => cache::cache(&registry, command, cache_dir),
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
    plan_of(registry, descry_graph::load_with(&args.file, &args.presets, &args.set), &args.plugins)
}

/// Validates a loaded graph with the `--plugin` libraries and those it names, printing every
/// diagnostic to stderr.
pub fn plan_of(
    registry: &Registry,
    mut loaded: descry_graph::LoadedGraph,
    plugins: &[std::path::PathBuf],
) -> Result<Plan, ExitCode> {
    let mut registry = registry.clone();
    for path in plugins {
        if let Err(e) = descry_operators::plugin::register(&mut registry, path) {
            eprintln!("error: {e}\n  (from --plugin {})", path.display());
            return Err(ExitCode::from(EXIT_INVALID));
        }
    }
    if let Some(spec) = &loaded.spec {
        for p in &spec.plugins {
            let loaded_plugin = match &p.kind {
                descry_graph::PluginKind::Native(path) => descry_operators::plugin::register(&mut registry, path),
                descry_graph::PluginKind::Exec { argv, timeout_s } => {
                    let cmd = descry_operators::plugin::exec::command(argv.clone(), *timeout_s, &spec.dir);
                    descry_operators::plugin::register_exec(&mut registry, &cmd)
                }
            };
            if let Err(e) = loaded_plugin {
                loaded.diagnostics.push(
                    descry_graph::Diagnostic::error(p.loc, e.to_string())
                        .with_help("plugin paths are relative to the graph file; build the plugin with `cargo build --release -p <crate>`"),
                );
            }
        }
    }
    let registry = &registry;
    let plan = loaded.spec.take().and_then(|spec| descry_graph::validate(spec, registry, &mut loaded.diagnostics));
    if !loaded.diagnostics.0.is_empty() {
        eprint!("{}", loaded.sources.render_all(&loaded.diagnostics));
    }
    match plan {
        Some(plan) if !loaded.diagnostics.has_errors() => Ok(plan),
        _ => Err(ExitCode::from(EXIT_INVALID)),
    }
}

/// `word` quoted for a POSIX shell, unchanged when it needs no quotes.
pub fn shell_quote(word: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "_-./=,:+@%".contains(c);
    if !word.is_empty() && word.chars().all(plain) {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', "'\\''"))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn shell_quote_leaves_plain_words_and_quotes_the_rest() {
        assert_eq!(super::shell_quote("graphs/a.yaml"), "graphs/a.yaml");
        assert_eq!(super::shell_quote("x.params.size=[16,12]"), "'x.params.size=[16,12]'");
        assert_eq!(super::shell_quote("it's"), "'it'\\''s'");
        assert_eq!(super::shell_quote(""), "''");
    }
}
