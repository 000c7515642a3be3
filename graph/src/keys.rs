//! The keys a graph file may have, and the check of a mapping's keys against such a list
//! (unknown ones with a did-you-mean, duplicates), shared by the graph, preset and sweep
//! parsers.

use std::collections::HashSet;

use crate::diag::{Diagnostic, Diagnostics, Loc};
use crate::suggest;
use crate::yaml::YamlKey;

/// The top-level keys of a graph file.
pub const GRAPH_KEYS: &[&str] =
    &["version", "name", "description", "seed", "vars", "plugins", "sweep", "presets", "nodes"];

/// Reports each of `keys` not in `allowed` (with a did-you-mean among `what`) and each
/// allowed key given twice; `one` names a key in messages (`top-level key`).
pub fn check_keys<'a>(
    keys: impl Iterator<Item = &'a YamlKey>,
    allowed: &[&str],
    what: &str,
    one: &str,
    diags: &mut Diagnostics,
) {
    let keys: Vec<&YamlKey> = keys.collect();
    for k in &keys {
        if !allowed.contains(&k.name.as_str()) {
            diags.push(
                Diagnostic::error(k.loc, format!("unknown {one} `{}`", k.name)).with_optional_help(suggest::help(
                    &k.name,
                    allowed.iter().copied(),
                    what,
                )),
            );
        }
    }
    for (name, loc, first) in duplicates(&keys) {
        if allowed.contains(&name.as_str()) {
            diags.push(Diagnostic::error(loc, format!("duplicate key `{name}` (first at line {})", first.line)));
        }
    }
}

/// Names that appear more than once among `keys`, with every location after the first.
pub fn duplicates(keys: &[&YamlKey]) -> Vec<(String, Loc, Loc)> {
    let mut seen: Vec<&YamlKey> = Vec::new();
    let mut names = HashSet::new();
    let mut out = Vec::new();
    for k in keys {
        if let Some(first) = seen.iter().find(|s| s.name == k.name) {
            out.push((k.name.clone(), k.loc, first.loc));
        } else if names.insert(k.name.clone()) {
            seen.push(k);
        }
    }
    out
}
