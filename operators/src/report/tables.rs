//! The paper's tables and curves computed from tagged evaluations (no I/O here).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::eval::metric::FpParts;
use crate::eval::summary::{CorrespondenceEval, MeanStd};

/// The tests of the paper an evaluation can belong to (its `test` tag).
pub const TESTS: [&str; 4] = ["video", "pairs", "pixelwise", "keypoints"];
/// Values of the `background` tag, in table order.
pub const BACKGROUNDS: [&str; 2] = ["same", "different"];
/// Values of the `split` tag, in table order.
pub const SPLITS: [&str; 3] = ["train-train", "train-test", "test-test"];

/// Why evaluations cannot be tabulated.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TableError {
    /// A tag has a value the tables do not know.
    #[error("evaluation `{method}` has {tag}: {value}, expected one of {expected}")]
    BadTag {
        /// The evaluation's method.
        method: String,
        /// Tag name.
        tag: &'static str,
        /// The value found.
        value: String,
        /// The allowed values.
        expected: String,
    },
    /// A test needs a tag the evaluation lacks.
    #[error("evaluation `{method}` (test {test}) has no `{tag}` tag")]
    MissingTag {
        /// The evaluation's method.
        method: String,
        /// The test.
        test: String,
        /// The missing tag.
        tag: &'static str,
    },
    /// Two evaluations claim the same table cell.
    #[error("evaluations fill the same cell twice: {0}")]
    Duplicate(String),
}

/// One evaluation reduced to what the tables show.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// `method` tag (or the evaluation's label).
    pub method: String,
    /// `object` tag (empty when absent).
    pub object: String,
    /// The `test` tag (`other` when absent).
    pub test: String,
    /// `background` tag (pairs test).
    pub background: Option<String>,
    /// `split` tag (pairs test).
    pub split: Option<String>,
    /// Frame pairs.
    pub pairs: usize,
    /// Queries.
    pub queries: usize,
    /// False-positive percentile over the image: mean ± std over pairs (%).
    pub fp_image: MeanStd,
    /// The same over the object mask, when masks were given.
    pub fp_object: Option<MeanStd>,
    /// The image-wide mean split by where the closer pixels lie (means over pairs), when
    /// masks were given.
    pub fp_parts: Option<FpParts<f64>>,
    /// Where that split puts "near" background: within this many pixels of the object.
    pub near_px: u32,
    /// Median false-positive percentile over all queries (image, %).
    pub fp_image_median: f64,
    /// Share of queries with a false-positive percentile below 1 % and 5 % (image).
    pub fp_below: [f64; 2],
    /// Mean and median pixel error of the best match.
    pub error_px: [f64; 2],
    /// Share of best matches within 3, 5 and 10 pixels.
    pub pck: [f64; 3],
    /// Area under PCK for k = 1…pck_max.
    pub pck_auc: f64,
}

fn tag(e: &CorrespondenceEval, name: &str) -> Option<String> {
    e.tags.get(name).cloned()
}

fn check(method: &str, t: &'static str, value: &str, allowed: &[&str]) -> Result<(), TableError> {
    if allowed.contains(&value) {
        Ok(())
    } else {
        Err(TableError::BadTag { method: method.into(), tag: t, value: value.into(), expected: allowed.join(", ") })
    }
}

