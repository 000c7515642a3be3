//! One module per subcommand; this one dispatches and holds the shared graph loading.

mod bench;
mod cache;
mod compare;
mod export;
mod extend;
mod graph;
mod ops;
mod render;
mod report;
mod run;
mod summary;
mod sweep;
mod view;

use std::process::ExitCode;

use descry_graph::{Plan, Registry};

use crate::cli::{Cli, Command, Output};
use crate::EXIT_INVALID;

/// Runs the chosen subcommand, talking as `out` says (colour, `-q`, `-v`).
pub fn dispatch(cli: Cli, out: Output) -> anyhow::Result<ExitCode> {
    let registry = descry_operators::builtin_registry();
    match cli.command {
        Command::Run(args) => run::run(&registry, args, out),
        Command::Validate { graph, load_plugins } => graph::validate(
            &registry,
            &graph,
            Load { plugins: plugins_flag(load_plugins), color: out.color, check_files: true },
        ),
        Command::Graph { graph, format, load_plugins } => {
            let load = Load { plugins: plugins_flag(load_plugins), color: out.color, check_files: false };
            graph::export(&registry, &graph, format, load)
        }
        Command::Ops { command, plugins, execs } => {
            let mut registry = registry;
            for path in &plugins {
                descry_operators::plugin::register(&mut registry, path)?;
            }
            for line in &execs {
                let argv: Vec<String> = line.split_whitespace().map(str::to_string).collect();
                if argv.is_empty() {
                    anyhow::bail!("--exec needs a command, e.g. --exec 'python3 my_op.py'");
                }
                let cmd = descry_operators::plugin::exec::command(
                    argv,
                    descry_graph::spec::EXEC_TIMEOUT_S,
                    std::path::Path::new("."),
                );
                descry_operators::plugin::register_exec(&mut registry, &cmd)?;
            }
            ops::ops(&registry, command)
        }
        Command::Render(args) => render::render(&registry, args, out),
        Command::Bench { command } => bench::bench(&registry, command),
        Command::Sweep(args) => sweep::sweep(&registry, args, out),
        Command::Cache { command, cache_dir, cache_remote } => {
            cache::cache(&registry, command, cache::Tiers { dir: cache_dir, remote: cache_remote })
        }
        Command::Compare { run_a, run_b, out } => {
            let path = compare::compare(&run_a, &run_b, &out)?;
            println!("comparison: {}", path.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::View { run_dir, port } => {
            view::view(&run_dir, port)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Export { source, onnx, torch, size, node } => {
            let to = export::Targets { onnx: onnx.as_deref(), torch: torch.as_deref(), size };
            for line in export::export(&source, to, node.as_deref())? {
                println!("{line}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Report { run_dir, out } => {
            let path = report::report(&run_dir, out.as_deref())?;
            println!("report: {}", path.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn plugins_flag(load: bool) -> Plugins {
    if load {
        Plugins::Load
    } else {
        Plugins::Describe
    }
}

/// Whether loading a graph may run the code of the plugins it names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Plugins {
    /// Load them (running their code): `descry run`, `descry sweep`, `--load-plugins`.
    Load,
    /// Describe them from their remembered manifests only, running nothing
    /// (`descry validate`, `descry graph`; see `descry_operators::plugin::manifests`).
    Describe,
}

/// How a graph is loaded for a command: its plugins, and whether diagnostics are coloured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Load {
    /// Load or describe the plugins.
    pub plugins: Plugins,
    /// Colour the diagnostics.
    pub color: bool,
    /// Check that the files and folders the nodes read are there (see
    /// `descry_graph::validate::check_input_paths`): `descry validate`, but not its extra
    /// preset checks (a preset may name files a setup step fetches).
    pub check_files: bool,
}

impl Load {
    /// Loading for `run` and `sweep`: plugins loaded; a missing file fails its node, which
    /// names it, as the run goes.
    pub fn running(color: bool) -> Load {
        Load { plugins: Plugins::Load, color, check_files: false }
    }
}

/// Loads, resolves and validates a graph, printing every diagnostic to stderr.
/// `Err` carries the exit code to return when the graph is invalid.
pub fn load_plan(registry: &Registry, args: &crate::cli::GraphArgs, how: Load) -> Result<Plan, ExitCode> {
    plan_of(registry, descry_graph::load_with(&args.file, &args.presets, &args.set), &args.plugins, how)
}

/// [`load_plan`] of the graph file's `text`, read once by the caller.
pub fn load_plan_text(
    registry: &Registry,
    args: &crate::cli::GraphArgs,
    text: &str,
    how: Load,
) -> Result<Plan, ExitCode> {
    plan_of(registry, descry_graph::load_str_with(&args.file, text, &args.presets, &args.set), &args.plugins, how)
}

/// Registers the native plugin library at `path`: loaded, or described from its manifest.
fn register_native(
    registry: &mut Registry,
    path: &std::path::Path,
    how: Plugins,
) -> Result<Vec<String>, descry_operators::plugin::PluginError> {
    match how {
        Plugins::Load => descry_operators::plugin::register(registry, path),
        Plugins::Describe => descry_operators::plugin::register_described(registry, path),
    }
}

/// Registers the plugin `p` of a graph: loaded, or described from its manifest.
fn register_plugin(
    registry: &mut Registry,
    p: &descry_graph::PluginRef,
    dir: &std::path::Path,
    how: Plugins,
) -> Result<Vec<String>, descry_operators::plugin::PluginError> {
    use descry_operators::plugin;
    match (&p.kind, how) {
        (descry_graph::PluginKind::Native(path), _) => register_native(registry, path, how),
        (descry_graph::PluginKind::Exec { argv, timeout_s }, _) => {
            let cmd = plugin::exec::command(argv.clone(), *timeout_s, dir);
            match how {
                Plugins::Load => plugin::register_exec(registry, &cmd),
                Plugins::Describe => plugin::register_exec_described(registry, &cmd),
            }
        }
    }
}

/// Validates a loaded graph with the `--plugin` libraries and those it names, printing every
/// diagnostic to stderr.
pub fn plan_of(
    registry: &Registry,
    mut loaded: descry_graph::LoadedGraph,
    plugins: &[std::path::PathBuf],
    load: Load,
) -> Result<Plan, ExitCode> {
    let how = load.plugins;
    let mut registry = registry.clone();
    for path in plugins {
        if let Err(e) = register_native(&mut registry, path, how) {
            eprintln!("error: {e}\n  (from --plugin {})", path.display());
            return Err(ExitCode::from(EXIT_INVALID));
        }
    }
    if let Some(spec) = &loaded.spec {
        for p in &spec.plugins {
            if let Err(e) = register_plugin(&mut registry, p, &spec.dir, how) {
                let help = match e {
                    descry_operators::plugin::PluginError::NotLoaded { .. } => {
                        "pass --load-plugins to load the graph's plugins, trusting their code"
                    }
                    _ => "plugin paths are relative to the graph file; build the plugin with `cargo build --release -p <crate>`",
                };
                loaded.diagnostics.push(descry_graph::Diagnostic::error(p.loc, e.to_string()).with_help(help));
            }
        }
    }
    let registry = &registry;
    let plan = loaded.spec.take().and_then(|spec| descry_graph::validate(spec, registry, &mut loaded.diagnostics));
    if let (Some(plan), true) = (&plan, load.check_files) {
        descry_graph::validate::check_input_paths(plan, &mut loaded.diagnostics);
    }
    if !loaded.diagnostics.0.is_empty() {
        loaded.sources.color = load.color;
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
