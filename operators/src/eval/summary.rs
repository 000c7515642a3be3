//! Aggregates of per-query correspondence results: per pair and over a whole evaluation,
//! and the `correspondence-eval` value that carries them between nodes.

use descry_graph::value::{PortValue, TypedValue, ValueType};
use serde::Serialize;

use super::metric::{FpParts, QueryResult};

/// The thresholds (pixels) at which PCK is reported in summaries.
pub const PCK_REPORTED: [u32; 6] = [1, 3, 5, 10, 25, 50];

/// The results of one frame pair.
#[derive(Clone, Debug)]
pub struct PairEval {
    /// Source index of frame A.
    pub a: usize,
    /// Source index of frame B.
    pub b: usize,
    /// One result per query with a visible ground-truth match.
    pub queries: Vec<QueryResult>,
}

/// Statistics of a set of queries.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    /// Queries.
    pub queries: usize,
    /// Mean false-positive percentile over the whole image of B (%).
    pub fp_image_mean: f64,
    /// Median of the same (%).
    pub fp_image_median: f64,
    /// Mean false-positive percentile over B's object mask (%), when masks were given.
    pub fp_object_mean: Option<f64>,
    /// Median of the same (%).
    pub fp_object_median: Option<f64>,
    /// `fp_image_mean` split by where the closer pixels lie (%, when masks were given).
    pub fp_parts_mean: Option<FpParts<f64>>,
    /// Mean pixel error of the best match.
    pub error_px_mean: f64,
    /// Median pixel error of the best match.
    pub error_px_median: f64,
    /// Share of queries whose best match lies within k pixels, for k in [`PCK_REPORTED`].
    pub pck: Vec<(u32, f64)>,
    /// Area under the PCK curve for k = 1…`pck_max` (1 = every best match exact).
    pub pck_auc: f64,
    /// Share of queries whose best match is off the object (when masks were given).
    pub off_object: Option<f64>,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Means of split percentiles (`None` when there are none).
fn parts_mean(parts: &[FpParts<f64>]) -> Option<FpParts<f64>> {
    (!parts.is_empty()).then(|| {
        let m = |f: fn(&FpParts<f64>) -> f64| mean(&parts.iter().map(f).collect::<Vec<_>>());
        FpParts { object: m(|p| p.object), near: m(|p| p.near), far: m(|p| p.far) }
    })
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// The PCK curve: share of queries with error ≤ k, for k = 1…`max`.
pub fn pck_curve(queries: &[QueryResult], max: u32) -> Vec<f64> {
    let n = queries.len().max(1) as f64;
    (1..=max).map(|k| queries.iter().filter(|q| q.error_px <= k as f32).count() as f64 / n).collect()
}

impl Stats {
    /// Statistics of `queries`; PCK's area is taken over k = 1…`pck_max`.
    pub fn of(queries: &[QueryResult], pck_max: u32) -> Stats {
        // Sparse matchers (SIFT at keypoints) give no percentile: their NaNs are left out.
        let fp: Vec<f64> = queries.iter().map(|q| f64::from(q.fp_image)).filter(|v| v.is_finite()).collect();
        let fo: Vec<f64> = queries.iter().filter_map(|q| q.fp_object.map(f64::from)).collect();
        let err: Vec<f64> = queries.iter().map(|q| f64::from(q.error_px)).collect();
        let parts: Vec<FpParts<f64>> = queries
            .iter()
            .filter_map(|q| q.fp_parts)
            .map(|p| FpParts { object: f64::from(p.object), near: f64::from(p.near), far: f64::from(p.far) })
            .collect();
        let curve = pck_curve(queries, pck_max.max(1));
        let n = queries.len().max(1) as f64;
        let has_mask = !fo.is_empty();
        Stats {
            queries: queries.len(),
            fp_image_mean: mean(&fp),
            fp_image_median: median(fp),
            fp_object_mean: has_mask.then(|| mean(&fo)),
            fp_object_median: has_mask.then(|| median(fo.clone())),
            fp_parts_mean: parts_mean(&parts),
            error_px_mean: mean(&err),
            error_px_median: median(err),
            pck: PCK_REPORTED
                .iter()
                .map(|&k| (k, queries.iter().filter(|q| q.error_px <= k as f32).count() as f64 / n))
                .collect(),
            pck_auc: mean(&curve),
            off_object: has_mask.then(|| queries.iter().filter(|q| q.best_on_object == Some(false)).count() as f64 / n),
        }
    }
}

/// Mean and standard deviation (population) of per-pair values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
}

impl MeanStd {
    /// Of `values` (NaN for none).
    pub fn of(values: &[f64]) -> MeanStd {
        let m = mean(values);
        let var = mean(&values.iter().map(|v| (v - m).powi(2)).collect::<Vec<_>>());
        MeanStd { mean: m, std: var.sqrt() }
    }
}