impl Row {
    /// The row of one evaluation, its tags checked.
    pub fn of(e: &CorrespondenceEval) -> Result<Row, TableError> {
        let s = e.summary();
        let method = tag(e, "method").unwrap_or_else(|| e.method.clone());
        let test = tag(e, "test").unwrap_or_else(|| "other".into());
        if test != "other" {
            check(&method, "test", &test, &TESTS)?;
        }
        let (background, split) = (tag(e, "background"), tag(e, "split"));
        if test == "pairs" {
            for (name, value, allowed) in
                [("background", &background, &BACKGROUNDS[..]), ("split", &split, &SPLITS[..])]
            {
                let v = value.as_deref().ok_or_else(|| TableError::MissingTag {
                    method: method.clone(),
                    test: test.clone(),
                    tag: name,
                })?;
                check(&method, name, v, allowed)?;
            }
        }
        let fp: Vec<f64> = e.all_queries().iter().map(|q| f64::from(q.fp_image)).filter(|v| v.is_finite()).collect();
        let below = |t: f64| {
            if fp.is_empty() {
                f64::NAN
            } else {
                fp.iter().filter(|&&v| v < t).count() as f64 / fp.len() as f64
            }
        };
        let pck = |k: u32| s.pooled.pck.iter().find(|(t, _)| *t == k).map_or(f64::NAN, |(_, v)| *v);
        Ok(Row {
            object: tag(e, "object").unwrap_or_default(),
            method,
            test,
            background,
            split,
            pairs: s.pairs,
            queries: s.pooled.queries,
            fp_image: s.fp_image_over_pairs,
            fp_object: s.fp_object_over_pairs,
            fp_parts: s.fp_parts_over_pairs,
            near_px: s.near_px,
            fp_image_median: s.pooled.fp_image_median,
            fp_below: [below(1.0), below(5.0)],
            error_px: [s.pooled.error_px_mean, s.pooled.error_px_median],
            pck: [pck(3), pck(5), pck(10)],
            pck_auc: s.pooled.pck_auc,
        })
    }

    /// The table cell's identity, for duplicate detection.
    fn key(&self) -> String {
        format!(
            "test {}, method {}, object {}, background {}, split {}",
            self.test,
            self.method,
            self.object,
            self.background.as_deref().unwrap_or("-"),
            self.split.as_deref().unwrap_or("-")
        )
    }
}

/// Rows of every evaluation; refuses unknown tag values and two evaluations in one cell.
pub fn rows(evals: &[&CorrespondenceEval]) -> Result<Vec<Row>, TableError> {
    let rows: Vec<Row> = evals.iter().map(|e| Row::of(e)).collect::<Result<_, _>>()?;
    let mut seen = BTreeMap::new();
    for r in &rows {
        if seen.insert(r.key(), ()).is_some() {
            return Err(TableError::Duplicate(r.key()));
        }
    }
    Ok(rows)
}

/// Distinct values in first-seen order.
fn distinct<'a>(values: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for v in values {
        if !out.contains(&v) {
            out.push(v);
        }
    }
    out
}

fn ms(m: &MeanStd) -> String {
    if m.mean.is_finite() {
        format!("{:.2} ± {:.2}", m.mean, m.std)
    } else {
        "–".into()
    }
}

fn pct(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1} %", 100.0 * v)
    } else {
        "–".into()
    }
}

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2}")
    } else {
        "–".into()
    }
}

/// Which false-positive variant a table shows.
#[derive(Clone, Copy)]
enum Over {
    Image,
    Object,
}

impl Over {
    fn pick(self, r: &Row) -> Option<MeanStd> {
        match self {
            Over::Image => Some(r.fp_image),
            Over::Object => r.fp_object,
        }
    }
    fn name(self) -> &'static str {
        match self {
            Over::Image => "whole image",
            Over::Object => "object mask of B",
        }
    }
}

fn table_pairs(rows: &[&Row], intro: &str, cell: impl Fn(&Row) -> Option<String>, out: &mut String) {
    out.push_str(&format!("\n{intro}\n\n"));
    out.push_str("| Method | Object |");
    for bg in BACKGROUNDS {
        for sp in SPLITS {
            out.push_str(&format!(" {bg} bg, {} |", title(sp)));
        }
    }
    out.push_str("\n|---|---|");
    out.push_str(&"---:|".repeat(BACKGROUNDS.len() * SPLITS.len()));
    out.push('\n');
    for method in distinct(rows.iter().map(|r| r.method.as_str())) {
        for object in distinct(rows.iter().filter(|r| r.method == method).map(|r| r.object.as_str())) {
            out.push_str(&format!("| {method} | {} |", dash(object)));
            for bg in BACKGROUNDS {
                for sp in SPLITS {
                    let found = rows.iter().find(|r| {
                        r.method == method
                            && r.object == object
                            && r.background.as_deref() == Some(bg)
                            && r.split.as_deref() == Some(sp)
                    });
                    let text = found.and_then(|r| cell(r)).unwrap_or_else(|| "–".to_string());
                    out.push_str(&format!(" {text} |"));
                }
            }
            out.push('\n');
        }
    }
}

