//! `frames.mask`: every frame's background (where its mask is 127 or less) set to one
//! colour, so that whatever reads the frames afterwards sees the object alone.

use std::sync::Arc;

use descry_graph::{op_params, Inputs, NodeContext, OpError, Outputs, PortSpec, TypedOperator, TypedValue, Value};
use image::{GrayImage, Rgb, RgbImage};

use crate::types::{Frame, FrameSeq, MaskSeq};

op_params! {
    /// Params of `frames.mask`.
    pub struct MaskParams {
        /// The colour (RGB, 0–255) the background is set to; black is what the flow
        /// operators' `masked` option uses.
        fill: [u8; 3] = [0, 0, 0],
        /// Passes the frames through unchanged (masks still wired, not read): the switch a
        /// graph's variable turns to give its network the whole frame again.
        keep_background: bool = false,
    }
}

/// Sets every frame's background to one colour.
pub struct FramesMask;

impl TypedOperator for FramesMask {
    type Params = MaskParams;
    const NAME: &'static str = "frames.mask";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Sets the background of every frame (its mask's pixels of 127 or less) to \
        `fill`, keeping the object's pixels, indices and splits: a descriptor network or dense SIFT fed these \
        frames cannot see the surroundings, in training or at test time. Each frame needs the mask of its \
        index (e.g. a segmenter's, or a dataset's ground truth), of the same size. `keep_background: true` passes the frames through unchanged. Frames in parallel.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("frames", FrameSeq::TYPE, "the frames"),
            PortSpec::new("masks", MaskSeq::TYPE, "an object mask for every frame (a segment.* node's masks)"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new(
            "frames",
            FrameSeq::TYPE,
            "the frames with their background filled, same indices and splits",
        )]
    }

    fn run(p: &MaskParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let seq = inputs.get::<FrameSeq>("frames")?;
        if p.keep_background {
            return Ok(Outputs::new().with("frames", Value::new(seq.clone())));
        }
        let masks = crate::frames::masks_of_frames(seq, inputs.get::<MaskSeq>("masks")?)?;
        let frames = ctx.map_items(&seq.frames, "masking", |i, f| {
            let image = fill_background(&f.image, masks[i], p.fill);
            Ok(Frame { index: f.index, image: Arc::new(image), split: f.split })
        })?;
        Ok(Outputs::new().with("frames", Value::new(FrameSeq { frames, fps: seq.fps, info: seq.info.clone() })))
    }
}

/// A copy of `image` with the pixels where `mask` (of the same size) is 127 or less set to
/// `fill`.
fn fill_background(image: &RgbImage, mask: &GrayImage, fill: [u8; 3]) -> RgbImage {
    let mut out = image.clone();
    for (px, m) in out.pixels_mut().zip(mask.pixels()) {
        if m.0[0] <= 127 {
            *px = Rgb(fill);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{run_op, synthetic_frames};

    fn half_masks(seq: &FrameSeq) -> MaskSeq {
        let (w, h) = seq.frames[0].image.dimensions();
        let mask = GrayImage::from_fn(w, h, |x, _| image::Luma([if x < w / 2 { 255 } else { 0 }]));
        MaskSeq {
            indices: seq.frames.iter().map(|f| f.index).collect(),
            masks: seq.frames.iter().map(|_| Arc::new(mask.clone())).collect(),
        }
    }

    #[test]
    fn the_background_takes_the_fill_and_the_object_keeps_its_pixels() {
        let input = synthetic_frames(3, 16, 12, Some(5.0));
        let masks = half_masks(&input);
        let p = MaskParams { fill: [10, 20, 30], ..Default::default() };
        let out = run_op::<FramesMask>(&p, vec![Some(Value::new(input.clone())), Some(Value::new(masks))]).unwrap();
        let seq = out.get::<FrameSeq>().unwrap();
        assert_eq!(seq.fps, Some(5.0));
        for (a, b) in input.frames.iter().zip(&seq.frames) {
            assert_eq!((a.index, a.split), (b.index, b.split));
            for (x, y, px) in b.image.enumerate_pixels() {
                let want = if x < 8 { *a.image.get_pixel(x, y) } else { Rgb([10, 20, 30]) };
                assert_eq!(*px, want, "frame {} pixel ({x}, {y})", a.index);
            }
        }
    }

    #[test]
    fn keep_background_passes_the_frames_through() {
        let input = synthetic_frames(2, 16, 12, None);
        let masks = half_masks(&input);
        let p = MaskParams { keep_background: true, ..Default::default() };
        let out = run_op::<FramesMask>(&p, vec![Some(Value::new(input.clone())), Some(Value::new(masks))]).unwrap();
        for (a, b) in input.frames.iter().zip(&out.get::<FrameSeq>().unwrap().frames) {
            assert_eq!(a.image.as_raw(), b.image.as_raw());
        }
    }

    #[test]
    fn a_frame_without_a_mask_or_with_one_of_another_size_is_an_error() {
        let input = synthetic_frames(2, 16, 12, None);
        let mut masks = half_masks(&input);
        masks.indices[1] = 99;
        let err = run_op::<FramesMask>(
            &MaskParams::default(),
            vec![Some(Value::new(input.clone())), Some(Value::new(masks))],
        )
        .unwrap_err();
        assert!(err.to_string().contains(&format!("frame {} has no mask", input.frames[1].index)), "{err}");
        let small = MaskSeq {
            indices: input.frames.iter().map(|f| f.index).collect(),
            masks: (0..2).map(|_| Arc::new(GrayImage::new(8, 6))).collect(),
        };
        let first = input.frames[0].index;
        let err = run_op::<FramesMask>(&MaskParams::default(), vec![Some(Value::new(input)), Some(Value::new(small))])
            .unwrap_err();
        assert!(
            err.to_string().contains(&format!("the mask of frame {first} and the frame differ in size: 8×6 and 16×12")),
            "{err}"
        );
    }
}
