//! The graph-file schema (format version 1), read from the located YAML tree.
//!
//! Reading is strict: unknown keys are errors with a did-you-mean, and every problem is
//! collected rather than stopping at the first. Operator-level checks (known ops, ports,
//! params) happen later in [`crate::validate`].

use std::path::{Path, PathBuf};

use crate::diag::{Diagnostic, Diagnostics, Loc, Origin, Sources};
use crate::keys::{check_keys, GRAPH_KEYS};
use crate::preset::{self, PresetInfo};
use crate::resolve;
use crate::yaml::{self, Yaml, YamlKey, YamlNode};

/// The graph-file format version this build reads.
pub const FORMAT_VERSION: i64 = 1;

const NODE_KEYS: &[&str] = &["op", "in", "params", "seed", "doc"];

/// A graph file after overrides and variables were resolved and its shape was checked.
#[derive(Clone, Debug)]
pub struct GraphSpec {
    /// Graph name (defaults to the file stem).
    pub name: String,
    /// Optional free-text description.
    pub description: Option<String>,
    /// Graph seed; every node derives its own seed from it and its id.
    pub seed: u64,
    /// Nodes in file order.
    pub nodes: Vec<NodeSpec>,
    /// Folder of the graph file: relative paths in params are resolved against it.
    pub dir: PathBuf,
    /// The resolved document (written to run directories).
    pub resolved: YamlNode,
    /// Plugin libraries the graph loads (`plugins:`), resolved against `dir`.
    pub plugins: Vec<PluginRef>,
    /// The presets the file defines (`presets:`), whether applied or not.
    pub presets: Vec<PresetInfo>,
}

/// A plugin named by a graph file.
#[derive(Clone, Debug)]
pub struct PluginRef {
    /// What to load.
    pub kind: PluginKind,
    /// Where the graph names it.
    pub loc: Loc,
}

/// The two kinds of plugins.
#[derive(Clone, Debug, PartialEq)]
pub enum PluginKind {
    /// A native library (relative paths resolved against the graph's folder).
    Native(PathBuf),
    /// An out-of-process plugin: a command run in the graph's folder.
    Exec {
        /// Program and arguments.
        argv: Vec<String>,
        /// Seconds to wait for each answer.
        timeout_s: f64,
    },
}

/// Default seconds an exec plugin may take per answer.
pub const EXEC_TIMEOUT_S: f64 = 120.0;

/// The longest `timeout` an exec plugin may be given: one week, in seconds.
pub const EXEC_TIMEOUT_MAX_S: f64 = 7.0 * 86_400.0;

fn parse_plugin(item: &YamlNode, dir: &Path, diags: &mut Diagnostics) -> Option<PluginRef> {
    let help = "write a library path (`plugins: [libmy_op.so]`) or a command (`plugins: [{exec: [python3, my_op.py], timeout: 60}]`)";
    if let Some(p) = item.as_str() {
        return Some(PluginRef { kind: PluginKind::Native(dir.join(p)), loc: item.loc });
    }
    let Some(entries) = item.as_map() else {
        diags.push(
            Diagnostic::error(item.loc, format!("a plugin entry cannot be {}", item.value.kind())).with_help(help),
        );
        return None;
    };
    check_keys(entries.iter().map(|(k, _)| k), &["exec", "timeout"], "plugin keys", "key", diags);
    let argv: Option<Vec<String>> = item
        .get("exec")
        .and_then(|e| e.as_seq())
        .map(|a| a.iter().filter_map(|x| x.as_str().map(str::to_string).or_else(|| Some(scalar_text(x)))).collect());
    let Some(argv) = argv.filter(|a| !a.is_empty()) else {
        diags.push(Diagnostic::error(item.loc, "an exec plugin needs `exec: [program, args…]`").with_help(help));
        return None;
    };
    let timeout_s = match item.get("timeout") {
        None => EXEC_TIMEOUT_S,
        Some(t) => match t.value {
            Yaml::Int(i) if i > 0 && i as f64 <= EXEC_TIMEOUT_MAX_S => i as f64,
            Yaml::Float(f) if f > 0.0 && f <= EXEC_TIMEOUT_MAX_S => f,
            _ => {
                diags.push(
                    Diagnostic::error(t.loc, "`timeout` must be a positive number of seconds, at most one week")
                        .with_help(format!("write e.g. `timeout: 60`; the most is {EXEC_TIMEOUT_MAX_S}")),
                );
                EXEC_TIMEOUT_S
            }
        },
    };
    Some(PluginRef { kind: PluginKind::Exec { argv, timeout_s }, loc: item.loc })
}

