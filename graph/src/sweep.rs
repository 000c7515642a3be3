//! Sweeps: a graph file's `sweep:` section expanded into variants, each a list of
//! `--set` overrides applied to the same file.
//!
//! ```yaml
//! sweep:
//!   grid:                                   # every combination, keys in file order
//!     flow.op: [flow.farneback, flow.dis]
//!     loss.params.margin: [0.25, 0.5, 1.0]
//!   zip:                                    # each group's lists vary together
//!     - {sample.params.matches: [1000, 2500], sample.params.non_matches: [60, 120]}
//!   seeds: [1, 2, 3]                        # repeats with other graph seeds
//! ```
//!
//! `seeds` may instead name the nodes to reseed, so that every other node (the
//! evaluation's pairs, say) keeps its draw and the settings are compared on paired draws:
//!
//! ```yaml
//!   seeds: {values: [1, 2, 3], nodes: [fcn, train]}   # sets fcn.seed and train.seed
//! ```

use crate::diag::Origin;
use crate::diag::{Diagnostic, Diagnostics};
use crate::keys::check_keys;
use crate::yaml::{self, YamlNode};

/// One variant of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// Position in the sweep (0-based).
    pub index: usize,
    /// `KEY=VALUE` overrides (VALUE as YAML), in the order the sweep names the keys.
    pub overrides: Vec<String>,
    /// The varying values, `(key, value text)`, for tables.
    pub values: Vec<(String, String)>,
}

impl Variant {
    /// Folder name of the variant's run (`v000`, `v001`, …).
    pub fn dir_name(&self) -> String {
        format!("v{:03}", self.index)
    }
}

/// One axis: keys that vary together and their value lists (equal lengths).
struct Axis {
    keys: Vec<String>,
    values: Vec<Vec<String>>,
    /// Tabulated as one column of this name (the first key's value) instead of per key.
    label: Option<String>,
}

impl Axis {
    /// An axis of one key.
    fn single(key: String, values: Vec<String>) -> Axis {
        Axis { keys: vec![key], values: values.into_iter().map(|x| vec![x]).collect(), label: None }
    }
}

fn value_text(v: &YamlNode) -> String {
    v.to_json().to_string()
}

fn list(node: &YamlNode, key: &str, diags: &mut Diagnostics) -> Option<Vec<String>> {
    match node.as_seq() {
        Some(items) if !items.is_empty() => Some(items.iter().map(value_text).collect()),
        _ => {
            diags.push(
                Diagnostic::error(node.loc, format!("sweep values of `{key}` must be a non-empty list"))
                    .with_help(format!("write `{key}: [value1, value2]`")),
            );
            None
        }
    }
}

/// The variants of the graph text's `sweep:` section (one variant without overrides when
/// there is none). Problems are reported with their line:column.
pub fn expand(text: &str, diags: &mut Diagnostics) -> Vec<Variant> {
    expand_with(text, &[], diags)
}

/// A `--sweep KEY=[v1, v2]` argument as an axis; problems located at the argument.
fn cli_axis(i: usize, arg: &str, diags: &mut Diagnostics) -> Option<Axis> {
    let Some((key, value)) = arg.split_once('=') else {
        diags.push(
            Diagnostic::error(crate::diag::Loc::override_arg(i), format!("`{arg}` is not KEY=[values]"))
                .with_help("write e.g. --sweep 'flow.op=[flow.farneback, flow.dis]'"),
        );
        return None;
    };
    let node = match yaml::parse(value, Origin::Override(i)) {
        Ok(n) => n,
        Err(d) => {
            diags.push(d);
            return None;
        }
    };
    let values = list(&node, key.trim(), diags)?;
    Some(Axis::single(key.trim().to_string(), values))
}

