//! Resolution before validation: `--set KEY=VALUE` overrides, then `${vars.x}` references.
//!
//! Overrides are applied to the located YAML tree, so a bad value given on the command line
//! is reported at its `--set` argument. A string that is exactly `${vars.x}` is replaced by
//! the variable's value with its type (a list stays a list); a reference inside a longer
//! string is interpolated as text.

use crate::diag::{Diagnostic, Diagnostics, Loc, Origin};
use crate::suggest;
use crate::yaml::{self, Yaml, YamlKey, YamlNode};

/// Top-level keys of a graph file that `--set` may address directly.
const TOP_LEVEL: &[&str] = crate::keys::GRAPH_KEYS;

/// Applies `--set` overrides to the document. `KEY` is `node.path…` (short for
/// `nodes.node.path…`), `vars.x…` or a top-level key; `VALUE` is YAML (`21`, `[64, 48]`, `x`).
pub fn apply_overrides(doc: &mut YamlNode, overrides: &[String], diags: &mut Diagnostics) {
    for (index, arg) in overrides.iter().enumerate() {
        let loc = Loc::override_arg(index);
        let Some((key, value_text)) = arg.split_once('=') else {
            diags.push(
                Diagnostic::error(loc, "an override must look like KEY=VALUE")
                    .with_help("e.g. `--set flow.params.winsize=21` or `--set flow.op=flow.dis`"),
            );
            continue;
        };
        let value = match yaml::parse(value_text, Origin::Override(index)) {
            Ok(v) if value_text.trim().is_empty() => YamlNode::new(Yaml::Str(String::new()), v.loc),
            Ok(v) => v,
            Err(mut d) => {
                d.loc = Some(loc);
                diags.push(d);
                continue;
            }
        };
        set_key(doc, key, value, loc, diags);
    }
}

/// Sets one override `key` (a `--set` key path, or a key of a preset's `set:`) to `value`,
/// reporting a bad path at `loc`.
pub(crate) fn set_key(doc: &mut YamlNode, key: &str, value: YamlNode, loc: Loc, diags: &mut Diagnostics) {
    let mut path: Vec<&str> = key.trim().split('.').collect();
    if path.iter().any(|p| p.is_empty()) {
        diags.push(
            Diagnostic::error(loc, format!("`{key}` is not a valid key path"))
                .with_help("use dot-separated names such as `flow.params.winsize`"),
        );
        return;
    }
    if path[0] == "presets" {
        diags.push(
            Diagnostic::error(loc, "presets cannot be changed by an override")
                .with_help("choose one with `--preset NAME`, or edit the graph file's `presets:` section"),
        );
        return;
    }
    if path[0] == "vars" && path.len() > 1 {
        let names: Vec<&str> = doc
            .get("vars")
            .and_then(YamlNode::as_map)
            .map_or(Vec::new(), |m| m.iter().map(|(k, _)| k.name.as_str()).collect());
        if !names.contains(&path[1]) {
            let help = suggest::help(path[1], names.iter().copied(), "variables")
                .unwrap_or_else(|| format!("the graph's variables are: {}", list_or_none(&names)));
            diags.push(
                Diagnostic::error(loc, format!("`vars.{}` is not a variable of this graph", path[1])).with_help(help),
            );
            return;
        }
    }
    if !TOP_LEVEL.contains(&path[0]) {
        let ids = node_ids(doc);
        if !ids.contains(&path[0]) {
            let help = suggest::help(
                path[0],
                ids.iter().copied().chain(TOP_LEVEL.iter().copied().filter(|k| *k != "presets")),
                "node ids and top-level keys",
            );
            diags.push(
                Diagnostic::error(loc, format!("`{}` is neither a node id nor a top-level key", path[0]))
                    .with_optional_help(help),
            );
            return;
        }
        path.insert(0, "nodes");
    }
    if let Err(msg) = set_path(doc, &path, value, loc) {
        diags.push(Diagnostic::error(loc, msg));
    }
}

fn list_or_none(names: &[&str]) -> String {
    if names.is_empty() {
        "none".into()
    } else {
        names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
    }
}

/// The ids of the document's `nodes`, in file order (none when it has no `nodes` mapping).
pub(crate) fn node_ids(doc: &YamlNode) -> Vec<&str> {
    doc.get("nodes")
        .and_then(YamlNode::as_map)
        .map(|m| m.iter().map(|(k, _)| k.name.as_str()).collect())
        .unwrap_or_default()
}

