//! The node cache with test-only operators: keys change exactly when they should (param,
//! operator version, input file, upstream change), hits load or skip instead of running,
//! artifacts come back, a corrupted entry is detected and recomputed, gc removes entries.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use descry_graph::cache::{self, ByteReader, ByteWriter, Cache, CodecError, GcPolicy, ValueCodec};
use descry_graph::operator::{BoundOperator, OpSpec};
use descry_graph::params::ParamIssue;
use descry_graph::scheduler::CacheUse;
use descry_graph::{
    execute, load_str, validate, Diagnostics, Inputs, NodeContext, OpError, Operator, Outputs, PortSpec, PortValue,
    Registry, RunOptions, TypedValue, Value, ValueType,
};

struct Num(u64);

impl PortValue for Num {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        self.0.to_string()
    }
}

impl TypedValue for Num {
    const TYPE: ValueType = ValueType { name: "num", doc: "a test number" };
}

struct NumCodec;

impl ValueCodec for NumCodec {
    fn value_type(&self) -> ValueType {
        Num::TYPE
    }
    fn version(&self) -> u32 {
        1
    }
    fn encode(&self, value: &Value, out: &mut ByteWriter) -> Result<(), CodecError> {
        out.u64(value.get::<Num>().ok_or_else(|| CodecError("not a num".into()))?.0);
        Ok(())
    }
    fn decode(&self, input: &mut ByteReader<'_>) -> Result<Value, CodecError> {
        Ok(Value::new(Num(input.u64()?)))
    }
}

/// `c.src` (params `value`, optional `file`: adds the file's length), `c.add` (input `a`,
/// param `add`; writes `note.txt` in its folder), `c.sink` (not cacheable), `c.pass`
/// (input `a`, passed on; says it does not use its seed), `c.view` (input `a`, passed on;
/// recomputed, never stored).
struct Toy {
    spec: OpSpec,
    runs: Arc<AtomicUsize>,
    cacheable: bool,
    recomputed: bool,
    seeded: bool,
}

struct Bound {
    name: String,
    params: serde_json::Value,
    runs: Arc<AtomicUsize>,
    seeded: bool,
}

impl Operator for Toy {
    fn spec(&self) -> &OpSpec {
        &self.spec
    }
    fn bind(&self, params: &serde_json::Value) -> Result<Box<dyn BoundOperator>, Vec<ParamIssue>> {
        Ok(Box::new(Bound {
            name: self.spec.name.clone(),
            params: params.clone(),
            runs: self.runs.clone(),
            seeded: self.seeded,
        }))
    }
    fn cacheable(&self) -> bool {
        self.cacheable
    }
    fn recomputed(&self) -> bool {
        self.recomputed
    }
}

impl BoundOperator for Bound {
    fn params(&self) -> serde_json::Value {
        self.params.clone()
    }
    fn run(&self, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        self.runs.fetch_add(1, Ordering::SeqCst);
        let p = |k: &str| self.params.get(k).and_then(|v| v.as_u64()).unwrap_or(0);
        let v = match self.name.as_str() {
            "c.src" => {
                let extra = match self.params.get("file").and_then(|f| f.as_str()) {
                    Some(f) => {
                        std::fs::read(ctx.resolve_path(Path::new(f))).map_err(|e| OpError::io("read", f, e))?.len()
                    }
                    None => 0,
                };
                p("value") + extra as u64
            }
            "c.add" => {
                let v = inputs.get::<Num>("a")?.0 + p("add");
                std::fs::write(ctx.artifact_dir()?.join("note.txt"), v.to_string()).unwrap();
                v
            }
            _ => inputs.get::<Num>("a")?.0,
        };
        Ok(Outputs::new().with("out", Value::new(Num(v))))
    }
    fn uses_seed(&self) -> bool {
        self.seeded
    }
}

struct World {
    registry: Registry,
    runs: Vec<Arc<AtomicUsize>>,
    dir: tempfile::TempDir,
}

