//! Extending a finished or interrupted run (`descry run --extend OLD_RUN`): which nodes of a
//! new plan may start from the state a node of the earlier run saved (its operator's
//! [`crate::Operator::cache_excludes`] folders, e.g. `train.fit`'s `resume/`), and carrying
//! those folders into the new run directory.
//!
//! A node's state is carried when the node and everything upstream of it compute the same
//! thing in both plans up to their operators' growable params (equal
//! [`crate::cache::key::extension_keys`]): e.g. `train.fit` with more `epochs` on a
//! `sample.pairs` with more `draws`. The loading node then checks what only it can (that the
//! epochs already trained saw the same draws); with the run resumed from the carried state
//! the result is that of an uninterrupted run of the new graph.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::cache::key::{extension_keys, fixed_params};
use crate::validate::Plan;

/// A node whose saved state goes into the new run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Carried {
    /// Node id (the same in both plans).
    pub node: String,
    /// Its state folders, relative to its artifact folder.
    pub folders: Vec<String>,
}

/// What may be carried, and why the other stateful nodes may not.
#[derive(Clone, Debug, Default)]
pub struct Extension {
    /// Nodes whose state is carried.
    pub carried: Vec<Carried>,
    /// Stateful nodes of the new plan that start afresh, with the reason.
    pub refused: Vec<(String, String)>,
}

/// Decides which stateful nodes of `new` may start from the state their namesakes in `old`
/// saved in the run directory `old_run`.
pub fn plan(old: &Plan, new: &Plan, old_run: &Path) -> Extension {
    let old_keys = extension_keys(old);
    let new_keys = extension_keys(new);
    let old_index: HashMap<&str, usize> = old.nodes.iter().enumerate().map(|(i, n)| (n.id.as_str(), i)).collect();
    let mut ext = Extension::default();
    for (i, node) in new.nodes.iter().enumerate() {
        let folders = node.op.cache_excludes();
        if folders.is_empty() {
            continue;
        }
        let Some(&j) = old_index.get(node.id.as_str()) else {
            ext.refused.push((node.id.clone(), format!("the earlier run has no node `{}`", node.id)));
            continue;
        };
        if new_keys[i].is_none() || old_keys[j] != new_keys[i] {
            ext.refused.push((node.id.clone(), differences(old, new, &old_index, &old_keys, &new_keys, i).join("; ")));
            continue;
        }
        let present: Vec<String> = folders
            .iter()
            .filter(|f| old_run.join("nodes").join(&node.id).join(f).is_dir())
            .map(|f| f.to_string())
            .collect();
        if present.is_empty() {
            ext.refused.push((
                node.id.clone(),
                format!(
                    "it left no saved state in `{}` (nodes/{}/{}; a node loaded from the cache saves none)",
                    old_run.display(),
                    node.id,
                    folders.join(", ")
                ),
            ));
            continue;
        }
        ext.carried.push(Carried { node: node.id.clone(), folders: present });
    }
    ext
}

/// Why node `i` of `new` differs from its namesake in `old` (`old_index`: `old`'s node
/// positions by id): the nodes upstream of it (or it) that differ while their inputs do not,
/// each with what differs.
fn differences(
    old: &Plan,
    new: &Plan,
    old_index: &HashMap<&str, usize>,
    old_keys: &[Option<crate::cache::key::CacheKey>],
    new_keys: &[Option<crate::cache::key::CacheKey>],
    i: usize,
) -> Vec<String> {
    let same = |k: usize| {
        old_index.get(new.nodes[k].id.as_str()).is_some_and(|&j| new_keys[k].is_some() && old_keys[j] == new_keys[k])
    };
    // Every node upstream of `i`, and `i`.
    let mut upstream = vec![false; new.nodes.len()];
    let mut stack = vec![i];
    while let Some(k) = stack.pop() {
        if !std::mem::replace(&mut upstream[k], true) {
            stack.extend(new.nodes[k].wires.iter().map(|w| w.from));
        }
    }
    let mut out = Vec::new();
    for k in (0..new.nodes.len()).filter(|&k| upstream[k] && !same(k)) {
        if !new.nodes[k].wires.iter().all(|w| same(w.from)) {
            continue;
        }
        let node = &new.nodes[k];
        let Some(&j) = old_index.get(node.id.as_str()) else {
            out.push(format!("node `{}` is new", node.id));
            continue;
        };
        let before = &old.nodes[j];
        let what = if before.op.spec().name != node.op.spec().name {
            format!("its operator ({} → {})", before.op.spec().name, node.op.spec().name)
        } else {
            let changed = changed_params(&fixed_params(before), &fixed_params(node));
            if changed.is_empty() {
                "its inputs, seed, operator version or the files it reads".to_string()
            } else {
                changed.join(", ")
            }
        };
        out.push(format!("node `{}` differs in {what}", node.id));
    }
    if out.is_empty() {
        out.push(format!("node `{}` differs from the earlier run's", new.nodes[i].id));
    }
    out
}

