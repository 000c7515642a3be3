//! Deciding, before a run, what each node does with the cache.
//!
//! A cacheable node whose entry covers every output this graph consumes is a hit. A hit
//! whose values some running node needs is loaded ([`NodeAction::Load`]); a hit nobody
//! needs is skipped outright ([`NodeAction::Skip`]: its artifacts are still restored).
//! Everything else runs, and cacheable nodes that run store their outputs. Hits are
//! verified (checksums) here, before any node starts, so a corrupt entry turns into a
//! run of that node with its inputs available, never into a failure half-way.
//!
//! A node whose operator is recomputed ([`crate::Operator::recomputed`]: its outputs are
//! cheap views of its inputs) has a key but never an entry: it runs when a running node
//! needs its values ([`NodeAction::Recompute`]) and is left alone otherwise
//! ([`NodeAction::Idle`]), so its own inputs are loaded only when it runs.

use super::{Cache, CacheKey, Entry};
use crate::validate::Plan;

/// What one node does.
#[derive(Clone, Debug)]
pub enum NodeAction {
    /// Run the operator; nothing is stored (not cacheable, or caching off).
    Run,
    /// Run the operator and store its outputs under the key.
    RunAndStore(CacheKey),
    /// Load the outputs from the entry instead of running.
    Load(CacheKey, Box<Entry>),
    /// Cached, and no running node needs the values: neither run nor load.
    Skip(CacheKey, Box<Entry>),
    /// Recomputed (never stored), and a running node needs the values: run, store nothing.
    Recompute(CacheKey),
    /// Recomputed (never stored), and no running node needs the values: nothing to do.
    Idle(CacheKey),
}

impl NodeAction {
    /// Does the node's operator run?
    pub fn runs(&self) -> bool {
        matches!(self, NodeAction::Run | NodeAction::RunAndStore(_) | NodeAction::Recompute(_))
    }

    /// The node's key, when it has one.
    pub fn key(&self) -> Option<&CacheKey> {
        match self {
            NodeAction::Run => None,
            NodeAction::RunAndStore(k)
            | NodeAction::Load(k, _)
            | NodeAction::Skip(k, _)
            | NodeAction::Recompute(k)
            | NodeAction::Idle(k) => Some(k),
        }
    }
}

/// The action of every node of a plan.
#[derive(Clone, Debug)]
pub struct CachePlan {
    /// One per node, in plan order.
    pub actions: Vec<NodeAction>,
    /// Entries found corrupt (and removed) while planning, with the reason.
    pub corrupt: Vec<(String, String)>,
}

impl CachePlan {
    /// Every node runs, nothing is stored (`--no-cache`).
    pub fn off(plan: &Plan) -> Self {
        CachePlan { actions: vec![NodeAction::Run; plan.nodes.len()], corrupt: Vec::new() }
    }

    /// Nodes served from the cache (loaded or skipped).
    pub fn hits(&self) -> usize {
        self.actions.iter().filter(|a| matches!(a, NodeAction::Load(..) | NodeAction::Skip(..))).count()
    }
}

/// Is node `i` cacheable: its operator allows it, is not recomputed, and every output type
/// has a codec?
pub fn cacheable(plan: &Plan, cache: &Cache, i: usize) -> bool {
    let op = &plan.nodes[i].op;
    op.cacheable() && !op.recomputed() && op.spec().outputs.iter().all(|o| cache.codec(o.ty.name).is_some())
}

/// Is `op` recomputed: keyed, never stored, run only when a running node needs it (and so
/// any entry of it an older descry stored is read by no run)?
pub fn recomputed(op: &dyn crate::Operator) -> bool {
    op.cacheable() && op.recomputed()
}

/// Output ports of node `i` that some node of the plan reads.
pub fn consumed_ports(plan: &Plan, i: usize) -> Vec<&str> {
    let spec = plan.nodes[i].op.spec();
    (0..spec.outputs.len()).filter(|&p| plan.consumers_of(i, p) > 0).map(|p| spec.outputs[p].name.as_str()).collect()
}

/// Plans the run of `plan` against `cache`. `assume_stored` holds keys that count as
/// present though not yet on disk (a sweep's dry run: what earlier variants will store).
pub fn plan(plan: &Plan, cache: &Cache, assume_stored: &[CacheKey]) -> CachePlan {
    let n = plan.nodes.len();
    let can: Vec<bool> = (0..n).map(|i| cacheable(plan, cache, i)).collect();
    let again: Vec<bool> = plan.nodes.iter().map(|node| recomputed(node.op.as_ref())).collect();
    let keyed: Vec<bool> = can.iter().zip(&again).map(|(c, a)| *c || *a).collect();
    let keys = super::key::node_keys(plan, &keyed);
    let mut corrupt = Vec::new();
    // A hit: an entry covering every consumed output, or a key assumed stored.
    let mut hit: Vec<Option<Option<Entry>>> = vec![None; n];
    for i in 0..n {
        let Some(key) = keys[i].filter(|_| can[i]) else { continue };
        if assume_stored.contains(&key) {
            hit[i] = Some(None);
            continue;
        }
        if let Some(entry) = cache.lookup(&key) {
            if cache.covers(&entry, &consumed_ports(plan, i)) {
                hit[i] = Some(Some(entry));
            }
        }
    }
    let order = super::key::topo_order(plan);
    let mut actions = vec![NodeAction::Run; n];
    let mut consumers: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (c, node) in plan.nodes.iter().enumerate() {
        for w in &node.wires {
            consumers[w.from].push(c);
        }
    }
    // Consumers first, so each node knows whether a running node needs its values.
    for &i in order.iter().rev() {
        let needed = consumers[i].iter().any(|&c| actions[c].runs());
        if let Some(key) = keys[i].filter(|_| again[i]) {
            actions[i] = if needed { NodeAction::Recompute(key) } else { NodeAction::Idle(key) };
            continue;
        }
        let key = keys[i].filter(|_| can[i]);
        actions[i] = match (key, hit[i].take()) {
            (Some(key), Some(entry)) => {
                let ports = if needed { consumed_ports(plan, i) } else { Vec::new() };
                match entry {
                    Some(entry) => match cache.verify(&entry, &ports) {
                        Ok(()) if needed => NodeAction::Load(key, Box::new(entry)),
                        Ok(()) => NodeAction::Skip(key, Box::new(entry)),
                        Err(e) => {
                            tracing::warn!(node = %plan.nodes[i].id, "{e}; recomputing the node");
                            corrupt.push((plan.nodes[i].id.clone(), e.to_string()));
                            let _ = cache.remove(&entry);
                            NodeAction::RunAndStore(key)
                        }
                    },
                    // Assumed stored (dry run): report as a hit without an entry.
                    None => NodeAction::Skip(key, Box::new(assumed(&key))),
                }
            }
            (Some(key), None) => NodeAction::RunAndStore(key),
            (None, _) => NodeAction::Run,
        };
    }
    CachePlan { actions, corrupt }
}

/// The stand-in entry of a key a dry run assumes an earlier variant will store.
fn assumed(key: &CacheKey) -> Entry {
    Entry { dir: Default::default(), meta: super::broken_meta(key) }
}