impl World {
    fn new(src_version: u32) -> Self {
        let mut registry = Registry::new();
        let mut runs = Vec::new();
        for (name, inputs, cacheable) in [
            ("c.src", &[][..], true),
            ("c.add", &["a"][..], true),
            ("c.sink", &["a"][..], false),
            ("c.pass", &["a"][..], true),
            ("c.view", &["a"][..], true),
        ] {
            let counter = Arc::new(AtomicUsize::new(0));
            runs.push(counter.clone());
            let spec = OpSpec {
                name: name.into(),
                version: if name == "c.src" { src_version } else { 1 },
                doc: "test operator".into(),
                inputs: inputs.iter().map(|n| PortSpec::new(n, Num::TYPE, "a number")).collect(),
                outputs: vec![PortSpec::new("out", Num::TYPE, "a number")],
                params: Vec::new(),
                provider: "test".into(),
            };
            let seeded = name != "c.pass";
            let recomputed = name == "c.view";
            registry.register(Arc::new(Toy { spec, runs: counter, cacheable, recomputed, seeded })).unwrap();
        }
        registry.register_codec(Arc::new(NumCodec));
        World { registry, runs, dir: tempfile::tempdir().unwrap() }
    }

    fn cache(&self) -> Arc<Cache> {
        Arc::new(Cache::new(self.dir.path().join("cache"), self.registry.codecs().clone()))
    }

    fn plan(&self, yaml: &str) -> descry_graph::Plan {
        let graph = self.dir.path().join("g.yaml");
        let loaded = load_str(&graph, yaml, &[]);
        let mut diags: Diagnostics = loaded.diagnostics;
        let plan = validate(loaded.spec.expect("graph parses"), &self.registry, &mut diags);
        assert!(!diags.has_errors(), "{diags}");
        plan.expect("graph validates")
    }

    fn keys(&self, yaml: &str) -> Vec<String> {
        let plan = self.plan(yaml);
        let cache = self.cache();
        cache::plan::plan(&plan, &cache, &[])
            .actions
            .iter()
            .map(|a| a.key().map(|k| k.hex()).unwrap_or_default())
            .collect()
    }

    /// Runs into run directory `name`; returns the report.
    fn run(&self, yaml: &str, name: &str) -> descry_graph::RunReport {
        let plan = self.plan(yaml);
        let mut opts = RunOptions::new(2, self.dir.path().join(name));
        opts.cache = Some(self.cache());
        let report = execute(&plan, &opts).unwrap();
        assert!(report.succeeded(), "{:?}", report.nodes);
        report
    }

    fn counts(&self) -> Vec<usize> {
        self.runs.iter().map(|r| r.load(Ordering::SeqCst)).collect()
    }
}

fn graph(value: u64, add: u64, file: Option<&str>) -> String {
    let file = file.map(|f| format!(", file: {f}")).unwrap_or_default();
    format!(
        "version: 1\nseed: 3\nnodes:\n  src: {{op: c.src, params: {{value: {value}{file}}}}}\n  add: {{op: c.add, in: {{a: src.out}}, params: {{add: {add}}}}}\n  sink: {{op: c.sink, in: {{a: add.out}}}}\n"
    )
}

fn uses(report: &descry_graph::RunReport) -> Vec<Option<CacheUse>> {
    report.nodes.iter().map(|n| n.cache).collect()
}

#[test]
fn keys_change_exactly_when_they_should() {
    let w = World::new(1);
    let base = w.keys(&graph(1, 2, None));
    assert_eq!(base.len(), 3);
    assert!(base[0].len() == 64 && base[1].len() == 64, "cacheable nodes have keys: {base:?}");
    assert!(base[2].is_empty(), "an uncacheable node has no key");
    assert_eq!(base, w.keys(&graph(1, 2, None)), "keys are stable");
    // A downstream param: upstream key unchanged, that node's key changes.
    let down = w.keys(&graph(1, 5, None));
    assert_eq!(down[0], base[0]);
    assert_ne!(down[1], base[1]);
    // An upstream param changes every key below it.
    let up = w.keys(&graph(9, 2, None));
    assert_ne!(up[0], base[0]);
    assert_ne!(up[1], base[1]);
    // The operator's version.
    let w2 = World::new(2);
    let bumped = w2.keys(&graph(1, 2, None));
    assert_ne!(bumped[0], base[0]);
    assert_ne!(bumped[1], base[1]);
    // A file a param names: its content, not its name or timestamp.
    std::fs::write(w.dir.path().join("input.txt"), "abc").unwrap();
    let f1 = w.keys(&graph(1, 2, Some("input.txt")));
    assert_ne!(f1[0], base[0]);
    std::fs::write(w.dir.path().join("input.txt"), "abc").unwrap();
    assert_eq!(f1, w.keys(&graph(1, 2, Some("input.txt"))), "rewriting the same bytes keeps the key");
    std::fs::write(w.dir.path().join("input.txt"), "abd").unwrap();
    let f2 = w.keys(&graph(1, 2, Some("input.txt")));
    assert_ne!(f2[0], f1[0]);
    assert_ne!(f2[1], f1[1]);
    // A node's own seed: its key changes, the node above it keeps its own; the graph seed
    // changes both, and no longer reaches the seed of a node with a seed of its own.
    let seeded = graph(1, 2, None).replace("params: {add: 2}}", "params: {add: 2}, seed: 5}");
    let own = w.keys(&seeded);
    assert_eq!(own[0], base[0]);
    assert_ne!(own[1], base[1]);
    let reseeded = w.keys(&graph(1, 2, None).replace("seed: 3", "seed: 4"));
    assert_ne!(reseeded[0], base[0]);
    assert_ne!(reseeded[1], base[1]);
    let both = w.keys(&seeded.replace("seed: 3", "seed: 4"));
    assert_ne!(both[0], base[0]);
    assert_ne!(both[1], own[1], "its input's key changed with the graph seed");
    let plan = w.plan(&seeded.replace("seed: 3", "seed: 4"));
    assert_eq!(plan.nodes[1].seed, descry_graph::seed::node_seed(5, "add"));
    assert_eq!(plan.nodes[0].seed, descry_graph::seed::node_seed(4, "src"));
}