/// `name before → after` for every top-level param whose value differs.
fn changed_params(before: &serde_json::Value, after: &serde_json::Value) -> Vec<String> {
    let (Some(b), Some(a)) = (before.as_object(), after.as_object()) else {
        return if before == after { Vec::new() } else { vec![format!("its params ({before} → {after})")] };
    };
    let mut names: Vec<&String> = b.keys().chain(a.keys()).collect();
    names.sort();
    names.dedup();
    let show = |v: Option<&serde_json::Value>| v.map_or_else(|| "(absent)".to_string(), |v| v.to_string());
    names
        .into_iter()
        .filter(|n| b.get(*n) != a.get(*n))
        .map(|n| format!("`{n}` {} → {}", show(b.get(n)), show(a.get(n))))
        .collect()
}

/// Copies the carried state folders from `old_run` into `new_run`: copies, never links, so
/// the earlier run stays as it was whatever the new one does ([`crate::rundir::copy_atomic`]).
pub fn carry(ext: &Extension, old_run: &Path, new_run: &Path) -> std::io::Result<()> {
    for c in &ext.carried {
        for f in &c.folders {
            let from = old_run.join("nodes").join(&c.node).join(f);
            let to = new_run.join("nodes").join(&c.node).join(f);
            if to.exists() {
                std::fs::remove_dir_all(&to)?;
            }
            copy_tree(&from, &to)?;
        }
    }
    Ok(())
}

fn copy_tree(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let target: PathBuf = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_tree(&entry.path(), &target)?;
        } else {
            crate::rundir::copy_atomic(&entry.path(), &target)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn names_each_changed_param_with_both_values() {
        let before = json!({"lr": 0.0003, "batch": 2, "gone": true});
        let after = json!({"lr": 0.0001, "batch": 2, "new": 1});
        assert_eq!(
            changed_params(&before, &after),
            ["`gone` true → (absent)", "`lr` 0.0003 → 0.0001", "`new` (absent) → 1"]
        );
        assert!(changed_params(&before, &before).is_empty());
    }

    #[test]
    fn carries_folders_as_copies_that_leave_the_old_run_alone() {
        let tmp = tempfile::tempdir().unwrap();
        let (old, new) = (tmp.path().join("old"), tmp.path().join("new"));
        std::fs::create_dir_all(old.join("nodes/t/resume/sub")).unwrap();
        std::fs::write(old.join("nodes/t/resume/state.json"), "{}").unwrap();
        std::fs::write(old.join("nodes/t/resume/sub/x.bpk"), "x").unwrap();
        std::fs::create_dir_all(new.join("nodes/t/resume")).unwrap();
        std::fs::write(new.join("nodes/t/resume/stale"), "s").unwrap();
        let ext = Extension {
            carried: vec![Carried { node: "t".into(), folders: vec!["resume".into()] }],
            refused: Vec::new(),
        };
        carry(&ext, &old, &new).unwrap();
        assert_eq!(std::fs::read_to_string(new.join("nodes/t/resume/state.json")).unwrap(), "{}");
        assert_eq!(std::fs::read_to_string(new.join("nodes/t/resume/sub/x.bpk")).unwrap(), "x");
        assert!(!new.join("nodes/t/resume/stale").exists(), "what was there before is replaced");
        let mut f = std::fs::OpenOptions::new().append(true).open(new.join("nodes/t/resume/sub/x.bpk")).unwrap();
        std::io::Write::write_all(&mut f, b"y").unwrap();
        assert_eq!(std::fs::read_to_string(old.join("nodes/t/resume/sub/x.bpk")).unwrap(), "x", "not a shared file");
    }
}
