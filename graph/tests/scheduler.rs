//! Scheduler behaviour with test-only toy operators: concurrency of independent
//! branches, cancellation on failure, panics caught, values dropped after their last
//! consumer, and results independent of the thread count.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Barrier, Mutex};
use std::time::Duration;

use descry_graph::operator::{BoundOperator, OpSpec};
use descry_graph::params::ParamIssue;
use descry_graph::{
    execute, load_str, validate, Diagnostics, Inputs, NodeContext, NodeStatus, OpError, Operator, Outputs, PortSpec,
    PortValue, Registry, RunOptions, TypedValue, Value, ValueType,
};

/// A number on a port; counts live instances so tests can see when values are dropped.
struct Num {
    value: u64,
    live: Arc<AtomicUsize>,
}

impl Num {
    fn new(value: u64, live: &Arc<AtomicUsize>) -> Self {
        live.fetch_add(1, Ordering::SeqCst);
        Num { value, live: live.clone() }
    }
}

impl Drop for Num {
    fn drop(&mut self) {
        self.live.fetch_sub(1, Ordering::SeqCst);
    }
}

impl PortValue for Num {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        self.value.to_string()
    }
}

impl TypedValue for Num {
    const TYPE: ValueType = ValueType { name: "num", doc: "a test number" };
}

type Behaviour = Arc<dyn Fn(&Inputs, &NodeContext) -> Result<u64, OpError> + Send + Sync>;

/// A toy operator: `inputs` number inputs, one output `out`, behaviour given by a closure.
struct Toy {
    spec: OpSpec,
    behaviour: Behaviour,
    live: Arc<AtomicUsize>,
}

impl Toy {
    fn operator(name: &str, inputs: &[&str], behaviour: Behaviour, live: Arc<AtomicUsize>) -> Arc<dyn Operator> {
        Arc::new(Toy {
            spec: OpSpec {
                name: name.into(),
                version: 1,
                doc: "test operator".into(),
                inputs: inputs.iter().map(|n| PortSpec::new(n, Num::TYPE, "a number")).collect(),
                outputs: vec![PortSpec::new("out", Num::TYPE, "a number")],
                params: Vec::new(),
                provider: "test".into(),
            },
            behaviour,
            live,
        })
    }
}

struct BoundToy {
    behaviour: Behaviour,
    live: Arc<AtomicUsize>,
}

impl Operator for Toy {
    fn spec(&self) -> &OpSpec {
        &self.spec
    }
    fn bind(&self, _params: &serde_json::Value) -> Result<Box<dyn BoundOperator>, Vec<ParamIssue>> {
        Ok(Box::new(BoundToy { behaviour: self.behaviour.clone(), live: self.live.clone() }))
    }
}

impl BoundOperator for BoundToy {
    fn params(&self) -> serde_json::Value {
        serde_json::json!({})
    }
    fn run(&self, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let value = (self.behaviour)(inputs, ctx)?;
        Ok(Outputs::new().with("out", Value::new(Num::new(value, &self.live))))
    }
}

fn sum_inputs(inputs: &Inputs, names: &[&str]) -> Result<u64, OpError> {
    names.iter().map(|n| inputs.get::<Num>(n).map(|v| v.value)).sum()
}

fn plan(registry: &Registry, yaml: &str) -> descry_graph::Plan {
    let loaded = load_str(Path::new("test.yaml"), yaml, &[]);
    let mut diags: Diagnostics = loaded.diagnostics;
    let plan = validate(loaded.spec.expect("graph parses"), registry, &mut diags);
    assert!(!diags.has_errors(), "{diags}");
    plan.expect("graph validates")
}

fn opts(threads: usize, dir: &Path) -> RunOptions {
    RunOptions::new(threads, dir.to_path_buf())
}

const DIAMOND: &str = "version: 1\nseed: 11\nnodes:\n  src: {op: t.seed}\n  left: {op: t.left, in: {a: src.out}}\n  right: {op: t.right, in: {a: src.out}}\n  join: {op: t.join, in: {a: left.out, b: right.out}}\n";

fn diamond_registry(left: Behaviour, right: Behaviour, alive: &Arc<AtomicUsize>) -> Registry {
    let mut r = Registry::new();
    let seeded: Behaviour = Arc::new(|_, ctx| Ok(ctx.seed() % 1000));
    r.register(Toy::operator("t.seed", &[], seeded, alive.clone())).unwrap();
    r.register(Toy::operator("t.left", &["a"], left, alive.clone())).unwrap();
    r.register(Toy::operator("t.right", &["a"], right, alive.clone())).unwrap();
    let join: Behaviour = Arc::new(|i, _| sum_inputs(i, &["a", "b"]));
    r.register(Toy::operator("t.join", &["a", "b"], join, alive.clone())).unwrap();
    r
}

