//! Presets: named sets of overrides kept in the graph file and chosen with `--preset NAME`.
//!
//! ```yaml
//! presets:
//!   paper-size:
//!     doc: the paper's frame size and video length
//!     set: {vars.size: [640, 480], vars.frames: 120}
//!   paper-size-best:
//!     extends: paper-size          # applied first (a name or a list of names)
//!     set: {vars.epochs: 4, loss.params.background_weight: 10}
//! ```
//!
//! A preset's `set:` keys are `--set` keys; its values stay located in the file, so an error
//! in one is reported at its line. Presets are applied before the `--set` overrides (which
//! may then change what a preset set) and before `${vars.x}` is resolved. The resolved
//! document keeps their effect, not the section: a run records which presets it used, and
//! editing a preset it did not use leaves its graph as it was.

use crate::diag::{Diagnostic, Diagnostics};
use crate::keys::check_keys;
use crate::resolve;
use crate::suggest;
use crate::yaml::{Yaml, YamlNode};

const PRESET_KEYS: &[&str] = &["doc", "extends", "set"];

/// A preset as the graph file defines it, for listing.
#[derive(Clone, Debug, PartialEq)]
pub struct PresetInfo {
    /// Its name (`--preset NAME`).
    pub name: String,
    /// Its `doc:` line, if any.
    pub doc: Option<String>,
    /// The presets it applies first.
    pub extends: Vec<String>,
}

/// Reads and shape-checks the document's `presets:` section (none when absent).
pub fn list(doc: &YamlNode, diags: &mut Diagnostics) -> Vec<PresetInfo> {
    let Some(section) = doc.get("presets") else {
        return Vec::new();
    };
    let Some(entries) = section.as_map() else {
        if !matches!(section.value, Yaml::Null) {
            diags.push(
                Diagnostic::error(section.loc, format!("`presets` must be a mapping, found {}", section.value.kind()))
                    .with_help("write `presets:` followed by `name: {doc: …, set: {KEY: VALUE, …}}` entries"),
            );
        }
        return Vec::new();
    };
    check_names(entries.iter().map(|(k, _)| k), diags);
    let names: Vec<&str> = entries.iter().map(|(k, _)| k.name.as_str()).collect();
    let mut out = Vec::new();
    for (key, body) in entries {
        let Some(map) = body.as_map() else {
            diags.push(
                Diagnostic::error(
                    body.loc,
                    format!("preset `{}` must be a mapping, found {}", key.name, body.value.kind()),
                )
                .with_help("write it as `{doc: …, extends: other, set: {KEY: VALUE, …}}`"),
            );
            continue;
        };
        check_keys(map.iter().map(|(k, _)| k), PRESET_KEYS, "preset keys", "preset key", diags);
        let doc = body.get("doc").and_then(|d| match d.as_str() {
            Some(s) => Some(s.to_string()),
            None => {
                diags.push(Diagnostic::error(d.loc, format!("`doc` must be a string, found {}", d.value.kind())));
                None
            }
        });
        let mut extends = Vec::new();
        if let Some(e) = body.get("extends") {
            let items: Vec<&YamlNode> = match e.as_seq() {
                Some(items) => items.iter().collect(),
                None => vec![e],
            };
            for item in items {
                match item.as_str() {
                    Some(name) if names.contains(&name) => extends.push(name.to_string()),
                    Some(name) => diags.push(
                        Diagnostic::error(
                            item.loc,
                            format!("preset `{}` extends an unknown preset `{name}`", key.name),
                        )
                        .with_optional_help(suggest::help(
                            name,
                            names.iter().copied(),
                            "presets",
                        )),
                    ),
                    None => diags.push(Diagnostic::error(
                        item.loc,
                        format!("`extends` names presets, found {}", item.value.kind()),
                    )),
                }
            }
        }
        if let Some(set) = body.get("set") {
            if set.as_map().is_none() && !matches!(set.value, Yaml::Null) {
                diags.push(
                    Diagnostic::error(set.loc, format!("`set` must be a mapping, found {}", set.value.kind()))
                        .with_help("map `--set` keys to values, e.g. `set: {vars.size: [640, 480]}`"),
                );
            }
        }
        out.push(PresetInfo { name: key.name.clone(), doc, extends });
    }
    out
}

fn check_names<'a>(keys: impl Iterator<Item = &'a crate::yaml::YamlKey>, diags: &mut Diagnostics) {
    let keys: Vec<_> = keys.collect();
    for (name, loc, first) in crate::keys::duplicates(&keys) {
        diags.push(Diagnostic::error(loc, format!("duplicate preset `{name}` (first at line {})", first.line)));
    }
}

