//! `descry report RUN_DIR`: one self-contained HTML page of a run directory — run record,
//! results tables, figures, loss curves, descriptor and tracking images and videos, all
//! embedded (data URIs), so the file can be mailed or opened anywhere.

pub(super) mod markdown;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use base64::Engine as _;
use descry_graph::rundir::write_atomic;

use markdown::{escape, to_html};

/// Media larger than this are linked by relative path instead of embedded.
const EMBED_LIMIT: u64 = 24 << 20;

pub(super) const STYLE: &str =
    "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:14px}th,td{border:1px solid #ccc;padding:4px 8px}\
th{background:#f3f3f3}td.num,th.num{text-align:right}code{background:#f3f3f3;padding:0 3px}\
figure{display:inline-block;margin:8px;vertical-align:top}figcaption{font-size:13px;color:#555}\
img,video{max-width:100%;border:1px solid #ddd}.failed{color:#b00}";

fn data_uri(path: &Path, mime: &str) -> anyhow::Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read `{}`", path.display()))?;
    Ok(format!("data:{mime};base64,{}", base64::engine::general_purpose::STANDARD.encode(bytes)))
}

/// Files with extension `ext` directly inside `dir`, sorted.
pub(super) fn files_in(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == ext))
        .collect();
    v.sort();
    v
}

/// Appends `path` (a PNG or MP4 inside `run`) as a figure, embedded unless it is large.
pub(super) fn media(out: &mut String, run: &Path, path: &Path) -> anyhow::Result<()> {
    let rel = path.strip_prefix(run).unwrap_or(path).display().to_string();
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let is_video = path.extension().is_some_and(|e| e == "mp4");
    let src = if size <= EMBED_LIMIT {
        data_uri(path, if is_video { "video/mp4" } else { "image/png" })?
    } else {
        escape(&rel)
    };
    if is_video {
        let _ = writeln!(
            out,
            "<figure><video controls loop src=\"{src}\"></video><figcaption>{}</figcaption></figure>",
            escape(&rel)
        );
    } else {
        let _ =
            writeln!(out, "<figure><img src=\"{src}\" alt=\"{0}\"><figcaption>{0}</figcaption></figure>", escape(&rel));
    }
    Ok(())
}

/// The sweep directory `dir`'s listing (`sweep.json`).
fn sweep_listing(dir: &Path) -> anyhow::Result<serde_json::Value> {
    let listing_path = dir.join("sweep.json");
    serde_json::from_str(
        &std::fs::read_to_string(&listing_path).with_context(|| format!("cannot read `{}`", listing_path.display()))?,
    )
    .with_context(|| format!("`{}` is not valid JSON", listing_path.display()))
}

