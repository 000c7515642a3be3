//! `flow.compose`: long-range flow by chaining the consecutive fields of any flow
//! operator, so that the sampler can draw matches between frames several steps apart
//! (wider viewpoint changes than one frame step gives).

use std::collections::HashMap;
use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};
use image::GrayImage;

use crate::types::{FlowField, FlowSeq, MaskSeq};

op_params! {
    /// Params of `flow.compose`.
    pub struct ComposeParams {
        /// Frame gaps to compose. For each gap g and start frame, the g consecutive fields from
        /// that frame are chained into one pair (start, start + g); gap 1 passes the input's pairs
        /// through. Chains that would run past the end of the input are skipped. Gap 0 pairs
        /// each start frame with itself (zero flow, valid everywhere): pairs that differ only
        /// by `sample.pairs`' augmentation — its flips and, with `randomize_background`, the
        /// backgrounds behind the same view of the object.
        gaps: Vec<usize> = vec![1, 2, 4, 8],
        /// Start a chain at every `stride`-th pair of the input (1: at every frame).
        stride: usize = 1,
    }
}

/// Chains consecutive flow fields into flow between frames further apart.
pub struct FlowCompose;

impl TypedOperator for FlowCompose {
    type Params = ComposeParams;
    const NAME: &'static str = "flow.compose";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Chains the consecutive fields of a flow sequence (any flow.* node, or ground truth) \
        into flow between frames `gap` steps apart: each pixel of the first frame follows the fields one after \
        the other (bilinear lookup at its current, sub-pixel position). It stays valid only while every step \
        is valid where it lands, it stays inside the image and, with `masks`, on the object of every frame it \
        passes through. Gap 0 pairs a frame with itself (zero flow). Feeds sample.pairs with wide-baseline \
        matches; pairs in parallel.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("flow", FlowSeq::TYPE, "consecutive flow fields (from a flow.* node or ground truth)"),
            PortSpec::optional(
                "valid",
                MaskSeq::TYPE,
                "where each field is valid, one mask per field; all of it when unwired",
            ),
            PortSpec::optional(
                "masks",
                MaskSeq::TYPE,
                "object masks per frame: a chained pixel must stay on the object in every frame between the pair's two",
            ),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("flow", FlowSeq::TYPE, "flow from each start frame to the frame `gap` steps later, per gap"),
            PortSpec::optional(
                "valid",
                MaskSeq::TYPE,
                "255 where the whole chain was valid, one mask per composed pair",
            ),
        ]
    }

    fn check(p: &ComposeParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.gaps.is_empty() {
            issues.push(ParamIssue::at("gaps", "give one or more gaps, e.g. [1, 2, 4, 8]"));
        }
        if p.stride == 0 {
            issues.push(ParamIssue::at("stride", "`stride` must be at least 1"));
        }
        issues
    }

    fn run(p: &ComposeParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let flow = inputs.get::<FlowSeq>("flow")?;
        let valid = inputs.optional::<MaskSeq>("valid")?;
        let masks = inputs.optional::<MaskSeq>("masks")?;
        if let Some(v) = valid {
            super::aligned(flow, v)?;
        }
        let size = flow.fields.first().map(|f| (f.width, f.height));
        for (i, f) in flow.fields.iter().enumerate() {
            if Some((f.width, f.height)) != size
                || valid.is_some_and(|v| v.masks[i].dimensions() != (f.width, f.height))
            {
                return Err(OpError::failed(format!(
                    "flow fields or validity masks differ in size (pair {}→{})",
                    flow.from[i], flow.to[i]
                )));
            }
        }
        let mask_at: HashMap<usize, &GrayImage> = masks
            .map(|m| m.indices.iter().copied().zip(m.masks.iter().map(|m| m.as_ref())).collect())
            .unwrap_or_default();
        if let Some(a) = repeated_start(flow) {
            return Err(OpError::with_help(
                format!(
                    "frame {a} starts more than one pair of the input flow: it is not a sequence of consecutive fields"
                ),
                "wire the flow of a flow.* node (or exact flow), not the output of another flow.compose",
            ));
        }
        let chains = chains(flow, &p.gaps, p.stride);
        if chains.is_empty() {
            return Err(OpError::with_help(
                format!("no chain of {:?} consecutive fields in {} flow pairs", p.gaps, flow.fields.len()),
                "give smaller `gaps` or more frames",
            ));
        }
        let results = ctx.map_items(&chains, "composing", |_, (start, chain)| {
            if chain.is_empty() {
                let (field, all) = identity(&flow.fields[*start]);
                return Ok((Arc::new(field), Arc::new(all)));
            }
            let mut steps = Vec::with_capacity(chain.len());
            for (n, &j) in chain.iter().enumerate() {
                // The object mask of the frame each step starts from (none for the pair's first frame).
                let mask = match n {
                    0 => None,
                    _ if masks.is_none() => None,
                    _ => Some(*mask_at.get(&flow.from[j]).ok_or_else(|| {
                        OpError::failed(format!(
                            "no mask for frame {}: give one mask per frame of the flow",
                            flow.from[j]
                        ))
                    })?),
                };
                if let Some(m) = mask {
                    if m.dimensions() != (flow.fields[j].width, flow.fields[j].height) {
                        return Err(OpError::failed("masks and flow differ in size"));
                    }
                }
                steps.push(Step { field: &flow.fields[j], valid: valid.map(|v| v.masks[j].as_ref()), mask });
            }
            if let [only] = chain.as_slice() {
                let v = valid.map(|v| Arc::clone(&v.masks[*only]));
                return Ok((Arc::clone(&flow.fields[*only]), v.unwrap_or_else(|| Arc::new(compose(&steps).1))));
            }
            let (field, ok) = compose(&steps);
            Ok((Arc::new(field), Arc::new(ok)))
        })?;
        let from: Vec<usize> = chains.iter().map(|(start, _)| flow.from[*start]).collect();
        let to: Vec<usize> =
            chains.iter().map(|(start, c)| c.last().map_or(flow.from[*start], |&j| flow.to[j])).collect();
        let (fields, valid): (Vec<_>, Vec<_>) = results.into_iter().unzip();
        Ok(Outputs::new()
            .with("flow", Value::new(FlowSeq { from: from.clone(), to, fields }))
            .with("valid", Value::new(MaskSeq { indices: from, masks: valid })))
    }
}