/// Applies the presets `chosen` (in order, each after the presets it extends) to the
/// document, then removes its `presets:` section; returns the presets it defined. Unknown
/// names and cycles are errors.
pub fn apply(doc: &mut YamlNode, chosen: &[String], diags: &mut Diagnostics) -> Vec<PresetInfo> {
    let defined = list(doc, diags);
    let section = doc.get("presets").cloned();
    if let Yaml::Map(entries) = &mut doc.value {
        entries.retain(|(k, _)| k.name != "presets");
    }
    let mut order = Vec::new();
    for name in chosen {
        if !defined.iter().any(|p| &p.name == name) {
            let help = if defined.is_empty() {
                Some("this graph file has no `presets:` section".to_string())
            } else {
                suggest::help(name, defined.iter().map(|p| p.name.as_str()), "presets of this graph")
            };
            diags.push(Diagnostic::error(None, format!("unknown preset `{name}`")).with_optional_help(help));
            continue;
        }
        expand(name, &defined, &mut Vec::new(), &mut order, diags);
    }
    let Some(section) = section else { return defined };
    for name in order {
        let Some(set) = section.get(&name).and_then(|p| p.get("set")).and_then(YamlNode::as_map) else {
            continue;
        };
        for (key, value) in set {
            resolve::set_key(doc, &key.name, value.clone(), key.loc, diags);
        }
    }
    defined
}

/// Appends `name`'s application order (the presets it extends first) to `order`.
fn expand(
    name: &str,
    defined: &[PresetInfo],
    stack: &mut Vec<String>,
    order: &mut Vec<String>,
    diags: &mut Diagnostics,
) {
    if let Some(start) = stack.iter().position(|s| s == name) {
        let cycle: Vec<&str> = stack[start..].iter().map(String::as_str).chain([name]).collect();
        diags.push(
            Diagnostic::error(None, format!("presets extend each other in a cycle: {}", cycle.join(" → ")))
                .with_help("remove one of these `extends:`"),
        );
        return;
    }
    let Some(info) = defined.iter().find(|p| p.name == name) else { return };
    stack.push(name.to_string());
    for base in &info.extends {
        expand(base, defined, stack, order, diags);
    }
    stack.pop();
    order.push(name.to_string());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::{Origin, Sources};
    use crate::yaml;

    fn doc(text: &str) -> YamlNode {
        yaml::parse(text, Origin::File).unwrap()
    }

    const TEXT: &str = "vars: {size: [8, 6], epochs: 1}
presets:
  big:
    doc: larger frames
    set: {vars.size: [64, 48]}
  long:
    extends: big
    set: {vars.epochs: 10, train.params.lr: 0.001}
nodes:
  train: {op: train.fit, params: {epochs: 1}}
";

    #[test]
    fn applies_bases_first_and_drops_the_section() {
        let mut d = doc(TEXT);
        let mut diags = Diagnostics::default();
        apply(&mut d, &["long".into()], &mut diags);
        assert!(!diags.has_errors(), "{diags}");
        assert!(d.get("presets").is_none());
        let vars = d.get("vars").unwrap();
        assert_eq!(vars.get("size").unwrap().to_json().to_string(), "[64,48]");
        assert_eq!(vars.get("epochs").unwrap().to_json().to_string(), "10");
        let lr = d.get("nodes").unwrap().get("train").unwrap().get("params").unwrap().get("lr").unwrap();
        // The value keeps its place in the file.
        assert_eq!((lr.loc.line, lr.loc.col), (8, 45));
    }

    #[test]
    fn no_preset_leaves_the_values_and_drops_the_section() {
        let mut d = doc(TEXT);
        let mut diags = Diagnostics::default();
        apply(&mut d, &[], &mut diags);
        assert!(!diags.has_errors(), "{diags}");
        assert!(d.get("presets").is_none());
        assert_eq!(d.get("vars").unwrap().get("size").unwrap().to_json().to_string(), "[8,6]");
    }

    #[test]
    fn unknown_names_suggest_and_cycles_are_errors() {
        let mut d = doc(TEXT);
        let mut diags = Diagnostics::default();
        apply(&mut d, &["lon".into()], &mut diags);
        let text = Sources::new("g.yaml", TEXT, Vec::new()).render_all(&diags);
        assert!(text.contains("unknown preset `lon`") && text.contains("did you mean `long`?"), "{text}");

        let mut d = doc("presets:\n  a: {extends: b}\n  b: {extends: [a]}\nnodes: {}\n");
        let mut diags = Diagnostics::default();
        apply(&mut d, &["a".into()], &mut diags);
        assert!(diags.to_string().contains("cycle: a → b → a"), "{diags}");
    }

    #[test]
    fn bad_shapes_are_located() {
        let mut d =
            doc("presets:\n  a: {sett: {}}\n  b: {extends: c}\n  d: 3\n  e: {set: [x]}\nnodes:\n  n: {op: x.y}\n");
        let mut diags = Diagnostics::default();
        apply(&mut d, &[], &mut diags);
        let text = diags.to_string();
        assert!(text.contains("2:7: unknown preset key `sett`"), "{text}");
        assert!(text.contains("3:16: preset `b` extends an unknown preset `c`"), "{text}");
        assert!(text.contains("4:6: preset `d` must be a mapping"), "{text}");
        assert!(text.contains("5:12: `set` must be a mapping"), "{text}");
    }

    #[test]
    fn a_bad_key_is_reported_at_its_line() {
        let mut d = doc("presets:\n  a:\n    set: {nope.params.x: 1}\nnodes:\n  n: {op: x.y}\n");
        let mut diags = Diagnostics::default();
        apply(&mut d, &["a".into()], &mut diags);
        assert!(diags.to_string().contains("3:11: `nope` is neither a node id nor a top-level key"), "{diags}");
    }
}
