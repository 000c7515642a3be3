//! Resumable training state in a node's artifact folder: the network and optimiser (burnpack
//! files, which keep parameter ids so the optimiser's moments find their parameters again),
//! and where training stood (epoch, batch, step, loss log) in `resume/state.json`, written
//! last and atomically so a crash never leaves a state that points at half-written files.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::{ModuleOptimizer, OptimizerRecord};
use burn::prelude::*;
use burn::store::{BurnpackStore, ModuleSnapshot};
use descry_graph::rundir::write_atomic;
use serde::{Deserialize, Serialize};

use crate::learn::fcn::Fcn;
use crate::learn::model::Architecture;

const FORMAT: u32 = 1;

/// Where training stands.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Current epoch (0-based).
    pub epoch: usize,
    /// Batches of the current epoch already done.
    pub batch: usize,
    /// Optimiser steps done in all.
    pub step: usize,
    /// The loss log so far (CSV text with header).
    pub csv: String,
    /// The newest per-epoch checkpoint, if any.
    pub last_checkpoint: Option<PathBuf>,
    /// All epochs are done.
    pub done: bool,
}

#[derive(Serialize, Deserialize)]
struct StateFile {
    format: u32,
    /// What the state belongs to (params, architecture, data size); a resume must match.
    fingerprint: String,
    progress: Progress,
    model: String,
    optimizer: String,
}

/// The state folder inside a node's artifact folder.
pub fn dir(artifacts: &Path) -> PathBuf {
    artifacts.join("resume")
}

/// Saves `net` and `optimizer` with `progress`. Files are named by step and the state file
/// is replaced last; files of older states are removed afterwards.
pub fn save(
    dir: &Path,
    fingerprint: &str,
    progress: &Progress,
    net: &Fcn,
    optimizer: &ModuleOptimizer,
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create `{}`: {e}", dir.display()))?;
    let model = format!("model-{:06}.bpk", progress.step);
    let optim = format!("optimizer-{:06}.bpk", progress.step);
    let tmp = |name: &str| dir.join(format!("{name}.tmp-{}", std::process::id()));
    let mut store = BurnpackStore::from_file(tmp(&model)).auto_extension(false).overwrite(true);
    net.save_into(&mut store).map_err(|e| format!("cannot write training state in `{}`: {e}", dir.display()))?;
    optimizer
        .to_record()
        .save(tmp(&optim))
        .map_err(|e| format!("cannot write optimiser state in `{}`: {e}", dir.display()))?;
    for name in [&model, &optim] {
        std::fs::rename(tmp(name), dir.join(name))
            .map_err(|e| format!("cannot move training state into `{}`: {e}", dir.display()))?;
    }
    let file = StateFile {
        format: FORMAT,
        fingerprint: fingerprint.to_string(),
        progress: progress.clone(),
        model: model.clone(),
        optimizer: optim.clone(),
    };
    let json = serde_json::to_string_pretty(&file).map_err(|e| e.to_string())?;
    let path = dir.join("state.json");
    write_atomic(&path, json.as_bytes()).map_err(|e| format!("cannot write `{}`: {e}", path.display()))?;
    // Older states are no longer referenced.
    if let Ok(entries) = std::fs::read_dir(dir) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().to_string();
            if name.ends_with(".bpk") && name != model && name != optim {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    Ok(())
}

/// Removes the temporary files of a save that never finished (the process was killed in
/// the middle of it): `model-….bpk.tmp-PID`, `.state.json.tmp-PID` and the like. They are
/// never referenced, and a state is only ever read through `state.json`.
fn remove_leftovers(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        if entry.file_name().to_string_lossy().contains(".tmp-") {
            if let Err(e) = std::fs::remove_file(entry.path()) {
                tracing::warn!(file = %entry.path().display(), error = %e, "cannot remove a half-written state file");
            }
        }
    }
}

/// A saved state: where training stood, the network and the optimiser's record.
pub struct Saved {
    /// Where training stood.
    pub progress: Progress,
    /// The network (inference copy, on `flex`).
    pub net: Fcn,
    /// The optimiser's moments and step counts.
    pub optimizer: OptimizerRecord,
}

/// Loads the state in `dir`, or `None` when there is none. `check` sees the state's
/// fingerprint and progress first and refuses one the current settings cannot continue
/// (other params, architecture or data); a damaged state is refused too.
pub fn load(
    dir: &Path,
    check: impl FnOnce(&str, &Progress) -> Result<(), String>,
    arch: Architecture,
    device: &Device,
) -> Result<Option<Saved>, String> {
    remove_leftovers(dir);
    let path = dir.join("state.json");
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
    let file: StateFile =
        serde_json::from_str(&text).map_err(|e| format!("training state `{}` is damaged: {e}", path.display()))?;
    if file.format != FORMAT {
        return Err(format!(
            "training state `{}` has format {}, this descry reads {FORMAT}",
            path.display(),
            file.format
        ));
    }
    check(&file.fingerprint, &file.progress).map_err(|e| format!("training state `{}`: {e}", path.display()))?;
    let mut net = arch.network(device, 0);
    let model = dir.join(&file.model);
    let mut store = BurnpackStore::from_file(&model).auto_extension(false).allow_partial(false).validate(true);
    let applied = net.load_from(&mut store).map_err(|e| format!("cannot read `{}`: {e}", model.display()))?;
    if !applied.missing.is_empty() || !applied.errors.is_empty() || !applied.unused.is_empty() {
        return Err(format!(
            "`{}` does not fit the network ({} tensors missing)",
            model.display(),
            applied.missing.len()
        ));
    }
    let optim = dir.join(&file.optimizer);
    let optimizer = OptimizerRecord::load(&optim).map_err(|e| format!("cannot read `{}`: {e}", optim.display()))?;
    Ok(Some(Saved { progress: file.progress, net: net.valid(), optimizer }))
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_killed_save_leaves_nothing_for_the_next_start() {
        let tmp = tempfile::tempdir().unwrap();
        for name in ["model-000010.bpk", "model-000020.bpk.tmp-4242", ".state.json.tmp-4242", "state.json"] {
            std::fs::write(tmp.path().join(name), "x").unwrap();
        }
        super::remove_leftovers(tmp.path());
        let mut left: Vec<String> =
            std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
        left.sort();
        assert_eq!(left, ["model-000010.bpk", "state.json"]);
    }
}
