//! The scheduler: runs every node as soon as its inputs are ready, independent nodes in
//! parallel on a rayon pool of `threads` workers. When more nodes are ready than workers are
//! free, the one with the longest chain of consumers below it goes first (critical path
//! first, then graph order), so that a long branch — a training and everything downstream of
//! it — is not left waiting behind short ones.
//!
//! Invariants: a node starts only after all its producers succeeded; a failing node sets
//! the cancel flag, so nodes not yet started are cancelled and running ones stop at their
//! next `check_cancelled`; results never depend on the thread count, because operators
//! get seeds from ids, not from scheduling order.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::Serialize;

use crate::cache::{self, Cache, CachePlan, NodeAction, NodeOutputs};
use crate::context::{NodeContext, ProgressHub};
use crate::operator::{Inputs, OpError};
use crate::store::ValueStore;
use crate::validate::Plan;
use crate::value::Value;

/// How to run a plan.
#[derive(Clone)]
pub struct RunOptions {
    /// Worker threads (at least 1).
    pub threads: usize,
    /// Where node artifact folders go (`<dir>/nodes/<id>`).
    pub run_dir: PathBuf,
    /// Progress bars.
    pub progress: ProgressHub,
    /// Set from outside (Ctrl-C) to stop the run: nodes not started are cancelled, running
    /// ones stop at their next `check_cancelled` (and may save state to resume from).
    pub interrupt: Arc<AtomicBool>,
    /// The node cache (`None`: every node runs and nothing is stored).
    pub cache: Option<Arc<Cache>>,
    /// This run continues an interrupted one in the same run directory: nodes may pick up
    /// state they left in their artifact folders (see [`NodeContext::resuming`]).
    pub resume: bool,
    /// A failed node stops only the nodes that read from it, directly or not; every other
    /// node runs to its end (`descry run --keep-going`). Off: the first failure cancels the run.
    pub keep_going: bool,
}

impl RunOptions {
    /// Options for a fresh run of `threads` workers into `run_dir`, without progress bars.
    pub fn new(threads: usize, run_dir: PathBuf) -> Self {
        RunOptions {
            threads,
            run_dir,
            progress: ProgressHub::hidden(),
            interrupt: Arc::new(AtomicBool::new(false)),
            resume: false,
            keep_going: false,
            cache: None,
        }
    }
}

/// Final state of a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum NodeStatus {
    /// Ran and produced all its outputs.
    Succeeded,
    /// Returned an error or panicked.
    Failed,
    /// Did not run (or stopped) because another node failed.
    Cancelled,
}

/// How a node used the cache.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CacheUse {
    /// It ran and its outputs were stored.
    Stored,
    /// It ran; storing its outputs failed (the log says why).
    Unstored,
    /// Its outputs were loaded from the cache instead of running it.
    Loaded,
    /// It was cached and nothing that ran needed its outputs: neither run nor loaded.
    Skipped,
    /// Its operator is recomputed ([`crate::Operator::recomputed`]): it ran because a
    /// running node needed its outputs, and they were not stored.
    Recomputed,
    /// Its operator is recomputed and nothing that ran needed its outputs: not run.
    Unneeded,
}

impl CacheUse {
    /// The lowercase name (as in `run.json`).
    pub fn name(self) -> &'static str {
        match self {
            CacheUse::Stored => "stored",
            CacheUse::Unstored => "unstored",
            CacheUse::Loaded => "loaded",
            CacheUse::Skipped => "skipped",
            CacheUse::Recomputed => "recomputed",
            CacheUse::Unneeded => "unneeded",
        }
    }
}