/// A frame that starts two pairs of `flow`, if any (chaining needs one field per start frame).
fn repeated_start(flow: &FlowSeq) -> Option<usize> {
    let mut seen = std::collections::HashSet::new();
    flow.from.iter().copied().find(|&a| !seen.insert(a))
}

/// For each start pair (every `stride`-th) and each gap, the start pair's position and the
/// positions of the consecutive fields that chain from its first frame, where the whole
/// chain exists (none for gap 0: the frame paired with itself).
fn chains(flow: &FlowSeq, gaps: &[usize], stride: usize) -> Vec<(usize, Vec<usize>)> {
    let by_from: HashMap<usize, usize> = flow.from.iter().enumerate().map(|(j, &f)| (f, j)).collect();
    let mut gaps = gaps.to_vec();
    gaps.sort_unstable();
    gaps.dedup();
    let mut out = Vec::new();
    for start in (0..flow.fields.len()).step_by(stride) {
        for &g in &gaps {
            if g == 0 {
                out.push((start, Vec::new()));
                continue;
            }
            let mut chain = vec![start];
            while chain.len() < g {
                match by_from.get(&flow.to[*chain.last().expect("not empty")]) {
                    Some(&j) => chain.push(j),
                    None => break,
                }
            }
            if chain.len() == g {
                out.push((start, chain));
            }
        }
    }
    out
}

/// Gap 0: the flow from a frame (of `like`'s size) to itself, zero and valid everywhere.
fn identity(like: &FlowField) -> (FlowField, GrayImage) {
    (FlowField::zeros(like.width, like.height), GrayImage::from_pixel(like.width, like.height, image::Luma([255])))
}

/// One field of a chain with what constrains a pixel passing through it.
struct Step<'a> {
    field: &'a FlowField,
    valid: Option<&'a GrayImage>,
    mask: Option<&'a GrayImage>,
}

