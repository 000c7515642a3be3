//! The sweep's results: `results.md`, `results.csv` and `results.png` from the variants'
//! run directories. One row per variant (the values that vary, status, wall time, nodes
//! served from the cache, each evaluation's headline: the mean false-positive percentile
//! over the image of a correspondence evaluation, the mean object endpoint error of a flow
//! evaluation),
//! sorted by the first evaluation; when the sweep repeats seeds, a second table gives each
//! setting's mean ± standard deviation over its seeds, and the chart shows those.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use descry_graph::rundir::write_atomic;
use descry_graph::sweep::Variant;
use descry_operators::plot::{Bar, BarChart};

/// The run record (`run.json`) of a variant's run directory, if it has a readable one.
pub fn record(dir: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).ok()?).ok()
}

/// Column suffix of flow evaluations (their headline is an endpoint error, not a percentile).
const EPE: &str = " (EPE px)";

/// The headline of every node that wrote `metrics.json`, by node id: the mean over pairs of
/// `fp_image_over_pairs` (eval.correspondence) or of `epe_object_over_pairs`, else
/// `epe_valid_over_pairs` (eval.flow; the column is named `<id> (EPE px)`).
fn metrics(dir: &Path) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let Ok(nodes) = std::fs::read_dir(dir.join("nodes")) else { return out };
    let mut nodes: Vec<PathBuf> = nodes.flatten().map(|e| e.path()).collect();
    nodes.sort();
    for node in nodes {
        let Ok(text) = std::fs::read_to_string(node.join("metrics.json")) else { continue };
        let Ok(m) = serde_json::from_str::<serde_json::Value>(&text) else { continue };
        let id = node.file_name().unwrap_or_default().to_string_lossy().into_owned();
        if let Some(v) = m["fp_image_over_pairs"]["mean"].as_f64() {
            out.push((id, v));
        } else if let Some(v) =
            m["epe_object_over_pairs"]["mean"].as_f64().or_else(|| m["epe_valid_over_pairs"]["mean"].as_f64())
        {
            out.push((format!("{id}{EPE}"), v));
        }
    }
    out
}

/// The values of a variant other than its seed.
type Setting = Vec<(String, String)>;

/// One variant's outcome.
struct Row<'a> {
    variant: &'a Variant,
    status: String,
    wall_s: Option<f64>,
    /// (nodes from the cache, nodes).
    cache: Option<(u64, u64)>,
    metrics: Vec<(String, f64)>,
}

impl Row<'_> {
    fn metric(&self, name: &str) -> Option<f64> {
        self.metrics.iter().find(|(k, _)| k == name).map(|(_, v)| *v)
    }

    /// The variant's values other than the seed: its setting.
    fn setting(&self) -> Setting {
        self.variant.values.iter().filter(|(k, _)| k != "seed").cloned().collect()
    }
}

fn clean(v: &str) -> String {
    v.trim_matches('"').to_string()
}

/// Mean and sample standard deviation (0 for one value).
fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = if xs.len() > 1 { xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    (mean, var.sqrt())
}

fn table(md: &mut String, csv: Option<&mut String>, header: &[String], rows: &[Vec<String>]) {
    let _ = writeln!(md, "| {} |", header.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(header.len()));
    for r in rows {
        let _ = writeln!(md, "| {} |", r.join(" | "));
    }
    if let Some(csv) = csv {
        let _ = writeln!(csv, "{}", header.join(","));
        for r in rows {
            let _ = writeln!(csv, "{}", r.join(","));
        }
    }
}

/// Each variant's outcome, read from its run directory.
fn rows<'a>(out: &Path, variants: &'a [Variant]) -> Vec<Row<'a>> {
    variants
        .iter()
        .map(|v| {
            let dir = out.join(v.dir_name());
            let rec = record(&dir);
            let get = |k: &str| rec.as_ref().map(|r| r[k].clone()).unwrap_or_default();
            let status = get("status").as_str().unwrap_or("not run").to_string();
            let wall_s = get("wall_ms").as_f64().map(|ms| ms / 1e3);
            let nodes = get("nodes").as_array().map(|a| a.len() as u64);
            let cache = get("cache_hits").as_u64().zip(nodes);
            Row { variant: v, status, wall_s, cache, metrics: metrics(&dir) }
        })
        .collect()
}

