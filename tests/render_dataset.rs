//! `descry render` writes valid datasets; `source.dataset` reads them back identically;
//! missing layers and corrupt files give errors naming them.

mod common;

use std::path::{Path, PathBuf};

fn all_files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    for layer in ["frames", "masks", "coords", "flow", "valid"] {
        let d = dir.join(layer);
        let mut files: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort();
        for f in files {
            out.push((f.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&f).unwrap()));
        }
    }
    out
}

#[test]
fn paper_preset_round_trips_through_source_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("paper");
    let out = common::run(&[
        "render",
        "--preset",
        "paper",
        "--frames",
        "4",
        "--size",
        "48x36",
        "--antialias",
        "1",
        "--no-progress",
        "--out",
        ds.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    for video in ["drill-office", "drill-clutter", "figure-office", "figure-clutter"] {
        let meta = std::fs::read_to_string(ds.join(video).join("meta.yaml")).unwrap();
        assert!(meta.contains("frames: 4") && meta.contains("- test"), "{meta}");
        assert_eq!(std::fs::read_dir(ds.join(video).join("flow")).unwrap().count(), 3);
    }
    assert!(ds.join("render.yaml").exists(), "the generating graph is kept");

    let copy = tmp.path().join("copy");
    let yaml = format!(
        "version: 1\nnodes:\n  read: {{op: source.dataset, params: {{dir: {}}}}}\n  write:\n    op: io.write_dataset\n    in: {{frames: read.frames, masks: read.masks, coords: read.coords, flow: read.flow, valid: read.valid}}\n    params: {{dir: {}}}\n",
        ds.join("figure-clutter").display(),
        copy.display()
    );
    let out = common::run_graph(tmp.path(), "copy.yaml", &yaml, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    assert_eq!(all_files(&ds.join("figure-clutter")), all_files(&copy), "read back identically");
    let a = std::fs::read_to_string(ds.join("figure-clutter/meta.yaml")).unwrap();
    let b = std::fs::read_to_string(copy.join("meta.yaml")).unwrap();
    assert_eq!(a, b);
    assert!(a.contains("camera:") && a.contains("fx:"), "{a}");
}

#[test]
fn missing_layers_and_corrupt_files_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let frames_only = tmp.path().join("frames-only");
    let yaml = format!(
        "version: 1\nnodes:\n  video: {{op: source.render, params: {{size: [32, 24], frames: 3}}}}\n  write: {{op: io.write_dataset, in: {{frames: video.frames}}, params: {{dir: {}}}}}\n",
        frames_only.display()
    );
    assert_eq!(common::run_graph(tmp.path(), "make.yaml", &yaml, &[]).status.code(), Some(0));
    let needs_flow = format!(
        "version: 1\nnodes:\n  read: {{op: source.dataset, params: {{dir: {}}}}}\n  write: {{op: io.write_dataset, in: {{frames: read.frames, flow: read.flow}}, params: {{dir: {}}}}}\n",
        frames_only.display(),
        tmp.path().join("never").display()
    );
    let out = common::run_graph(tmp.path(), "needs.yaml", &needs_flow, &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("has no `flow` layer, which node `read` needs for its output `flow`"), "{text}");

    let full = tmp.path().join("full");
    let out =
        common::run(&["render", "--frames", "3", "--size", "32x24", "--no-progress", "--out", full.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let flo = full.join("drill-office/flow/000001.flo");
    let bytes = std::fs::read(&flo).unwrap();
    std::fs::write(&flo, &bytes[..bytes.len() / 2]).unwrap();
    let read_flow = format!(
        "version: 1\nnodes:\n  read: {{op: source.dataset, params: {{dir: {}}}}}\n  write: {{op: io.write_dataset, in: {{frames: read.frames, flow: read.flow}}, params: {{dir: {}}}}}\n",
        full.join("drill-office").display(),
        tmp.path().join("never2").display()
    );
    let out = common::run_graph(tmp.path(), "corrupt.yaml", &read_flow, &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("flow/000001.flo") && text.contains("data bytes"), "{text}");

    let out =
        common::run(&["render", "--frames", "3", "--size", "32x24", "--no-progress", "--out", full.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(common::text(&out).contains("already holds a dataset; pass --overwrite"));
}

#[test]
fn render_graph_runs_with_truth_matches() {
    let tmp = tempfile::tempdir().unwrap();
    let out = common::run(&[
        "run",
        "graphs/render.yaml",
        "--no-progress",
        "--set",
        "video.params.size=[64,48]",
        "--set",
        "video.params.frames=6",
        "--out",
        tmp.path().join("run").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let record = common::read_json(&tmp.path().join("run/run.json"));
    let truth = common::node(&record, "truth");
    let summary = truth["outputs"]["matches"].as_str().unwrap();
    assert!(summary.starts_with("10 pairs, "), "{summary}");
    assert!(tmp.path().join("run/nodes/dataset/meta.yaml").exists());
}

/// A writer pointed at a folder that already holds files refuses unless `overwrite: true`;
/// with it, `io.write_dataset` leaves none of the earlier dataset's files behind.
#[test]
fn writing_over_an_existing_dataset_needs_overwrite_and_leaves_no_old_files() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("ds");
    let graph = |frames: u32, overwrite: bool| {
        format!(
            "version: 1\nnodes:\n  video: {{op: source.render, params: {{size: [32, 24], frames: {frames}}}}}\n  write: {{op: io.write_dataset, in: {{frames: video.frames, masks: video.masks}}, params: {{dir: {}, overwrite: {overwrite}}}}}\n",
            ds.display()
        )
    };
    assert_eq!(common::run_graph(tmp.path(), "a.yaml", &graph(5, false), &[]).status.code(), Some(0));
    let before = std::fs::read(ds.join("frames/000004.png")).unwrap();
    let out = common::run_graph(tmp.path(), "b.yaml", &graph(3, false), &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("already holds files") && text.contains("overwrite: true"), "{text}");
    assert_eq!(std::fs::read(ds.join("frames/000004.png")).unwrap(), before, "nothing was written");
    let out = common::run_graph(tmp.path(), "c.yaml", &graph(3, true), &[]);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    assert_eq!(std::fs::read_dir(ds.join("frames")).unwrap().count(), 3, "the old frames 3 and 4 are gone");
    assert_eq!(std::fs::read_dir(ds.join("masks")).unwrap().count(), 3);
}

/// Dataset files that are not regular files (a FIFO, a link to `/dev/zero`) are refused by
/// name when the dataset is opened, never read (they would block or never end).
#[test]
fn special_files_in_a_dataset_are_refused_not_read() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("ds");
    let make = format!(
        "version: 1\nnodes:\n  video: {{op: source.render, params: {{size: [32, 24], frames: 3}}}}\n  write: {{op: io.write_dataset, in: {{frames: video.frames, masks: video.masks}}, params: {{dir: {}}}}}\n",
        ds.display()
    );
    assert_eq!(common::run_graph(tmp.path(), "make.yaml", &make, &[]).status.code(), Some(0));
    let read = format!(
        "version: 1\nnodes:\n  read: {{op: source.dataset, params: {{dir: {}}}}}\n  flow: {{op: flow.farneback, in: {{frames: read.frames}}}}\n",
        ds.display()
    );
    let frame = ds.join("frames/000001.png");
    std::fs::remove_file(&frame).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &frame).unwrap();
    let out = common::run_graph(tmp.path(), "read.yaml", &read, &[]);
    let text = common::text(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("000001.png` is a device, not a regular file"), "{text}");
    std::fs::remove_file(&frame).unwrap();
    assert!(std::process::Command::new("mkfifo").arg(&frame).status().unwrap().success());
    let cached = common::descry_cached(&tmp.path().join("cache"))
        .args(["run", tmp.path().join("read.yaml").to_str().unwrap(), "--no-progress", "--overwrite"])
        .args(["--out", tmp.path().join("r2").to_str().unwrap()])
        .output()
        .unwrap();
    let text = common::text(&cached);
    assert_eq!(cached.status.code(), Some(1), "{text}");
    assert!(text.contains("000001.png` is a FIFO (named pipe), not a regular file"), "{text}");
}