/// What happened to one node.
#[derive(Clone, Debug, Serialize)]
pub struct NodeReport {
    /// Node id.
    pub id: String,
    /// Operator name.
    pub op: String,
    /// Operator version.
    pub op_version: u32,
    /// Where the operator came from.
    pub provider: String,
    /// Final state.
    pub status: NodeStatus,
    /// The node's seed.
    pub seed: u64,
    /// Start, in ms since the run started.
    pub started_ms: Option<f64>,
    /// End, in ms since the run started.
    pub finished_ms: Option<f64>,
    /// Wall time in ms.
    pub wall_ms: Option<f64>,
    /// Params with defaults filled in.
    pub params: serde_json::Value,
    /// Summary per produced output.
    pub outputs: BTreeMap<String, String>,
    /// The error, for failed nodes.
    pub error: Option<String>,
    /// The hint that came with the error.
    pub help: Option<String>,
    /// How it used the cache (`None`: not cacheable, or caching off).
    pub cache: Option<CacheUse>,
    /// Its cache key (hex), when it has one.
    pub cache_key: Option<String>,
}

/// What happened to a whole run.
#[derive(Clone, Debug, Serialize)]
pub struct RunReport {
    /// Per node, in graph order.
    pub nodes: Vec<NodeReport>,
    /// Worker threads used.
    pub threads: usize,
    /// Total wall time in ms.
    pub wall_ms: f64,
    /// Cache entries found corrupt (node id, reason); they were removed and recomputed.
    pub cache_corrupt: Vec<(String, String)>,
}

impl RunReport {
    /// True when every node succeeded.
    pub fn succeeded(&self) -> bool {
        self.nodes.iter().all(|n| n.status == NodeStatus::Succeeded)
    }

    /// Nodes served from the cache (loaded or skipped).
    pub fn cache_hits(&self) -> usize {
        self.nodes.iter().filter(|n| matches!(n.cache, Some(CacheUse::Loaded | CacheUse::Skipped))).count()
    }

    /// The nodes that failed (not those cancelled because of them).
    pub fn failures(&self) -> impl Iterator<Item = &NodeReport> {
        self.nodes.iter().filter(|n| n.status == NodeStatus::Failed)
    }
}

/// Why a run could not start at all.
#[derive(Debug, thiserror::Error)]
pub enum SchedulerError {
    /// The thread pool could not be built.
    #[error("cannot start {threads} worker threads: {source}")]
    Pool {
        /// Requested thread count.
        threads: usize,
        /// The underlying error.
        source: rayon::ThreadPoolBuildError,
    },
}

struct State<'p> {
    plan: &'p Plan,
    opts: &'p RunOptions,
    store: ValueStore,
    pending: Vec<AtomicUsize>,
    cancel: Arc<AtomicBool>,
    reports: Vec<Mutex<NodeReport>>,
    consumers: Vec<Vec<usize>>,
    actions: Vec<NodeAction>,
    /// Ready nodes not yet started: (chain length, earlier in the graph first).
    ready: Mutex<BinaryHeap<(usize, Reverse<usize>)>>,
    /// Per node, the number of nodes on its longest chain of consumers (itself included).
    chain: Vec<usize>,
    start: Instant,
}

impl State<'_> {
    /// How many running nodes read output `port` of node `node`.
    fn readers(&self, node: usize, port: usize) -> usize {
        self.consumers[node]
            .iter()
            .filter(|&&c| self.actions[c].runs())
            .map(|&c| self.plan.nodes[c].wires.iter().filter(|w| w.from == node && w.from_port == port).count())
            .sum()
    }
}