#[test]
fn a_seedless_node_keys_alike_under_any_id_and_its_own_seed() {
    let w = World::new(1);
    let g = |seed: u64, id: &str, own: &str| {
        format!("version: 1\nseed: 3\nnodes:\n  src: {{op: c.src, params: {{value: 1}}, seed: {seed}}}\n  {id}: {{op: c.pass, in: {{a: src.out}}{own}}}\n")
    };
    let base = w.keys(&g(5, "pass", ""));
    assert_eq!(base, w.keys(&g(5, "renamed", "")), "another id, the same key");
    assert_eq!(base, w.keys(&g(5, "pass", ", seed: 9")), "its own seed does not enter");
    assert_eq!(base, w.keys(&g(5, "pass", "").replace("seed: 3", "seed: 4")), "nor the graph's");
    // A seeded node above it still reaches it through its input key.
    let other = w.keys(&g(6, "pass", ""));
    assert_ne!(other[0], base[0]);
    assert_ne!(other[1], base[1]);
    // Run under one id, then loaded under another.
    let first = w.run(&format!("{}  sink: {{op: c.sink, in: {{a: pass.out}}}}\n", g(5, "pass", "")), "r1");
    assert_eq!(uses(&first), vec![Some(CacheUse::Stored), Some(CacheUse::Stored), None]);
    let second = w.run(&format!("{}  sink: {{op: c.sink, in: {{a: renamed.out}}}}\n", g(5, "renamed", "")), "r2");
    assert_eq!(uses(&second), vec![Some(CacheUse::Skipped), Some(CacheUse::Loaded), None]);
    assert_eq!(w.counts()[3], 1, "the renamed node was not run again");
}

#[test]
fn hits_load_or_skip_and_restore_artifacts() {
    let w = World::new(1);
    let g = graph(1, 2, None);
    let first = w.run(&g, "r1");
    assert_eq!(uses(&first), vec![Some(CacheUse::Stored), Some(CacheUse::Stored), None]);
    assert_eq!(w.counts(), vec![1, 1, 1, 0, 0]);

    // Nothing changed: `add` is loaded for the sink, `src` is not even loaded.
    let second = w.run(&g, "r2");
    assert_eq!(uses(&second), vec![Some(CacheUse::Skipped), Some(CacheUse::Loaded), None]);
    assert_eq!(w.counts(), vec![1, 1, 2, 0, 0]);
    assert_eq!(second.nodes[2].outputs["out"], "3");
    assert_eq!(second.nodes[0].outputs["out"], "1", "a skipped node reports its stored summary");
    let note = std::fs::read_to_string(w.dir.path().join("r2/nodes/add/note.txt")).unwrap();
    assert_eq!(note, "3", "the node's artifacts are restored into the new run directory");
    assert_eq!(second.cache_hits(), 2);

    // A downstream change reruns only that node; src comes from the cache.
    let third = w.run(&graph(1, 10, None), "r3");
    assert_eq!(uses(&third), vec![Some(CacheUse::Loaded), Some(CacheUse::Stored), None]);
    assert_eq!(w.counts(), vec![1, 2, 3, 0, 0]);
    assert_eq!(third.nodes[2].outputs["out"], "11");
}