fn table_pairs_fp(rows: &[&Row], over: Over, out: &mut String) {
    let intro = format!("Mean false-positive percentile (%, mean ± std over pairs), over the {}:", over.name());
    table_pairs(rows, &intro, |r| over.pick(r).map(|m| ms(&m)), out);
}

/// The split of the image-wide table: where the closer pixels lie.
fn table_pairs_parts(rows: &[&Row], out: &mut String) {
    let mut near: Vec<u32> = rows.iter().filter(|r| r.fp_parts.is_some()).map(|r| r.near_px).collect();
    near.sort_unstable();
    near.dedup();
    let near = match near.as_slice() {
        [one] => format!("within {one} px of it"),
        _ => "near it (each evaluation's `near` × its frame width)".to_string(),
    };
    let intro = format!(
        "Where the image-wide false positives lie (% of B's pixels, means over pairs; they add up to the \
         first table): on the object / on the background {near} / on the background beyond:"
    );
    table_pairs(
        rows,
        &intro,
        |r| r.fp_parts.map(|p| format!("{} / {} / {}", num(p.object), num(p.near), num(p.far))),
        out,
    );
}

fn title(split: &str) -> String {
    split.split('-').map(|w| w[..1].to_uppercase() + &w[1..]).collect::<Vec<_>>().join("-")
}

fn dash(s: &str) -> &str {
    if s.is_empty() {
        "–"
    } else {
        s
    }
}

/// Where the best match lands: its median pixel error and the queries within 3 / 5 / 10 px.
fn located(r: &Row) -> String {
    let p = |v: f64| if v.is_finite() { format!("{:.0}", 100.0 * v) } else { "–".into() };
    let median = if r.error_px[1].is_finite() { format!("{:.1} px", r.error_px[1]) } else { "–".into() };
    format!("{median} · {}/{}/{} %", p(r.pck[0]), p(r.pck[1]), p(r.pck[2]))
}

/// The intro of the tables of [`located`] cells.
const LOCATED: &str = "Where the best match lands (queries lie on the object): median pixel error · queries \
    within 3 / 5 / 10 px (all queries pooled):";

fn table_video_fp(rows: &[&Row], over: Over, out: &mut String) {
    let intro = format!(
        "Mean false-positive percentile (%, mean ± std over the video's frame pairs), over the {}:",
        over.name()
    );
    table_video(rows, &intro, |r| over.pick(r).map(|m| ms(&m)), out);
}

fn table_video(rows: &[&Row], intro: &str, cell: impl Fn(&Row) -> Option<String>, out: &mut String) {
    let objects = distinct(rows.iter().map(|r| r.object.as_str()));
    out.push_str(&format!("\n{intro}\n\n"));
    out.push_str("| Method |");
    for o in &objects {
        out.push_str(&format!(" {} |", dash(o)));
    }
    out.push_str("\n|---|");
    out.push_str(&"---:|".repeat(objects.len()));
    out.push('\n');
    for method in distinct(rows.iter().map(|r| r.method.as_str())) {
        out.push_str(&format!("| {method} |"));
        for o in &objects {
            let found = rows.iter().find(|r| r.method == method && r.object == *o);
            out.push_str(&format!(" {} |", found.and_then(|r| cell(r)).unwrap_or_else(|| "–".to_string())));
        }
        out.push('\n');
    }
}

fn table_pixelwise(rows: &[&Row], out: &mut String) {
    out.push_str("\n| Method | Object | Pixels | Median false-positive % | Pixels < 1 % | Pixels < 5 % |\n");
    out.push_str("|---|---|---:|---:|---:|---:|\n");
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.method,
            dash(&r.object),
            r.queries,
            num(r.fp_image_median),
            pct(r.fp_below[0]),
            pct(r.fp_below[1])
        ));
    }
}

