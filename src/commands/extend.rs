//! `descry run --extend OLD_RUN`: a new run of a graph that differs from an earlier run's
//! only in growable params (more `epochs`, more sample `draws`) starts its stateful nodes
//! (training) from the state they saved there, and gives what an uninterrupted run gives.

use std::path::Path;

use anyhow::Context;
use descry_graph::extend::Extension;
use descry_graph::{Plan, Registry, Sources};

use crate::cli::RunArgs;

/// Checks which nodes of `plan` may start from the state saved in `old` (before the new run
/// directory exists, so a refusal leaves nothing behind).
pub fn plan(registry: &Registry, args: &RunArgs, plan: &Plan, old: &Path, color: bool) -> anyhow::Result<Extension> {
    if !old.join("run.json").is_file() {
        anyhow::bail!(
            "`{}` holds no run to extend (no run.json); pass the run directory of an earlier run",
            old.display()
        );
    }
    let old_graph = old.join("graph.yaml");
    let text = std::fs::read_to_string(&old_graph).with_context(|| format!("cannot read `{}`", old_graph.display()))?;
    // Resolved against the new graph's folder (where its relative paths and plugins are);
    // messages name the file the text came from.
    let mut loaded = descry_graph::load_str(&args.graph.file, &text, &[]);
    loaded.sources = Sources::new(&old_graph, &text, Vec::new());
    let Ok(before) = super::plan_of(
        registry,
        loaded,
        &args.graph.plugins,
        super::Load { plugins: super::Plugins::Load, color, check_files: false },
    ) else {
        anyhow::bail!(
            "the graph `{}` was run with does not validate now (above); extend a run of this descry's graphs",
            old_graph.display()
        );
    };
    let ext = descry_graph::extend::plan(&before, plan, old);
    if ext.carried.is_empty() {
        let why: Vec<String> = ext.refused.iter().map(|(node, why)| format!("\n  node `{node}`: {why}")).collect();
        anyhow::bail!(
            "no node of this graph can start from the state saved in `{}`{}\n  = help: extend a run of the same graph \
             and settings, changing only growable params (`train.fit` epochs, `sample.pairs` draws)",
            old.display(),
            if why.is_empty() { " (the graph has no node that saves state)".to_string() } else { why.concat() }
        );
    }
    Ok(ext)
}

/// Copies the carried state into the new run directory `new` and says what was carried.
pub fn carry(ext: &Extension, old: &Path, new: &Path) -> anyhow::Result<()> {
    descry_graph::extend::carry(ext, old, new)
        .with_context(|| format!("cannot copy the saved state from `{}` into `{}`", old.display(), new.display()))?;
    for c in &ext.carried {
        tracing::info!(node = %c.node, from = %old.display(), "starting from the state the earlier run saved");
    }
    for (node, why) in &ext.refused {
        tracing::warn!(node = %node, "starts afresh: {why}");
    }
    Ok(())
}