/// One node: an operator instance with its wiring and params.
#[derive(Clone, Debug)]
pub struct NodeSpec {
    /// Unique id within the graph.
    pub id: String,
    /// Location of the id key.
    pub id_loc: Loc,
    /// Operator name, `family.name`.
    pub op: String,
    /// Location of the `op` value.
    pub op_loc: Loc,
    /// Wired inputs, in file order.
    pub inputs: Vec<InputSpec>,
    /// Every port named under `in`, well-formed or not (so a malformed wire is not also
    /// reported as a missing input).
    pub wired_ports: Vec<String>,
    /// The `params` mapping, if given.
    pub params: Option<YamlNode>,
    /// The node's own `seed:`, if given: its seed is then derived from this number instead
    /// of the graph's (a seed study of one node leaves every other node as it was).
    pub seed: Option<u64>,
    /// Free-text note about the node.
    pub doc: Option<String>,
}

impl NodeSpec {
    /// The seed this node runs with in a graph seeded with `graph_seed`.
    pub fn node_seed(&self, graph_seed: u64) -> u64 {
        crate::seed::node_seed(self.seed.unwrap_or(graph_seed), &self.id)
    }
}

/// One wired input `port: node.output`.
#[derive(Clone, Debug)]
pub struct InputSpec {
    /// Input port of this node.
    pub port: String,
    /// Location of the port key.
    pub port_loc: Loc,
    /// Upstream node id.
    pub from_node: String,
    /// Output port of the upstream node.
    pub from_port: String,
    /// Location of the `node.output` value.
    pub loc: Loc,
    /// Written as an item of a list (`port: [a.out, b.out]`).
    pub listed: bool,
}

/// A graph file read from disk, with everything needed to report on it.
#[derive(Clone, Debug)]
pub struct LoadedGraph {
    /// The texts diagnostics refer to.
    pub sources: Sources,
    /// The graph, when its shape was valid.
    pub spec: Option<GraphSpec>,
    /// Problems found so far.
    pub diagnostics: Diagnostics,
}

/// The largest graph file read: 16 MiB (a 10,000-node graph is well under 1 MiB).
pub const GRAPH_FILE_MAX_BYTES: u64 = 16 << 20;

/// Reads, resolves and shape-checks a graph file. I/O errors become diagnostics too.
pub fn load(path: &Path, overrides: &[String]) -> LoadedGraph {
    load_with(path, &[], overrides)
}

/// Like [`load`], applying the file's presets `presets` (in order) before the overrides.
pub fn load_with(path: &Path, presets: &[String], overrides: &[String]) -> LoadedGraph {
    let text = match crate::files::read_text(path, GRAPH_FILE_MAX_BYTES) {
        Ok(t) => t,
        Err(e) => {
            let mut diagnostics = Diagnostics::default();
            diagnostics.push(
                Diagnostic::error(None, format!("cannot read the graph file: {e}"))
                    .with_help("check the path; graph files are YAML, e.g. `graphs/quickstart.yaml`"),
            );
            return LoadedGraph { sources: Sources::new(path, "", overrides.to_vec()), spec: None, diagnostics };
        }
    };
    load_str_with(path, &text, presets, overrides)
}