/// Follows every pixel of the first frame through the steps: the composed field, and
/// where it is valid (255).
fn compose(steps: &[Step]) -> (FlowField, GrayImage) {
    let first = steps[0].field;
    let (w, h) = (first.width, first.height);
    let mut field = FlowField::zeros(w, h);
    let mut ok = GrayImage::new(w, h);
    let set = |img: Option<&GrayImage>, x: f32, y: f32| {
        img.is_none_or(|m| m.get_pixel(x.round() as u32, y.round() as u32).0[0] > 127)
    };
    for y in 0..h {
        for x in 0..w {
            let (mut px, mut py) = (x as f32, y as f32);
            let mut good = true;
            for s in steps {
                if !set(s.valid, px, py) || !set(s.mask, px, py) {
                    good = false;
                    break;
                }
                let [dx, dy] = super::sample(s.field, px, py);
                (px, py) = (px + dx, py + dy);
                if !(px >= 0.0 && py >= 0.0 && px <= (w - 1) as f32 && py <= (h - 1) as f32) {
                    good = false;
                    break;
                }
            }
            if good {
                let i = 2 * (y as usize * w as usize + x as usize);
                field.data[i] = px - x as f32;
                field.data[i + 1] = py - y as f32;
                ok.put_pixel(x, y, image::Luma([255]));
            }
        }
    }
    (field, ok)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uniform(w: u32, h: u32, dx: f32, dy: f32) -> Arc<FlowField> {
        let mut f = FlowField::zeros(w, h);
        for v in f.data.chunks_mut(2) {
            v[0] = dx;
            v[1] = dy;
        }
        Arc::new(f)
    }

    fn seq(n: usize, dx: f32) -> FlowSeq {
        FlowSeq {
            from: (0..n).collect(),
            to: (1..=n).collect(),
            fields: (0..n).map(|_| uniform(12, 8, dx, 0.5)).collect(),
        }
    }

    #[test]
    fn chains_cover_every_start_and_gap_that_fits() {
        let flow = seq(5, 1.0);
        let c = chains(&flow, &[2, 1, 4, 2], 1);
        // gap 1: 5 starts, gap 2: 4, gap 4: 2
        assert_eq!(c.len(), 11);
        assert!(c.contains(&(1, vec![1, 2, 3, 4])));
        assert_eq!(chains(&flow, &[1], 2), vec![(0, vec![0]), (2, vec![2]), (4, vec![4])]);
        // gap 0: every start paired with itself, before its other gaps
        assert_eq!(
            chains(&flow, &[1, 0], 2),
            vec![(0, vec![]), (0, vec![0]), (2, vec![]), (2, vec![2]), (4, vec![]), (4, vec![4])]
        );
        assert!(chains(&flow, &[6], 1).is_empty());
        assert_eq!(repeated_start(&flow), None);
        let composed = FlowSeq { from: vec![0, 0, 1], to: vec![1, 2, 2], fields: flow.fields[..3].to_vec() };
        assert_eq!(repeated_start(&composed), Some(0), "already composed flow is not chained again");
    }

    #[test]
    fn gap_zero_is_zero_flow_valid_everywhere() {
        let flow = seq(2, 1.5);
        let (field, ok) = identity(&flow.fields[0]);
        assert_eq!((field.width, field.height, ok.dimensions()), (12, 8, (12, 8)));
        assert!(field.data.iter().all(|&v| v == 0.0));
        assert!(ok.pixels().all(|p| p.0[0] == 255));
    }

    #[test]
    fn composition_adds_displacements_and_stops_at_the_border() {
        let flow = seq(3, 1.5);
        let steps: Vec<Step> = flow.fields.iter().map(|f| Step { field: f, valid: None, mask: None }).collect();
        let (field, ok) = compose(&steps);
        assert_eq!(field.get(0, 0), [4.5, 1.5]);
        assert_eq!(ok.get_pixel(6, 5).0[0], 255, "6 + 4.5 and 5 + 1.5 stay inside");
        assert_eq!(ok.get_pixel(7, 0).0[0], 0, "7 + 4.5 leaves a 12-pixel-wide image");
        assert_eq!(ok.get_pixel(0, 7).0[0], 0, "7 + 1.5 leaves an 8-pixel-high image");
    }

    #[test]
    fn an_invalid_or_off_object_step_invalidates_the_chain() {
        let flow = seq(2, 2.0);
        let mut valid = GrayImage::from_pixel(12, 8, image::Luma([255]));
        valid.put_pixel(3, 1, image::Luma([0])); // reached from (1, 0) + (2, 0.5) = (3, 0.5) → rounds to (3, 1)
        let mut mask = GrayImage::from_pixel(12, 8, image::Luma([255]));
        mask.put_pixel(4, 2, image::Luma([0])); // reached from (2, 1) + (2, 0.5) = (4, 1.5) → rounds to (4, 2)
        let steps = [
            Step { field: &flow.fields[0], valid: None, mask: None },
            Step { field: &flow.fields[1], valid: Some(&valid), mask: Some(&mask) },
        ];
        let (_, ok) = compose(&steps);
        assert_eq!(ok.get_pixel(1, 0).0[0], 0, "lands on (3, 0.5) → (3, 1), invalid there");
        assert_eq!(ok.get_pixel(2, 1).0[0], 0, "passes through frame 1 off the object");
        assert_eq!(ok.get_pixel(0, 0).0[0], 255);
    }

    #[test]
    fn validity_from_another_flow_is_refused() {
        let flow = seq(3, 1.0);
        let mask = Arc::new(GrayImage::new(12, 8));
        let valid = MaskSeq { indices: vec![0, 1], masks: vec![Arc::clone(&mask), mask] };
        let err = crate::flow::aligned(&flow, &valid).unwrap_err().to_string();
        assert!(err.contains("do not belong to this flow"), "{err}");
    }
}