#[test]
fn independent_branches_run_concurrently() {
    // Both branches wait on one barrier: the run finishes only if they are in flight at
    // the same time (a sequential scheduler would time out and fail the node).
    let barrier = Arc::new(Barrier::new(2));
    let branch = |barrier: Arc<Barrier>| -> Behaviour {
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let rx = Mutex::new(rx);
        Arc::new(move |i: &Inputs, _: &NodeContext| {
            let barrier = barrier.clone();
            let tx = tx.clone();
            std::thread::spawn(move || {
                barrier.wait();
                let _ = tx.send(());
            });
            rx.lock()
                .unwrap()
                .recv_timeout(Duration::from_secs(20))
                .map_err(|_| OpError::failed("the other branch never ran at the same time"))?;
            sum_inputs(i, &["a"])
        })
    };
    let alive = Arc::new(AtomicUsize::new(0));
    let registry = diamond_registry(branch(barrier.clone()), branch(barrier), &alive);
    let dir = tempfile::tempdir().unwrap();
    let report = execute(&plan(&registry, DIAMOND), &opts(2, dir.path())).unwrap();
    assert!(report.succeeded(), "{:?}", report.nodes);
    let left = &report.nodes[1];
    let right = &report.nodes[2];
    assert!(
        left.started_ms.unwrap() < right.finished_ms.unwrap() && right.started_ms.unwrap() < left.finished_ms.unwrap()
    );
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let alive = Arc::new(AtomicUsize::new(0));
    let double: Behaviour = Arc::new(|i, ctx| {
        let items: Vec<u64> = (0..64).collect();
        let a = i.get::<Num>("a")?.value;
        let per_item = ctx.map_items(&items, "items", |k, x| Ok(ctx.item_seed(k) % 97 + x * a))?;
        Ok(per_item.iter().sum())
    });
    let triple: Behaviour = Arc::new(|i, _| Ok(3 * i.get::<Num>("a")?.value));
    let registry = diamond_registry(double, triple, &alive);
    let p = plan(&registry, DIAMOND);
    let dir = tempfile::tempdir().unwrap();
    let outputs = |threads| {
        let r = execute(&p, &opts(threads, dir.path())).unwrap();
        r.nodes.iter().map(|n| (n.id.clone(), n.outputs.clone(), n.seed)).collect::<Vec<_>>()
    };
    let one = outputs(1);
    assert_eq!(one, outputs(2));
    assert_eq!(one, outputs(4));
}

#[test]
fn a_failing_node_cancels_the_rest_and_keeps_finished_results() {
    let alive = Arc::new(AtomicUsize::new(0));
    let started = Arc::new(AtomicUsize::new(0));
    let s2 = started.clone();
    let fail: Behaviour = Arc::new(|_, _| Err(OpError::with_help("flow diverged", "lower the pyramid levels")));
    let slow: Behaviour = Arc::new(move |i, ctx| {
        s2.fetch_add(1, Ordering::SeqCst);
        for _ in 0..200 {
            ctx.check_cancelled()?;
            std::thread::sleep(Duration::from_millis(5));
        }
        sum_inputs(i, &["a"])
    });
    let registry = diamond_registry(fail, slow, &alive);
    let dir = tempfile::tempdir().unwrap();
    let report = execute(&plan(&registry, DIAMOND), &opts(2, dir.path())).unwrap();
    let status: Vec<_> = report.nodes.iter().map(|n| n.status).collect();
    assert_eq!(status[0], NodeStatus::Succeeded);
    assert_eq!(status[1], NodeStatus::Failed);
    assert_eq!(status[3], NodeStatus::Cancelled, "join never runs");
    assert!(status[2] != NodeStatus::Failed);
    let failed = report.failures().next().unwrap();
    assert_eq!(failed.id, "left");
    assert_eq!(failed.error.as_deref(), Some("flow diverged"));
    assert_eq!(failed.help.as_deref(), Some("lower the pyramid levels"));
    assert!(!report.nodes[0].outputs.is_empty(), "the finished source keeps its output record");
}

