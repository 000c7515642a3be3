//! `descry validate` and `descry graph`.

use std::process::ExitCode;

use descry_graph::export::{self, Format};
use descry_graph::Registry;

use crate::cli::{GraphArgs, GraphFormat};

/// Validates and prints a one-line verdict.
pub fn validate(registry: &Registry, args: &GraphArgs) -> anyhow::Result<ExitCode> {
    match super::load_plan(registry, args) {
        Ok(plan) => {
            println!(
                "{}: ok — graph `{}`, {} nodes, {} wires",
                args.file.display(),
                plan.spec.name,
                plan.nodes.len(),
                plan.dag.edge_count()
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(code) => Ok(code),
    }
}

/// Prints the validated graph as Mermaid or dot.
pub fn export(registry: &Registry, args: &GraphArgs, format: GraphFormat) -> anyhow::Result<ExitCode> {
    match super::load_plan(registry, args) {
        Ok(plan) => {
            let format = match format {
                GraphFormat::Mermaid => Format::Mermaid,
                GraphFormat::Dot => Format::Dot,
            };
            print!("{}", export::export(&plan, format));
            Ok(ExitCode::SUCCESS)
        }
        Err(code) => Ok(code),
    }
}
