//! `truth.flow`: pseudo ground truth for footage without any: matches between consecutive
//! frames from a forward–backward-checked optical flow, at query pixels on the object.

use descry_graph::{op_params, Inputs, NodeContext, OpError, Outputs, PortSpec, TypedOperator, TypedValue, Value};

use crate::rng::Rng;
use crate::types::{FlowSeq, MaskSeq, MatchSet, PairMatches, PixelMatch};

op_params! {
    /// Params of `truth.flow`.
    pub struct FlowTruthParams {
        /// Query pixels per pair, drawn on A's object where the flow is valid; 0 takes every one.
        queries: usize = 400,
    }
}

/// Matches from flow, as `truth.matches` gives them from coordinate maps.
pub struct TruthFlow;

impl TypedOperator for TruthFlow {
    type Params = FlowTruthParams;
    const NAME: &'static str = "truth.flow";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Pseudo ground truth where there is none (a user's video): for each flow pair A→B, \
        query pixels on A's object where the flow is valid (wire a flow computed with `fb_check: true`, so that only \
        pixels whose forward and backward flow agree count), each matched to A + flow rounded to B's pixel grid. Feed \
        it to eval.correspondence like truth.matches. Flow held out from training (frames.select on the last part of \
        the video) makes it a check of what the descriptors learned, not of what they were trained on.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("flow", FlowSeq::TYPE, "flow between frame pairs (from a flow operator)"),
            PortSpec::new("valid", MaskSeq::TYPE, "where that flow is valid (its forward–backward check)"),
            PortSpec::new("masks", MaskSeq::TYPE, "object masks of the frames (queries lie on A's object)"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("matches", MatchSet::TYPE, "the matches, one entry per flow pair")]
    }

    fn uses_seed(_: &FlowTruthParams) -> bool {
        // The query draw.
        true
    }

    fn run(p: &FlowTruthParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let flow = inputs.get::<FlowSeq>("flow")?;
        let valid = inputs.get::<MaskSeq>("valid")?;
        let masks = inputs.get::<MaskSeq>("masks")?;
        crate::flow::aligned(flow, valid)?;
        let pairs: Vec<usize> = (0..flow.fields.len()).collect();
        let result = ctx.map_items(&pairs, "flow matches", |k, &i| {
            let (a, b) = (flow.from[i], flow.to[i]);
            let mask = masks.mask_of(a).ok_or_else(|| {
                OpError::failed(format!("no mask for frame {a}: flow and masks must cover the same frames"))
            })?;
            let (field, ok) = (&flow.fields[i], valid.masks[i].as_ref());
            if mask.dimensions() != (field.width, field.height) || ok.dimensions() != mask.dimensions() {
                return Err(OpError::failed(format!("flow, validity and mask of pair {a}→{b} differ in size")));
            }
            let (w, h) = (field.width, field.height);
            let candidates: Vec<[u32; 2]> = (0..h)
                .flat_map(|y| (0..w).map(move |x| [x, y]))
                .filter(|&[x, y]| mask.get_pixel(x, y).0[0] > 127 && ok.get_pixel(x, y).0[0] > 127)
                .collect();
            let queries: Vec<[u32; 2]> = if p.queries == 0 || p.queries >= candidates.len() {
                candidates
            } else {
                let mut idx = Rng::new(ctx.item_seed(k)).sample_indices(candidates.len(), p.queries);
                idx.sort_unstable();
                idx.into_iter().map(|j| candidates[j]).collect()
            };
            let matches = queries
                .into_iter()
                .map(|[x, y]| {
                    let o = 2 * (y * w + x) as usize;
                    // Pixel centres at half-integers: the match is the pixel holding x + 0.5 + dx.
                    let (bx, by) = (x as f32 + 0.5 + field.data[o], y as f32 + 0.5 + field.data[o + 1]);
                    let inside = bx >= 0.0 && by >= 0.0 && bx < w as f32 && by < h as f32;
                    PixelMatch { a: [x, y], b: inside.then_some([bx as u32, by as u32]) }
                })
                .collect();
            Ok(PairMatches { a, b, matches })
        })?;
        if result.iter().all(|m| m.matches.is_empty()) {
            return Err(OpError::with_help(
                "the flow is valid on no object pixel of any pair: there is nothing to check against",
                "check the masks and the flow's forward–backward check (`fb_check`)",
            ));
        }
        Ok(Outputs::new().with("matches", Value::new(MatchSet { pairs: result, across: false })))
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use image::GrayImage;

    use super::*;
    use crate::types::FlowField;

    #[test]
    fn matches_follow_the_flow_on_valid_object_pixels() {
        let (w, h) = (6u32, 4u32);
        let mut field = FlowField::zeros(w, h);
        for v in field.data.chunks_mut(2) {
            v[0] = 2.0;
            v[1] = 1.0;
        }
        let flow = FlowSeq { from: vec![3], to: vec![4], fields: vec![Arc::new(field)] };
        let all = |on: fn(u32, u32) -> bool| {
            Arc::new(GrayImage::from_fn(w, h, |x, y| image::Luma([if on(x, y) { 255 } else { 0 }])))
        };
        let valid = MaskSeq { indices: vec![3], masks: vec![all(|x, _| x != 1)] };
        let masks = MaskSeq { indices: vec![3, 4], masks: vec![all(|x, y| x < 3 && y < 2), all(|_, _| true)] };
        let p = FlowTruthParams { queries: 0 };
        let value = crate::testing::run_op::<TruthFlow>(
            &p,
            vec![Some(Value::new(flow)), Some(Value::new(valid)), Some(Value::new(masks))],
        )
        .unwrap();
        let set = value.get::<MatchSet>().unwrap();
        let m = &set.pairs[0];
        assert_eq!((m.a, m.b), (3, 4));
        // Object pixels x < 3, y < 2 without the invalid column x = 1: four queries.
        let got: Vec<([u32; 2], Option<[u32; 2]>)> = m.matches.iter().map(|q| (q.a, q.b)).collect();
        assert_eq!(
            got,
            [([0, 0], Some([2, 1])), ([2, 0], Some([4, 1])), ([0, 1], Some([2, 2])), ([2, 1], Some([4, 2]))]
        );
    }
}