/// The figures an evaluation is judged by, one number each (what `descry sweep --metric`
/// names, see [`METRICS`]): the paper's false-positive percentile over the image and over
/// the object (means over pairs, %), and where the best match lands: its median pixel error
/// and the share of queries within 3, 5 and 10 px of the truth (pooled over queries, %).
/// Queries lie on the object, so the last four say whether the right point of the object
/// is found.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Figures {
    /// Mean over pairs of the false-positive percentile over B's whole image (%).
    pub fp_image: f64,
    /// The same over B's object mask (%), when masks were given.
    pub fp_object: Option<f64>,
    /// Median pixel error of the best match, all queries pooled.
    pub median_px: f64,
    /// Queries whose best match lies within 3 px (%).
    pub pck3: f64,
    /// Within 5 px (%).
    pub pck5: f64,
    /// Within 10 px (%).
    pub pck10: f64,
}

/// The names of [`Figures`]' fields, what each is, and whether higher is better.
pub const METRICS: [(&str, &str, bool); 6] = [
    ("fp_image", "false-positive percentile over the image (%, mean over pairs)", false),
    ("fp_object", "false-positive percentile over the object (%, mean over pairs)", false),
    ("median_px", "median pixel error of the best match (px)", false),
    ("pck3", "queries matched within 3 px (%)", true),
    ("pck5", "queries matched within 5 px (%)", true),
    ("pck10", "queries matched within 10 px (%)", true),
];

impl Figures {
    /// The figure named `name` (one of [`METRICS`]); `None` for an unknown name or a figure
    /// the evaluation lacks.
    pub fn get(&self, name: &str) -> Option<f64> {
        match name {
            "fp_image" => Some(self.fp_image),
            "fp_object" => self.fp_object,
            "median_px" => Some(self.median_px),
            "pck3" => Some(self.pck3),
            "pck5" => Some(self.pck5),
            "pck10" => Some(self.pck10),
            _ => None,
        }
        .filter(|v| v.is_finite())
    }
}

impl Stats {
    /// The pooled share of queries within `k` px (one of [`PCK_REPORTED`]), in %.
    pub fn pck_percent(&self, k: u32) -> f64 {
        self.pck.iter().find(|(t, _)| *t == k).map_or(f64::NAN, |(_, v)| 100.0 * v)
    }
}

/// A whole evaluation: per-pair statistics, all queries pooled, and per-pair spread.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// What was evaluated (the descriptor source).
    pub method: String,
    /// The evaluation's labels.
    pub tags: std::collections::BTreeMap<String, String>,
    /// Pairs evaluated.
    pub pairs: usize,
    /// The figures it is judged by.
    pub figures: Figures,
    /// All queries pooled.
    pub pooled: Stats,
    /// Mean ± std over pairs of each pair's mean false-positive percentile (image).
    pub fp_image_over_pairs: MeanStd,
    /// The same over the object mask.
    pub fp_object_over_pairs: Option<MeanStd>,
    /// Pixels from the object where the split of the image-wide percentile puts "near".
    pub near_px: u32,
    /// Mean over pairs of each pair's split image-wide percentile (adds up to
    /// `fp_image_over_pairs.mean`).
    pub fp_parts_over_pairs: Option<FpParts<f64>>,
    /// Per pair: (A, B, statistics).
    pub per_pair: Vec<(usize, usize, Stats)>,
}

/// The result of `eval.correspondence`.
#[derive(Clone, Debug)]
pub struct CorrespondenceEval {
    /// What was evaluated.
    pub method: String,
    /// PCK curve range.
    pub pck_max: u32,
    /// Pixels from the object that bound "near" background in the split percentile (of the
    /// last pair's frame size; 0 where nothing is split: no pairs, or sparse matchers).
    pub near_px: u32,
    /// Labels for results tables (`test`, `method`, `object`, `background`, `split`, …).
    pub tags: std::collections::BTreeMap<String, String>,
    /// Per pair results.
    pub pairs: Vec<PairEval>,
}

impl CorrespondenceEval {
    /// Every query of every pair.
    pub fn all_queries(&self) -> Vec<QueryResult> {
        self.pairs.iter().flat_map(|p| p.queries.iter().copied()).collect()
    }

