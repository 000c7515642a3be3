//! `descry validate` and `descry graph`.

use std::process::ExitCode;

use descry_graph::export::{self, Format};
use descry_graph::Registry;

use crate::cli::{GraphArgs, GraphFormat};

/// Validates the graph, then each of its presets on top of the given presets and overrides
/// (an invalid one fails the check), and prints a one-line verdict and the presets.
pub fn validate(registry: &Registry, args: &GraphArgs, plugins: super::Load) -> anyhow::Result<ExitCode> {
    // The file is read once: the graph, its presets and its sweep section all come from
    // this text (an unreadable file is reported, located, by the load itself).
    let loaded = descry_graph::load_with(&args.file, &args.presets, &args.set);
    let text = loaded.sources.text.clone();
    let plan = match super::plan_of(registry, loaded, &args.plugins, plugins) {
        Ok(plan) => plan,
        Err(code) => return Ok(code),
    };
    // The `sweep:` section's shape (`descry sweep FILE --dry-run` validates every variant).
    let mut diags = descry_graph::Diagnostics::default();
    let variants = descry_graph::sweep::expand(&text, &mut diags);
    if !diags.0.is_empty() {
        let sources = descry_graph::Sources::new(&args.file, text.clone(), args.set.clone()).with_color(plugins.color);
        eprint!("{}", sources.render_all(&diags));
        if diags.has_errors() {
            return Ok(ExitCode::from(crate::EXIT_INVALID));
        }
    }
    let mut invalid = Vec::new();
    for p in plan.spec.presets.iter().filter(|p| !args.presets.contains(&p.name)) {
        let with = GraphArgs {
            file: args.file.clone(),
            presets: args.presets.iter().cloned().chain([p.name.clone()]).collect(),
            set: args.set.clone(),
            plugins: args.plugins.clone(),
        };
        // A preset may name files that only a setup step fetches: its files are not checked.
        if super::load_plan_text(registry, &with, &text, super::Load { check_files: false, ..plugins }).is_err() {
            invalid.push(format!("`{}`", p.name));
        }
    }
    if !invalid.is_empty() {
        eprintln!(
            "{}: the graph is valid, its preset(s) {} are not (above); fix them or leave them out",
            args.file.display(),
            invalid.join(", ")
        );
        return Ok(ExitCode::from(crate::EXIT_INVALID));
    }
    println!(
        "{}: ok — graph `{}`, {} nodes, {} wires",
        args.file.display(),
        plan.spec.name,
        plan.nodes.len(),
        plan.dag.edge_count()
    );
    if variants.len() > 1 {
        println!(
            "sweep: {} variants (`descry sweep {} --dry-run` validates each)",
            variants.len(),
            args.file.display()
        );
    }
    if !plan.spec.presets.is_empty() {
        println!("presets (--preset NAME):");
        for p in &plan.spec.presets {
            let base =
                if p.extends.is_empty() { String::new() } else { format!(" [extends {}]", p.extends.join(", ")) };
            println!("  {}{base}: {}", p.name, p.doc.as_deref().unwrap_or(""));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Prints the validated graph as Mermaid or dot, or as the resolved YAML a run records.
pub fn export(
    registry: &Registry,
    args: &GraphArgs,
    format: GraphFormat,
    plugins: super::Load,
) -> anyhow::Result<ExitCode> {
    match super::load_plan(registry, args, plugins) {
        Ok(plan) => {
            let format = match format {
                GraphFormat::Mermaid => Format::Mermaid,
                GraphFormat::Dot => Format::Dot,
                GraphFormat::Yaml => {
                    print!("{}", plan.spec.resolved.to_yaml_string());
                    return Ok(ExitCode::SUCCESS);
                }
            };
            print!("{}", export::export(&plan, format));
            Ok(ExitCode::SUCCESS)
        }
        Err(code) => Ok(code),
    }
}
