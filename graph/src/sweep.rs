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

use crate::diag::Origin;
use crate::diag::{Diagnostic, Diagnostics};
use crate::spec::check_keys;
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
    Some(Axis { keys: vec![key.trim().to_string()], values: values.into_iter().map(|x| vec![x]).collect() })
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
                        axes.push(Axis {
                            keys: vec![k.name.clone()],
                            values: values.into_iter().map(|x| vec![x]).collect(),
                        });
                    }
                }
            }
            None => diags.push(Diagnostic::error(grid.loc, "`grid` must map override keys to value lists")),
        }
    }
    if let Some(zip) = sweep.get("zip") {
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
                });
            }
        }
    }
    for (i, arg) in cli_grid.iter().enumerate() {
        if let Some(axis) = cli_axis(i, arg, diags) {
            axes.push(axis);
        }
    }
    if let Some(seeds) = sweep.get("seeds") {
        if let Some(values) = list(seeds, "seeds", diags) {
            axes.push(Axis { keys: vec!["seed".into()], values: values.into_iter().map(|x| vec![x]).collect() });
        }
    }
    if diags.has_errors() {
        return Vec::new();
    }
    // The cartesian product, the first axis varying slowest.
    let mut combos: Vec<Vec<(String, String)>> = vec![Vec::new()];
    for axis in &axes {
        combos = combos
            .into_iter()
            .flat_map(|c| {
                axis.values.iter().map(move |vals| {
                    let mut c = c.clone();
                    c.extend(axis.keys.iter().cloned().zip(vals.iter().cloned()));
                    c
                })
            })
            .collect();
    }
    combos
        .into_iter()
        .enumerate()
        .map(|(index, values)| Variant {
            index,
            overrides: values.iter().map(|(k, v)| format!("{k}={v}")).collect(),
            values,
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
