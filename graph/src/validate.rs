//! Whole-graph validation against the registry, before anything runs.
//!
//! Checks unknown ops, ports and nodes (with did-you-mean), port types, missing required
//! inputs, cycles (naming every node on each), params (decoded into the operator's typed
//! struct, errors located at the offending YAML node) and unused outputs (warnings).
//! Everything is reported together. The result is a [`Plan`] the scheduler can run.

use std::collections::HashMap;
use std::sync::Arc;

use petgraph::algo::tarjan_scc;
use petgraph::graph::{DiGraph, NodeIndex};

use crate::diag::{Diagnostic, Diagnostics, Loc};
use crate::operator::{BoundOperator, Operator};
use crate::params::{ParamIssue, PathSeg};
use crate::registry::Registry;
use crate::spec::{GraphSpec, NodeSpec};
use crate::suggest;
use crate::yaml::{Yaml, YamlNode};

/// An input of a planned node: which upstream node and output feed it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Wire {
    /// Index of the input port in the operator's spec.
    pub port: usize,
    /// Index of the upstream node in [`Plan::nodes`].
    pub from: usize,
    /// Index of the output port in the upstream operator's spec.
    pub from_port: usize,
}

/// A node ready to run.
pub struct PlannedNode {
    /// Node id.
    pub id: String,
    /// Its operator.
    pub op: Arc<dyn Operator>,
    /// The operator with decoded params.
    pub bound: Box<dyn BoundOperator>,
    /// Its wired inputs.
    pub wires: Vec<Wire>,
    /// Its seed (from the graph's seed, or its own `seed:`, and its id).
    pub seed: u64,
}

/// A validated graph: nodes in file order plus the DAG over them.
pub struct Plan {
    /// The graph as read.
    pub spec: GraphSpec,
    /// Nodes, same order as `spec.nodes`.
    pub nodes: Vec<PlannedNode>,
    /// Edges from producer to consumer (one per wire); node weights index `nodes`.
    pub dag: DiGraph<usize, Wire>,
}

impl Plan {
    /// How many wires read output `port` of node `node`.
    pub fn consumers_of(&self, node: usize, port: usize) -> usize {
        self.nodes.iter().flat_map(|n| &n.wires).filter(|w| w.from == node && w.from_port == port).count()
    }
}

/// Validates `spec`; returns the plan, or every problem found. Warnings go into `diags`.
pub fn validate(spec: GraphSpec, registry: &Registry, diags: &mut Diagnostics) -> Option<Plan> {
    let before = diags.error_count();
    if spec.nodes.is_empty() && spec.resolved.get("nodes").is_some() {
        diags.push(Diagnostic::error(Loc::file(1, 1), "the graph has no nodes").with_help("add nodes under `nodes:`"));
    }
    let (ops, bound) = bind_all(&spec, registry, diags);
    let wires = wire(&spec, &ops, diags);
    let dag = acyclic_dag(&spec, &wires, diags);
    warn_unused(&spec, &ops, &wires, diags);
    if diags.error_count() > before {
        return None;
    }
    // Nodes whose params were skipped (an unresolved `${…}` reported earlier) have no
    // binding: then there is no plan, whatever the error count says.
    let nodes = spec
        .nodes
        .iter()
        .zip(ops)
        .zip(bound)
        .zip(wires)
        .map(|(((node, op), bound), wires)| {
            Some(PlannedNode { id: node.id.clone(), op: op?, bound: bound?, wires, seed: node.node_seed(spec.seed) })
        })
        .collect::<Option<Vec<_>>>()?;
    Some(Plan { spec, nodes, dag })
}

/// Each node's operator, `None` where it is unknown.
type Ops = Vec<Option<Arc<dyn Operator>>>;
/// Each node's bound params, `None` where refused.
type Bound = Vec<Option<Box<dyn BoundOperator>>>;

/// Each node's operator and bound params (`None` where unknown or refused, reported).
fn bind_all(spec: &GraphSpec, registry: &Registry, diags: &mut Diagnostics) -> (Ops, Bound) {
    let mut ops: Vec<Option<Arc<dyn Operator>>> = Vec::new();
    let mut bound: Vec<Option<Box<dyn BoundOperator>>> = Vec::new();
    for node in &spec.nodes {
        let op = registry.get(&node.op).cloned();
        if op.is_none() {
            diags.push(
                Diagnostic::error(node.op_loc, format!("unknown operator `{}` in node `{}`", node.op, node.id))
                    .with_help(suggest::help(&node.op, registry.names(), "operators").map_or_else(
                        || "`descry ops list` shows the available operators".to_string(),
                        |h| format!("{h} (`descry ops list` shows them all)"),
                    )),
            );
        }
        bound.push(op.as_ref().and_then(|op| bind_params(node, op.as_ref(), diags)));
        ops.push(op);
    }
    (ops, bound)
}

