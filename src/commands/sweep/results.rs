//! The sweep's results: `results.md`, `results.csv` and `results.png` from the variants'
//! run directories. One row per variant (the values that vary, status, wall time, nodes
//! served from the cache, each evaluation's headline: the figure `--metric` names of a
//! correspondence evaluation — by default the false-positive percentile over the object —
//! and the mean object endpoint error of a flow evaluation), sorted by the first
//! evaluation; when the sweep repeats seeds, a second table gives each setting's mean ±
//! standard deviation over its seeds, and the chart shows those. A last table gives every
//! correspondence evaluation's figures (`eval::summary::METRICS`); `results.csv` has them
//! all, one column per evaluation and figure.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use descry_graph::rundir::write_atomic;
use descry_graph::sweep::Variant;
use descry_operators::eval::summary::METRICS;
use descry_operators::plot::{Bar, BarChart};

/// The run record (`run.json`) of a variant's run directory, if it has a readable one.
pub fn record(dir: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).ok()?).ok()
}

/// Column suffix of flow evaluations (their headline is an endpoint error, not a percentile).
const EPE: &str = " (EPE px)";

/// One evaluation node's figures in a variant: `(column, value)`, the column `<id> <metric>`
/// for each figure of a correspondence evaluation's `figures` (see [`METRICS`]), or
/// `<id> (EPE px)` for a flow evaluation's mean over pairs of `epe_object_over_pairs`, else
/// of `epe_valid_over_pairs`.
fn metrics(dir: &Path) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let Ok(nodes) = std::fs::read_dir(dir.join("nodes")) else { return out };
    let mut nodes: Vec<PathBuf> = nodes.flatten().map(|e| e.path()).collect();
    nodes.sort();
    for node in nodes {
        let Ok(text) = std::fs::read_to_string(node.join("metrics.json")) else { continue };
        let Ok(m) = serde_json::from_str::<serde_json::Value>(&text) else { continue };
        let id = node.file_name().unwrap_or_default().to_string_lossy().into_owned();
        if m["figures"].is_object() {
            for (name, _, _) in METRICS {
                if let Some(v) = m["figures"][name].as_f64() {
                    out.push((column(&id, name), v));
                }
            }
        } else if let Some(v) =
            m["epe_object_over_pairs"]["mean"].as_f64().or_else(|| m["epe_valid_over_pairs"]["mean"].as_f64())
        {
            out.push((format!("{id}{EPE}"), v));
        }
    }
    out
}

/// The column of figure `metric` of evaluation node `id`.
fn column(id: &str, metric: &str) -> String {
    format!("{id} {metric}")
}

/// Whether higher is better in `column` (a PCK), by its metric's entry in [`METRICS`].
fn higher_is_better(column: &str) -> bool {
    METRICS.iter().any(|(name, _, higher)| *higher && column.ends_with(&format!(" {name}")))
}

/// The figure the tables lead with: `asked` (checked against [`METRICS`]), else the
/// percentile over the object when every correspondence evaluation has one, else the one
/// over the image.
pub fn headline(asked: Option<&str>, columns: &[String]) -> anyhow::Result<&'static str> {
    if let Some(name) = asked {
        return METRICS.iter().map(|(n, _, _)| *n).find(|n| *n == name).ok_or_else(|| {
            let names: Vec<&str> = METRICS.iter().map(|(n, _, _)| *n).collect();
            anyhow::anyhow!("unknown --metric `{name}`: give one of {}", names.join(", "))
        });
    }
    let evals: Vec<&str> = columns.iter().filter_map(|c| c.strip_suffix(" fp_image")).collect();
    let all_object = evals.iter().all(|id| columns.contains(&column(id, "fp_object")));
    Ok(if all_object { "fp_object" } else { "fp_image" })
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