/// The over-seeds table (one row per setting: mean ± std of each metric over its finished
/// seeds) appended to `md`, and the chart's bars of the headline `main`.
fn over_seeds(rows: &[Row], keys: &[String], columns: &[String], main: Option<&str>, md: &mut String) -> Vec<Bar> {
    let mut groups: Vec<(Setting, Vec<usize>)> = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        let s = r.setting();
        match groups.iter_mut().find(|(g, _)| *g == s) {
            Some((_, members)) => members.push(i),
            None => groups.push((s, vec![i])),
        }
    }
    let stats = |members: &[usize], k: &str| -> Option<(f64, f64, usize)> {
        let xs: Vec<f64> = members.iter().filter_map(|&i| rows[i].metric(k)).collect();
        (!xs.is_empty()).then(|| {
            let (m, s) = mean_std(&xs);
            (m, s, xs.len())
        })
    };
    let mut bars: Vec<Bar> = Vec::new();
    let setting_keys: Vec<String> = keys.iter().filter(|k| *k != "seed").cloned().collect();
    let mut g_order: Vec<usize> = (0..groups.len()).collect();
    let g_score = |g: usize| main.and_then(|m| stats(&groups[g].1, m)).map_or(f64::INFINITY, |s| s.0);
    g_order.sort_by(|&a, &b| g_score(a).total_cmp(&g_score(b)).then(a.cmp(&b)));
    let mut header: Vec<String> = setting_keys.clone();
    header.push("seeds".into());
    header.extend(columns.iter().map(|c| format!("{c} (mean ± std)")));
    let cells: Vec<Vec<String>> = g_order
        .iter()
        .map(|&g| {
            let (setting, members) = &groups[g];
            let mut c: Vec<String> = setting.iter().map(|(_, x)| clean(x)).collect();
            let done = members.iter().filter(|&&i| !rows[i].metrics.is_empty()).count();
            c.push(format!("{done}/{}", members.len()));
            c.extend(
                columns.iter().map(|k| stats(members, k).map_or(String::new(), |(m, s, _)| format!("{m:.2} ± {s:.2}"))),
            );
            c
        })
        .collect();
    md.push_str("\n## Over seeds\n\nMean ± sample standard deviation over each setting's finished seeds.\n\n");
    table(md, None, &header, &cells);
    for &g in &g_order {
        if let Some((m, s, _)) = main.and_then(|k| stats(&groups[g].1, k)) {
            let label = groups[g].0.iter().map(|(_, x)| clean(x)).collect::<Vec<_>>().join(" ");
            bars.push(Bar { label: if label.is_empty() { "graph".into() } else { label }, value: m, spread: Some(s) });
        }
    }
    bars
}

/// The chart's bars of the headline `main`, one per variant in table order.
fn variant_bars(rows: &[Row], order: &[usize], main: Option<&str>) -> Vec<Bar> {
    let mut bars: Vec<Bar> = Vec::new();
    for &i in order {
        if let Some(v) = main.and_then(|m| rows[i].metric(m)) {
            let r = &rows[i];
            let label = format!(
                "{} {}",
                r.variant.dir_name(),
                r.setting().iter().map(|(_, x)| clean(x)).collect::<Vec<_>>().join(" ")
            );
            bars.push(Bar { label: label.trim().to_string(), value: v, spread: None });
        }
    }
    bars
}

/// `results.png`: the bars of the headline metric `m` (nothing when there are none).
fn write_chart(out: &Path, m: &str, bars: Vec<Bar>, md: &mut String) {
    if bars.is_empty() {
        return;
    }
    let (what, axis) = if m.ends_with(EPE) {
        ("endpoint error (px", "endpoint error on the object (px)")
    } else {
        ("false positives (%", "false-positive percentile (%)")
    };
    let chart = BarChart { title: format!("{m}: {what}, lower is better)"), x_label: axis.into(), bars };
    match chart.write_png(&out.join("results.png"), 900) {
        Ok(()) => md.push_str("\nChart: `results.png`.\n"),
        Err(e) => tracing::warn!("{e}"),
    }
}