/// Builds the page of a sweep directory from its `listing`: its results tables and chart,
/// and per variant its overrides, status and page.
pub fn sweep_page(dir: &Path, listing: &serde_json::Value) -> anyhow::Result<String> {
    let graph = listing["graph_file"].as_str().unwrap_or("?");
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>descry sweep — {0}</title><style>{STYLE}</style></head><body>\n\
         <h1>descry sweep: <code>{0}</code></h1>\n",
        escape(graph)
    );
    let _ = writeln!(out, "<p>Command: <code>{}</code></p>", escape(&command_line(listing, "sweep")));
    match std::fs::read_to_string(dir.join("results.md")) {
        Ok(md) => out.push_str(&to_html(&md)),
        Err(_) => out.push_str("<p>No results.md yet: run <code>descry sweep</code> on the graph.</p>\n"),
    }
    let chart = dir.join("results.png");
    if chart.is_file() {
        media(&mut out, dir, &chart)?;
    }
    out.push_str("<h2>Variants</h2>\n<table><tr><th>variant</th><th>overrides</th><th>status</th><th class=\"num\">wall (s)</th><th>report</th></tr>\n");
    for v in listing["variants"].as_array().into_iter().flatten() {
        let name = v["dir"].as_str().unwrap_or("?");
        let overrides: Vec<&str> = v["overrides"].as_array().into_iter().flatten().filter_map(|o| o.as_str()).collect();
        let record: serde_json::Value = std::fs::read_to_string(dir.join(name).join("run.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default();
        let status = record["status"].as_str().unwrap_or("not run");
        let wall = record["wall_ms"].as_f64().map_or(String::new(), |ms| format!("{:.1}", ms / 1e3));
        let class = if status == "failed" { " class=\"failed\"" } else { "" };
        // `report` writes each variant's page beside its run.json before this one.
        let link = if dir.join(name).join("report.html").is_file() {
            format!("<a href=\"{0}/report.html\">{0}/report.html</a>", escape(name))
        } else {
            format!("<code>descry report {}</code>", escape(&dir.join(name).display().to_string()))
        };
        let _ = writeln!(
            out,
            "<tr><td>{0}</td><td><code>{1}</code></td><td{class}>{2}</td><td class=\"num\">{wall}</td><td>{link}</td></tr>",
            escape(name),
            escape(&overrides.join(" ")),
            escape(status),
        );
    }
    out.push_str("</table>\n</body></html>\n");
    Ok(out)
}

/// The `descry run`/`descry sweep` command line a record (`run.json`, `sweep.json`) was
/// made with: its graph file, presets, `--set` overrides and `--sweep` axes.
pub(super) fn command_line(record: &serde_json::Value, sub: &str) -> String {
    let strings = |key: &str| -> Vec<String> {
        record[key].as_array().into_iter().flatten().filter_map(|v| v.as_str().map(str::to_string)).collect()
    };
    let mut line = format!("descry {sub} {}", record["graph_file"].as_str().unwrap_or("?"));
    for p in strings("presets") {
        line.push_str(&format!(" --preset {p}"));
    }
    for (flag, key) in [("--set", "overrides"), ("--sweep", "sweep")] {
        for s in strings(key) {
            line.push_str(&format!(" {flag} '{s}'"));
        }
    }
    line
}

/// The evaluation figures reports and comparisons show, with their names in tables.
pub(super) const FIGURES: [(&str, &str); 6] = [
    ("fp_image", "fp image %"),
    ("fp_object", "fp object %"),
    ("median_px", "median px"),
    ("pck3", "PCK@3 %"),
    ("pck5", "PCK@5 %"),
    ("pck10", "PCK@10 %"),
];

/// Per node id, the `figures` of its metrics.json (evaluation nodes), in node order.
pub(super) fn figures(run: &Path, rec: &serde_json::Value) -> Vec<(String, serde_json::Value)> {
    rec["nodes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|n| {
            let id = n["id"].as_str()?;
            let text = std::fs::read_to_string(run.join("nodes").join(id).join("metrics.json")).ok()?;
            let m: serde_json::Value = serde_json::from_str(&text).ok()?;
            m.get("figures").map(|f| (id.to_string(), f.clone()))
        })
        .collect()
}

/// The run record (`run.json`) of run directory `run`.
pub(super) fn run_record(run: &Path) -> anyhow::Result<serde_json::Value> {
    let record_path = run.join("run.json");
    let text = std::fs::read_to_string(&record_path).with_context(|| {
        format!("`{}` is not a run directory (no readable run.json); give a folder `descry run` wrote", run.display())
    })?;
    serde_json::from_str(&text).with_context(|| format!("`{}` is not valid JSON", record_path.display()))
}

/// A node folder's images and videos: the named ones (figure.png, loss.png, tracking.mp4)
/// and the per-frame ones (000012.png …), each sorted.
pub(super) fn node_media(dir: &Path) -> (Vec<PathBuf>, Vec<PathBuf>) {
    let all = files_in(dir, "png").into_iter().chain(files_in(dir, "mp4"));
    let per_frame =
        |p: &PathBuf| p.file_stem().is_some_and(|s| s.to_string_lossy().chars().all(|c| c.is_ascii_digit()));
    let (frames, named): (Vec<PathBuf>, Vec<PathBuf>) = all.partition(per_frame);
    (named, frames)
}

