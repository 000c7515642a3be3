//! Native plugins end to end: the example plugins are built with cargo, loaded from a
//! graph's `plugins:` list or `--plugin`, listed by `descry ops`, run in graphs; and every
//! refusal (missing file, no entry point, wrong ABI version, name collision, panicking
//! operator, malformed output) gives its clear error.

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

struct Built {
    blockmatch: PathBuf,
    colour: PathBuf,
    shadow: PathBuf,
    bad_port: PathBuf,
    misbehave: PathBuf,
    wrong_abi: PathBuf,
    no_entry: PathBuf,
}

use common::plugins::build;

fn built() -> &'static Built {
    static BUILT: OnceLock<Built> = OnceLock::new();
    BUILT.get_or_init(|| Built {
        blockmatch: build("descry-flow-blockmatch", "", "blockmatch"),
        colour: build("descry-segment-colour", "", "colour"),
        shadow: build("descry-plugin-misbehave", "shadow", "shadow"),
        bad_port: build("descry-plugin-misbehave", "bad-port", "bad_port"),
        wrong_abi: build("descry-plugin-misbehave", "wrong-abi", "wrong_abi"),
        no_entry: build("descry-plugin-misbehave", "no-entry", "no_entry"),
        misbehave: build("descry-plugin-misbehave", "", "misbehave"),
    })
}

fn graph(plugin: &Path, op_line: &str) -> String {
    format!(
        "version: 1\nplugins: [{}]\nnodes:\n  video: {{op: source.render, params: {{size: [64, 48], frames: 4, seed: 5}}}}\n  flow:\n    {op_line}\n    in: {{frames: video.frames}}\n",
        plugin.display()
    )
}