/// Writes results.md, results.csv and (when some variant has a metric) results.png into
/// `out`; returns the text of results.md.
pub fn write(out: &Path, variants: &[Variant]) -> anyhow::Result<String> {
    let rows = rows(out, variants);
    let mut columns: Vec<String> = Vec::new();
    for r in &rows {
        for (k, _) in &r.metrics {
            if !columns.contains(k) {
                columns.push(k.clone());
            }
        }
    }
    let main = columns.first().cloned();
    let score = |r: &Row| main.as_deref().and_then(|m| r.metric(m)).unwrap_or(f64::INFINITY);
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&a, &b| score(&rows[a]).total_cmp(&score(&rows[b])).then(a.cmp(&b)));
    let keys: Vec<String> =
        variants.first().map(|v| v.values.iter().map(|(k, _)| k.clone()).collect()).unwrap_or_default();

    let mut md = String::from(
        "# Sweep results\n\nFalse-positive percentile (%, over the image, mean over pairs) of each correspondence \
         evaluation; for flow evaluations (`(EPE px)`) the endpoint error on the object (px, mean over pairs); \
         sorted by the first. `cached` counts the nodes served from the node cache.\n\n",
    );
    let mut csv = String::new();
    let mut header = vec!["variant".to_string()];
    header.extend(keys.iter().cloned());
    header.extend(["status", "wall_s", "cached"].map(String::from));
    header.extend(columns.iter().cloned());
    let cells: Vec<Vec<String>> = order
        .iter()
        .map(|&i| {
            let r = &rows[i];
            let mut c = vec![r.variant.dir_name()];
            c.extend(r.variant.values.iter().map(|(_, x)| clean(x)));
            c.push(r.status.clone());
            c.push(r.wall_s.map_or(String::new(), |w| format!("{w:.1}")));
            c.push(r.cache.map_or(String::new(), |(h, n)| format!("{h}/{n}")));
            c.extend(columns.iter().map(|k| r.metric(k).map_or(String::new(), |x| format!("{x:.2}"))));
            c
        })
        .collect();
    table(&mut md, Some(&mut csv), &header, &cells);

    let bars = if keys.iter().any(|k| k == "seed") {
        over_seeds(&rows, &keys, &columns, main.as_deref(), &mut md)
    } else {
        variant_bars(&rows, &order, main.as_deref())
    };
    if let Some(m) = &main {
        write_chart(out, m, bars, &mut md);
    }
    write_atomic(&out.join("results.md"), md.as_bytes()).context("cannot write results.md")?;
    write_atomic(&out.join("results.csv"), csv.as_bytes()).context("cannot write results.csv")?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_std() {
        assert_eq!(mean_std(&[2.0]), (2.0, 0.0));
        let (m, s) = mean_std(&[1.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!((s - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn headlines_of_correspondence_and_flow_evaluations() {
        let dir = tempfile::tempdir().unwrap();
        let put = |node: &str, json: &str| {
            std::fs::create_dir_all(dir.path().join("nodes").join(node)).unwrap();
            std::fs::write(dir.path().join("nodes").join(node).join("metrics.json"), json).unwrap();
        };
        put("eval", r#"{"fp_image_over_pairs": {"mean": 4.5, "std": 1.0}}"#);
        put(
            "flow_eval",
            r#"{"epe_object_over_pairs": {"mean": 0.75, "std": 0.1}, "epe_valid_over_pairs": {"mean": 0.2}}"#,
        );
        put("flow_eval_no_masks", r#"{"epe_object_over_pairs": null, "epe_valid_over_pairs": {"mean": 0.3}}"#);
        put("other", r#"{"something": 1}"#);
        assert_eq!(
            metrics(dir.path()),
            vec![
                ("eval".to_string(), 4.5),
                ("flow_eval (EPE px)".to_string(), 0.75),
                ("flow_eval_no_masks (EPE px)".to_string(), 0.3)
            ]
        );
    }
}