fn set_path(node: &mut YamlNode, path: &[&str], value: YamlNode, loc: Loc) -> Result<(), String> {
    let (head, rest) = path.split_first().expect("paths are non-empty");
    if matches!(node.value, Yaml::Null) {
        node.value = Yaml::Map(Vec::new());
    }
    let Yaml::Map(entries) = &mut node.value else {
        return Err(format!(
            "cannot set `{head}`: the value that should contain it is {}, not a mapping",
            node.value.kind()
        ));
    };
    let idx = match entries.iter().rposition(|(k, _)| k.name == *head) {
        Some(i) => i,
        None => {
            entries.push((YamlKey { name: head.to_string(), loc }, YamlNode::new(Yaml::Null, loc)));
            entries.len() - 1
        }
    };
    let slot = &mut entries[idx].1;
    if rest.is_empty() {
        *slot = value;
        Ok(())
    } else {
        set_path(slot, rest, value, loc)
    }
}

/// Replaces every `${vars.x}` (also `${vars.x.y}` into mappings) outside the `vars`
/// section itself; variables may refer to other variables.
pub fn resolve_vars(doc: &mut YamlNode, diags: &mut Diagnostics) {
    let vars = doc.get("vars").cloned().unwrap_or(YamlNode::new(Yaml::Map(Vec::new()), doc.loc));
    if !matches!(vars.value, Yaml::Map(_)) {
        diags.push(Diagnostic::error(vars.loc, format!("`vars` must be a mapping, found {}", vars.value.kind())));
        return;
    }
    let Yaml::Map(entries) = &mut doc.value else {
        return;
    };
    for (key, value) in entries.iter_mut() {
        if key.name != "vars" {
            substitute(value, &vars, &mut Vec::new(), diags);
        }
    }
}

fn substitute(node: &mut YamlNode, vars: &YamlNode, stack: &mut Vec<String>, diags: &mut Diagnostics) {
    match &mut node.value {
        Yaml::Seq(items) => items.iter_mut().for_each(|x| substitute(x, vars, stack, diags)),
        Yaml::Map(entries) => entries.iter_mut().for_each(|(_, v)| substitute(v, vars, stack, diags)),
        Yaml::Str(s) if s.contains("${") => {
            let text = s.clone();
            if let Some(new) = expand(&text, node.loc, vars, stack, diags) {
                *node = new;
            }
        }
        _ => {}
    }
}

/// Expands the references in one string; `None` when an error was reported.
fn expand(text: &str, loc: Loc, vars: &YamlNode, stack: &mut Vec<String>, diags: &mut Diagnostics) -> Option<YamlNode> {
    let refs = match find_refs(text) {
        Ok(r) => r,
        Err(msg) => {
            diags.push(Diagnostic::error(loc, msg).with_help("write a variable reference as `${vars.name}`"));
            return None;
        }
    };
    let whole = refs.len() == 1 && refs[0].0 == 0 && refs[0].1 == text.len();
    let mut out = String::new();
    let mut last = 0;
    for (start, end, name) in refs {
        let value = lookup(&name, loc, vars, stack, diags)?;
        if whole {
            return Some(YamlNode::new(value.value, loc));
        }
        out.push_str(&text[last..start]);
        match &value.value {
            Yaml::Str(s) => out.push_str(s),
            Yaml::Int(i) => out.push_str(&i.to_string()),
            Yaml::Float(f) => out.push_str(&f.to_string()),
            Yaml::Bool(b) => out.push_str(&b.to_string()),
            other => {
                diags.push(
                    Diagnostic::error(
                        loc,
                        format!("`${{{name}}}` is {} and cannot be part of a longer string", other.kind()),
                    )
                    .with_help("use the reference as the whole value: `key: \"${vars.name}\"`"),
                );
                return None;
            }
        }
        last = end;
    }
    out.push_str(&text[last..]);
    Some(YamlNode::new(Yaml::Str(out), loc))
}

/// Finds `${…}` references: (start, end, inner name).
fn find_refs(text: &str) -> Result<Vec<(usize, usize, String)>, String> {
    let mut refs = Vec::new();
    let mut rest = 0;
    while let Some(off) = text[rest..].find("${") {
        let start = rest + off;
        let Some(close) = text[start..].find('}') else {
            return Err(format!("unterminated variable reference in `{text}`"));
        };
        let end = start + close + 1;
        refs.push((start, end, text[start + 2..end - 1].trim().to_string()));
        rest = end;
    }
    Ok(refs)
}

