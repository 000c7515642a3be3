//! `eval.flow`: accuracy of an estimated optical flow against exact flow — endpoint error
//! over the valid pixels and over the object, accuracy within 1 and 3 px, and the
//! outlier rate — per pair and over the video, with the error of zero flow beside it so a
//! reader sees how much motion there was to find.

use std::collections::{BTreeMap, HashMap};

use descry_graph::rundir::write_atomic;
use descry_graph::{
    op_params, FileList, Inputs, NodeContext, OpError, Outputs, PortSpec, TypedOperator, TypedValue, Value,
};
use image::GrayImage;
use serde::Serialize;

use crate::types::{FlowField, FlowSeq, MaskSeq};

op_params! {
    /// Params of `eval.flow`.
    pub struct EvalFlowParams {
        /// Name of the evaluated method in tables (default: the node id).
        label: Option<String> = None,
        /// Labels of this evaluation for results tables, e.g. `{flow: farneback, object: drill}`.
        tags: BTreeMap<String, String> = BTreeMap::new(),
    }
}

/// Flow accuracy against exact flow.
pub struct EvalFlow;

/// Error statistics over one set of pixels.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FlowStats {
    /// Pixels counted.
    pub pixels: usize,
    /// Mean endpoint error (px).
    pub epe: f64,
    /// Share of pixels with an endpoint error ≤ 1 px.
    pub within_1px: f64,
    /// Share with an endpoint error ≤ 3 px.
    pub within_3px: f64,
    /// Share of outliers: error > 3 px and > 5 % of the true motion (KITTI's rule).
    pub outliers: f64,
    /// Mean endpoint error of zero flow on the same pixels (the mean true motion, px).
    pub zero_flow_epe: f64,
}

/// Running sums of [`FlowStats`].
#[derive(Clone, Copy, Default)]
struct Sums {
    n: usize,
    epe: f64,
    within1: usize,
    within3: usize,
    outliers: usize,
    motion: f64,
}

impl Sums {
    /// Adds a pixel; a non-finite estimate counts as zero flow and as an outlier.
    fn add(&mut self, est: [f32; 2], truth: [f32; 2]) {
        let finite = est[0].is_finite() && est[1].is_finite();
        let est = if finite { est } else { [0.0, 0.0] };
        let e = f64::from(((est[0] - truth[0]).powi(2) + (est[1] - truth[1]).powi(2)).sqrt());
        let m = f64::from((truth[0].powi(2) + truth[1].powi(2)).sqrt());
        self.n += 1;
        self.epe += e;
        self.within1 += usize::from(e <= 1.0);
        self.within3 += usize::from(e <= 3.0);
        self.outliers += usize::from(!finite || (e > 3.0 && e > 0.05 * m));
        self.motion += m;
    }

    fn merge(&mut self, o: &Sums) {
        self.n += o.n;
        self.epe += o.epe;
        self.within1 += o.within1;
        self.within3 += o.within3;
        self.outliers += o.outliers;
        self.motion += o.motion;
    }

    fn stats(&self) -> Option<FlowStats> {
        let n = self.n as f64;
        (self.n > 0).then(|| FlowStats {
            pixels: self.n,
            epe: self.epe / n,
            within_1px: self.within1 as f64 / n,
            within_3px: self.within3 as f64 / n,
            outliers: self.outliers as f64 / n,
            zero_flow_epe: self.motion / n,
        })
    }
}

/// The result of one frame pair.
#[derive(Clone, Debug, Serialize)]
pub struct PairFlowEval {
    /// Source index of frame A.
    pub a: usize,
    /// Source index of frame B.
    pub b: usize,
    /// Over every pixel where the exact flow is valid.
    pub valid: Option<FlowStats>,
    /// Over the valid pixels on A's object (when masks are wired).
    pub object: Option<FlowStats>,
}

/// Mean and sample standard deviation.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one value).
    pub std: f64,
}

