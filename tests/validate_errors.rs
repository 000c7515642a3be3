//! `descry validate` on every bad graph in tests/graphs/bad: each file states, in
//! `# expect-error: LINE:COL message` and `# expect-help: text` comments, what descry
//! must print; the exit code must be 2 and nothing may panic.

mod common;

use std::path::Path;

fn expectations(text: &str) -> (Vec<(String, String)>, Vec<String>) {
    let mut errors = Vec::new();
    let mut helps = Vec::new();
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# expect-error: ") {
            let (loc, msg) = rest.split_once(' ').expect("expect-error: LINE:COL message");
            errors.push((loc.to_string(), msg.to_string()));
        } else if let Some(rest) = line.strip_prefix("# expect-help: ") {
            helps.push(rest.to_string());
        }
    }
    (errors, helps)
}

#[test]
fn every_bad_graph_reports_its_locations_and_exits_2() {
    let dir = common::repo().join("tests/graphs/bad");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    files.sort();
    assert!(files.len() >= 15, "at least 15 bad graphs, found {}", files.len());
    let mut failures = Vec::new();
    for path in &files {
        let rel = path.strip_prefix(common::repo()).unwrap();
        let text = std::fs::read_to_string(path).unwrap();
        let (errors, helps) = expectations(&text);
        assert!(!errors.is_empty(), "{} states no expected error", rel.display());
        let out = common::run(&["validate", rel.to_str().unwrap()]);
        let printed = common::text(&out);
        if out.status.code() != Some(2) {
            failures.push(format!("{}: exit code {:?}\n{printed}", rel.display(), out.status.code()));
        }
        if printed.contains("panicked") {
            failures.push(format!("{}: panicked\n{printed}", rel.display()));
        }
        for (loc, msg) in &errors {
            let want = format!("{}:{loc}: error: {msg}", rel.display());
            if !printed.contains(&want) {
                failures.push(format!("{}: expected `{want}` in\n{printed}", rel.display()));
            }
        }
        for help in &helps {
            if !printed.contains(&format!("= help: {help}")) {
                failures.push(format!("{}: expected help `{help}` in\n{printed}", rel.display()));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n---\n"));
}

#[test]
fn missing_graph_file_is_a_clear_error() {
    let out = common::run(&["validate", "tests/graphs/does-not-exist.yaml"]);
    assert_eq!(out.status.code(), Some(2));
    let text = common::text(&out);
    assert!(text.contains("tests/graphs/does-not-exist.yaml: error: cannot read the graph file: `tests/graphs/does-not-exist.yaml` does not exist"), "{text}");
}

#[test]
fn bad_overrides_point_at_the_argument() {
    let out = common::run(&[
        "validate",
        "graphs/quickstart.yaml",
        "--set",
        "smal.params.size=[8,6]",
        "--set",
        "small.params.filter=bicubic",
        "--set",
        "novalue",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let text = common::text(&out);
    assert!(
        text.contains("--set smal.params.size=[8,6]: error: `smal` is neither a node id nor a top-level key"),
        "{text}"
    );
    assert!(text.contains("= help: did you mean `small`?"), "{text}");
    assert!(text.contains("--set small.params.filter=bicubic: error: bad param: unknown variant `bicubic`"), "{text}");
    assert!(text.contains("--set novalue: error: an override must look like KEY=VALUE"), "{text}");
}

#[test]
fn good_graph_validates_with_warnings_only() {
    let out = common::run(&["validate", "graphs/quickstart.yaml"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("ok — graph `quickstart`, 5 nodes, 4 wires"), "{text}");
    assert!(Path::new(&common::repo().join("graphs/quickstart.yaml")).exists());
}

#[test]
fn every_shipped_graph_validates() {
    let dir = common::repo().join("graphs");
    // graphs/dataset.yaml reads dataset folders a user renders or brings (docs/dataset.md):
    // validate it against tiny rendered ones.
    let data = tempfile::tempdir().unwrap();
    common::render_paper(data.path(), "4", "32x24");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "yaml") {
            let rel = path.strip_prefix(common::repo()).unwrap();
            let text = std::fs::read_to_string(&path).unwrap();
            let mut args = vec!["validate".to_string(), rel.to_str().unwrap().to_string()];
            // Graphs of the example native plugins name the release build; validate them
            // against a test build of the same plugin instead.
            if let Some(line) = text.lines().find(|l| l.starts_with("plugins: [../target/release/lib")) {
                let lib = line.trim_start_matches("plugins: [../target/release/lib").split('.').next().unwrap();
                let built = common::plugins::build(&lib.replace('_', "-"), "", lib);
                args.push("--set".into());
                args.push(format!("plugins=[{}]", built.display()));
            }
            // A fresh machine has loaded no plugin yet: validation knows a plugin only from a
            // load (tests/plugins.rs checks that it runs no plugin code without this flag).
            if text.lines().any(|l| l.starts_with("plugins:")) {
                args.push("--load-plugins".into());
            }
            // graphs/video.yaml reads the user's clip and a fetched segmenter: validate it on
            // an empty file in place of the clip, with a segmenter that needs no model.
            if path.file_name().is_some_and(|f| f == "video.yaml") {
                let clip = data.path().join("clip.mp4");
                std::fs::write(&clip, b"").unwrap();
                for set in [
                    format!("vars.video={}", clip.display()),
                    "segment.op=segment.motion".to_string(),
                    "segment.in={frames: video.frames}".to_string(),
                    "segment.params={}".to_string(),
                ] {
                    args.push("--set".into());
                    args.push(set);
                }
            }
            if path.file_name().is_some_and(|f| f == "dataset.yaml") {
                for (var, folder) in [("train", "drill-office"), ("other", "drill-clutter")] {
                    args.push("--set".into());
                    args.push(format!("vars.{var}={}", data.path().join(folder).display()));
                }
            }
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let out = common::run(&args);
            assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
            n += 1;
        }
    }
    assert!(n >= 3, "graphs/ holds {n} graphs");
}

/// A graph "file" that is a device, a folder or a FIFO is refused at once, never read.
#[test]
fn a_graph_file_that_is_not_a_regular_file_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let fifo = tmp.path().join("g.yaml");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    for (path, want) in [
        ("/dev/zero".to_string(), "`/dev/zero` is a device, not a regular file"),
        (tmp.path().display().to_string(), "is a folder, not a regular file"),
        (fifo.display().to_string(), "is a FIFO (named pipe), not a regular file"),
    ] {
        let out = common::run(&["validate", &path]);
        let text = common::text(&out);
        assert_eq!(out.status.code(), Some(2), "{path}: {text}");
        assert!(text.contains(want), "{path}: {text}");
    }
}

/// `--set vars.x=…` for a variable the graph does not have is an error, not a silent no-op.
#[test]
fn a_set_of_an_unknown_variable_is_refused() {
    let out = common::run(&["validate", "graphs/train.yaml", "--set", "vars.sise=[8,6]"]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(2), "{text}");
    assert!(text.contains("--set vars.sise=[8,6]: error: `vars.sise` is not a variable of this graph"), "{text}");
    assert!(text.contains("did you mean `size`?"), "{text}");
}

/// A `--set name=…` that is a path is refused like one in the file: the default run
/// directory stays under `runs/`.
#[test]
fn a_graph_name_that_is_a_path_is_refused_from_the_command_line_too() {
    for name in ["../..", "/tmp/x", "a/b"] {
        let set = format!("name={name}");
        let out = common::run(&["validate", "graphs/quickstart.yaml", "--set", &set]);
        let text = common::text(&out);
        assert_eq!(out.status.code(), Some(2), "{text}");
        assert!(text.contains(&format!("--set {set}: error: the graph name")), "{text}");
    }
}

/// A run directory that cannot be made says why once, without suggesting `--overwrite`.
#[test]
fn a_run_directory_that_cannot_be_made_says_why_once() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let out = common::run(&["run", "graphs/quickstart.yaml", "--out", file.join("run").to_str().unwrap()]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("cannot prepare the run directory: cannot create"), "{text}");
    assert_eq!(text.matches("Not a directory").count(), 1, "{text}");
    assert!(!text.contains("--overwrite"), "{text}");
}