#[test]
fn keep_going_stops_only_what_reads_from_the_failure() {
    let alive = Arc::new(AtomicUsize::new(0));
    let fail: Behaviour = Arc::new(|_, _| Err(OpError::failed("no valid match")));
    let slow: Behaviour = Arc::new(|i, ctx| {
        for _ in 0..20 {
            ctx.check_cancelled()?;
            std::thread::sleep(Duration::from_millis(5));
        }
        sum_inputs(i, &["a"])
    });
    let registry = diamond_registry(fail, slow, &alive);
    let dir = tempfile::tempdir().unwrap();
    let options = RunOptions { keep_going: true, ..opts(2, dir.path()) };
    let report = execute(&plan(&registry, DIAMOND), &options).unwrap();
    let status: Vec<_> = report.nodes.iter().map(|n| n.status).collect();
    assert_eq!(status, [NodeStatus::Succeeded, NodeStatus::Failed, NodeStatus::Succeeded, NodeStatus::Cancelled]);
    assert!(!report.succeeded(), "a failure still fails the run");
    assert_eq!(report.nodes[3].error.as_deref(), Some("not run: it reads from `left`, which failed"));
    assert_eq!(report.failures().map(|f| f.id.as_str()).collect::<Vec<_>>(), ["left"]);
}

#[test]
fn a_panicking_operator_fails_its_node_only() {
    let alive = Arc::new(AtomicUsize::new(0));
    let boom: Behaviour = Arc::new(|_, _| panic!("index out of range in test op"));
    let ok: Behaviour = Arc::new(|i, _| sum_inputs(i, &["a"]));
    let registry = diamond_registry(boom, ok, &alive);
    let dir = tempfile::tempdir().unwrap();
    let report = execute(&plan(&registry, DIAMOND), &opts(1, dir.path())).unwrap();
    let failed = report.failures().next().unwrap();
    assert_eq!(failed.id, "left");
    assert!(failed.error.as_deref().unwrap().contains("operator panicked: index out of range in test op"));
}

#[test]
fn values_are_dropped_after_their_last_consumer() {
    // `probe` runs after `left` and `right` consumed `src`: at that moment only left.out and
    // right.out may be alive; after the run nothing is.
    let live = Arc::new(AtomicUsize::new(0));
    let ok: Behaviour = Arc::new(|i, _| sum_inputs(i, &["a"]));
    let mut registry = diamond_registry(ok.clone(), ok, &live);
    let seen = live.clone();
    let probe: Behaviour = Arc::new(move |i, _| {
        sum_inputs(i, &["a", "b"])?;
        Ok(seen.load(Ordering::SeqCst) as u64)
    });
    registry.register(Toy::operator("t.probe", &["a", "b"], probe, live.clone())).unwrap();
    let graph = DIAMOND.replace("op: t.join", "op: t.probe");
    let dir = tempfile::tempdir().unwrap();
    let report = execute(&plan(&registry, &graph), &opts(2, dir.path())).unwrap();
    assert!(report.succeeded());
    assert_eq!(report.nodes[3].outputs["out"], "2", "src.out was dropped once left and right ran");
    assert_eq!(live.load(Ordering::SeqCst), 0, "no value outlives the run");
}

#[test]
fn a_list_port_receives_every_wire_in_order_and_single_ports_refuse_lists() {
    let alive = Arc::new(AtomicUsize::new(0));
    let ok: Behaviour = Arc::new(|i, _| sum_inputs(i, &["a"]));
    let mut registry = diamond_registry(ok.clone(), ok, &alive);
    // The values are concatenated as base-1000 digits, so the result shows their order.
    struct WithSpec(OpSpec, Arc<dyn Operator>);
    impl Operator for WithSpec {
        fn spec(&self) -> &OpSpec {
            &self.0
        }
        fn bind(&self, p: &serde_json::Value) -> Result<Box<dyn BoundOperator>, Vec<ParamIssue>> {
            self.1.bind(p)
        }
    }
    let inner = Toy::operator(
        "t.concat",
        &[],
        Arc::new(|i, _| Ok(i.all::<Num>("xs")?.iter().fold(0, |acc, n| acc * 1000 + n.value))),
        alive.clone(),
    );
    let mut spec = inner.spec().clone();
    spec.inputs = vec![PortSpec::many("xs", Num::TYPE, "numbers")];
    registry.register(Arc::new(WithSpec(spec, inner))).unwrap();
    let yaml = "version: 1\nseed: 11\nnodes:\n  src: {op: t.seed}\n  left: {op: t.left, in: {a: src.out}}\n  right: {op: t.right, in: {a: src.out}}\n  cat: {op: t.concat, in: {xs: [right.out, left.out, right.out]}}\n";
    let dir = tempfile::tempdir().unwrap();
    let p = plan(&registry, yaml);
    let report = execute(&p, &opts(2, dir.path())).unwrap();
    assert!(report.succeeded(), "{:?}", report.nodes);
    let seed = report.nodes[0].outputs["out"].clone();
    let s: u64 = seed.split_whitespace().next().unwrap().parse().unwrap();
    let cat: u64 = report.nodes[3].outputs["out"].split_whitespace().next().unwrap().parse().unwrap();
    assert_eq!(cat, (s * 1000 + s) * 1000 + s, "three wires, in order");

    for (bad, want) in [
        ("  cat: {op: t.concat, in: {xs: []}}\n", "lists no wires"),
        ("  cat: {op: t.left, in: {a: [src.out, src.out]}}\n", "takes one wire, not a list"),
    ] {
        let text = format!("version: 1\nnodes:\n  src: {{op: t.seed}}\n{bad}");
        let loaded = load_str(Path::new("test.yaml"), &text, &[]);
        let mut diags = loaded.diagnostics;
        if let Some(spec) = loaded.spec {
            let _ = validate(spec, &registry, &mut diags);
        }
        assert!(diags.to_string().contains(want), "{bad}: {diags}");
    }
}