/// The wires of every node, and the required inputs left unwired.
fn wire(spec: &GraphSpec, ops: &Ops, diags: &mut Diagnostics) -> Vec<Vec<Wire>> {
    let index: HashMap<&str, usize> = spec.nodes.iter().enumerate().map(|(i, n)| (n.id.as_str(), i)).collect();
    let mut wires: Vec<Vec<Wire>> = vec![Vec::new(); spec.nodes.len()];
    for (i, node) in spec.nodes.iter().enumerate() {
        let Some(op) = &ops[i] else { continue };
        let ospec = op.spec();
        for input in &node.inputs {
            if let Some(w) = wire_input(node, ospec, input, (ops, &index), diags) {
                wires[i].push(w);
            }
        }
        // A misspelt port is most likely the missing one: report only the misspelling.
        let misspelt = node.wired_ports.iter().any(|w| ospec.input(w).is_none());
        for port in &ospec.inputs {
            if port.required && !misspelt && !node.wired_ports.contains(&port.name) {
                diags.push(
                    Diagnostic::error(
                        node.id_loc,
                        format!("node `{}` ({}) needs input `{}` ({})", node.id, ospec.name, port.name, port.ty),
                    )
                    .with_help(format!("wire it under `in:`, e.g. `in: {{{}: other_node.output}}`", port.name)),
                );
            }
        }
    }
    wires
}

/// The wire of one written input, or `None` with its problem reported (a port the
/// operator does not have, an unknown node or output, a type mismatch).
fn wire_input(
    node: &NodeSpec,
    ospec: &crate::operator::OpSpec,
    input: &crate::spec::InputSpec,
    (ops, index): (&Ops, &HashMap<&str, usize>),
    diags: &mut Diagnostics,
) -> Option<Wire> {
    let Some(port) = ospec.inputs.iter().position(|p| p.name == input.port) else {
        let help = suggest::help(&input.port, ospec.inputs.iter().map(|p| p.name.as_str()), "inputs")
            .unwrap_or_else(|| format!("`{}` takes no inputs", ospec.name));
        diags.push(
            Diagnostic::error(input.port_loc, format!("`{}` has no input port `{}`", ospec.name, input.port))
                .with_help(help),
        );
        return None;
    };
    if input.listed && !ospec.inputs[port].many {
        diags.push(
            Diagnostic::error(
                input.loc,
                format!("input `{}` of `{}` takes one wire, not a list", input.port, ospec.name),
            )
            .with_help(format!("write `{}: node.output`", input.port)),
        );
        return None;
    }
    let Some(&from) = index.get(input.from_node.as_str()) else {
        diags.push(
            Diagnostic::error(
                input.loc,
                format!("input `{}` refers to unknown node `{}`", input.port, input.from_node),
            )
            .with_optional_help(suggest::help(&input.from_node, index.keys().copied(), "nodes")),
        );
        return None;
    };
    let Some(from_op) = &ops[from] else { return None };
    let from_spec = from_op.spec();
    let Some(from_port) = from_spec.outputs.iter().position(|p| p.name == input.from_port) else {
        let help = suggest::help(&input.from_port, from_spec.outputs.iter().map(|p| p.name.as_str()), "outputs")
            .unwrap_or_else(|| format!("`{}` has no outputs", from_spec.name));
        diags.push(
            Diagnostic::error(
                input.loc,
                format!("node `{}` ({}) has no output `{}`", input.from_node, from_spec.name, input.from_port),
            )
            .with_help(help),
        );
        return None;
    };
    let want = ospec.inputs[port].ty;
    let got = from_spec.outputs[from_port].ty;
    if want != got {
        diags.push(
            Diagnostic::error(
                input.loc,
                format!(
                    "type mismatch: input `{}` of `{}` takes {want}, but `{}.{}` is {got}",
                    input.port, node.id, input.from_node, input.from_port
                ),
            )
            .with_help(format!(
                "wire an output of type {want} here; `descry ops describe {}` lists the ports",
                ospec.name
            )),
        );
        return None;
    }
    Some(Wire { port, from, from_port })
}

/// The DAG of the wires, each cycle in it reported.
fn acyclic_dag(spec: &GraphSpec, wires: &[Vec<Wire>], diags: &mut Diagnostics) -> DiGraph<usize, Wire> {
    let dag = dag_of(wires);
    for scc in tarjan_scc(&dag) {
        let cyclic = scc.len() > 1 || dag.contains_edge(scc[0], scc[0]);
        if cyclic {
            let mut members: Vec<usize> = scc.iter().map(|n| dag[*n]).collect();
            members.sort_unstable();
            let names: Vec<String> = members.iter().map(|&m| format!("`{}`", spec.nodes[m].id)).collect();
            diags.push(
                Diagnostic::error(spec.nodes[members[0]].id_loc, format!("cycle between nodes {}", names.join(", ")))
                    .with_help("a graph must be acyclic: remove one of the inputs that close the loop"),
            );
        }
    }
    dag
}