/// Runs `plan` to completion (or to its first failure) and reports on every node.
pub fn execute(plan: &Plan, opts: &RunOptions) -> Result<RunReport, SchedulerError> {
    let threads = opts.threads.max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("descry-worker-{i}"))
        .build()
        .map_err(|source| SchedulerError::Pool { threads, source })?;
    let n = plan.nodes.len();
    let mut consumers = vec![Vec::new(); n];
    for (i, node) in plan.nodes.iter().enumerate() {
        for w in &node.wires {
            if !consumers[w.from].contains(&i) {
                consumers[w.from].push(i);
            }
        }
    }
    let cache_plan = match &opts.cache {
        Some(c) => {
            let cache_plan = cache::plan::plan(plan, c, &[]);
            // Mark every hit as used now, not when its node gets a worker (maybe hours later):
            // another run trimming the cache to its size limit removes the least recently used
            // entries, and must not pick the ones this run is counting on.
            for action in &cache_plan.actions {
                if let NodeAction::Load(_, entry) | NodeAction::Skip(_, entry) = action {
                    c.touch(entry);
                }
            }
            cache_plan
        }
        None => CachePlan::off(plan),
    };
    let pending = plan
        .nodes
        .iter()
        .map(|p| {
            let producers: std::collections::BTreeSet<usize> = p.wires.iter().map(|w| w.from).collect();
            AtomicUsize::new(producers.len())
        })
        .collect();
    let state = State {
        plan,
        opts,
        store: ValueStore::new(),
        pending,
        cancel: opts.interrupt.clone(),
        reports: plan
            .nodes
            .iter()
            .map(|p| {
                let spec = p.op.spec();
                Mutex::new(NodeReport {
                    id: p.id.clone(),
                    op: spec.name.clone(),
                    op_version: spec.version,
                    provider: spec.provider.clone(),
                    status: NodeStatus::Cancelled,
                    seed: p.seed,
                    started_ms: None,
                    finished_ms: None,
                    wall_ms: None,
                    params: p.bound.params(),
                    outputs: BTreeMap::new(),
                    error: None,
                    help: None,
                    cache: None,
                    cache_key: None,
                })
            })
            .collect(),
        chain: chain_lengths(&consumers),
        consumers,
        actions: cache_plan.actions,
        ready: Mutex::new(BinaryHeap::new()),
        start: Instant::now(),
    };
    let state = &state;
    pool.scope(|s| {
        for i in 0..n {
            // Cached nodes need no inputs: they start at once.
            if plan.nodes[i].wires.is_empty() || !state.actions[i].runs() {
                make_ready(s, state, i);
            }
        }
    });
    let nodes =
        state.reports.iter().map(|m| m.lock().map(|r| r.clone()).unwrap_or_else(|e| e.into_inner().clone())).collect();
    Ok(RunReport {
        nodes,
        threads,
        wall_ms: state.start.elapsed().as_secs_f64() * 1e3,
        cache_corrupt: cache_plan.corrupt,
    })
}

/// Per node, the number of nodes on its longest chain of consumers, itself included (a DAG:
/// validation refused cycles).
fn chain_lengths(consumers: &[Vec<usize>]) -> Vec<usize> {
    fn visit(i: usize, consumers: &[Vec<usize>], memo: &mut [usize]) -> usize {
        if memo[i] == 0 {
            memo[i] = 1 + consumers[i].iter().map(|&c| visit(c, consumers, memo)).max().unwrap_or(0);
        }
        memo[i]
    }
    let mut memo = vec![0; consumers.len()];
    (0..consumers.len()).map(|i| visit(i, consumers, &mut memo)).collect()
}

/// Queues node `i` as ready and spawns one task, which starts the best ready node (not
/// necessarily `i`): one task per queued node, so every node runs once.
fn make_ready<'s>(s: &rayon::Scope<'s>, state: &'s State<'s>, i: usize) {
    state.ready.lock().unwrap_or_else(|e| e.into_inner()).push((state.chain[i], Reverse(i)));
    s.spawn(move |s| {
        let next = state.ready.lock().unwrap_or_else(|e| e.into_inner()).pop();
        if let Some((_, Reverse(i))) = next {
            run_node(s, state, i);
        }
    });
}