/// The `seeds` axis: a list of graph seeds, or `{values: [...], nodes: [...]}` that sets
/// the named nodes' own seeds (tabulated as `seed` either way).
fn seeds_axis(doc: &YamlNode, seeds: &YamlNode, diags: &mut Diagnostics) -> Option<Axis> {
    let Some(entries) = seeds.as_map() else {
        return list(seeds, "seeds", diags).map(|values| Axis::single("seed".into(), values));
    };
    check_keys(entries.iter().map(|(k, _)| k), &["values", "nodes"], "`seeds` keys", "key", diags);
    let values = match seeds.get("values") {
        Some(v) => list(v, "seeds.values", diags)?,
        None => {
            diags.push(
                Diagnostic::error(seeds.loc, "`seeds` names nodes but gives no `values`")
                    .with_help("write `seeds: {values: [1, 2, 3], nodes: [node_a, node_b]}`"),
            );
            return None;
        }
    };
    let ids = crate::resolve::node_ids(doc);
    let named = seeds.get("nodes").and_then(YamlNode::as_seq).filter(|n| !n.is_empty());
    let Some(named) = named else {
        let loc = seeds.get("nodes").map_or(seeds.loc, |n| n.loc);
        diags.push(Diagnostic::error(loc, "`seeds.nodes` must be a non-empty list of node ids").with_help(
            "name the nodes whose seeds vary, e.g. `nodes: [fcn, train]`; for graph seeds write `seeds: [1, 2, 3]`",
        ));
        return None;
    };
    let mut keys: Vec<String> = Vec::new();
    for n in named {
        let Some(id) = n.as_str() else {
            diags.push(Diagnostic::error(n.loc, format!("a node id must be a string, found {}", n.value.kind())));
            continue;
        };
        if !ids.contains(&id) {
            diags.push(
                Diagnostic::error(n.loc, format!("`seeds.nodes` names `{id}`, which is not a node of this graph"))
                    .with_optional_help(crate::suggest::help(id, ids.iter().copied(), "node ids")),
            );
        } else if keys.contains(&format!("{id}.seed")) {
            diags.push(Diagnostic::error(n.loc, format!("`{id}` is named twice in `seeds.nodes`")));
        } else {
            keys.push(format!("{id}.seed"));
        }
    }
    let values = values.into_iter().map(|v| vec![v; keys.len()]).collect();
    Some(Axis { keys, values, label: Some("seed".into()) })
}

/// Like [`expand`], with grid axes from the command line (`cli_grid[i]` = `KEY=[v1, v2]`,
/// located as override `i`) varying after the file's `grid` and `zip`, before `seeds`.
pub fn expand_with(text: &str, cli_grid: &[String], diags: &mut Diagnostics) -> Vec<Variant> {
    let doc = match yaml::parse(text, Origin::File) {
        Ok(d) => d,
        Err(d) => {
            diags.push(d);
            return Vec::new();
        }
    };
    let empty = YamlNode::new(yaml::Yaml::Map(Vec::new()), crate::diag::Loc::file(1, 1));
    let sweep = match doc.get("sweep") {
        Some(s) => s,
        None if cli_grid.is_empty() => return vec![Variant { index: 0, overrides: Vec::new(), values: Vec::new() }],
        None => &empty,
    };
    let Some(entries) = sweep.as_map() else {
        diags.push(Diagnostic::error(sweep.loc, "`sweep` must be a mapping with `grid`, `zip` and/or `seeds`"));
        return Vec::new();
    };
    check_keys(entries.iter().map(|(k, _)| k), &["grid", "zip", "seeds"], "sweep keys", "key", diags);
    let mut axes: Vec<Axis> = Vec::new();
    if let Some(grid) = sweep.get("grid") {
        match grid.as_map() {
            Some(g) => {
                for (k, v) in g {
                    if let Some(values) = list(v, &k.name, diags) {
                        axes.push(Axis::single(k.name.clone(), values));
                    }
                }
            }
            None => diags.push(Diagnostic::error(grid.loc, "`grid` must map override keys to value lists")),
        }
    }
    if let Some(zip) = sweep.get("zip") {
        axes.extend(zip_axes(zip, diags));
    }
    for (i, arg) in cli_grid.iter().enumerate() {
        if let Some(axis) = cli_axis(i, arg, diags) {
            axes.push(axis);
        }
    }
    if let Some(seeds) = sweep.get("seeds") {
        if let Some(axis) = seeds_axis(&doc, seeds, diags) {
            axes.push(axis);
        }
    }
    if diags.has_errors() {
        return Vec::new();
    }
    combine(&axes)
}