fn lookup(name: &str, loc: Loc, vars: &YamlNode, stack: &mut Vec<String>, diags: &mut Diagnostics) -> Option<YamlNode> {
    let Some(path) = name.strip_prefix("vars.") else {
        diags.push(
            Diagnostic::error(loc, format!("unknown reference `${{{name}}}`"))
                .with_help("only variables can be referenced, as `${vars.name}`"),
        );
        return None;
    };
    if stack.iter().any(|s| s == path) {
        stack.push(path.to_string());
        diags.push(Diagnostic::error(loc, format!("variables refer to each other in a cycle: {}", stack.join(" -> "))));
        stack.pop();
        return None;
    }
    let mut node = vars;
    let mut seen = Vec::new();
    for part in path.split('.') {
        match node.get(part) {
            Some(n) => node = n,
            None => {
                let names: Vec<&str> =
                    node.as_map().map(|m| m.iter().map(|(k, _)| k.name.as_str()).collect()).unwrap_or_default();
                let scope = if seen.is_empty() { "vars".to_string() } else { format!("vars.{}", seen.join(".")) };
                diags.push(
                    Diagnostic::error(loc, format!("`{scope}` has no entry `{part}`"))
                        .with_optional_help(suggest::help(part, names, "names")),
                );
                return None;
            }
        }
        seen.push(part);
    }
    let mut value = node.clone();
    stack.push(path.to_string());
    let before = diags.error_count();
    substitute(&mut value, vars, stack, diags);
    stack.pop();
    (diags.error_count() == before).then_some(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(text: &str) -> YamlNode {
        yaml::parse(text, Origin::File).unwrap()
    }

    #[test]
    fn whole_reference_keeps_type_and_partial_interpolates() {
        let mut d =
            doc("vars: {size: [4, 3], n: 7}\nnodes:\n  a: {params: {size: \"${vars.size}\", tag: \"n${vars.n}x\"}}\n");
        let mut diags = Diagnostics::default();
        resolve_vars(&mut d, &mut diags);
        assert!(!diags.has_errors(), "{diags}");
        let p = d.get("nodes").unwrap().get("a").unwrap().get("params").unwrap();
        assert_eq!(p.to_json(), serde_json::json!({"size": [4, 3], "tag": "n7x"}));
    }

    #[test]
    fn unknown_and_cyclic_vars_are_errors() {
        let mut d = doc("vars: {a: \"${vars.b}\", b: \"${vars.a}\", size: 1}\nnodes:\n  x: {params: {p: \"${vars.a}\", q: \"${vars.sise}\"}}\n");
        let mut diags = Diagnostics::default();
        resolve_vars(&mut d, &mut diags);
        let text = diags.to_string();
        assert!(text.contains("cycle: a -> b -> a"), "{text}");
        assert!(text.contains("has no entry `sise`"), "{text}");
        assert!(diags.0.iter().any(|d| d.help.as_deref() == Some("did you mean `size`?")));
    }

    #[test]
    fn overrides_set_params_ops_and_vars() {
        let mut d = doc("vars: {n: 1}\nnodes:\n  flow: {op: flow.farneback}\n");
        let mut diags = Diagnostics::default();
        let sets = vec!["flow.op=flow.dis".into(), "flow.params.winsize=21".into(), "vars.n=[1, 2]".into()];
        apply_overrides(&mut d, &sets, &mut diags);
        assert!(!diags.has_errors(), "{diags}");
        let flow = d.get("nodes").unwrap().get("flow").unwrap();
        assert_eq!(flow.get("op").unwrap().as_str(), Some("flow.dis"));
        assert_eq!(flow.get("params").unwrap().get("winsize").unwrap().loc.origin, Origin::Override(1));
        assert_eq!(d.get("vars").unwrap().to_json(), serde_json::json!({"n": [1, 2]}));
    }

    #[test]
    fn override_of_unknown_node_suggests() {
        let mut d = doc("nodes:\n  flow: {op: flow.farneback}\n");
        let mut diags = Diagnostics::default();
        apply_overrides(&mut d, &["flwo.op=x".into(), "novalue".into()], &mut diags);
        assert_eq!(diags.error_count(), 2);
        assert_eq!(diags.0[0].help.as_deref(), Some("did you mean `flow`?"));
    }
}