    /// The aggregated statistics.
    pub fn summary(&self) -> Summary {
        let per_pair: Vec<(usize, usize, Stats)> =
            self.pairs.iter().map(|p| (p.a, p.b, Stats::of(&p.queries, self.pck_max))).collect();
        let with_queries: Vec<&Stats> = per_pair.iter().map(|(_, _, s)| s).filter(|s| s.queries > 0).collect();
        let fp_image: Vec<f64> = with_queries.iter().map(|s| s.fp_image_mean).collect();
        let fp_object: Vec<f64> = with_queries.iter().filter_map(|s| s.fp_object_mean).collect();
        let parts: Vec<FpParts<f64>> = with_queries.iter().filter_map(|s| s.fp_parts_mean).collect();
        let pooled = Stats::of(&self.all_queries(), self.pck_max);
        let fp_image_over_pairs = MeanStd::of(&fp_image);
        let fp_object_over_pairs = (!fp_object.is_empty()).then(|| MeanStd::of(&fp_object));
        let figures = Figures {
            fp_image: fp_image_over_pairs.mean,
            fp_object: fp_object_over_pairs.map(|m| m.mean),
            median_px: pooled.error_px_median,
            pck3: pooled.pck_percent(3),
            pck5: pooled.pck_percent(5),
            pck10: pooled.pck_percent(10),
        };
        Summary {
            method: self.method.clone(),
            tags: self.tags.clone(),
            pairs: self.pairs.len(),
            figures,
            pooled,
            fp_image_over_pairs,
            fp_object_over_pairs,
            near_px: self.near_px,
            fp_parts_over_pairs: parts_mean(&parts),
            per_pair,
        }
    }
}

impl PortValue for CorrespondenceEval {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let s = self.summary();
        let object =
            s.fp_object_over_pairs.map(|m| format!(", object {:.2} ± {:.2} %", m.mean, m.std)).unwrap_or_default();
        let f = s.figures;
        format!(
            "{}: {} pairs, {} queries, false positives image {:.2} ± {:.2} %{object}, median error {:.1} px, \
             PCK@3/5/10 {:.0}/{:.0}/{:.0} %",
            s.method,
            s.pairs,
            s.pooled.queries,
            s.fp_image_over_pairs.mean,
            s.fp_image_over_pairs.std,
            f.median_px,
            f.pck3,
            f.pck5,
            f.pck10
        )
    }
}

impl TypedValue for CorrespondenceEval {
    const TYPE: ValueType = ValueType {
        name: "correspondence-eval",
        doc: "per-query correspondence results (false-positive percentile, best-match error) for frame pairs",
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_of_an_evaluation_and_their_names() {
        let pairs = vec![
            PairEval { a: 0, b: 1, queries: vec![q(10.0, 2.0, true), q(20.0, 4.0, true)] },
            PairEval { a: 1, b: 2, queries: vec![q(30.0, 8.0, true), q(40.0, 20.0, false)] },
        ];
        let e = CorrespondenceEval { method: "m".into(), pck_max: 20, near_px: 0, tags: Default::default(), pairs };
        let f = e.summary().figures;
        assert_eq!((f.fp_image, f.fp_object), (25.0, Some(50.0)));
        assert_eq!((f.median_px, f.pck3, f.pck5, f.pck10), (6.0, 25.0, 50.0, 75.0));
        for (name, _, _) in METRICS {
            assert!(f.get(name).is_some(), "{name}");
        }
        assert_eq!(f.get("pck5"), Some(50.0));
        assert_eq!(f.get("typo"), None);
        let text = PortValue::summary(&e);
        assert!(text.contains("median error 6.0 px, PCK@3/5/10 25/50/75 %"), "{text}");
    }

    fn q(fp: f32, err: f32, on: bool) -> QueryResult {
        QueryResult {
            a: [0, 0],
            truth: [0, 0],
            fp_image: fp,
            fp_object: Some(fp * 2.0),
            best: [0, 0],
            error_px: err,
            best_on_object: Some(on),
            fp_parts: Some(FpParts { object: fp * 0.5, near: fp * 0.25, far: fp * 0.25 }),
        }
    }

    #[test]
    fn statistics_of_known_queries() {
        let s = Stats::of(&[q(0.0, 0.0, true), q(10.0, 2.0, true), q(20.0, 30.0, false), q(30.0, 100.0, false)], 100);
        assert_eq!((s.queries, s.fp_image_mean, s.fp_image_median), (4, 15.0, 15.0));
        assert_eq!((s.fp_object_mean, s.error_px_median, s.off_object), (Some(30.0), 16.0, Some(0.5)));
        assert_eq!(s.fp_parts_mean, Some(FpParts { object: 7.5, near: 3.75, far: 3.75 }));
        assert_eq!(s.pck[0], (1, 0.25));
        assert_eq!(s.pck[3], (10, 0.5));
        // AUC over k = 1..100: 1/4 + 1/4·[k ≥ 2] + 1/4·[k ≥ 30] + 1/4·[k ≥ 100], averaged.
        let auc = (100.0 + 99.0 + 71.0 + 1.0) / 400.0;
        assert!((s.pck_auc - auc).abs() < 1e-12, "{}", s.pck_auc);
        assert_eq!((s.pck_percent(3), s.pck_percent(10)), (50.0, 50.0));
        let m = MeanStd::of(&[1.0, 3.0]);
        assert_eq!((m.mean, m.std), (2.0, 1.0));
    }
}
