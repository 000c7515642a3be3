//! `baseline.sift_match`: SIFT matching at its own keypoints, scored like descriptors.

use std::collections::{BTreeMap, HashMap};

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use crate::eval::metric::QueryResult;
use crate::eval::summary::{CorrespondenceEval, PairEval};
use crate::types::{Keypoint, KeypointSeq, MaskSeq, MatchSet};

op_params! {
    /// Params of `baseline.sift_match`.
    pub struct SiftMatchParams {
        /// Name of the method in tables (default: the node id).
        label: Option<String> = None,
        /// PCK's area is taken over k = 1…pck_max pixels.
        pck_max: u32 = 100,
        /// Labels for the results tables, as in eval.correspondence.
        tags: BTreeMap<String, String> = BTreeMap::new(),
    }
}

/// Nearest-neighbour SIFT matching between keypoints.
pub struct SiftMatch;

/// The strongest keypoint of `list` at each pixel.
fn by_pixel(list: &[Keypoint], w: u32, h: u32) -> HashMap<[u32; 2], &Keypoint> {
    let mut map: HashMap<[u32; 2], &Keypoint> = HashMap::new();
    for k in list {
        let e = map.entry(k.pixel(w, h)).or_insert(k);
        if k.response > e.response {
            *e = k;
        }
    }
    map
}

fn nearest<'a>(q: &[f32], candidates: &'a [Keypoint]) -> Option<&'a Keypoint> {
    let d = |k: &Keypoint| k.descriptor.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum::<f32>();
    candidates.iter().min_by(|a, b| d(a).total_cmp(&d(b)))
}

impl TypedOperator for SiftMatch {
    type Params = SiftMatchParams;
    const NAME: &'static str = "baseline.sift_match";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Classical sparse matching: for each query of the matches (keypoints of A, from \
        truth.matches with `keypoints`), the keypoint of B whose SIFT descriptor (own scale and orientation) is \
        nearest is its best match; scored with the same statistics as eval.correspondence (pixel error, PCK, \
        off-object share). Sparse matching ranks only B's keypoints, so no false-positive percentile is given \
        (NaN in queries, left out of means). Writes metrics.json.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("keypoints", KeypointSeq::TYPE, "keypoints of the frames (A's, and B's without keypoints_b)"),
            PortSpec::new("matches", MatchSet::TYPE, "ground truth for queries at A's keypoints"),
            PortSpec::optional("keypoints_b", KeypointSeq::TYPE, "keypoints of B's video, for pairs across videos"),
            PortSpec::optional("masks", MaskSeq::TYPE, "object masks of B's frames (for the off-object share)"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional("eval", CorrespondenceEval::TYPE, "per-query results and their statistics")]
    }

    fn check(p: &SiftMatchParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.pck_max == 0 {
            issues.push(ParamIssue::at("pck_max", "`pck_max` must be at least 1 pixel"));
        }
        issues
    }

    fn run(p: &SiftMatchParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let kp_a = inputs.get::<KeypointSeq>("keypoints")?;
        let matches = inputs.get::<MatchSet>("matches")?;
        let kp_b = match (matches.across, inputs.optional::<KeypointSeq>("keypoints_b")?) {
            (true, Some(b)) => b,
            (true, None) => {
                return Err(OpError::with_help(
                    "the matches pair frames of two videos, but `keypoints_b` is not wired",
                    "wire the keypoints of B's video to keypoints_b",
                ))
            }
            (false, _) => kp_a,
        };
        let masks = inputs.optional::<MaskSeq>("masks")?;
        let frame = |seq: &KeypointSeq, i: usize| -> Result<usize, OpError> {
            seq.indices.iter().position(|&j| j == i).ok_or_else(|| {
                OpError::with_help(
                    format!("frame {i} of the matches has no keypoints"),
                    "detect keypoints on the frames the matches were made from",
                )
            })
        };
        let (w, h) = kp_a.size;
        let mut pairs = Vec::with_capacity(matches.pairs.len());
        for pm in &matches.pairs {
            ctx.check_cancelled()?;
            let list_a = &kp_a.frames[frame(kp_a, pm.a)?];
            let list_b = &kp_b.frames[frame(kp_b, pm.b)?];
            let at = by_pixel(list_a, w, h);
            let mask = match masks {
                Some(m) => Some(
                    m.indices
                        .iter()
                        .position(|&j| j == pm.b)
                        .map(|k| m.masks[k].clone())
                        .ok_or_else(|| OpError::failed(format!("frame {} has no mask", pm.b)))?,
                ),
                None => None,
            };
            let mut queries = Vec::new();
            for m in &pm.matches {
                let Some(truth) = m.b else { continue };
                let query = at.get(&m.a).ok_or_else(|| {
                    OpError::with_help(
                        format!("query ({}, {}) of frame {} is not one of its keypoints", m.a[0], m.a[1], pm.a),
                        "make the matches with truth.matches from the same keypoints (its `keypoints` input)",
                    )
                })?;
                let Some(best) = nearest(&query.descriptor, list_b) else { continue };
                let best = best.pixel(kp_b.size.0, kp_b.size.1);
                let error =
                    ((best[0] as f32 - truth[0] as f32).powi(2) + (best[1] as f32 - truth[1] as f32).powi(2)).sqrt();
                queries.push(QueryResult {
                    a: m.a,
                    truth,
                    fp_image: f32::NAN,
                    fp_object: None,
                    best,
                    error_px: error,
                    best_on_object: mask.as_ref().map(|mk| mk.get_pixel(best[0], best[1])[0] != 0),
                    fp_parts: None,
                });
            }
            pairs.push(PairEval { a: pm.a, b: pm.b, queries });
        }
        let eval = CorrespondenceEval {
            method: p.label.clone().unwrap_or_else(|| ctx.node_id.to_string()),
            pck_max: p.pck_max,
            // No percentile at keypoints, so nothing is split.
            near_px: 0,
            tags: p.tags.clone(),
            pairs,
        };
        crate::eval::correspondence::write_metrics(&eval, ctx)?;
        Ok(Outputs::new().with("eval", Value::new(eval)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kp(x: f32, y: f32, d: [f32; 2], r: f32) -> Keypoint {
        Keypoint { x, y, size: 4.0, angle: 0.0, response: r, descriptor: d.to_vec() }
    }

    #[test]
    fn strongest_keypoint_per_pixel_and_nearest_descriptor() {
        let list = vec![kp(3.2, 4.4, [1.0, 0.0], 0.1), kp(2.8, 3.6, [0.0, 1.0], 0.5), kp(9.0, 9.0, [0.7, 0.7], 0.2)];
        let at = by_pixel(&list, 16, 16);
        assert_eq!(at.len(), 2);
        assert_eq!(at[&[3, 4]].response, 0.5, "the stronger of two keypoints at one pixel");
        assert_eq!(nearest(&[0.6, 0.8], &list).unwrap().x, 9.0);
        assert!(nearest(&[1.0, 0.0], &[]).is_none());
    }
}