/// Like [`load`], for graph text already in memory (`path` is used for messages and `dir`).
pub fn load_str(path: &Path, text: &str, overrides: &[String]) -> LoadedGraph {
    load_str_with(path, text, &[], overrides)
}

/// Like [`load_with`], for graph text already in memory.
pub fn load_str_with(path: &Path, text: &str, presets: &[String], overrides: &[String]) -> LoadedGraph {
    let sources = Sources::new(path, text, overrides.to_vec());
    let mut diagnostics = Diagnostics::default();
    let spec = parse_spec(path, text, presets, overrides, &mut diagnostics);
    LoadedGraph { sources, spec, diagnostics }
}

fn parse_spec(
    path: &Path,
    text: &str,
    chosen: &[String],
    overrides: &[String],
    diags: &mut Diagnostics,
) -> Option<GraphSpec> {
    let mut doc = match yaml::parse(text, Origin::File) {
        Ok(d) => d,
        Err(d) => {
            diags.push(d);
            return None;
        }
    };
    if matches!(doc.value, Yaml::Null) {
        diags.push(
            Diagnostic::error(Loc::file(1, 1), "the graph file is empty")
                .with_help("a graph needs at least `version: 1` and `nodes:`; see docs/graph-format.md"),
        );
        return None;
    }
    if !matches!(doc.value, Yaml::Map(_)) {
        diags.push(Diagnostic::error(doc.loc, format!("a graph file must be a mapping, found {}", doc.value.kind())));
        return None;
    }
    // Keys are checked before presets apply (which drops their section), so a misspelt
    // top-level key is reported whatever is chosen.
    let map = doc.as_map().expect("checked above");
    check_keys(map.iter().map(|(k, _)| k), GRAPH_KEYS, "graph keys", "top-level key", diags);
    check_value_duplicates(&doc, diags);
    let presets = preset::apply(&mut doc, chosen, diags);
    apply_and_resolve(&mut doc, overrides, diags);

    match doc.get("version") {
        None => diags.push(
            Diagnostic::error(Loc::file(1, 1), "missing `version`")
                .with_help(format!("add `version: {FORMAT_VERSION}` at the top of the file")),
        ),
        Some(v) => match v.value {
            Yaml::Int(FORMAT_VERSION) => {}
            _ => diags.push(
                Diagnostic::error(v.loc, format!("unsupported graph format version {}", scalar_text(v)))
                    .with_help(format!("this descry reads format version {FORMAT_VERSION}")),
            ),
        },
    }
    let name = match doc.get("name") {
        Some(n) => {
            let name = string_value(n, "name", diags).unwrap_or_default();
            if name.is_empty() || name.contains(['/', '\\']) || name == "." || name == ".." {
                diags.push(
                    Diagnostic::error(n.loc, format!("the graph name {name:?} is not a plain name"))
                        .with_help("a graph's name names its run directory under `runs/`: use letters, digits, `-` and `_`, no `/` or `..`; pass `--out DIR` to put a run elsewhere"),
                );
            }
            name
        }
        None => path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "graph".into()),
    };
    let description = doc.get("description").and_then(|d| string_value(d, "description", diags));
    let seed = doc.get("seed").and_then(|s| seed_value(s, diags)).unwrap_or(0);
    let nodes = match doc.get("nodes") {
        None => {
            diags.push(
                Diagnostic::error(Loc::file(1, 1), "missing `nodes`")
                    .with_help("add a `nodes:` mapping of node ids to `{op: …}`"),
            );
            Vec::new()
        }
        Some(n) => parse_nodes(n, diags),
    };
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let dir = if dir.as_os_str().is_empty() { PathBuf::from(".") } else { dir };
    let mut plugins = Vec::new();
    if let Some(list) = doc.get("plugins") {
        match list.as_seq() {
            Some(items) => plugins.extend(items.iter().filter_map(|item| parse_plugin(item, &dir, diags))),
            None => diags.push(
                Diagnostic::error(list.loc, format!("`plugins` must be a list of paths, found {}", list.value.kind()))
                    .with_help("write `plugins: [path/to/libmy_plugin.so]` (relative to the graph file)"),
            ),
        }
    }
    Some(GraphSpec { name, description, seed, nodes, dir, resolved: doc, plugins, presets })
}