/// A run directory and the cache never share a file: editing a run's artifact changes
/// neither the entry nor another run, and an entry edited in place changes no run.
#[test]
fn artifacts_are_copies_an_edit_in_one_place_changes_no_other() {
    let w = World::new(1);
    let g = graph(1, 2, None);
    w.run(&g, "r1");
    w.run(&g, "r2");
    let note = |run: &str| std::fs::read_to_string(w.dir.path().join(run).join("nodes/add/note.txt")).unwrap();
    let mut f = std::fs::OpenOptions::new().append(true).open(w.dir.path().join("r2/nodes/add/note.txt")).unwrap();
    std::io::Write::write_all(&mut f, b"edited").unwrap();
    assert_eq!(note("r1"), "3", "another run's file");
    let entry = w.cache().list().unwrap().into_iter().find(|e| e.meta.op == "c.add").unwrap();
    assert_eq!(std::fs::read_to_string(entry.dir.join("artifacts/note.txt")).unwrap(), "3", "the entry's file");
    // The entry edited in place is caught by its checksum and leaves the runs alone.
    std::fs::write(entry.dir.join("artifacts/note.txt"), "9").unwrap();
    let third = w.run(&g, "r3");
    assert_eq!(third.cache_corrupt.len(), 1, "{:?}", third.cache_corrupt);
    assert_eq!((note("r1").as_str(), note("r3").as_str()), ("3", "3"));
}

/// An entry whose artifact path climbs out of it (`../`) is corrupt: recomputed, and
/// nothing is read or written outside the entry and the node's folder.
#[test]
fn an_artifact_path_outside_the_entry_is_corrupt() {
    let w = World::new(1);
    let g = graph(1, 2, None);
    w.run(&g, "r1");
    let entry = w.cache().list().unwrap().into_iter().find(|e| e.meta.op == "c.add").unwrap();
    let json = entry.dir.join("entry.json");
    let text = std::fs::read_to_string(&json).unwrap();
    std::fs::write(w.dir.path().join("escaped.txt"), "3").unwrap();
    std::fs::write(&json, text.replace("\"note.txt\"", "\"../../../../../escaped.txt\"")).unwrap();
    let again = w.run(&g, "r2");
    assert_eq!(again.cache_corrupt.len(), 1, "{:?}", again.cache_corrupt);
    assert!(again.cache_corrupt[0].1.contains("is not inside the entry"), "{}", again.cache_corrupt[0].1);
    assert_eq!(uses(&again)[1], Some(CacheUse::Stored), "recomputed");
    assert_eq!(std::fs::read_to_string(w.dir.path().join("r2/nodes/add/note.txt")).unwrap(), "3");
}

#[test]
fn a_corrupted_entry_is_recomputed_never_used() {
    let w = World::new(1);
    let g = graph(4, 2, None);
    w.run(&g, "r1");
    let cache = w.cache();
    let entries = cache.list().unwrap();
    assert_eq!(entries.len(), 2);
    let add = entries.iter().find(|e| e.meta.op == "c.add").unwrap();
    // Same length, other bytes: only the checksum can tell.
    let bin = add.dir.join("out.bin");
    let mut bytes = std::fs::read(&bin).unwrap();
    bytes[0] ^= 0xff;
    std::fs::write(&bin, bytes).unwrap();

    let again = w.run(&g, "r2");
    assert_eq!(again.cache_corrupt.len(), 1, "{:?}", again.cache_corrupt);
    assert_eq!(again.cache_corrupt[0].0, "add");
    assert!(again.cache_corrupt[0].1.contains("checksum"), "{}", again.cache_corrupt[0].1);
    assert_eq!(uses(&again), vec![Some(CacheUse::Loaded), Some(CacheUse::Stored), None]);
    assert_eq!(again.nodes[2].outputs["out"], "6", "the recomputed value, not the corrupt one");
    assert_eq!(w.counts(), vec![1, 2, 2, 0, 0]);
    // The entry was rewritten whole.
    let third = w.run(&g, "r3");
    assert!(third.cache_corrupt.is_empty());
    assert_eq!(uses(&third)[1], Some(CacheUse::Loaded));

    // A garbled entry.json is a miss, and gc removes it.
    let add = cache.list().unwrap().into_iter().find(|e| e.meta.op == "c.add").unwrap();
    std::fs::write(add.dir.join("entry.json"), "{not json").unwrap();
    let fourth = w.run(&g, "r4");
    assert_eq!(uses(&fourth)[1], Some(CacheUse::Stored));
}

