//! `eval.correspondence`: the paper's false-positive percentile and best-match errors for
//! descriptor images against ground-truth matches.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;

use burn::prelude::*;
use descry_graph::rundir::write_atomic;
use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use super::metric::evaluate_pair;
use super::summary::{CorrespondenceEval, PairEval};
use crate::types::{DescriptorSeq, MaskSeq, MatchSet};

op_params! {
    /// Params of `eval.correspondence`.
    pub struct EvalParams {
        /// Name of the evaluated method in tables (default: the node id).
        label: Option<String> = None,
        /// PCK's area is taken over k = 1…pck_max pixels.
        pck_max: u32 = 100,
        /// With masks, the image-wide percentile is split by where the closer pixels lie: on
        /// the object, on the background within `near` × B's width of it (16 px at 160×120,
        /// 64 px at 640×480: the same share of the frame at every size), or beyond.
        near: f32 = 0.1,
        /// Labels of this evaluation for the results tables (`report.paper` reads `test`, `method`,
        /// `object`, `background`, `split`), e.g. `{test: pairs, method: ours, split: test-test}`.
        tags: BTreeMap<String, String> = BTreeMap::new(),
    }
}

/// Correspondence evaluation of descriptor images.
pub struct EvalCorrespondence;

impl TypedOperator for EvalCorrespondence {
    type Params = EvalParams;
    const NAME: &'static str = "eval.correspondence";
    const VERSION: u32 = 1;
    const DOC: &'static str = "For every query pixel u_a of A with a visible ground-truth match u_b* in B: the \
        false-positive percentile (the paper's metric: % of pixels of B whose descriptor is closer to f_A(u_a) than \
        f_B(u_b*); ties count half), over the whole image and, with masks, over B's object; the best match (nearest \
        descriptor in B), its pixel error, PCK@k and its area for k = 1…pck_max, and the share of best matches off \
        the object; with masks also the image-wide percentile split by where the closer pixels lie (object, \
        background within `near` × the frame's width of it, background beyond). Distances are matrix products \
        on the backend, in blocks of queries. Writes metrics.json (pooled, per pair, mean ± std over pairs) and \
        queries.csv (one row per query).";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("descriptors", DescriptorSeq::TYPE, "descriptor images of the frames"),
            PortSpec::new("matches", MatchSet::TYPE, "ground-truth matches of the frame pairs (from truth.matches)"),
            PortSpec::optional("masks", MaskSeq::TYPE, "object masks of the frames (adds the object-mask variants)"),
            PortSpec::optional(
                "descriptors_b",
                DescriptorSeq::TYPE,
                "descriptor images of B's video, for matches across two videos (truth.matches with coords_b)",
            ),
            PortSpec::optional("masks_b", MaskSeq::TYPE, "object masks of B's video, for matches across two videos"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional("eval", CorrespondenceEval::TYPE, "per-query results and their statistics")]
    }

    fn check(p: &EvalParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.pck_max == 0 {
            issues.push(ParamIssue::at("pck_max", "`pck_max` must be at least 1 pixel"));
        }
        if !(0.0..=1.0).contains(&p.near) {
            issues.push(ParamIssue::at("near", "`near` is a share of the frame's width, from 0 to 1 (e.g. 0.1)"));
        }
        issues
    }

    fn run(p: &EvalParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let desc = inputs.get::<DescriptorSeq>("descriptors")?;
        let matches = inputs.get::<MatchSet>("matches")?;
        let (desc_b, masks) = if matches.across {
            let d = inputs.optional::<DescriptorSeq>("descriptors_b")?.ok_or_else(|| {
                OpError::with_help(
                    "the matches pair frames of two videos, but `descriptors_b` is not wired",
                    "wire the descriptors of B's video (the one given to truth.matches as coords_b) to descriptors_b",
                )
            })?;
            (d, inputs.optional::<MaskSeq>("masks_b")?)
        } else {
            if inputs.value("descriptors_b")?.is_some() {
                return Err(OpError::with_help(
                    "`descriptors_b` is wired, but the matches pair frames of one video",
                    "give truth.matches the second video's coordinate maps as coords_b, or unwire descriptors_b",
                ));
            }
            (desc, inputs.optional::<MaskSeq>("masks")?)
        };
        let bar = ctx.progress(matches.pairs.len(), "evaluating");
        let (pairs, near_px) =
            score_pairs(matches, (desc, desc_b), masks, p.near, &|| ctx.check_cancelled(), &|| bar.inc(1))?;
        bar.finish_and_clear();
        let eval = CorrespondenceEval {
            method: p.label.clone().unwrap_or_else(|| ctx.node_id.to_string()),
            pck_max: p.pck_max,
            near_px,
            tags: p.tags.clone(),
            pairs,
        };
        write_metrics(&eval, ctx)?;
        tracing::info!(summary = %descry_graph::PortValue::summary(&eval), "evaluated");
        Ok(Outputs::new().with("eval", Value::new(eval)))
    }
}

