//! `cargo xtask bench alloc|load|join` on tiny inputs: the figures they print are there and
//! well-formed (their values are measurements, so only their shape and sign are checked).

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs the xtask binary with `args` from the repository root.
fn run(args: &[&str]) -> Output {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    Command::new(env!("CARGO_BIN_EXE_xtask")).args(args).current_dir(root).output().expect("xtask starts")
}

/// stdout + stderr as text.
fn text(out: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

/// The `descry` binary `cargo test --workspace` builds beside this one.
fn descry() -> PathBuf {
    let exe =
        PathBuf::from(env!("CARGO_BIN_EXE_xtask")).with_file_name(format!("descry{}", std::env::consts::EXE_SUFFIX));
    assert!(exe.is_file(), "`{}` is missing: run `cargo build` (or `cargo test --workspace`) first", exe.display());
    exe
}

/// Runs `xtask bench ARGS…`; its stdout and the lines of its rounds table (those starting
/// with a round number), after success.
fn rounds(args: &[&str]) -> (String, Vec<String>) {
    let out = run(args);
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let rows = stdout
        .lines()
        .filter(|l| l.split_whitespace().next().is_some_and(|w| w.parse::<usize>().is_ok()))
        .map(str::to_string)
        .collect();
    (stdout, rows)
}

#[test]
fn alloc_runs_both_settings_in_every_round() {
    let descry = descry();
    let args = ["bench", "alloc", "--descry", descry.to_str().unwrap(), "--encoder", "resnet18", "--steps", "1"];
    let out = run(&[&args[..], &["--warmup", "0", "--size", "64x48", "--rounds", "2"]].concat());
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<Vec<&str>> = stdout
        .lines()
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .filter(|w| w.len() == 9 && w[0].parse::<usize>().is_ok())
        .collect();
    let settings: Vec<(&str, &str)> = rows.iter().map(|w| (w[0], w[1])).collect();
    // Round 1 runs glibc's defaults first, round 2 the heap-retaining setting first.
    assert_eq!(settings, [("1", "default"), ("1", "retain"), ("2", "retain"), ("2", "default")], "{stdout}");
    for w in &rows {
        let ms: f64 = w[2].parse().unwrap();
        let faults: i64 = w[6].parse().unwrap();
        assert!(ms > 0.0 && faults > 0, "{stdout}");
    }
    let ratios = stdout.lines().find(|l| l.contains("retain / default per round")).expect("the ratio line");
    assert!(ratios.contains("geometric mean"), "{stdout}");
}

#[test]
fn load_times_both_ways_in_every_round() {
    let (stdout, rows) = rounds(&["bench", "load", "--frames", "2", "--size", "32x24", "--dim", "4", "--rounds", "2"]);
    assert_eq!(rows.len(), 4, "{stdout}");
    // Round 1 decodes from the file first, round 2 reads the whole file first.
    assert!(rows[0].contains("decoding from the file") && rows[1].contains("whole file first"), "{stdout}");
    assert!(rows[2].contains("whole file first") && rows[3].contains("decoding from the file"), "{stdout}");
    for r in &rows {
        let secs: f64 = r.split_whitespace().find_map(|w| w.parse::<f64>().ok().filter(|_| w.contains('.'))).unwrap();
        assert!(secs >= 0.0, "{stdout}");
    }
    assert!(stdout.contains("whole file first / decoding from the file ="), "{stdout}");
}

#[test]
fn join_reads_the_view_and_its_copy_alike_in_every_round() {
    // 1000 pixels: two blocks of 512, the second partial.
    let out =
        run(&["bench", "join", "--frames", "2", "--size", "40x25", "--parts", "3", "--dim", "5", "--rounds", "2"]);
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<&str> =
        stdout.lines().filter(|l| l.split_whitespace().next().is_some_and(|w| w.parse::<usize>().is_ok())).collect();
    assert_eq!(rows.len(), 4, "{stdout}");
    assert!(rows[0].contains("a view") && rows[1].contains("stored float16 copy"), "{stdout}");
    assert!(rows[2].contains("stored float16 copy") && rows[3].contains("a view"), "{stdout}");
    assert!(stdout.contains("(15 channels)") && stdout.contains("the same values"), "{stdout}");
}

#[test]
fn a_missing_descry_is_named() {
    let out = run(&["bench", "alloc", "--descry", "/nonexistent/descry", "--size", "8x8", "--rounds", "1"]);
    assert!(!out.status.success());
    assert!(text(&out).contains("cannot run `/nonexistent/descry`"), "{}", text(&out));
}