#[test]
fn gc_removes_by_size_and_all() {
    let w = World::new(1);
    w.run(&graph(1, 2, None), "r1");
    w.run(&graph(1, 3, None), "r2");
    let cache = w.cache();
    assert_eq!(cache.list().unwrap().len(), 3);
    let report = cache.gc(&GcPolicy { max_bytes: Some(18), ..Default::default() }).unwrap();
    assert_eq!((report.removed, report.kept), (1, 2), "8 bytes per value, 1 per note: 26 in all, one entry goes");
    // Entries of an operator no run reads any more go whatever their age and size.
    let unread = GcPolicy { unread_ops: vec!["c.add".into()], ..Default::default() };
    let report = cache.gc(&unread).unwrap();
    assert_eq!((report.removed, report.kept), (1, 1), "the newer `c.add` entry goes, `c.src` stays");
    assert!(cache.list().unwrap().iter().all(|e| e.meta.op != "c.add"));
    w.run(&graph(1, 2, None), "r3");
    let report = cache.gc(&GcPolicy { all: true, ..Default::default() }).unwrap();
    assert_eq!((report.removed, report.kept), (2, 0));
    assert!(cache.list().unwrap().is_empty());
}

#[test]
fn a_run_marks_its_hits_used_before_any_node_starts() {
    // Another run trimming the cache removes the least recently used entries first; the
    // entries a long run will load hours later must not look unused meanwhile.
    let w = World::new(1);
    let g = graph(1, 2, None);
    w.run(&g, "r1");
    let cache = w.cache();
    let old = std::time::UNIX_EPOCH + std::time::Duration::from_secs(3600);
    for e in cache.list().unwrap() {
        std::fs::File::options().append(true).open(e.dir.join("entry.json")).unwrap().set_modified(old).unwrap();
        assert_eq!(e.last_used(), old);
    }
    // A run interrupted before its first node: nothing is loaded, yet both hits are fresh.
    let plan = w.plan(&g);
    let mut opts = RunOptions::new(1, w.dir.path().join("r2"));
    opts.cache = Some(w.cache());
    opts.interrupt.store(true, std::sync::atomic::Ordering::SeqCst);
    let report = execute(&plan, &opts).unwrap();
    assert!(!report.succeeded());
    assert_eq!(w.counts(), vec![1, 1, 1, 0, 0], "no node ran");
    for e in cache.list().unwrap() {
        assert!(e.last_used() > old + std::time::Duration::from_secs(3600), "{} was not marked used", e.meta.op);
    }
}

#[test]
fn a_recomputed_node_is_keyed_never_stored_and_runs_only_when_needed() {
    let w = World::new(1);
    let g = |add: u64| {
        format!("version: 1\nseed: 3\nnodes:\n  src: {{op: c.src, params: {{value: 1}}}}\n  view: {{op: c.view, in: {{a: src.out}}}}\n  add: {{op: c.add, in: {{a: view.out}}, params: {{add: {add}}}}}\n  sink: {{op: c.sink, in: {{a: add.out}}}}\n")
    };
    let keys = w.keys(&g(2));
    assert_eq!(keys[1].len(), 64, "a recomputed node has a key, so the nodes after it have theirs");
    let first = w.run(&g(2), "r1");
    assert_eq!(uses(&first), vec![Some(CacheUse::Stored), Some(CacheUse::Recomputed), Some(CacheUse::Stored), None]);
    assert_eq!(first.nodes[3].outputs["out"], "3");
    let ops: Vec<String> = w.cache().list().unwrap().into_iter().map(|e| e.meta.op).collect();
    assert!(!ops.contains(&"c.view".to_string()), "the view was not stored: {ops:?}");
    assert_eq!(ops.len(), 2);
    // `add` is loaded: nothing that runs needs the view, so neither it nor `src` runs or loads.
    let second = w.run(&g(2), "r2");
    assert_eq!(uses(&second), vec![Some(CacheUse::Skipped), Some(CacheUse::Unneeded), Some(CacheUse::Loaded), None]);
    assert!(second.succeeded());
    assert_eq!(second.nodes[3].outputs["out"], "3");
    assert_eq!(w.counts(), vec![1, 1, 2, 0, 1]);
    // A node after it changes: the view runs again on its input, loaded from the cache.
    let third = w.run(&g(5), "r3");
    assert_eq!(uses(&third), vec![Some(CacheUse::Loaded), Some(CacheUse::Recomputed), Some(CacheUse::Stored), None]);
    assert_eq!(third.nodes[3].outputs["out"], "6");
    assert_eq!(w.counts(), vec![1, 2, 3, 0, 2]);
    assert_eq!(w.keys(&g(2))[1], keys[1], "its key is stable");
}
