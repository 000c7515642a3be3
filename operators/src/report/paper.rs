//! `report.paper`: the paper's tables and figures from tagged evaluations, written into the
//! run directory.

use std::path::PathBuf;

use descry_graph::rundir::write_atomic;
use descry_graph::{
    op_params, FileList, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use super::tables::{cumulative, error_histogram, markdown, rows, Row};
use super::tracks::tracks_markdown;
use crate::eval::summary::CorrespondenceEval;
use crate::eval::track::result::TrackEval;
use crate::plot::{LineChart, Series};

op_params! {
    /// Params of `report.paper`.
    pub struct PaperParams {
        /// Heading of results.md.
        title: String = "Results".into(),
        /// Bin width of the test-4 error histogram, pixels.
        error_bin: f64 = 2.0,
        /// Errors beyond this many pixels share the histogram's last bin.
        error_max: f64 = 50.0,
    }
}

/// The results tables and figures of a run.
pub struct ReportPaper;

fn series_name(e: &CorrespondenceEval) -> String {
    let method = e.tags.get("method").cloned().unwrap_or_else(|| e.method.clone());
    match e.tags.get("object") {
        Some(o) => format!("{method} ({o})"),
        None => method,
    }
}

impl TypedOperator for ReportPaper {
    type Params = PaperParams;
    const NAME: &'static str = "report.paper";
    const VERSION: u32 = 2;
    const DOC: &'static str = "Collects evaluations (eval.correspondence, baseline.sift_match) into the paper's \
        tables by their tags: `test: video` (Table 2: columns per `object`), `test: pairs` (Table 1: `background` \
        same|different × `split` train-train|train-test|test-test), `test: pixelwise` (Figure 6), `test: keypoints` \
        (Figure 5); rows per `method`. Writes into the run directory results.md (mean ± std, over the image and over \
        the object mask), results.json (every row and every evaluation's summary) and figures/test1-cumulative.png, \
        figures/test3-pixelwise.png, figures/test4-errors.png for the tests present. Tracking results wired into \
        `tracks` (eval.track) add a table of cycle errors and errors.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::many("evals", CorrespondenceEval::TYPE, "the evaluations, tagged (see the doc)"),
            PortSpec::optional_many("tracks", TrackEval::TYPE, "tracking results (eval.track), a table row each"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional("files", FileList::TYPE, "the written tables and figures")]
    }

    fn check(p: &PaperParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if !(p.error_bin > 0.0 && p.error_max >= p.error_bin && p.error_max.is_finite()) {
            issues.push(ParamIssue::at("error_bin", "need 0 < error_bin ≤ error_max"));
        }
        issues
    }

    fn run(p: &PaperParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let evals = inputs.all::<CorrespondenceEval>("evals")?;
        let tracks = inputs.all::<TrackEval>("tracks")?;
        let table: Vec<Row> = rows(&evals).map_err(|e| {
            OpError::with_help(
                e.to_string(),
                "tag each evaluation (`tags:` param) with test: video|pairs|pixelwise|keypoints, method, object and, \
                 for pairs, background: same|different and split: train-train|train-test|test-test",
            )
        })?;
        let dir = ctx.run_dir()?.to_path_buf();
        let mut files: Vec<PathBuf> = Vec::new();
        let mut write = |name: &str, bytes: &[u8]| -> Result<(), OpError> {
            let path = dir.join(name);
            write_atomic(&path, bytes).map_err(|e| OpError::io("write", &path, e))?;
            files.push(path);
            Ok(())
        };
        let text = markdown(&p.title, &table) + &tracks_markdown(&tracks);
        write("results.md", text.as_bytes())?;
        let json = serde_json::json!({
            "title": p.title,
            "rows": table,
            "evaluations": evals.iter().map(|e| {
                let mut s = serde_json::to_value(e.summary()).unwrap_or_default();
                if let Some(o) = s.as_object_mut() {
                    o.remove("per_pair");
                }
                s
            }).collect::<Vec<_>>(),
            "tracks": tracks.iter().map(|t| serde_json::json!({"tags": t.tags, "summary": t.summary()})).collect::<Vec<_>>(),
        });
        let text = serde_json::to_string_pretty(&json).map_err(|e| OpError::failed(e.to_string()))?;
        write("results.json", text.as_bytes())?;

        let of =
            |t: &'static str| evals.iter().copied().filter(move |e| e.tags.get("test").map(String::as_str) == Some(t));
        let figures = dir.join("figures");
        std::fs::create_dir_all(&figures).map_err(|e| OpError::io("create", &figures, e))?;
        let mut charts: Vec<(&str, LineChart)> = Vec::new();
        let video: Vec<Series> = of("video").map(|e| Series { name: series_name(e), points: cumulative(e) }).collect();
        if !video.is_empty() {
            charts.push((
                "test1-cumulative.png",
                LineChart {
                    title: "Test 1: consecutive frames, cumulative histogram".into(),
                    x_label: "false-positive percentile (%)".into(),
                    y_label: "fraction of queries".into(),
                    series: video,
                    right: None,
                },
            ));
        }
        let pixelwise: Vec<Series> =
            of("pixelwise").map(|e| Series { name: series_name(e), points: cumulative(e) }).collect();
        if !pixelwise.is_empty() {
            charts.push((
                "test3-pixelwise.png",
                LineChart {
                    title: "Test 3: pixel-wise distribution".into(),
                    x_label: "false-positive percentile (%)".into(),
                    y_label: "fraction of pixels".into(),
                    series: pixelwise,
                    right: None,
                },
            ));
        }
        let errors: Vec<Series> = of("keypoints")
            .map(|e| Series { name: series_name(e), points: error_histogram(e, p.error_bin, p.error_max) })
            .collect();
        if !errors.is_empty() {
            charts.push((
                "test4-errors.png",
                LineChart {
                    title: format!("Test 4: error at SIFT keypoints (last bin: ≥ {} px)", p.error_max),
                    x_label: "pixel error of the best match".into(),
                    y_label: "fraction of keypoints".into(),
                    series: errors,
                    right: None,
                },
            ));
        }
        for (name, chart) in charts {
            let path = figures.join(name);
            chart.write_png(&path, 720, 450).map_err(OpError::failed)?;
            files.push(path);
        }
        tracing::info!(rows = table.len(), dir = %dir.display(), "results written");
        Ok(Outputs::new().with("files", Value::new(FileList { paths: files })))
    }
}