fn mean_std(xs: &[f64]) -> Option<MeanStd> {
    if xs.is_empty() {
        return None;
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = if xs.len() > 1 { xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    Some(MeanStd { mean, std: var.sqrt() })
}

/// What `metrics.json` holds.
#[derive(Debug, Serialize)]
pub struct FlowEvalSummary {
    /// The evaluated method.
    pub method: String,
    /// The evaluation's tags.
    pub tags: BTreeMap<String, String>,
    /// Frame pairs evaluated.
    pub pairs_evaluated: usize,
    /// Pooled over every valid pixel of every pair.
    pub pooled_valid: Option<FlowStats>,
    /// Pooled over every valid object pixel of every pair.
    pub pooled_object: Option<FlowStats>,
    /// Per-pair mean EPE over valid pixels: mean ± std over pairs.
    pub epe_valid_over_pairs: Option<MeanStd>,
    /// Per-pair mean EPE over valid object pixels: mean ± std over pairs.
    pub epe_object_over_pairs: Option<MeanStd>,
    /// Each pair.
    pub pairs: Vec<PairFlowEval>,
}

/// Compares `est` with `truth` where `valid` is set, separately on `object` when given.
pub fn compare(
    est: &FlowField,
    truth: &FlowField,
    valid: &GrayImage,
    object: Option<&GrayImage>,
) -> (Option<FlowStats>, Option<FlowStats>) {
    let (s_valid, s_object) = sums(est, truth, valid, object);
    (s_valid.stats(), object.and_then(|_| s_object.stats()))
}

fn sums(est: &FlowField, truth: &FlowField, valid: &GrayImage, object: Option<&GrayImage>) -> (Sums, Sums) {
    let (mut all, mut obj) = (Sums::default(), Sums::default());
    for y in 0..truth.height {
        for x in 0..truth.width {
            if valid.get_pixel(x, y).0[0] < 128 {
                continue;
            }
            let (e, t) = (est.get(x, y), truth.get(x, y));
            if !(t[0].is_finite() && t[1].is_finite()) {
                continue;
            }
            all.add(e, t);
            if object.is_some_and(|m| m.get_pixel(x, y).0[0] > 127) {
                obj.add(e, t);
            }
        }
    }
    (all, obj)
}

impl TypedOperator for EvalFlow {
    type Params = EvalFlowParams;
    const NAME: &'static str = "eval.flow";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Accuracy of an estimated flow (any flow operator's `flow`) against exact flow \
        (source.render's or source.dataset's `flow` and `valid`): mean endpoint error over the valid pixels and, with \
        masks, over A's object; the shares within 1 px and 3 px; outliers (error > 3 px and > 5 % of the motion); and \
        zero flow's error on the same pixels (the mean true motion). Pairs are matched by their frame indices. Writes \
        metrics.json (pooled, per pair, mean ± std over pairs); sweeps tabulate the object EPE.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("flow", FlowSeq::TYPE, "the estimated flow"),
            PortSpec::new("truth", FlowSeq::TYPE, "the exact flow of the same frames"),
            PortSpec::new("valid", MaskSeq::TYPE, "where the exact flow is valid (one mask per exact pair)"),
            PortSpec::optional("masks", MaskSeq::TYPE, "object masks of the frames (adds the on-object statistics)"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional("files", FileList::TYPE, "the written metrics.json")]
    }

    fn run(p: &EvalFlowParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let est = inputs.get::<FlowSeq>("flow")?;
        let truth = inputs.get::<FlowSeq>("truth")?;
        let valid = inputs.get::<MaskSeq>("valid")?;
        let masks = inputs.optional::<MaskSeq>("masks")?;
        if valid.masks.len() != truth.fields.len() {
            return Err(OpError::with_help(
                format!("{} validity masks for {} exact flow fields", valid.masks.len(), truth.fields.len()),
                "wire the `valid` output of the node whose `flow` is wired to `truth`",
            ));
        }
        let by_pair: HashMap<(usize, usize), usize> =
            est.from.iter().zip(&est.to).enumerate().map(|(k, (&a, &b))| ((a, b), k)).collect();
        let mask_of: Option<HashMap<usize, usize>> =
            masks.map(|m| m.indices.iter().enumerate().map(|(k, &i)| (i, k)).collect());
        let mut pairs = Vec::with_capacity(truth.fields.len());
        let (mut pooled_valid, mut pooled_object) = (Sums::default(), Sums::default());
        for (i, t) in truth.fields.iter().enumerate() {
            ctx.check_cancelled()?;
            let (a, b) = (truth.from[i], truth.to[i]);
            let k = by_pair.get(&(a, b)).copied().ok_or_else(|| {
                OpError::with_help(
                    format!("the estimated flow has no field for the pair {a}→{b} of the exact flow"),
                    "estimate the flow on the same frames (wire the same frames to the flow operator)",
                )
            })?;
            let e = &est.fields[k];
            let v = &valid.masks[i];
            if (e.width, e.height) != (t.width, t.height) || v.dimensions() != (t.width, t.height) {
                return Err(OpError::with_help(
                    format!(
                        "pair {a}→{b}: estimated flow {}×{}, exact flow {}×{}, validity {}×{}",
                        e.width,
                        e.height,
                        t.width,
                        t.height,
                        v.width(),
                        v.height()
                    ),
                    "compare flow of frames of one size (resize the frames before the flow operator, not after)",
                ));
            }
            let object = match (masks, &mask_of) {
                (Some(m), Some(ix)) => {
                    let j = ix.get(&a).ok_or_else(|| {
                        OpError::failed(format!("frame {a} has no object mask; wire masks of the same frames"))
                    })?;
                    let o = m.masks[*j].as_ref();
                    if o.dimensions() != (t.width, t.height) {
                        return Err(OpError::failed(format!(
                            "frame {a}'s object mask is {}×{}, its flow {}×{}",
                            o.width(),
                            o.height(),
                            t.width,
                            t.height
                        )));
                    }
                    Some(o)
                }
                _ => None,
            };
            let (sv, so) = sums(e, t, v, object);
            pooled_valid.merge(&sv);
            pooled_object.merge(&so);
            pairs.push(PairFlowEval { a, b, valid: sv.stats(), object: object.and_then(|_| so.stats()) });
        }
        let over = |f: fn(&PairFlowEval) -> Option<&FlowStats>| {
            mean_std(&pairs.iter().filter_map(|p| f(p).map(|s| s.epe)).collect::<Vec<_>>())
        };
        let summary = FlowEvalSummary {
            method: p.label.clone().unwrap_or_else(|| ctx.node_id.to_string()),
            tags: p.tags.clone(),
            pairs_evaluated: pairs.len(),
            pooled_valid: pooled_valid.stats(),
            pooled_object: masks.and_then(|_| pooled_object.stats()),
            epe_valid_over_pairs: over(|p| p.valid.as_ref()),
            epe_object_over_pairs: over(|p| p.object.as_ref()),
            pairs,
        };
        match (&summary.epe_valid_over_pairs, &summary.epe_object_over_pairs) {
            (Some(v), Some(o)) => tracing::info!(
                valid = format_args!("{:.3}", v.mean),
                object = format_args!("{:.3}", o.mean),
                "endpoint error (px, mean over pairs)"
            ),
            (Some(v), None) => tracing::info!(valid = format_args!("{:.3}", v.mean), "endpoint error (px)"),
            _ => tracing::warn!("no valid pixel to evaluate the flow on"),
        }
        let path = ctx.artifact_dir()?.join("metrics.json");
        let json = serde_json::to_string_pretty(&summary).map_err(|e| OpError::failed(e.to_string()))?;
        write_atomic(&path, json.as_bytes()).map_err(|e| OpError::io("write", &path, e))?;
        Ok(Outputs::new().with("files", Value::new(FileList { paths: vec![path] })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(w: u32, h: u32, f: impl Fn(u32, u32) -> [f32; 2]) -> FlowField {
        let mut out = FlowField::zeros(w, h);
        for y in 0..h {
            for x in 0..w {
                let v = f(x, y);
                let i = 2 * (y * w + x) as usize;
                out.data[i] = v[0];
                out.data[i + 1] = v[1];
            }
        }
        out
    }

    #[test]
    fn known_errors_on_valid_and_object_pixels() {
        let truth = field(4, 2, |_, _| [3.0, 4.0]);
        // Exact on the left half, 2 px off in x on the right half.
        let est = field(4, 2, |x, _| if x < 2 { [3.0, 4.0] } else { [5.0, 4.0] });
        let valid = GrayImage::from_fn(4, 2, |x, y| image::Luma([if (x, y) == (3, 1) { 0 } else { 255 }]));
        let object = GrayImage::from_fn(4, 2, |x, _| image::Luma([if x >= 2 { 255 } else { 0 }]));
        let (v, o) = compare(&est, &truth, &valid, Some(&object));
        let (v, o) = (v.unwrap(), o.unwrap());
        assert_eq!((v.pixels, o.pixels), (7, 3));
        assert!((v.epe - 6.0 / 7.0).abs() < 1e-9 && (o.epe - 2.0).abs() < 1e-9);
        assert!((v.within_1px - 4.0 / 7.0).abs() < 1e-9 && v.within_3px == 1.0 && v.outliers == 0.0);
        assert!((o.zero_flow_epe - 5.0).abs() < 1e-9);
        // A 10-px miss is an outlier; a non-finite estimate too (two pixels each).
        let far = field(4, 2, |x, _| {
            if x == 0 {
                [13.0, 4.0]
            } else if x == 1 {
                [f32::NAN, 0.0]
            } else {
                [3.0, 4.0]
            }
        });
        let (v, _) = compare(&far, &truth, &valid, None);
        assert!((v.unwrap().outliers - 4.0 / 7.0).abs() < 1e-9);
    }

    #[test]
    fn no_valid_pixel_gives_no_statistics() {
        let f = field(2, 2, |_, _| [1.0, 0.0]);
        let (v, o) = compare(&f, &f, &GrayImage::new(2, 2), Some(&GrayImage::new(2, 2)));
        assert!(v.is_none() && o.is_none());
    }
}
