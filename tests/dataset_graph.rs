//! `graphs/dataset.yaml` on two rendered dataset folders (format v1): it trains on one
//! folder's train split and writes the paper's tables with the on-object figures, against
//! dense SIFT, for both folders; a folder that is not a dataset is named at validation.

mod common;

#[test]
fn the_dataset_graph_trains_on_one_folder_and_tests_on_both() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    common::render_paper(&data, "8", "64x48");
    let run = tmp.path().join("run");
    let (train, other) = (data.join("figure-office"), data.join("figure-clutter"));
    let sets = [
        format!("vars.train={}", train.display()),
        format!("vars.other={}", other.display()),
        "vars.object=figure".to_string(),
        "vars.epochs=1".to_string(),
        "vars.encoder=resnet18".to_string(),
        "vars.pairs=2".to_string(),
        "vars.queries=40".to_string(),
    ];
    let mut args = vec!["run", "graphs/dataset.yaml", "--no-progress", "--out", run.to_str().unwrap()];
    for s in &sets {
        args.extend(["--set", s.as_str()]);
    }
    let out = common::run(&args);
    assert_eq!(out.status.code(), Some(0), "{}", common::text(&out));
    let md = std::fs::read_to_string(run.join("results.md")).unwrap();
    assert!(md.contains("## Test 1") && md.contains("## Test 2"), "{md}");
    assert!(md.contains("Where the best match lands"), "{md}");
    for method in ["| ours | figure |", "| SIFT | figure |"] {
        assert!(md.contains(method), "{method}: {md}");
    }
    assert!(md.contains(" px · "), "median error and PCK in the cells: {md}");
    assert!(run.join("nodes/figure/figure.png").exists());
    let record = common::read_json(&run.join("run.json"));
    let summary = common::node(&record, "e2_ours_diff_xx")["outputs"]["eval"].as_str().unwrap().to_string();
    assert!(summary.contains("PCK@3/5/10"), "{summary}");

    // A missing folder is named at its param's location by validate; a folder that is no
    // dataset fails its node, naming the missing meta.yaml.
    let out = common::run(&["validate", "graphs/dataset.yaml", "--set", "vars.train=nowhere", "--set", &sets[1]]);
    assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
    assert!(common::text(&out).contains("does not exist (node `data`, source.dataset)"), "{}", common::text(&out));
    let not_data = tmp.path().join("empty");
    std::fs::create_dir(&not_data).unwrap();
    let set = format!("vars.other={}", not_data.display());
    let out = common::run(&[
        "run",
        "graphs/dataset.yaml",
        "--no-progress",
        "--out",
        tmp.path().join("bad").to_str().unwrap(),
        "--set",
        &sets[0],
        "--set",
        &set,
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", common::text(&out));
    assert!(common::text(&out).contains("meta.yaml"), "{}", common::text(&out));
}