/// Scores `matches` between descriptor images `desc` (A's video) and `desc_b` (B's; the
/// same for matches within one video), with B's `masks` for the on-object figures: one
/// [`PairEval`] per pair, and the `near` band in pixels. `check` is asked before each pair
/// (cancellation), `tick` after it (progress).
pub fn score_pairs(
    matches: &MatchSet,
    (desc, desc_b): (&DescriptorSeq, &DescriptorSeq),
    masks: Option<&MaskSeq>,
    near: f32,
    check: &dyn Fn() -> Result<(), OpError>,
    tick: &dyn Fn(),
) -> Result<(Vec<PairEval>, u32), OpError> {
    let index = |seq: &DescriptorSeq| -> HashMap<usize, usize> {
        seq.indices.iter().enumerate().map(|(k, &i)| (i, k)).collect()
    };
    let (by_index, by_index_b) = (index(desc), index(desc_b));
    let mask_by_index: Option<HashMap<usize, usize>> =
        masks.as_ref().map(|m| m.indices.iter().enumerate().map(|(k, &i)| (i, k)).collect());
    let find = |map: &HashMap<usize, usize>, i: usize, what: &str| {
        map.get(&i).copied().ok_or_else(|| {
            OpError::with_help(
                format!("frame {i} of the matches has no descriptor image"),
                format!("describe the same frames the matches were made from ({what})"),
            )
        })
    };
    let device = Device::flex();
    let mut pairs = Vec::with_capacity(matches.pairs.len());
    let mut near_px = 0;
    for pm in &matches.pairs {
        check()?;
        let (fa, fb) =
            (&desc.maps[find(&by_index, pm.a, "frame A")?], &desc_b.maps[find(&by_index_b, pm.b, "frame B")?]);
        let mask = match (&masks, &mask_by_index) {
            (Some(m), Some(ix)) => {
                let k = ix.get(&pm.b).ok_or_else(|| {
                    OpError::failed(format!("frame {} of the matches has no mask; give masks of the same frames", pm.b))
                })?;
                Some(m.masks[*k].as_ref())
            }
            _ => None,
        };
        let queries: Vec<([u32; 2], [u32; 2])> = pm.matches.iter().filter_map(|m| m.b.map(|b| (m.a, b))).collect();
        near_px = (near * fb.width as f32).round() as u32;
        let queries = evaluate_pair(fa, fb, &queries, mask, near_px, &device)
            .map_err(|e| OpError::failed(format!("pair {}→{}: {e}", pm.a, pm.b)))?;
        pairs.push(PairEval { a: pm.a, b: pm.b, queries });
        tick();
    }
    Ok((pairs, near_px))
}

/// Writes `metrics.json` (pooled, per pair, mean ± std over pairs) and `queries.csv` (one
/// row per query) of `eval` into the node's artifact folder, atomically.
pub fn write_metrics(eval: &CorrespondenceEval, ctx: &NodeContext) -> Result<(), OpError> {
    let dir = ctx.artifact_dir()?;
    let json = serde_json::to_string_pretty(&eval.summary()).map_err(|e| OpError::failed(e.to_string()))?;
    let path = dir.join("metrics.json");
    write_atomic(&path, json.as_bytes()).map_err(|e| OpError::io("write", &path, e))?;
    let mut csv = String::from("a,b,ax,ay,truth_x,truth_y,fp_image,fp_object,best_x,best_y,error_px,best_on_object,fp_object_part,fp_near,fp_far\n");
    for pe in &eval.pairs {
        for q in &pe.queries {
            let opt = |v: Option<String>| v.unwrap_or_default();
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{:.4},{},{},{},{:.3},{},{}",
                pe.a,
                pe.b,
                q.a[0],
                q.a[1],
                q.truth[0],
                q.truth[1],
                q.fp_image,
                opt(q.fp_object.map(|v| format!("{v:.4}"))),
                q.best[0],
                q.best[1],
                q.error_px,
                opt(q.best_on_object.map(|b| u8::from(b).to_string())),
                q.fp_parts.map_or(",,".into(), |p| format!("{:.4},{:.4},{:.4}", p.object, p.near, p.far))
            );
        }
    }
    let path = dir.join("queries.csv");
    write_atomic(&path, csv.as_bytes()).map_err(|e| OpError::io("write", &path, e))?;
    Ok(())
}