/// The axes of a `zip:` list: each entry's lists vary together (equal lengths).
fn zip_axes(zip: &YamlNode, diags: &mut Diagnostics) -> Vec<Axis> {
    let mut axes = Vec::new();
    for group in zip.as_seq().unwrap_or(&[]) {
        let Some(g) = group.as_map() else {
            diags.push(Diagnostic::error(group.loc, "each `zip` entry must map keys to value lists"));
            continue;
        };
        let lists: Vec<(String, Vec<String>)> =
            g.iter().filter_map(|(k, v)| list(v, &k.name, diags).map(|l| (k.name.clone(), l))).collect();
        let n = lists.first().map_or(0, |(_, l)| l.len());
        if lists.iter().any(|(_, l)| l.len() != n) {
            let lens: Vec<String> = lists.iter().map(|(k, l)| format!("`{k}` {}", l.len())).collect();
            diags.push(
                Diagnostic::error(group.loc, format!("zipped lists differ in length: {}", lens.join(", ")))
                    .with_help("lists in one `zip` entry vary together, so they need the same length"),
            );
            continue;
        }
        if n > 0 {
            axes.push(Axis {
                keys: lists.iter().map(|(k, _)| k.clone()).collect(),
                values: (0..n).map(|i| lists.iter().map(|(_, l)| l[i].clone()).collect()).collect(),
                label: None,
            });
        }
    }
    axes
}