fn table(md: &mut String, header: &[String], rows: &[Vec<String>]) {
    let _ = writeln!(md, "| {} |", header.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(header.len()));
    for r in rows {
        let _ = writeln!(md, "| {} |", r.join(" | "));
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

/// The rows grouped by their setting (their values other than the seed), in first-seen order.
fn by_setting(rows: &[Row]) -> Vec<(Setting, Vec<usize>)> {
    let mut groups: Vec<(Setting, Vec<usize>)> = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        let s = r.setting();
        match groups.iter_mut().find(|(g, _)| *g == s) {
            Some((_, members)) => members.push(i),
            None => groups.push((s, vec![i])),
        }
    }
    groups
}

/// The over-seeds table (one row per setting: mean ± std of each metric over its finished
/// seeds) appended to `md`, and the chart's bars of the headline `main`.
fn over_seeds(rows: &[Row], keys: &[String], columns: &[String], main: Option<&str>, md: &mut String) -> Vec<Bar> {
    let groups = by_setting(rows);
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
    let sign = if main.is_some_and(higher_is_better) { -1.0 } else { 1.0 };
    let g_score = |g: usize| main.and_then(|m| stats(&groups[g].1, m)).map_or(f64::INFINITY, |s| sign * s.0);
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
    table(md, &header, &cells);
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
        ("endpoint error (px), lower is better".to_string(), "endpoint error on the object (px)".to_string())
    } else {
        let (_, doc, higher) = METRICS.iter().find(|(n, _, _)| m.ends_with(&format!(" {n}"))).unwrap_or(&METRICS[0]);
        let better = if *higher { "higher" } else { "lower" };
        (format!("{better} is better"), doc.to_string())
    };
    let chart = BarChart { title: format!("{m}: {what}"), x_label: axis, bars };
    match chart.write_png(&out.join("results.png"), 900) {
        Ok(()) => md.push_str("\nChart: `results.png`.\n"),
        Err(e) => tracing::warn!("{e}"),
    }
}

/// Every figure column of `rows`, in order of first appearance.
fn all_columns(rows: &[Row]) -> Vec<String> {
    let mut columns: Vec<String> = Vec::new();
    for r in rows {
        for (k, _) in &r.metrics {
            if !columns.contains(k) {
                columns.push(k.clone());
            }
        }
    }
    columns
}

/// The correspondence evaluations' node ids, in column order.
fn evaluations(all: &[String]) -> Vec<&str> {
    all.iter().filter_map(|c| c.strip_suffix(" fp_image")).collect()
}

/// The last table: each correspondence evaluation's figures per variant, or per setting as
/// mean ± std over its seeds when the sweep repeats seeds.
fn figures_table(rows: &[Row], keys: &[String], ids: &[&str], seeds: bool, md: &mut String) {
    if ids.is_empty() {
        return;
    }
    // With seeds, a row per setting over its seeds; without, a row per variant.
    let groups: Vec<Vec<usize>> = if seeds {
        by_setting(rows).into_iter().map(|(_, members)| members).collect()
    } else {
        (0..rows.len()).map(|i| vec![i]).collect()
    };
    let mut header: Vec<String> = if seeds { Vec::new() } else { vec!["variant".into()] };
    header.extend(keys.iter().filter(|k| !seeds || *k != "seed").cloned());
    header.push("evaluation".into());
    header.extend(METRICS.iter().map(|(n, _, _)| n.to_string()));
    let mut cells = Vec::new();
    for members in &groups {
        let first = &rows[members[0]];
        for id in ids {
            let mut c: Vec<String> = if seeds {
                first.setting().iter().map(|(_, x)| clean(x)).collect()
            } else {
                std::iter::once(first.variant.dir_name())
                    .chain(first.variant.values.iter().map(|(_, x)| clean(x)))
                    .collect()
            };
            c.push(id.to_string());
            for (metric, _, _) in METRICS {
                let xs: Vec<f64> = members.iter().filter_map(|&i| rows[i].metric(&column(id, metric))).collect();
                c.push(match xs.as_slice() {
                    [] => String::new(),
                    [one] if !seeds => format!("{one:.2}"),
                    _ => {
                        let (m, sd) = mean_std(&xs);
                        format!("{m:.2} ± {sd:.2}")
                    }
                });
            }
            cells.push(c);
        }
    }
    let spread =
        if seeds { "mean ± sample standard deviation over each setting's finished seeds" } else { "per variant" };
    let names: Vec<String> = METRICS.iter().map(|(n, doc, _)| format!("`{n}`: {doc}")).collect();
    let _ =
        write!(md, "\n## Figures\n\nEvery correspondence evaluation's figures, {spread}. {}.\n\n", names.join("; "));
    table(md, &header, &cells);
}

/// `results.csv`: the main table's first columns, then every figure of every evaluation.
fn csv_text(rows: &[Row], order: &[usize], keys: &[String], all: &[String]) -> String {
    let mut csv = String::new();
    let mut header = vec!["variant".to_string()];
    header.extend(keys.iter().cloned());
    header.extend(["status", "wall_s", "cached"].map(String::from));
    header.extend(all.iter().cloned());
    let _ = writeln!(csv, "{}", header.join(","));
    for &i in order {
        let _ = writeln!(csv, "{}", row_cells(&rows[i], all).join(","));
    }
    csv
}