/// Warns of outputs that no wire reads.
fn warn_unused(spec: &GraphSpec, ops: &[Option<Arc<dyn Operator>>], wires: &[Vec<Wire>], diags: &mut Diagnostics) {
    for (i, node) in spec.nodes.iter().enumerate() {
        let Some(op) = &ops[i] else { continue };
        let unused: Vec<String> = op
            .spec()
            .outputs
            .iter()
            .enumerate()
            .filter(|(p, port)| port.required && !wires.iter().flatten().any(|w| w.from == i && w.from_port == *p))
            .map(|(_, port)| format!("`{}`", port.name))
            .collect();
        if !unused.is_empty() {
            let (what, verb) = if unused.len() == 1 { ("output", "is") } else { ("outputs", "are") };
            diags.push(Diagnostic::warning(
                node.id_loc,
                format!("{what} {} of node `{}` {verb} never used", unused.join(", "), node.id),
            ));
        }
    }
}

fn bind_params(node: &NodeSpec, op: &dyn Operator, diags: &mut Diagnostics) -> Option<Box<dyn BoundOperator>> {
    if node.params.as_ref().is_some_and(has_unresolved_reference) {
        // The failed `${…}` was already reported; its raw text would only add a type error.
        return None;
    }
    let json = node.params.as_ref().map(YamlNode::to_json).unwrap_or_else(|| serde_json::json!({}));
    match op.bind(&json) {
        Ok(b) => Some(b),
        Err(issues) => {
            for issue in issues {
                diags.push(param_diagnostic(node, op, issue));
            }
            None
        }
    }
}

fn has_unresolved_reference(node: &YamlNode) -> bool {
    match &node.value {
        Yaml::Str(s) => s.contains("${"),
        Yaml::Seq(items) => items.iter().any(has_unresolved_reference),
        Yaml::Map(entries) => entries.iter().any(|(_, v)| has_unresolved_reference(v)),
        _ => false,
    }
}

fn param_diagnostic(node: &NodeSpec, op: &dyn Operator, issue: ParamIssue) -> Diagnostic {
    let loc = match &node.params {
        Some(params) => locate(params, &issue.path, issue.on_key),
        None => node.id_loc,
    };
    Diagnostic::error(loc, format!("{} (node `{}`, {})", issue.message, node.id, op.spec().name))
        .with_optional_help(issue.help)
}

/// Reports every file or folder a node reads ([`BoundOperator::input_paths`]) that is not
/// there, at its param's location, as an error (`descry run` would fail on it later).
pub fn check_input_paths(plan: &Plan, diags: &mut Diagnostics) {
    for node in &plan.nodes {
        let Some(spec) = plan.spec.nodes.iter().find(|n| n.id == node.id) else { continue };
        for (param, path) in node.bound.input_paths() {
            let full = if path.is_absolute() { path.clone() } else { plan.spec.dir.join(&path) };
            // A folder (a frame folder, a dataset) is fine; anything else must be a file.
            let problem = if full.is_dir() { None } else { crate::files::regular(&full).err().map(|e| e.to_string()) };
            if let Some(problem) = problem {
                let loc = match &spec.params {
                    Some(params) => locate(params, &[PathSeg::Key(param.clone())], false),
                    None => spec.id_loc,
                };
                let relative = "paths in a graph are relative to the graph file's folder";
                let help = match node.bound.missing_path_help(&param, &path) {
                    Some(how) => format!("{how}; {relative}"),
                    None => relative.to_string(),
                };
                diags.push(
                    Diagnostic::error(
                        loc,
                        format!("`{param}`: {problem} (node `{}`, {})", node.id, node.op.spec().name),
                    )
                    .with_help(help),
                );
            }
        }
    }
}

/// The location of the deepest YAML node along `path`: the value for a scalar, the key for
/// a collection or when `on_key` (the key itself is the problem, e.g. an unknown param).
pub fn locate(root: &YamlNode, path: &[PathSeg], on_key: bool) -> Loc {
    let mut node = root;
    let mut loc = root.loc;
    for (i, seg) in path.iter().enumerate() {
        let last = i + 1 == path.len();
        match (seg, &node.value) {
            (PathSeg::Key(k), Yaml::Map(entries)) => match entries.iter().find(|(key, _)| &key.name == k) {
                Some((key, value)) => {
                    let point_at_value = last && !on_key && !matches!(value.value, Yaml::Map(_) | Yaml::Seq(_));
                    loc = if point_at_value { value.loc } else { key.loc };
                    node = value;
                }
                None => return loc,
            },
            (PathSeg::Index(idx), Yaml::Seq(items)) => match items.get(*idx) {
                Some(item) => {
                    loc = item.loc;
                    node = item;
                }
                None => return loc,
            },
            _ => return loc,
        }
    }
    loc
}

/// The DAG of a graph whose node `i` reads through `wires[i]`: node weights are node
/// indices, and each wire is an edge from the node read to the node reading.
pub(crate) fn dag_of<'a>(wires: impl IntoIterator<Item = &'a Vec<Wire>>) -> DiGraph<usize, Wire> {
    let wires: Vec<&Vec<Wire>> = wires.into_iter().collect();
    let mut dag = DiGraph::new();
    let ids: Vec<NodeIndex> = (0..wires.len()).map(|i| dag.add_node(i)).collect();
    for (i, ws) in wires.iter().enumerate() {
        for w in ws.iter() {
            dag.add_edge(ids[w.from], ids[i], w.clone());
        }
    }
    dag
}