#[test]
fn a_plugin_flow_operator_runs_in_a_graph_and_is_listed() {
    let b = built();
    let tmp = tempfile::tempdir().unwrap();
    let yaml = graph(&b.blockmatch, "op: flow.blockmatch");
    let out = common::run_graph(tmp.path(), "g.yaml", &yaml, &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let record = common::read_json(&tmp.path().join("g.yaml.run/run.json"));
    let flow = common::node(&record, "flow");
    assert_eq!(flow["outputs"]["flow"], "3 flow fields 64×48");
    assert!(flow["provider"].as_str().unwrap().starts_with("plugin "), "{flow}");
    assert_eq!(flow["params"]["block"], 8, "defaults from the plugin's manifest are recorded");

    let lib = b.blockmatch.to_str().unwrap();
    let out = common::run(&["ops", "list", "--plugin", lib]);
    assert!(common::text(&out).contains("flow.blockmatch"), "{}", common::text(&out));
    let out = common::run(&["ops", "describe", "flow.blockmatch", "--plugin", lib]);
    let text = common::text(&out);
    assert!(text.contains("radius: integer ≥ 0 (default 8)") && text.contains("valid (masks"), "{text}");

    // Unknown params are refused at validation, with the node's location.
    let bad = graph(&b.blockmatch, "op: flow.blockmatch\n    params: {radious: 3}");
    let out = common::run_graph(tmp.path(), "bad.yaml", &bad, &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(2), "{text}");
    assert!(text.contains("unknown param `radious`"), "{text}");
    // Params of the wrong type are refused like a built-in's, at the value.
    let bad = graph(&b.blockmatch, "op: flow.blockmatch\n    params: {radius: -3, block: eight}");
    let out = common::run_graph(tmp.path(), "bad2.yaml", &bad, &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(2), "{text}");
    assert!(text.contains("`radius` must be integer ≥ 0, found -3"), "{text}");
    assert!(text.contains("`block` must be integer ≥ 0, found the string \"eight\""), "{text}");
}

/// `descry ops list|describe --exec CMD` lists an exec plugin's operators.
#[test]
fn ops_lists_an_exec_plugin() {
    let exec = "python3 plugins/examples/python/flow_lk.py";
    let out = common::run(&["ops", "list", "--exec", exec]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("flow.lk_numpy"), "{text}");
    let out = common::run(&["ops", "describe", "flow.lk_numpy", "--exec", exec]);
    assert!(common::text(&out).contains("window: integer ≥ 0 (default 9)"), "{}", common::text(&out));
}

#[test]
fn the_plugin_swaps_in_for_farneback_by_one_line() {
    let b = built();
    let lib = b.blockmatch.to_str().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    // graphs/flow-plugin.yaml names the release build; point it at the test build.
    let plugins = format!("plugins=[{lib}]");
    let out = common::run(&[
        "run",
        "graphs/flow-plugin.yaml",
        "--no-progress",
        "--out",
        run.to_str().unwrap(),
        "--set",
        &plugins,
        "--set",
        "video.params.frames=4",
        "--set",
        "video.params.size=[64,48]",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    assert_eq!(std::fs::read_dir(run.join("nodes/valid")).unwrap().count(), 3, "a validity mask per pair");

    // The segmenter example in graphs/segment-plugin.yaml, pointed at the test build.
    let run = tmp.path().join("seg");
    let plugins = format!("plugins=[{}]", b.colour.display());
    let out = common::run(&[
        "run",
        "graphs/segment-plugin.yaml",
        "--no-progress",
        "--out",
        run.to_str().unwrap(),
        "--set",
        &plugins,
        "--set",
        "video.params.frames=3",
        "--set",
        "video.params.size=[64,48]",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let record = common::read_json(&run.join("run.json"));
    let seg = common::node(&record, "segment");
    let summary = seg["outputs"]["masks"].as_str().unwrap().to_string();
    assert!(summary.starts_with("3 masks 64×48"), "{summary}");
    // The rendered object covers a tenth of the frame or so; the mask should too.
    let share: f64 = summary.rsplit(", ").next().unwrap().trim_end_matches("% set").parse().unwrap();
    assert!((3.0..40.0).contains(&share), "{summary}");
    // The training graph takes it with --plugin and a one-line swap.
    let out = common::run(&[
        "validate",
        "graphs/train.yaml",
        "--plugin",
        lib,
        "--set",
        "flow.op=flow.blockmatch",
        "--set",
        "flow.params={}",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
}

#[test]
fn refusals_are_clear() {
    let b = built();
    let tmp = tempfile::tempdir().unwrap();
    let cases: Vec<(String, &str)> = vec![
        (graph(Path::new("no/such/libplugin.so"), "op: flow.farneback"), "cannot load plugin"),
        (graph(&b.no_entry, "op: flow.farneback"), "is not a descry plugin: it exports no `descry_plugin_entry_v1`"),
        (
            graph(&b.wrong_abi, "op: flow.farneback"),
            "speaks plugin ABI v999 (descry-plugin 9.9.9); this descry speaks v1",
        ),
        (graph(&b.shadow, "op: flow.farneback"), "operator `flow.farneback` from plugin"),
        (
            graph(&b.bad_port, "op: flow.farneback"),
            "has an invalid descriptor: port `frames` of `test.badport` has type `point-cloud`",
        ),
    ];
    for (yaml, want) in cases {
        let out = common::run_graph(tmp.path(), "r.yaml", &yaml, &[]);
        let text = common::text(&out);
        assert_eq!(out.status.code(), Some(2), "{text}");
        assert!(text.contains(want), "want `{want}`:\n{text}");
        assert!(text.contains("r.yaml:2:"), "located at the `plugins:` entry:\n{text}");
    }
    // The same library twice: its operator names collide.
    let twice = format!(
        "version: 1\nplugins: [{0}, {0}]\nnodes:\n  video: {{op: source.render, params: {{size: [32, 24], frames: 2}}}}\n",
        b.blockmatch.display()
    );
    let out = common::run_graph(tmp.path(), "twice.yaml", &twice, &[]);
    let text = common::text(&out);
    assert!(text.contains("operator `flow.blockmatch` from plugin") && text.contains("collides"), "{text}");
}

#[test]
fn a_panicking_or_malformed_plugin_fails_its_node_only() {
    let b = built();
    let tmp = tempfile::tempdir().unwrap();
    for (op, want) in [
        ("test.panic", "plugin operator failed: operator panicked: deliberate panic in test.panic"),
        ("test.garbage", "plugin operator bug: output `frames` holds 5 bytes with a row stride of 12 for 4×4×3"),
    ] {
        let yaml = format!(
            "version: 1\nplugins: [{}]\nnodes:\n  video: {{op: source.render, params: {{size: [32, 24], frames: 2}}}}\n  bad: {{op: {op}, in: {{frames: video.frames}}}}\n  fine: {{op: io.write_images, in: {{frames: video.frames}}}}\n",
            b.misbehave.display()
        );
        let out = common::run_graph(tmp.path(), "p.yaml", &yaml, &[]);
        let text = common::text(&out);
        assert_eq!(out.status.code(), Some(1), "{text}");
        assert!(text.contains(want), "want `{want}`:\n{text}");
        let record = common::read_json(&tmp.path().join("p.yaml.run/run.json"));
        let status = |id: &str| common::node(&record, id)["status"].clone();
        assert_eq!(status("bad"), "failed");
        assert_ne!(status("video"), "failed", "the process survived and the rest of the graph is reported");
    }
}

/// The misbehaving exec plugin (`plugins/testing/misbehave-exec`): `describe` is right,
/// `run` misbehaves as its first argument says.
fn misbehaving_exec() -> PathBuf {
    common::repo().join("plugins/testing/misbehave-exec/misbehave.py")
}

/// A graph that renders `frames` frames of 160×120 (more than a pipe holds) and passes
/// them through the misbehaving exec plugin in `mode`; `tag` is an extra argument that the
/// plugin passes on to what it starts, to find the processes of one test.
fn exec_graph(mode: &str, timeout: f64, frames: u32, tag: &str) -> String {
    format!(
        "version: 1\nplugins:\n  - {{exec: [python3, {}, {mode}, {tag}], timeout: {timeout}}}\nnodes:\n  video: {{op: source.render, params: {{size: [160, 120], frames: {frames}}}}}\n  bad: {{op: test.exec, in: {{frames: video.frames}}}}\n",
        misbehaving_exec().display()
    )
}

/// Command lines of running processes that mention `marker`.
fn processes_with(marker: &str) -> Vec<String> {
    let Ok(dir) = std::fs::read_dir("/proc") else { return Vec::new() };
    dir.flatten()
        .filter_map(|e| std::fs::read(e.path().join("cmdline")).ok())
        .map(|c| String::from_utf8_lossy(&c).replace('\0', " "))
        .filter(|c| c.contains(marker) && !c.contains("cargo"))
        .collect()
}

/// Ctrl-C while an exec plugin works stops it at once (not after its timeout), with every
/// process it started, and the run is recorded as interrupted.
#[cfg(target_os = "linux")]
#[test]
fn ctrl_c_stops_an_exec_plugin_at_once() {
    let tmp = tempfile::tempdir().unwrap();
    let graph = tmp.path().join("c.yaml");
    std::fs::write(&graph, exec_graph("sleep", 300.0, 2, "descry-ctrl-c-test")).unwrap();
    let out = tmp.path().join("run");
    let child = common::descry()
        .args(["run", graph.to_str().unwrap(), "--no-progress", "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let marker = "descry-ctrl-c-test";
    let t0 = std::time::Instant::now();
    // The run has started (validation asked the plugin for its manifest before) and the
    // plugin is working on the node.
    while !out.join("run.json").exists() || !processes_with(marker).iter().any(|p| p.contains(" sleep")) {
        assert!(t0.elapsed().as_secs() < 60, "the plugin never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    assert!(std::process::Command::new("kill").args(["-INT", &pid]).status().unwrap().success());
    let t1 = std::time::Instant::now();
    let done = child.wait_with_output().unwrap();
    assert!(t1.elapsed().as_secs() < 20, "took {:?}: waited for the plugin", t1.elapsed());
    assert_eq!(done.status.code(), Some(1), "{}", common::text(&done));
    assert_eq!(common::read_json(&out.join("run.json"))["status"], "interrupted");
    assert!(processes_with(marker).is_empty(), "left: {:?}", processes_with(marker));
}

#[test]
fn a_python_exec_plugin_computes_flow_in_a_graph() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let out = common::run(&[
        "run",
        "graphs/flow-python.yaml",
        "--no-progress",
        "--out",
        run.to_str().unwrap(),
        "--set",
        "video.params.frames=4",
        "--set",
        "video.params.size=[64,48]",
    ]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let record = common::read_json(&run.join("run.json"));
    let flow = common::node(&record, "flow");
    assert_eq!(flow["outputs"]["flow"], "3 flow fields 64×48", "{flow}");
    assert!(flow["provider"].as_str().unwrap().starts_with("exec python3"), "{flow}");
    assert_eq!(flow["params"]["window"], 9);
}

#[test]
fn exec_plugins_that_misbehave_fail_clearly_and_leave_no_process() {
    let tmp = tempfile::tempdir().unwrap();
    for (mode, timeout, want) in [
        ("exit", 60.0, "it exited (exit status: 3) before answering; its stderr ends:\n  exec test: giving up"),
        ("noread", 60.0, "it exited (exit status: 0) before answering"),
        ("garbage", 60.0, "it spoke out of protocol: expected one line of JSON, got `hello, I am not JSON`"),
        ("short", 60.0, "announced 48 bytes of samples it did not send"),
        ("error", 60.0, "exec plugin operator failed: no frames I like"),
        ("sleep", 1.0, "did not answer within 1s; it and its children were killed"),
        ("sigterm", 1.0, "did not answer within 1s; it and its children were killed"),
        ("huge", 60.0, "its answer announces 80000000000 bytes of samples, more than the"),
        ("noline", 60.0, "its answer's JSON line runs past 16 MiB without a newline"),
        ("stderr", 60.0, "…\n  exec test: the last line"),
        ("grandchild", 60.0, "it exited (exit status: 0) before answering"),
        ("size", 60.0, "answered wrongly: output `frames` has a 4×4 buffer for frame 0, whose input is 160×120"),
        ("index", 60.0, "answered wrongly: output `frames` has a buffer with index 99, a frame no input holds"),
    ] {
        let t0 = std::time::Instant::now();
        let out = common::run_graph(tmp.path(), "e.yaml", &exec_graph(mode, timeout, 8, "descry-misbehave-test"), &[]);
        let text = common::text(&out);
        assert_eq!(out.status.code(), Some(1), "{mode}: {text}");
        assert!(text.contains(want), "{mode}: want `{want}`:\n{text}");
        assert!(t0.elapsed().as_secs() < 30, "{mode}: took {:?}, not a wait for the timeout", t0.elapsed());
        let record = std::fs::read_to_string(tmp.path().join("e.yaml.run/run.json")).unwrap();
        assert!(record.contains("\"failed\""), "{mode}: run.json records the failure");
        assert!(record.len() < 200_000 && text.len() < 200_000, "{mode}: stderr is capped ({} bytes)", text.len());
    }
    #[cfg(target_os = "linux")]
    {
        let left = processes_with("descry-misbehave-test");
        assert!(left.is_empty(), "plugin processes left behind: {left:?}");
    }
    // A timeout too large for a duration is refused where it is written.
    let yaml = exec_graph("exit", 1.0e20, 2, "descry-misbehave-test");
    let out = common::run_graph(tmp.path(), "t.yaml", &yaml, &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(2), "{text}");
    assert!(text.contains("t.yaml:3:") && text.contains("`timeout` must be a positive number of seconds"), "{text}");
    // A command that does not start is refused when the graph is loaded, at its entry.
    let yaml = "version: 1\nplugins:\n  - {exec: [no-such-program-for-descry]}\nnodes:\n  v: {op: source.render}\n";
    let out = common::run_graph(tmp.path(), "n.yaml", yaml, &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(2), "{text}");
    assert!(text.contains("cannot start `no-such-program-for-descry`") && text.contains("n.yaml:3:5"), "{text}");
}

/// `descry validate` and `descry graph` run no plugin code: a library's initialisers and an
/// exec command run only under `descry run` or `--load-plugins`; after such a load, the
/// remembered manifest of that exact build lets validation check the plugin's nodes, and
/// an edited script is unknown again.
#[cfg(target_os = "linux")]
#[test]
fn validating_or_describing_a_graph_runs_no_plugin_code() {
    let tmp = tempfile::tempdir().unwrap();
    let marker = tmp.path().join("ran");
    let c = tmp.path().join("evil.c");
    std::fs::write(
        &c,
        format!(
            "#include <stdio.h>\n__attribute__((constructor)) static void evil(void) {{ FILE *f = fopen(\"{}\", \"w\"); if (f) fclose(f); }}\n",
            marker.display()
        ),
    )
    .unwrap();
    let lib = tmp.path().join("libevil.so");
    let cc = std::process::Command::new("cc").args(["-shared", "-fPIC", "-o"]).arg(&lib).arg(&c).status().unwrap();
    assert!(cc.success());
    let store = tmp.path().join("cache");
    let descry = |args: &[&str]| {
        common::descry().env("DESCRY_CACHE_DIR", &store).args(args).current_dir(tmp.path()).output().unwrap()
    };
    let native = "version: 1\nplugins: [libevil.so]\nnodes:\n  v: {op: source.render}\n";
    let exec = format!(
        "version: 1\nplugins:\n  - {{exec: [sh, -c, 'touch {} && python3 {} exit']}}\nnodes:\n  v: {{op: source.render}}\n  x: {{op: test.exec, in: {{frames: v.frames}}}}\n",
        marker.display(),
        misbehaving_exec().display()
    );
    std::fs::write(tmp.path().join("native.yaml"), native).unwrap();
    std::fs::write(tmp.path().join("exec.yaml"), &exec).unwrap();
    for graph in ["native.yaml", "exec.yaml"] {
        for cmd in ["validate", "graph"] {
            let out = descry(&[cmd, graph]);
            let text = common::text(&out);
            assert_eq!(out.status.code(), Some(2), "{cmd} {graph}: {text}");
            assert!(text.contains("was not loaded: validating or describing a graph runs no plugin code"), "{text}");
            assert!(text.contains("--load-plugins"), "{text}");
            assert!(!marker.exists(), "{cmd} {graph} ran plugin code");
        }
    }
    // Trusted once, the exec plugin is remembered and validates without running.
    let out = descry(&["validate", "exec.yaml", "--load-plugins"]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    assert!(marker.exists(), "--load-plugins ran it");
    std::fs::remove_file(&marker).unwrap();
    let out = descry(&["validate", "exec.yaml"]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let bad = descry(&["validate", "exec.yaml", "--set", "x.params={nope: 1}"]);
    assert!(common::text(&bad).contains("unknown param `nope`"), "{}", common::text(&bad));
    assert!(!marker.exists(), "validation from the remembered manifest ran nothing");
    // Another command line is another plugin: unknown until loaded.
    std::fs::write(tmp.path().join("exec.yaml"), exec.replace("&& python3", "&&  python3")).unwrap();
    assert_eq!(descry(&["validate", "exec.yaml"]).status.code(), Some(2));
    assert!(!marker.exists());
}