/// A variant's cells: its name, values, status, wall time, cache use and `columns`.
fn row_cells(r: &Row, columns: &[String]) -> Vec<String> {
    let mut c = vec![r.variant.dir_name()];
    c.extend(r.variant.values.iter().map(|(_, x)| clean(x)));
    c.push(r.status.clone());
    c.push(r.wall_s.map_or(String::new(), |w| format!("{w:.1}")));
    c.push(r.cache.map_or(String::new(), |(h, n)| format!("{h}/{n}")));
    c.extend(columns.iter().map(|k| r.metric(k).map_or(String::new(), |x| format!("{x:.2}"))));
    c
}

/// Writes results.md, results.csv and (when some variant has a metric) results.png into
/// `out`, leading with the figure `metric` (see [`headline`]); returns the text of results.md.
pub fn write(out: &Path, variants: &[Variant], metric: Option<&str>) -> anyhow::Result<String> {
    let rows = rows(out, variants);
    let all = all_columns(&rows);
    let head = headline(metric, &all)?;
    let ids = evaluations(&all);
    let columns: Vec<String> = all
        .iter()
        .filter_map(|c| match c.strip_suffix(" fp_image") {
            Some(id) => Some(column(id, head)),
            None => c.ends_with(EPE).then(|| c.clone()),
        })
        .collect();
    let main = columns.first().cloned();
    let sign = if main.as_deref().is_some_and(higher_is_better) { -1.0 } else { 1.0 };
    let score = |r: &Row| main.as_deref().and_then(|m| r.metric(m)).map_or(f64::INFINITY, |v| sign * v);
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&a, &b| score(&rows[a]).total_cmp(&score(&rows[b])).then(a.cmp(&b)));
    let keys: Vec<String> =
        variants.first().map(|v| v.values.iter().map(|(k, _)| k.clone()).collect()).unwrap_or_default();

    let (_, doc, _) = METRICS.iter().find(|(n, _, _)| *n == head).unwrap_or(&METRICS[0]);
    let mut md = format!(
        "# Sweep results\n\nEach correspondence evaluation's `{head}`: {doc} (choose with `--metric`); for flow \
         evaluations (`(EPE px)`) the endpoint error on the object (px, mean over pairs); sorted by the first, best \
         first. `cached` counts the nodes served from the node cache.\n\n"
    );
    let mut header = vec!["variant".to_string()];
    header.extend(keys.iter().cloned());
    header.extend(["status", "wall_s", "cached"].map(String::from));
    header.extend(columns.iter().cloned());
    let cells: Vec<Vec<String>> = order.iter().map(|&i| row_cells(&rows[i], &columns)).collect();
    table(&mut md, &header, &cells);

    let seeds = keys.iter().any(|k| k == "seed");
    let bars = if seeds {
        over_seeds(&rows, &keys, &columns, main.as_deref(), &mut md)
    } else {
        variant_bars(&rows, &order, main.as_deref())
    };
    figures_table(&rows, &keys, &ids, seeds, &mut md);
    if let Some(m) = &main {
        write_chart(out, m, bars, &mut md);
    }
    write_atomic(&out.join("results.md"), md.as_bytes()).context("cannot write results.md")?;
    write_atomic(&out.join("results.csv"), csv_text(&rows, &order, &keys, &all).as_bytes())
        .context("cannot write results.csv")?;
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
        put("eval", r#"{"figures": {"fp_image": 4.5, "fp_object": null, "median_px": 3.0, "pck3": 50.0}}"#);
        put(
            "flow_eval",
            r#"{"epe_object_over_pairs": {"mean": 0.75, "std": 0.1}, "epe_valid_over_pairs": {"mean": 0.2}}"#,
        );
        put("flow_eval_no_masks", r#"{"epe_object_over_pairs": null, "epe_valid_over_pairs": {"mean": 0.3}}"#);
        put("other", r#"{"something": 1}"#);
        assert_eq!(
            metrics(dir.path()),
            vec![
                ("eval fp_image".to_string(), 4.5),
                ("eval median_px".to_string(), 3.0),
                ("eval pck3".to_string(), 50.0),
                ("flow_eval (EPE px)".to_string(), 0.75),
                ("flow_eval_no_masks (EPE px)".to_string(), 0.3)
            ]
        );
        let columns: Vec<String> = metrics(dir.path()).into_iter().map(|(c, _)| c).collect();
        assert_eq!(headline(None, &columns).unwrap(), "fp_image", "no object figure: the image one");
        let with_object = vec![column("e", "fp_image"), column("e", "fp_object")];
        assert_eq!(headline(None, &with_object).unwrap(), "fp_object");
        assert_eq!(headline(Some("pck10"), &columns).unwrap(), "pck10");
        let e = headline(Some("pck7"), &columns).unwrap_err().to_string();
        assert!(e.contains("unknown --metric `pck7`: give one of fp_image, fp_object"), "{e}");
        assert!(higher_is_better("eval pck10") && !higher_is_better("eval median_px"));
    }
}