/// The variants of `axes`: their cartesian product, the first axis varying slowest.
fn combine(axes: &[Axis]) -> Vec<Variant> {
    // The cartesian product of value indices, the first axis varying slowest.
    let mut combos: Vec<Vec<usize>> = vec![Vec::new()];
    for axis in axes {
        combos = combos
            .into_iter()
            .flat_map(|c| {
                (0..axis.values.len()).map(move |i| {
                    let mut c = c.clone();
                    c.push(i);
                    c
                })
            })
            .collect();
    }
    combos
        .into_iter()
        .enumerate()
        .map(|(index, picks)| {
            let mut overrides = Vec::new();
            let mut values = Vec::new();
            for (axis, &i) in axes.iter().zip(&picks) {
                let vals = &axis.values[i];
                overrides.extend(axis.keys.iter().zip(vals).map(|(k, v)| format!("{k}={v}")));
                match &axis.label {
                    Some(label) => values.push((label.clone(), vals[0].clone())),
                    None => values.extend(axis.keys.iter().cloned().zip(vals.iter().cloned())),
                }
            }
            Variant { index, overrides, values }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_zip_and_seeds_multiply() {
        let text = "version: 1\nsweep:\n  grid:\n    flow.op: [flow.farneback, flow.dis]\n  zip:\n    - {a.params.m: [1, 2, 3], a.params.n: [10, 20, 30]}\n  seeds: [7, 8]\nnodes: {}\n";
        let mut d = Diagnostics::default();
        let v = expand(text, &mut d);
        assert!(!d.has_errors(), "{d}");
        assert_eq!(v.len(), 2 * 3 * 2);
        assert_eq!(v[0].overrides, vec!["flow.op=\"flow.farneback\"", "a.params.m=1", "a.params.n=10", "seed=7"]);
        assert_eq!(v[1].overrides[3], "seed=8");
        assert_eq!(v[2].overrides[1..3], ["a.params.m=2".to_string(), "a.params.n=20".to_string()]);
        assert_eq!(v[11].overrides[0], "flow.op=\"flow.dis\"");
        assert_eq!(v[11].dir_name(), "v011");
    }

    #[test]
    fn no_sweep_is_one_variant_and_bad_sections_are_located() {
        let mut d = Diagnostics::default();
        assert_eq!(expand("version: 1\nnodes: {}\n", &mut d).len(), 1);
        let text = "version: 1\nsweep:\n  grid: {x.op: []}\n  zip:\n    - {a: [1, 2], b: [1]}\n  seeds: 3\n  repeat: 2\nnodes: {}\n";
        let mut d = Diagnostics::default();
        assert!(expand(text, &mut d).is_empty());
        let s = d.to_string();
        assert!(s.contains("sweep values of `x.op` must be a non-empty list"), "{s}");
        assert!(s.contains("zipped lists differ in length: `a` 2, `b` 1"), "{s}");
        assert!(s.contains("sweep values of `seeds` must be a non-empty list"), "{s}");
        assert!(s.contains("repeat"), "{s}");
    }

    #[test]
    fn node_seeds_set_the_named_nodes_and_tabulate_as_one_seed_column() {
        let text = "version: 1\nsweep:\n  grid:\n    a.params.m: [1, 2]\n  seeds: {values: [5, 6], nodes: [a, b]}\nnodes:\n  a: {op: x.a}\n  b: {op: x.b}\n  c: {op: x.c}\n";
        let mut d = Diagnostics::default();
        let v = expand(text, &mut d);
        assert!(!d.has_errors(), "{d}");
        assert_eq!(v.len(), 4);
        assert_eq!(v[0].overrides, vec!["a.params.m=1", "a.seed=5", "b.seed=5"]);
        assert_eq!(v[3].overrides, vec!["a.params.m=2", "a.seed=6", "b.seed=6"]);
        assert_eq!(
            v[1].values,
            vec![("a.params.m".to_string(), "1".to_string()), ("seed".to_string(), "6".to_string())]
        );
    }

    #[test]
    fn bad_node_seeds_are_located_with_a_suggestion() {
        let text = "version: 1\nsweep:\n  seeds: {values: [1], nodes: [trian, a, a, 3]}\nnodes:\n  a: {op: x.a}\n  train: {op: x.b}\n";
        let mut d = Diagnostics::default();
        assert!(expand(text, &mut d).is_empty());
        let s = d.to_string();
        assert!(s.contains("3:32") && s.contains("names `trian`, which is not a node of this graph"), "{s}");
        assert_eq!(d.0[0].help.as_deref(), Some("did you mean `train`?"));
        assert!(s.contains("`a` is named twice"), "{s}");
        assert!(s.contains("a node id must be a string"), "{s}");
        for (bad, want) in [
            ("seeds: {nodes: [a]}", "gives no `values`"),
            ("seeds: {values: [1], nodes: []}", "`seeds.nodes` must be a non-empty list"),
            ("seeds: {values: [1]}", "`seeds.nodes` must be a non-empty list"),
            ("seeds: {values: [1], nodes: [a], graph: 2}", "graph"),
        ] {
            let mut d = Diagnostics::default();
            assert!(expand(&text.replace("seeds: {values: [1], nodes: [trian, a, a, 3]}", bad), &mut d).is_empty());
            assert!(d.to_string().contains(want), "{bad}: {d}");
        }
    }

    #[test]
    fn command_line_axes_multiply_the_file_sweep() {
        let text = "version: 1\nsweep:\n  grid:\n    a.op: [x.a, x.b]\n  seeds: [1, 2]\nnodes: {}\n";
        let mut d = Diagnostics::default();
        let v = expand_with(text, &["b.params.m=[1, 2, 3]".into()], &mut d);
        assert!(!d.has_errors());
        assert_eq!(v.len(), 12);
        assert_eq!(v[1].overrides, vec!["a.op=\"x.a\"", "b.params.m=1", "seed=2"]);
        // Without a sweep section, the command line alone makes the variants.
        let v = expand_with("version: 1\nnodes: {}\n", &["b.params.m=[4, 5]".into()], &mut d);
        assert_eq!(
            v.iter().map(|v| v.overrides.clone()).collect::<Vec<_>>(),
            vec![vec!["b.params.m=4"], vec!["b.params.m=5"]]
        );
        let mut d = Diagnostics::default();
        expand_with("version: 1\nnodes: {}\n", &["b.params.m=3".into(), "nokey".into()], &mut d);
        assert_eq!(d.error_count(), 2, "a scalar and a missing `=` are both refused");
    }
}
