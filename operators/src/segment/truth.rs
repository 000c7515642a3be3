//! `segment.truth`: the dataset's ground-truth masks, as a segmenter.

use descry_graph::{op_params, Inputs, NodeContext, OpError, Outputs, PortSpec, TypedOperator};
use image::GrayImage;

use crate::types::{FrameSeq, MaskSeq};

op_params! {
    /// Params of `segment.truth`.
    pub struct TruthParams {
        /// Grow (> 0) or shrink (< 0) each mask by this many pixels (to test robustness to mask errors).
        margin: i32 = 0,
    }
}

/// Ground-truth masks passed through (optionally grown or shrunk).
pub struct SegmentTruth;

impl TypedOperator for SegmentTruth {
    type Params = TruthParams;
    const NAME: &'static str = "segment.truth";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "Uses the ground-truth masks wired to `truth` (from source.render or source.dataset) as the \
        segmentation, optionally grown or shrunk by `margin` pixels — the upper bound the learned and classical \
        segmenters are measured against.";

    fn inputs() -> Vec<PortSpec> {
        super::inputs()
    }

    fn outputs() -> Vec<PortSpec> {
        super::outputs()
    }

    fn run(p: &TruthParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let frames = inputs.get::<FrameSeq>("frames")?;
        let truth = inputs.optional::<MaskSeq>("truth")?.ok_or_else(|| {
            OpError::with_help(
                "segment.truth needs its `truth` input",
                "wire `truth: <source>.masks` from source.render or source.dataset",
            )
        })?;
        // Masks are found by frame index, so a selection of the frames (frames.select) takes
        // the matching masks of the full sequence.
        let by_index: std::collections::HashMap<usize, usize> =
            truth.indices.iter().enumerate().map(|(k, &i)| (i, k)).collect();
        let chosen: Vec<&GrayImage> = frames
            .frames
            .iter()
            .map(|f| {
                by_index.get(&f.index).map(|&k| truth.masks[k].as_ref()).ok_or_else(|| {
                    OpError::with_help(
                        format!(
                            "frame {} has no truth mask ({} masks for {} frames)",
                            f.index,
                            truth.masks.len(),
                            frames.len()
                        ),
                        "wire the masks of the source the frames come from",
                    )
                })
            })
            .collect::<Result<_, _>>()?;
        let masks = ctx.map_items(&chosen, "masks", |_, m| Ok(morph(m, p.margin)))?;
        super::finish(masks, frames, None, ctx)
    }
}

/// Dilates (`r` > 0) or erodes (`r` < 0) a binary mask by a disk of radius |r|; pixels
/// outside the image count as background.
pub fn morph(m: &GrayImage, r: i32) -> GrayImage {
    if r == 0 {
        return m.clone();
    }
    let (w, h) = (m.width() as i32, m.height() as i32);
    let grow = r > 0;
    let r = r.abs();
    let on = |x: i32, y: i32| x >= 0 && y >= 0 && x < w && y < h && m.get_pixel(x as u32, y as u32).0[0] > 127;
    GrayImage::from_fn(w as u32, h as u32, |x, y| {
        let (x, y) = (x as i32, y as i32);
        let mut disk =
            (-r..=r).flat_map(|dy| (-r..=r).map(move |dx| (dx, dy))).filter(|(dx, dy)| dx * dx + dy * dy <= r * r);
        let set = if grow { disk.any(|(dx, dy)| on(x + dx, y + dy)) } else { disk.all(|(dx, dy)| on(x + dx, y + dy)) };
        image::Luma([if set { 255 } else { 0 }])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn margin_grows_and_shrinks() {
        let mut m = GrayImage::new(20, 20);
        for y in 5..15 {
            for x in 5..15 {
                m.put_pixel(x, y, image::Luma([255]));
            }
        }
        let count = |g: &GrayImage| g.pixels().filter(|p| p.0[0] == 255).count();
        assert!(count(&morph(&m, 2)) > 100);
        assert_eq!(count(&morph(&m, -1)), 64);
        assert_eq!(morph(&m, 0), m);
    }
}
