//! `descry bench train --json` on a tiny network: the figures it prints are there and
//! well-formed (their values are measurements, so only their shape and sign are checked).

mod common;

use common::{run, text};

/// Runs `descry bench SUB` on a one-step ResNet-18 with `args`; its stdout, after success.
fn bench(sub: &str, args: &[&str]) -> String {
    let mut all = vec!["bench", sub, "--encoder", "resnet18", "--steps", "1", "--warmup", "0"];
    all.extend_from_slice(args);
    let out = run(&all);
    assert!(out.status.success(), "{}", text(&out));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn train_json_prints_one_line_per_size_and_backend() {
    let stdout = bench("train", &["--json", "--sizes", "64x48,32x32", "--backends", "flex"]);
    let lines: Vec<serde_json::Value> =
        stdout.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}"))).collect();
    assert_eq!(lines.len(), 2, "{stdout}");
    for (line, size) in lines.iter().zip([[64, 48], [32, 32]]) {
        assert_eq!(line["size"], serde_json::json!(size));
        assert_eq!(line["backend"], "flex");
        let (median, min) = (line["median_ms"].as_f64().unwrap(), line["min_ms"].as_f64().unwrap());
        assert!(median > 0.0 && min > 0.0 && min <= median, "{line}");
    }
}