fn run_node<'s>(s: &rayon::Scope<'s>, state: &'s State<'s>, i: usize) {
    let node = &state.plan.nodes[i];
    let spec = node.op.spec();
    if state.cancel.load(Ordering::SeqCst) {
        return;
    }
    let span = tracing::info_span!("node", id = %node.id, op = %spec.name);
    let _guard = span.enter();
    let started = state.start.elapsed().as_secs_f64() * 1e3;
    let artifacts = state.opts.run_dir.join("nodes").join(&node.id);
    let action = &state.actions[i];
    let mut summaries = BTreeMap::new();
    let result = match action {
        NodeAction::Run | NodeAction::RunAndStore(_) | NodeAction::Recompute(_) => compute(state, i, &artifacts),
        NodeAction::Idle(_) => Ok(Vec::new()),
        NodeAction::Load(_, entry) | NodeAction::Skip(_, entry) => {
            let loaded = from_cache(state, i, entry, &artifacts, matches!(action, NodeAction::Load(..)));
            summaries = entry.meta.outputs.iter().map(|(k, o)| (k.clone(), o.summary.clone())).collect();
            loaded
        }
    };
    let finished = state.start.elapsed().as_secs_f64() * 1e3;
    if action.runs() {
        for w in &node.wires {
            state.store.release((w.from, w.from_port));
        }
    }
    let mut report = state.reports[i].lock().unwrap_or_else(|e| e.into_inner());
    report.started_ms = Some(started);
    report.finished_ms = Some(finished);
    report.wall_ms = Some(finished - started);
    report.cache_key = action.key().map(|k| k.hex());
    report.cache = match action {
        NodeAction::Load(..) => Some(CacheUse::Loaded),
        NodeAction::Skip(..) => Some(CacheUse::Skipped),
        NodeAction::Recompute(_) => Some(CacheUse::Recomputed),
        NodeAction::Idle(_) => Some(CacheUse::Unneeded),
        _ => None,
    };
    match result {
        Ok(produced) => {
            report.outputs = summaries;
            for (p, value) in &produced {
                let name = &spec.outputs[*p].name;
                report.outputs.insert(name.clone(), value.summary());
                tracing::debug!(output = %name, summary = %value.summary());
                state.store.put((i, *p), value.clone(), state.readers(i, *p));
            }
            report.status = NodeStatus::Succeeded;
            tracing::info!(
                wall_ms = format_args!("{:.1}", finished - started),
                cache = %report.cache.map_or("-", CacheUse::name),
                "done"
            );
            drop(report);
            for &c in &state.consumers[i] {
                if state.actions[c].runs() && state.pending[c].fetch_sub(1, Ordering::SeqCst) == 1 {
                    make_ready(s, state, c);
                }
            }
            if let (NodeAction::RunAndStore(key), Some(cache)) = (action, &state.opts.cache) {
                let values = produced.iter().map(|(p, v)| (spec.outputs[*p].name.as_str(), v)).collect();
                let outputs = NodeOutputs {
                    op: (&spec.name, spec.version),
                    node: (&node.id, &state.plan.spec.name),
                    params: node.bound.params(),
                    compute_ms: finished - started,
                    values,
                    artifacts: &artifacts,
                    excludes: node.op.cache_excludes(),
                };
                let used = match cache.store(key, &outputs) {
                    Ok(bytes) => {
                        tracing::debug!(bytes, key = %key.hex(), "stored in the cache");
                        CacheUse::Stored
                    }
                    Err(e) => {
                        tracing::warn!("{e}; the node's outputs are not cached");
                        CacheUse::Unstored
                    }
                };
                state.reports[i].lock().unwrap_or_else(|e| e.into_inner()).cache = Some(used);
            }
        }
        Err(OpError::Cancelled) => {
            report.status = NodeStatus::Cancelled;
        }
        Err(e) => {
            tracing::error!(error = %e, "failed");
            report.status = NodeStatus::Failed;
            report.help = e.help().map(str::to_string);
            report.error = Some(e.to_string());
            drop(report);
            if state.opts.keep_going {
                not_run_below(state, i);
            } else {
                state.cancel.store(true, Ordering::SeqCst);
            }
        }
    }
}

/// With `keep_going`: records on every node that reads from failed node `i`, directly or
/// through others, that it is not run because of it (they never become ready: `i` never
/// counts down their pending inputs).
fn not_run_below(state: &State<'_>, i: usize) {
    let failed = &state.plan.nodes[i].id;
    let mut stack: Vec<usize> = state.consumers[i].clone();
    let mut seen = vec![false; state.plan.nodes.len()];
    while let Some(c) = stack.pop() {
        if std::mem::replace(&mut seen[c], true) {
            continue;
        }
        let mut report = state.reports[c].lock().unwrap_or_else(|e| e.into_inner());
        if report.status == NodeStatus::Cancelled && report.error.is_none() {
            report.error = Some(format!("not run: it reads from `{failed}`, which failed"));
        }
        drop(report);
        stack.extend(state.consumers[c].iter().copied());
    }
}