#[test]
fn the_longest_chain_starts_first_when_workers_are_few() {
    // One worker, two ready sources: `short` (one consumer) comes first in the graph, `long`
    // heads a chain of four. The longest chain below a ready node goes first, graph order
    // breaks ties.
    let alive = Arc::new(AtomicUsize::new(0));
    let order = Arc::new(Mutex::new(Vec::new()));
    let mut r = Registry::new();
    for (name, inputs) in [("t.src", &[][..]), ("t.step", &["a"][..])] {
        let order = order.clone();
        let log: Behaviour = Arc::new(move |_: &Inputs, ctx: &NodeContext| {
            order.lock().unwrap().push(ctx.node_id.to_string());
            Ok(1)
        });
        r.register(Toy::operator(name, inputs, log, alive.clone())).unwrap();
    }
    let yaml = "version: 1\nnodes:\n  short: {op: t.src}\n  short_end: {op: t.step, in: {a: short.out}}\n  \
        long: {op: t.src}\n  long_2: {op: t.step, in: {a: long.out}}\n  long_3: {op: t.step, in: {a: long_2.out}}\n  \
        long_end: {op: t.step, in: {a: long_3.out}}\n";
    let dir = tempfile::tempdir().unwrap();
    let report = execute(&plan(&r, yaml), &opts(1, dir.path())).unwrap();
    assert!(report.succeeded(), "{:?}", report.nodes);
    // Chains: long 4, long_2 3, short 2, long_3 2 (short is earlier), short_end 1, long_end 1.
    assert_eq!(*order.lock().unwrap(), ["long", "long_2", "short", "long_3", "short_end", "long_end"]);
}

/// `t.seedless`: says its results do not depend on its seed; reads it when `reads` is set.
struct Seedless {
    spec: OpSpec,
    reads: bool,
}

struct BoundSeedless {
    reads: bool,
}

impl Operator for Seedless {
    fn spec(&self) -> &OpSpec {
        &self.spec
    }
    fn bind(&self, _params: &serde_json::Value) -> Result<Box<dyn BoundOperator>, Vec<ParamIssue>> {
        Ok(Box::new(BoundSeedless { reads: self.reads }))
    }
}

impl BoundOperator for BoundSeedless {
    fn params(&self) -> serde_json::Value {
        serde_json::json!({})
    }
    fn run(&self, _inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let value = if self.reads { ctx.seed() % 1000 } else { 7 };
        Ok(Outputs::new().with("out", Value::new(Num::new(value, &Arc::new(AtomicUsize::new(0))))))
    }
    fn uses_seed(&self) -> bool {
        false
    }
}

#[test]
fn a_node_that_reads_a_seed_it_said_it_does_not_use_is_refused() {
    for reads in [false, true] {
        let mut registry = Registry::new();
        let spec = OpSpec {
            name: "t.seedless".into(),
            version: 1,
            doc: "test operator".into(),
            inputs: Vec::new(),
            outputs: vec![PortSpec::new("out", Num::TYPE, "a number")],
            params: Vec::new(),
            provider: "test".into(),
        };
        registry.register(Arc::new(Seedless { spec, reads })).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let yaml = "version: 1\nseed: 11\nnodes:\n  a: {op: t.seedless}\n";
        let report = execute(&plan(&registry, yaml), &opts(1, dir.path())).unwrap();
        if reads {
            let failed = report.failures().next().expect("the node fails");
            assert_eq!(failed.id, "a");
            let error = failed.error.as_deref().unwrap();
            assert!(error.contains("operator `t.seedless` read its seed"), "{error}");
            assert!(failed.help.as_deref().unwrap().contains("uses_seed"), "{:?}", failed.help);
        } else {
            assert!(report.succeeded(), "an operator that keeps its word runs: {:?}", report.nodes);
            assert_eq!(report.nodes[0].outputs["out"], "7");
        }
    }
}