fn apply_and_resolve(doc: &mut YamlNode, overrides: &[String], diags: &mut Diagnostics) {
    resolve::apply_overrides(doc, overrides, diags);
    resolve::resolve_vars(doc, diags);
}

fn parse_nodes(nodes: &YamlNode, diags: &mut Diagnostics) -> Vec<NodeSpec> {
    let Some(entries) = nodes.as_map() else {
        diags.push(
            Diagnostic::error(
                nodes.loc,
                format!("`nodes` must be a mapping of node ids to nodes, found {}", nodes.value.kind()),
            )
            .with_help("write `nodes:` followed by indented `id: {op: family.name, …}` entries"),
        );
        return Vec::new();
    };
    let keys: Vec<&YamlKey> = entries.iter().map(|(k, _)| k).collect();
    for (name, loc, first) in crate::keys::duplicates(&keys) {
        diags.push(
            Diagnostic::error(loc, format!("duplicate node id `{name}` (first defined at line {})", first.line))
                .with_help("node ids must be unique; rename one of them"),
        );
    }
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (key, body) in entries {
        if !seen.insert(key.name.as_str()) {
            continue;
        }
        if !valid_id(&key.name) {
            diags.push(
                Diagnostic::error(key.loc, format!("`{}` is not a valid node id", key.name))
                    .with_help("use letters, digits, `_` and `-`, starting with a letter or `_` (no dots)"),
            );
        }
        if let Some(node) = parse_node(key, body, diags) {
            out.push(node);
        }
    }
    out
}

/// A `seed:` value (the graph's or a node's): a non-negative integer.
fn seed_value(s: &YamlNode, diags: &mut Diagnostics) -> Option<u64> {
    let found = match s.value {
        Yaml::Int(i) if i >= 0 => return Some(i as u64),
        Yaml::Int(i) => i.to_string(),
        ref other => other.kind().to_string(),
    };
    diags.push(
        Diagnostic::error(s.loc, format!("`seed` must be a non-negative integer, found {found}"))
            .with_help("write a whole number, e.g. `seed: 7`"),
    );
    None
}