/// Runs the operator of node `i` and checks what it produced.
fn compute(state: &State<'_>, i: usize, artifacts: &std::path::Path) -> Result<Vec<(usize, Value)>, OpError> {
    let node = &state.plan.nodes[i];
    let spec = node.op.spec();
    let seed = node.seed;
    let mut slots: Vec<Vec<Value>> = vec![Vec::new(); spec.inputs.len()];
    for w in &node.wires {
        slots[w.port].extend(state.store.get((w.from, w.from_port)));
    }
    let inputs = Inputs::from_lists(&spec.inputs, slots);
    let ctx = NodeContext::new(
        &node.id,
        seed,
        &state.plan.spec.dir,
        artifacts.to_path_buf(),
        &state.cancel,
        &state.opts.progress,
    )
    .with_resume(state.opts.resume)
    .with_wanted_outputs(
        spec.outputs
            .iter()
            .enumerate()
            .filter(|(p, _)| state.plan.consumers_of(i, *p) > 0)
            .map(|(_, port)| port.name.clone())
            .collect(),
    );
    tracing::debug!("started");
    let result = catch_unwind(AssertUnwindSafe(|| node.bound.run(&inputs, &ctx)))
        .unwrap_or_else(|panic| Err(OpError::failed(format!("operator panicked: {}", panic_message(&panic)))));
    drop(inputs);
    let mut outputs = result?;
    if ctx.seed_read() && !node.bound.uses_seed() {
        return Err(OpError::with_help(
            format!(
                "operator `{}` read its seed but its params say its results do not depend on it, so its outputs are refused (the node cache keys this node without a seed)",
                spec.name
            ),
            "this is a bug in the operator: make its `uses_seed` return true for these params",
        ));
    }
    let mut produced = Vec::new();
    for (p, port) in spec.outputs.iter().enumerate() {
        let value = match outputs.take(&port.name) {
            Some(v) => v,
            // Outputs nobody consumes may be skipped by the operator.
            None if state.plan.consumers_of(i, p) == 0 => continue,
            None => {
                return Err(OpError::failed(format!(
                    "operator bug: `{}` did not produce output `{}`",
                    spec.name, port.name
                )))
            }
        };
        if value.value_type() != port.ty {
            return Err(OpError::failed(format!(
                "operator bug: `{}` produced {} on output `{}`, declared {}",
                spec.name,
                value.value_type(),
                port.name,
                port.ty
            )));
        }
        produced.push((p, value));
    }
    Ok(produced)
}

/// Serves node `i` from its cache entry: restores its artifact folder and, when `load`,
/// reads the outputs running nodes consume.
fn from_cache(
    state: &State<'_>,
    i: usize,
    entry: &cache::Entry,
    artifacts: &std::path::Path,
    load: bool,
) -> Result<Vec<(usize, Value)>, OpError> {
    let Some(cache) = &state.opts.cache else {
        return Err(OpError::failed("scheduler bug: cache hit without a cache"));
    };
    let spec = state.plan.nodes[i].op.spec();
    let damaged = |e: cache::CacheError| {
        let _ = cache.remove(entry);
        OpError::with_help(
            format!("{e}"),
            "the entry was removed; run again to recompute the node (or pass --no-cache)",
        )
    };
    cache.restore_artifacts(entry, artifacts).map_err(damaged)?;
    let mut produced = Vec::new();
    if load {
        for (p, port) in spec.outputs.iter().enumerate() {
            if state.readers(i, p) == 0 {
                continue;
            }
            let value = cache.load(entry, &port.name).map_err(damaged)?;
            if value.value_type() != port.ty {
                return Err(damaged(cache::CacheError::Corrupt {
                    dir: entry.dir.clone(),
                    reason: format!(
                        "output `{}` holds {}, the operator declares {}",
                        port.name,
                        value.value_type(),
                        port.ty
                    ),
                }));
            }
            produced.push((p, value));
        }
    }
    cache.touch(entry);
    Ok(produced)
}

fn panic_message(panic: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = panic.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = panic.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".into()
    }
}
