//! `descry compare RUN_A RUN_B`: two run directories side by side on one self-contained
//! HTML page — their commands, the figures of every evaluation both hold with the
//! difference, their results tables, and the images and videos both wrote.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use descry_graph::rundir::write_atomic;

use super::report::markdown::{escape, to_html};
use super::report::{command_line, figures, files_in, media, node_media, run_record, FIGURES, STYLE};

fn record(run: &Path) -> anyhow::Result<serde_json::Value> {
    if !run.is_dir() {
        bail!("`{}` is not a folder; give two run directories written by `descry run`", run.display());
    }
    run_record(run)
}

/// The named images and videos of a run (figures/*.png, and files of the nodes' folders
/// that are not per-frame), as paths relative to it.
fn named_media(run: &Path, rec: &serde_json::Value) -> BTreeSet<PathBuf> {
    let mut out: BTreeSet<PathBuf> = files_in(&run.join("figures"), "png")
        .into_iter()
        .filter_map(|p| p.strip_prefix(run).ok().map(Path::to_path_buf))
        .collect();
    for n in rec["nodes"].as_array().into_iter().flatten() {
        let Some(id) = n["id"].as_str() else { continue };
        let (named, _) = node_media(&run.join("nodes").join(id));
        out.extend(named.iter().filter_map(|p| p.strip_prefix(run).ok().map(Path::to_path_buf)));
    }
    out
}

fn number(v: &serde_json::Value) -> Option<f64> {
    v.as_f64().filter(|x| x.is_finite())
}

/// The table of every evaluation both runs hold: each figure in A, in B, and B − A.
fn figures_table(a: &[(String, serde_json::Value)], b: &[(String, serde_json::Value)], out: &mut String) {
    let both: Vec<(&String, &serde_json::Value, &serde_json::Value)> =
        a.iter().filter_map(|(id, fa)| b.iter().find(|(j, _)| j == id).map(|(_, fb)| (id, fa, fb))).collect();
    if both.is_empty() {
        out.push_str("<p>No evaluation node (metrics.json) is in both runs.</p>\n");
        return;
    }
    out.push_str(
        "<h2>Figures of the evaluations in both runs</h2>\n<p>Each cell: A / B (B − A).</p>\n<table><tr><th>node</th>",
    );
    for (_, name) in FIGURES {
        let _ = write!(out, "<th class=\"num\">{name}</th>");
    }
    out.push_str("</tr>\n");
    for (id, fa, fb) in both {
        let _ = write!(out, "<tr><td>{}</td>", escape(id));
        for (key, _) in FIGURES {
            let cell = match (number(&fa[key]), number(&fb[key])) {
                (Some(x), Some(y)) => format!("{x:.2} / {y:.2} ({:+.2})", y - x),
                (x, y) => format!(
                    "{} / {}",
                    x.map_or("—".to_string(), |v| format!("{v:.2}")),
                    y.map_or("—".to_string(), |v| format!("{v:.2}"))
                ),
            };
            let _ = write!(out, "<td class=\"num\">{cell}</td>");
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
}

/// Builds the page comparing run directories `a` and `b`.
pub fn page(a: &Path, b: &Path) -> anyhow::Result<String> {
    let (ra, rb) = (record(a)?, record(b)?);
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>descry compare</title><style>{STYLE}\
         .pair{{display:grid;grid-template-columns:1fr 1fr;gap:1em}}.pair>div{{min-width:0;overflow-x:auto}}</style></head><body>\n\
         <h1>descry compare</h1>\n<table><tr><th></th><th>run</th><th>status</th><th class=\"num\">wall (s)</th><th>command</th></tr>\n"
    );
    for (label, dir, rec) in [("A", a, &ra), ("B", b, &rb)] {
        let _ = writeln!(
            out,
            "<tr><td>{label}</td><td><code>{}</code></td><td>{}</td><td class=\"num\">{:.1}</td><td><code>{}</code></td></tr>",
            escape(&dir.display().to_string()),
            escape(rec["status"].as_str().unwrap_or("?")),
            rec["wall_ms"].as_f64().unwrap_or(0.0) / 1e3,
            escape(&command_line(rec, "run")),
        );
    }
    out.push_str("</table>\n");
    figures_table(&figures(a, &ra), &figures(b, &rb), &mut out);
    let results = |run: &Path| -> String {
        std::fs::read_to_string(run.join("results.md"))
            .map_or_else(|_| "<p>No results.md.</p>\n".into(), |md| to_html(&md))
    };
    let _ = write!(
        out,
        "<h2>Results tables</h2>\n<div class=\"pair\"><div><h3>A</h3>{}</div><div><h3>B</h3>{}</div></div>\n",
        results(a),
        results(b)
    );
    let (ma, mb) = (named_media(a, &ra), named_media(b, &rb));
    let all: BTreeSet<&PathBuf> = ma.iter().chain(&mb).collect();
    if !all.is_empty() {
        out.push_str("<h2>Images and videos</h2>\n");
    }
    for rel in all {
        let _ = writeln!(out, "<h3>{}</h3>\n<div class=\"pair\">", escape(&rel.display().to_string()));
        for (run, have) in [(a, &ma), (b, &mb)] {
            out.push_str("<div>");
            if have.contains(rel) {
                media(&mut out, run, &run.join(rel))?;
            } else {
                out.push_str("<p>(not in this run)</p>");
            }
            out.push_str("</div>\n");
        }
        out.push_str("</div>\n");
    }
    out.push_str("</body></html>\n");
    Ok(out)
}

/// Writes the page comparing `a` and `b` to `out` and returns its path.
pub fn compare(a: &Path, b: &Path, out: &Path) -> anyhow::Result<PathBuf> {
    let html = page(a, b)?;
    write_atomic(out, html.as_bytes()).with_context(|| format!("cannot write `{}`", out.display()))?;
    Ok(out.to_path_buf())
}