fn table_errors(rows: &[&Row], out: &mut String) {
    out.push_str(
        "\n| Method | Object | Queries | Mean error (px) | Median error (px) | Within 3 px | Within 5 px | Within 10 px | PCK AUC |\n",
    );
    out.push_str("|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.method,
            dash(&r.object),
            r.queries,
            num(r.error_px[0]),
            num(r.error_px[1]),
            pct(r.pck[0]),
            pct(r.pck[1]),
            pct(r.pck[2]),
            num(r.pck_auc)
        ));
    }
}

/// `results.md`: one section per test present, in the paper's layout.
pub fn markdown(title_text: &str, rows: &[Row]) -> String {
    let of = |t: &str| rows.iter().filter(|r| r.test == t).collect::<Vec<_>>();
    let mut out = format!("# {title_text}\n");
    let video = of("video");
    if !video.is_empty() {
        out.push_str("\n## Test 1 — consecutive frames of a test video (paper Table 2)\n");
        table_video_fp(&video, Over::Image, &mut out);
        if video.iter().any(|r| r.fp_object.is_some()) {
            table_video_fp(&video, Over::Object, &mut out);
        }
        table_video(&video, LOCATED, |r| Some(located(r)), &mut out);
        out.push_str("\nCumulative histogram: `figures/test1-cumulative.png`.\n");
    }
    let pairs = of("pairs");
    if !pairs.is_empty() {
        out.push_str("\n## Test 2 — random frame pairs, train/test × background (paper Table 1)\n");
        table_pairs_fp(&pairs, Over::Image, &mut out);
        if pairs.iter().any(|r| r.fp_object.is_some()) {
            table_pairs_fp(&pairs, Over::Object, &mut out);
        }
        table_pairs(&pairs, LOCATED, |r| Some(located(r)), &mut out);
        if pairs.iter().any(|r| r.fp_parts.is_some()) {
            table_pairs_parts(&pairs, &mut out);
        }
    }
    let pixelwise = of("pixelwise");
    if !pixelwise.is_empty() {
        out.push_str("\n## Test 3 — pixel-wise distribution (paper Fig. 6)\n");
        out.push_str("\nEvery visible object pixel of A is a query; false-positive percentile over the whole image.\n");
        table_pixelwise(&pixelwise, &mut out);
        out.push_str("\nFraction of pixels vs false-positive percentile: `figures/test3-pixelwise.png`.\n");
    }
    let keypoints = of("keypoints");
    if !keypoints.is_empty() {
        out.push_str("\n## Test 4 — at SIFT keypoints (paper Fig. 5)\n");
        out.push_str("\nQueries are SIFT keypoints of A on the object; pixel error of the best match in B.\n");
        table_errors(&keypoints, &mut out);
        out.push_str("\nError histogram: `figures/test4-errors.png`.\n");
    }
    let other = of("other");
    if !other.is_empty() {
        out.push_str("\n## Other evaluations\n");
        table_errors(&other, &mut out);
        out.push_str("\n| Method | Object | Pairs | False-positive % (image) | False-positive % (object) |\n");
        out.push_str("|---|---|---:|---:|---:|\n");
        for r in &other {
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} |\n",
                r.method,
                dash(&r.object),
                r.pairs,
                ms(&r.fp_image),
                r.fp_object.as_ref().map_or("–".into(), ms)
            ));
        }
    }
    out
}

/// Share of queries with a false-positive percentile ≤ x, for x = 0, 0.5, …, 100 (image).
pub fn cumulative(e: &CorrespondenceEval) -> Vec<(f64, f64)> {
    let mut fp: Vec<f64> = e.all_queries().iter().map(|q| f64::from(q.fp_image)).filter(|v| v.is_finite()).collect();
    fp.sort_by(f64::total_cmp);
    let n = fp.len().max(1) as f64;
    (0..=200)
        .map(|i| {
            let x = i as f64 * 0.5;
            (x, fp.partition_point(|&v| v <= x) as f64 / n)
        })
        .collect()
}