fn valid_id(id: &str) -> bool {
    let mut chars = id.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

fn parse_node(key: &YamlKey, body: &YamlNode, diags: &mut Diagnostics) -> Option<NodeSpec> {
    let Some(map) = body.as_map() else {
        diags.push(
            Diagnostic::error(body.loc, format!("node `{}` must be a mapping, found {}", key.name, body.value.kind()))
                .with_help("write the node as `{op: family.name, in: {…}, params: {…}}`"),
        );
        return None;
    };
    check_keys(map.iter().map(|(k, _)| k), NODE_KEYS, "node keys", "node key", diags);
    let (op, op_loc) = match body.get("op") {
        Some(op) => match op.as_str() {
            Some(s) if !s.is_empty() => (s.to_string(), op.loc),
            _ => {
                diags.push(Diagnostic::error(
                    op.loc,
                    format!("`op` must be an operator name, found {}", op.value.kind()),
                ));
                return None;
            }
        },
        None => {
            diags.push(
                Diagnostic::error(key.loc, format!("node `{}` has no `op`", key.name))
                    .with_help("name its operator, e.g. `op: source.images`; `descry ops list` shows them all"),
            );
            return None;
        }
    };
    let mut inputs = Vec::new();
    let mut wired_ports = Vec::new();
    if let Some(wiring) = body.get("in") {
        match wiring.as_map() {
            Some(entries) => {
                let keys: Vec<&YamlKey> = entries.iter().map(|(k, _)| k).collect();
                for (name, loc, first) in crate::keys::duplicates(&keys) {
                    diags.push(Diagnostic::error(
                        loc,
                        format!("input `{name}` is wired twice (first at line {})", first.line),
                    ));
                }
                for (port, source) in entries {
                    wired_ports.push(port.name.clone());
                    match source.as_seq() {
                        Some(items) => {
                            if items.is_empty() {
                                diags.push(
                                    Diagnostic::error(source.loc, format!("input `{}` lists no wires", port.name))
                                        .with_help("list at least one `node.output`, or leave the input out"),
                                );
                            }
                            for item in items {
                                if let Some(mut input) = parse_input(port, item, diags) {
                                    input.listed = true;
                                    inputs.push(input);
                                }
                            }
                        }
                        None => inputs.extend(parse_input(port, source, diags)),
                    }
                }
            }
            None if matches!(wiring.value, Yaml::Null) => {}
            None => diags.push(Diagnostic::error(
                wiring.loc,
                format!("`in` must be a mapping of `port: node.output`, found {}", wiring.value.kind()),
            )),
        }
    }
    let params = match body.get("params") {
        None => None,
        Some(p) if matches!(p.value, Yaml::Null) => None,
        Some(p) if matches!(p.value, Yaml::Map(_)) => Some(p.clone()),
        Some(p) => {
            diags.push(Diagnostic::error(p.loc, format!("`params` must be a mapping, found {}", p.value.kind())));
            None
        }
    };
    let seed = body.get("seed").and_then(|s| seed_value(s, diags));
    let doc = body.get("doc").and_then(|d| string_value(d, "doc", diags));
    Some(NodeSpec { id: key.name.clone(), id_loc: key.loc, op, op_loc, inputs, wired_ports, params, seed, doc })
}

fn parse_input(port: &YamlKey, source: &YamlNode, diags: &mut Diagnostics) -> Option<InputSpec> {
    let wiring_help =
        "wire an input as `port: node.output`, e.g. `frames: video.frames` (list ports take `[a.out, b.out]`)";
    let Some(text) = source.as_str() else {
        diags.push(
            Diagnostic::error(
                source.loc,
                format!("input `{}` must be `node.output`, found {}", port.name, source.value.kind()),
            )
            .with_help(wiring_help),
        );
        return None;
    };
    match text.split_once('.') {
        Some((node, output)) if !node.is_empty() && !output.is_empty() && !output.contains('.') => Some(InputSpec {
            port: port.name.clone(),
            port_loc: port.loc,
            from_node: node.to_string(),
            from_port: output.to_string(),
            loc: source.loc,
            listed: false,
        }),
        _ => {
            diags.push(
                Diagnostic::error(source.loc, format!("`{text}` is not of the form `node.output`"))
                    .with_help(wiring_help),
            );
            None
        }
    }
}

/// Refuses a key given twice in `vars` or in a node's `params` (at any depth): YAML would
/// silently keep one of them.
fn check_value_duplicates(doc: &YamlNode, diags: &mut Diagnostics) {
    fn walk(node: &YamlNode, path: &str, diags: &mut Diagnostics) {
        match &node.value {
            Yaml::Map(entries) => {
                let keys: Vec<&YamlKey> = entries.iter().map(|(k, _)| k).collect();
                for (name, loc, first) in crate::keys::duplicates(&keys) {
                    diags.push(
                        Diagnostic::error(
                            loc,
                            format!("`{path}.{name}` is given twice (first at {}:{})", first.line, first.col),
                        )
                        .with_help("keep one of them: YAML would silently use only one"),
                    );
                }
                entries.iter().for_each(|(k, v)| walk(v, &format!("{path}.{}", k.name), diags));
            }
            Yaml::Seq(items) => items.iter().for_each(|v| walk(v, path, diags)),
            _ => {}
        }
    }
    if let Some(vars) = doc.get("vars") {
        walk(vars, "vars", diags);
    }
    for (id, body) in doc.get("nodes").and_then(YamlNode::as_map).unwrap_or(&[]) {
        if let Some(params) = body.get("params") {
            walk(params, &format!("{}.params", id.name), diags);
        }
    }
}

fn string_value(node: &YamlNode, key: &str, diags: &mut Diagnostics) -> Option<String> {
    match &node.value {
        Yaml::Str(s) => Some(s.clone()),
        Yaml::Int(_) | Yaml::Float(_) | Yaml::Bool(_) => Some(scalar_text(node)),
        other => {
            diags.push(Diagnostic::error(node.loc, format!("`{key}` must be a string, found {}", other.kind())));
            None
        }
    }
}

fn scalar_text(node: &YamlNode) -> String {
    match &node.value {
        Yaml::Str(s) => format!("`{s}`"),
        Yaml::Int(i) => i.to_string(),
        Yaml::Float(f) => f.to_string(),
        Yaml::Bool(b) => b.to_string(),
        other => other.kind().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load_text(text: &str) -> LoadedGraph {
        load_str(Path::new("g.yaml"), text, &[])
    }

    #[test]
    fn reads_nodes_and_wiring() {
        let g = load_text("version: 1\nseed: 3\nnodes:\n  a: {op: source.images, params: {dir: x}}\n  b: {op: frames.resize, in: {frames: a.frames}}\n");
        assert!(!g.diagnostics.has_errors(), "{}", g.diagnostics);
        let spec = g.spec.unwrap();
        assert_eq!(spec.name, "g");
        assert_eq!(spec.seed, 3);
        assert_eq!(spec.nodes[1].inputs[0].from_node, "a");
        assert_eq!(spec.nodes[1].inputs[0].loc, Loc::file(5, 39));
    }

    #[test]
    fn a_node_seed_replaces_the_graph_seed_for_that_node_only() {
        let g = load_text(
            "version: 1\nseed: 3\nnodes:\n  a: {op: source.images, params: {dir: x}, seed: 9}\n  b: {op: frames.resize, in: {frames: a.frames}}\n",
        );
        assert!(!g.diagnostics.has_errors(), "{}", g.diagnostics);
        let spec = g.spec.unwrap();
        let (a, b) = (&spec.nodes[0], &spec.nodes[1]);
        assert_eq!((a.seed, b.seed), (Some(9), None));
        assert_eq!(a.node_seed(spec.seed), crate::seed::node_seed(9, "a"));
        assert_eq!(b.node_seed(spec.seed), crate::seed::node_seed(3, "b"));
        // The graph seed no longer reaches the node with its own.
        assert_eq!(a.node_seed(4), a.node_seed(spec.seed));
        assert_ne!(b.node_seed(4), b.node_seed(spec.seed));
    }

    #[test]
    fn a_bad_node_seed_is_located() {
        let g =
            load_text("version: 1\nnodes:\n  a: {op: source.images, seed: -2}\n  b: {op: source.images, seed: x}\n");
        let text = g.diagnostics.to_string();
        assert!(text.contains("3:32: `seed` must be a non-negative integer, found -2"), "{text}");
        assert!(text.contains("4:32: `seed` must be a non-negative integer, found a string"), "{text}");
    }

    #[test]
    fn collects_all_shape_errors() {
        let g = load_text(
            "version: 2\nnodez: {}\nnodes:\n  a: {op: x, parms: {}}\n  b: {op: w, in: {f: nodot}}\n  a: {op: z}\n",
        );
        let text = g.diagnostics.to_string();
        assert!(text.contains("1:10: unsupported graph format version 2"), "{text}");
        assert!(text.contains("2:1: unknown top-level key `nodez`"), "{text}");
        assert!(text.contains("4:14: unknown node key `parms`"), "{text}");
        assert!(text.contains("5:22: `nodot` is not of the form `node.output`"), "{text}");
        assert!(text.contains("6:3: duplicate node id `a`"), "{text}");
    }
}
