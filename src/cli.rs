//! Command-line arguments.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// descry: computer-vision training pipelines as YAML graphs of operators.
#[derive(Debug, Parser)]
#[command(name = "descry", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate and run a graph, writing a run directory.
    Run(RunArgs),
    /// Check a graph without running it (exit code 2 when invalid).
    Validate(GraphArgs),
    /// Print a graph as a Mermaid flowchart or a Graphviz digraph.
    Graph {
        /// The graph and its overrides.
        #[command(flatten)]
        graph: GraphArgs,
        /// Output format.
        #[arg(long, value_enum, default_value_t = GraphFormat::Mermaid)]
        format: GraphFormat,
    },
    /// List and describe operators.
    Ops {
        /// What to show.
        #[command(subcommand)]
        command: OpsCommand,
    },
}

/// A graph file plus `--set` overrides.
#[derive(Debug, Args)]
pub struct GraphArgs {
    /// The graph file (YAML).
    pub file: PathBuf,
    /// Override a value before validation: `node.params.x=V`, `node.op=family.name`, `vars.x=V`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// Arguments of `descry run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The graph and its overrides.
    #[command(flatten)]
    pub graph: GraphArgs,
    /// Run directory (default: `runs/<graph name>-<UTC time>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace a run that already exists in `--out`.
    #[arg(long)]
    pub overwrite: bool,
    /// Worker threads (default: number of cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Log filter, e.g. `info`, `debug`, `descry_graph=trace` (tracing env-filter syntax).
    #[arg(long, default_value = "info")]
    pub log: String,
    /// Do not draw progress bars.
    #[arg(long)]
    pub no_progress: bool,
}

/// Output format of `descry graph`.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum GraphFormat {
    /// Mermaid flowchart.
    Mermaid,
    /// Graphviz dot.
    Dot,
}

/// Subcommands of `descry ops`.
#[derive(Debug, Subcommand)]
pub enum OpsCommand {
    /// One line per operator.
    List,
    /// Every port and param of one operator, with types, defaults and docs.
    Describe {
        /// Operator name, e.g. `source.images`.
        name: String,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}