/// Histogram of best-match pixel errors: share of queries per `bin`-pixel bin up to `max`
/// (the last bin holds everything beyond), as a step curve.
pub fn error_histogram(e: &CorrespondenceEval, bin: f64, max: f64) -> Vec<(f64, f64)> {
    let q = e.all_queries();
    let bins = (max / bin).ceil() as usize;
    let mut counts = vec![0usize; bins + 1];
    for r in &q {
        let k = ((f64::from(r.error_px) / bin).floor() as usize).min(bins);
        counts[k] += 1;
    }
    let n = q.len().max(1) as f64;
    counts
        .iter()
        .enumerate()
        .flat_map(|(k, &c)| {
            let y = c as f64 / n;
            [(k as f64 * bin, y), ((k + 1) as f64 * bin, y)]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::metric::QueryResult;
    use crate::eval::summary::PairEval;

    fn eval(tags: &[(&str, &str)], fps: &[f32]) -> CorrespondenceEval {
        let queries = fps
            .iter()
            .map(|&fp| QueryResult {
                a: [0, 0],
                truth: [0, 0],
                fp_image: fp,
                fp_object: Some(fp),
                best: [3, 4],
                error_px: 5.0,
                best_on_object: Some(true),
                fp_parts: Some(FpParts { object: fp / 2.0, near: fp / 4.0, far: fp / 4.0 }),
            })
            .collect();
        CorrespondenceEval {
            method: "m".into(),
            pck_max: 10,
            near_px: 32,
            tags: tags.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
            pairs: vec![PairEval { a: 0, b: 1, queries }],
        }
    }

    #[test]
    fn pairs_table_in_the_papers_layout() {
        let a = eval(
            &[("test", "pairs"), ("method", "ours"), ("background", "different"), ("split", "test-test")],
            &[1.0, 3.0],
        );
        let b =
            eval(&[("test", "pairs"), ("method", "SIFT"), ("background", "same"), ("split", "train-train")], &[40.0]);
        let r = rows(&[&a, &b]).unwrap();
        let md = markdown("Results", &r);
        assert!(md.contains("| Method | Object | same bg, Train-Train | same bg, Train-Test | same bg, Test-Test | different bg, Train-Train |"), "{md}");
        assert!(md.contains("| ours | – | – | – | – | – | – | 2.00 ± 0.00 |"), "{md}");
        assert!(md.contains("| SIFT | – | 40.00 ± 0.00 | – |"), "{md}");
        assert!(md.contains("on the background within 32 px of it"), "{md}");
        assert!(md.contains("| ours | – | – | – | – | – | – | 1.00 / 0.50 / 0.50 |"), "{md}");
        // Every best match is 5 px off: outside 3 px, within 5 and 10.
        assert!(md.contains("| ours | – | – | – | – | – | – | 5.0 px · 0/100/100 % |"), "{md}");
    }

    #[test]
    fn tags_are_checked() {
        let bad = eval(&[("test", "pairs"), ("background", "other"), ("split", "test-test")], &[1.0]);
        assert!(matches!(rows(&[&bad]), Err(TableError::BadTag { tag: "background", .. })));
        let missing = eval(&[("test", "pairs"), ("background", "same")], &[1.0]);
        assert!(matches!(rows(&[&missing]), Err(TableError::MissingTag { tag: "split", .. })));
        let unknown = eval(&[("test", "tracking")], &[1.0]);
        assert!(matches!(rows(&[&unknown]), Err(TableError::BadTag { tag: "test", .. })));
        let v = eval(&[("test", "video"), ("object", "drill")], &[1.0]);
        assert!(matches!(rows(&[&v, &v]), Err(TableError::Duplicate(_))));
    }

    #[test]
    fn curves_of_known_queries() {
        let e = eval(&[], &[0.0, 1.0, 50.0, 100.0]);
        let c = cumulative(&e);
        assert_eq!(c[0], (0.0, 0.25));
        assert_eq!(c[2], (1.0, 0.5));
        assert_eq!(c[200], (100.0, 1.0));
        let h = error_histogram(&e, 2.0, 10.0);
        // Every error is 5 px: bin [4, 6) holds all of them.
        assert_eq!(h[4], (4.0, 1.0));
        assert_eq!(h[0], (0.0, 0.0));
        let r = Row::of(&e).unwrap();
        assert_eq!(r.fp_below, [0.25, 0.5]);
    }
}