/// Builds the page of run directory `run`.
pub fn page(run: &Path) -> anyhow::Result<String> {
    let record = run_record(run)?;
    let name = record["graph"].as_str().unwrap_or("run");
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>descry — {0}</title><style>{STYLE}</style></head><body>\n\
         <h1>descry run: {0}</h1>\n<p>Status <b>{1}</b>, {2:.1} s on {3} thread(s), seed {4}; graph <code>{5}</code>.</p>\n",
        escape(name),
        escape(record["status"].as_str().unwrap_or("?")),
        record["wall_ms"].as_f64().unwrap_or(0.0) / 1e3,
        record["threads"].as_u64().unwrap_or(0),
        record["seed"],
        escape(record["graph_file"].as_str().unwrap_or("")),
    );
    let _ = writeln!(out, "<p>Command: <code>{}</code></p>", escape(&command_line(&record, "run")));
    if run.parent().is_some_and(|p| p.join("sweep.json").is_file()) {
        out.push_str("<p>A variant of a sweep: <a href=\"../report.html\">the sweep's page</a>.</p>\n");
    }

    let results = run.join("results.md");
    if results.is_file() {
        let md = std::fs::read_to_string(&results).with_context(|| format!("cannot read `{}`", results.display()))?;
        out.push_str(&to_html(&md));
    }
    evaluations_table(&figures(run, &record), &mut out);
    let images = files_in(&run.join("figures"), "png");
    if !images.is_empty() {
        out.push_str("<h2>Figures</h2>\n");
        for f in &images {
            media(&mut out, run, f)?;
        }
    }

    // Per-node images and videos (files directly in each node's folder).
    let nodes = record["nodes"].as_array().cloned().unwrap_or_default();
    let mut node_html = String::new();
    for n in &nodes {
        let id = n["id"].as_str().unwrap_or("");
        let dir = run.join("nodes").join(id);
        // Named files are shown; per-frame files are counted, not embedded.
        let (named, frames) = node_media(&dir);
        if named.is_empty() {
            continue;
        }
        let _ =
            writeln!(node_html, "<h3>{} <small>({})</small></h3>", escape(id), escape(n["op"].as_str().unwrap_or("")));
        for f in &named {
            media(&mut node_html, run, f)?;
        }
        if !frames.is_empty() {
            let _ =
                writeln!(node_html, "<p>{} per-frame images in <code>nodes/{}/</code>.</p>", frames.len(), escape(id));
        }
    }
    if !node_html.is_empty() {
        out.push_str("<h2>Images from the nodes</h2>\n");
        out.push_str(&node_html);
    }

    out.push_str("<h2>Nodes</h2>\n<table><thead><tr><th>Node</th><th>Operator</th><th>Status</th><th class=\"num\">ms</th><th>Outputs / error</th></tr></thead><tbody>\n");
    for n in &nodes {
        let status = n["status"].as_str().unwrap_or("?");
        let detail = match n["error"].as_str() {
            Some(e) => format!("<span class=\"failed\">{}</span>", escape(e)),
            None => n["outputs"]
                .as_object()
                .map(|o| {
                    o.iter()
                        .map(|(k, v)| format!("{}: {}", escape(k), escape(v.as_str().unwrap_or(""))))
                        .collect::<Vec<_>>()
                        .join("<br>")
                })
                .unwrap_or_default(),
        };
        let ms = n["wall_ms"].as_f64().map_or(String::new(), |v| format!("{v:.0}"));
        let _ = writeln!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td class=\"num\">{ms}</td><td>{detail}</td></tr>",
            escape(n["id"].as_str().unwrap_or("")),
            escape(n["op"].as_str().unwrap_or("")),
            escape(status)
        );
    }
    out.push_str("</tbody></table>\n");
    let graph = run.join("graph.yaml");
    if let Ok(g) = std::fs::read_to_string(&graph) {
        let _ = write!(out, "<h2>Graph (resolved)</h2>\n<pre>{}</pre>\n", escape(&g));
    }
    out.push_str("</body></html>\n");
    Ok(out)
}

/// The table of every evaluation node's figures (image-wide and on-object false-positive
/// percentiles, median pixel error, PCK), one row per node.
fn evaluations_table(evals: &[(String, serde_json::Value)], out: &mut String) {
    if evals.is_empty() {
        return;
    }
    out.push_str("<h2>Evaluations</h2>\n<table><thead><tr><th>Node</th>");
    for (_, name) in FIGURES {
        let _ = write!(out, "<th class=\"num\">{}</th>", escape(name));
    }
    out.push_str("</tr></thead><tbody>\n");
    for (id, f) in evals {
        let _ = write!(out, "<tr><td>{}</td>", escape(id));
        for (key, _) in FIGURES {
            let cell = f[key].as_f64().map_or("–".to_string(), |v| format!("{v:.2}"));
            let _ = write!(out, "<td class=\"num\">{cell}</td>");
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody></table>\n");
}

/// Writes `report.html` into every variant of sweep directory `dir` that has a run record,
/// so that the sweep's page can link to them.
fn variant_pages(dir: &Path, listing: &serde_json::Value) -> anyhow::Result<()> {
    for v in listing["variants"].as_array().into_iter().flatten() {
        let Some(name) = v["dir"].as_str() else { continue };
        let variant = dir.join(name);
        if variant.join("run.json").is_file() {
            let path = variant.join("report.html");
            write_atomic(&path, page(&variant)?.as_bytes())
                .with_context(|| format!("cannot write `{}`", path.display()))?;
        }
    }
    Ok(())
}

/// Writes the page of `run` to `out` (default `RUN/report.html`) and returns its path.
pub fn report(run: &Path, out: Option<&Path>) -> anyhow::Result<PathBuf> {
    if !run.is_dir() {
        bail!("`{}` is not a folder; give a run directory written by `descry run`", run.display());
    }
    let html = if run.join("sweep.json").is_file() {
        let listing = sweep_listing(run)?;
        variant_pages(run, &listing)?;
        sweep_page(run, &listing)?
    } else {
        page(run)?
    };
    let path = out.map_or_else(|| run.join("report.html"), Path::to_path_buf);
    write_atomic(&path, html.as_bytes()).with_context(|| format!("cannot write `{}`", path.display()))?;
    Ok(path)
}
