//! `baseline.dense_sift`: SIFT descriptors at every pixel (the paper's baseline).

use std::collections::HashSet;
use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use super::sift::describe_at;
use crate::cv;
use crate::types::{DescriptorMap, DescriptorSeq, FrameSeq, MatchSet};

op_params! {
    /// Params of `baseline.dense_sift`.
    pub struct DenseSiftParams {
        /// Keypoint diameter in pixels (OpenCV's `KeyPoint::size`; the descriptor spans about 6× this);
        /// when absent, the frame height / 30 (4 px at 160×120, 16 px at 640×480), at least 1 px.
        size: Option<f32> = None,
        /// Orientation of every descriptor, degrees.
        angle: f32 = 0.0,
        /// Describe on the Gaussian-pyramid octave where the keypoint is 4–8 px across, as
        /// SIFT does for keypoints it detects at that size: the work per pixel then stays that
        /// of a 4–8 px keypoint (16× less at 640×480's default 16 px), but OpenCV rounds
        /// positions to that octave's grid, so blocks of 2^o × 2^o pixels share a descriptor.
        /// false: every descriptor on the full-resolution image.
        pyramid: bool = false,
    }
}

/// The smallest keypoint diameter: OpenCV 4.6's SIFT corrupts memory below about 0.9 px.
pub const MIN_SIZE: f32 = super::sift::MIN_SIZE;

/// The pyramid octave on which a keypoint of diameter `size` is 4–8 px across (0 below 8 px).
pub fn octave_for(size: f32) -> u8 {
    (size / 4.0).log2().floor().clamp(0.0, 8.0) as u8
}

/// Dense SIFT descriptor images.
pub struct DenseSift;

impl TypedOperator for DenseSift {
    type Params = DenseSiftParams;
    const NAME: &'static str = "baseline.dense_sift";
    // 2: descriptors stored as OpenCV's bytes (the same values).
    const VERSION: u32 = 2;
    const DOC: &'static str = "SIFT descriptors (OpenCV, 128 values, unit length) at every pixel of each frame, \
        all with the same scale (`size`) and orientation (`angle`): a 128-channel descriptor image that \
        eval.correspondence scores exactly like a learned one. With `matches` wired, only the frames those pairs \
        use are described. Stored as OpenCV's bytes (exact): 128 bytes per pixel, 39 MB per 640×480 frame. \
        Frames in parallel.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("frames", FrameSeq::TYPE, "the frames to describe"),
            PortSpec::optional_many(
                "matches",
                MatchSet::TYPE,
                "describe only the frames these pairs use (as A, and as B for pairs within one video)",
            ),
            PortSpec::optional_many(
                "matches_b",
                MatchSet::TYPE,
                "describe only the frames these pairs use as B (pairs across videos whose B video this is)",
            ),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("descriptors", DescriptorSeq::TYPE, "one 128-channel descriptor image per frame")]
    }

    fn check(p: &DenseSiftParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.size.is_some_and(|s| !(s >= MIN_SIZE && s.is_finite())) {
            issues.push(ParamIssue::at(
                "size",
                format!("`size` must be a diameter of at least {MIN_SIZE} px (OpenCV's SIFT breaks below)"),
            ));
        }
        if !p.angle.is_finite() {
            issues.push(ParamIssue::at("angle", "`angle` must be a finite number of degrees"));
        }
        issues
    }

    fn run(p: &DenseSiftParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let frames = inputs.get::<FrameSeq>("frames")?;
        let as_a = inputs.all::<MatchSet>("matches")?;
        let as_b = inputs.all::<MatchSet>("matches_b")?;
        let wanted: Option<HashSet<usize>> = (!as_a.is_empty() || !as_b.is_empty()).then(|| {
            let a = as_a.iter().flat_map(|m| m.pairs.iter().flat_map(|p| [Some(p.a), (!m.across).then_some(p.b)]));
            let b = as_b.iter().flat_map(|m| m.pairs.iter().map(|p| Some(p.b)));
            a.chain(b).flatten().collect()
        });
        let chosen: Vec<_> =
            frames.frames.iter().filter(|f| wanted.as_ref().is_none_or(|w| w.contains(&f.index))).collect();
        if chosen.is_empty() {
            return Err(OpError::with_help(
                "none of the frames is used by the given matches",
                "wire the matches made from these frames (or leave `matches` unwired to describe every frame)",
            ));
        }
        let maps = ctx.map_items(&chosen, "dense SIFT", |_, f| {
            let gray = cv::gray(&f.image)?;
            let (w, h) = gray.dimensions();
            let points: Vec<[f32; 2]> = (0..h).flat_map(|y| (0..w).map(move |x| [x as f32, y as f32])).collect();
            let size = p.size.unwrap_or((h as f32 / 30.0).max(MIN_SIZE));
            let octave = if p.pyramid { octave_for(size) } else { 0 };
            let values = describe_at(&gray, &points, size, p.angle, octave)?;
            Ok(Arc::new(DescriptorMap { width: w, height: h, dim: 128, values }))
        })?;
        let indices = chosen.iter().map(|f| f.index).collect();
        Ok(Outputs::new().with("descriptors", Value::new(DescriptorSeq { indices, maps })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{run_op, synthetic_frames};
    use crate::types::PairMatches;

    #[test]
    fn describes_every_pixel_or_only_the_frames_of_the_pairs() {
        let frames = Value::new(synthetic_frames(4, 24, 16, None));
        let out = run_op::<DenseSift>(&DenseSiftParams::default(), vec![Some(frames.clone()), None, None]).unwrap();
        let d = out.get::<DescriptorSeq>().unwrap();
        assert_eq!(d.indices, vec![0, 1, 2, 3]);
        assert_eq!((d.maps[0].width, d.maps[0].height, d.maps[0].dim), (24, 16, 128));
        assert!(matches!(d.maps[0].values, crate::types::DescriptorValues::U8 { .. }));
        assert!(d.maps[0].values.to_f32().iter().all(|v| v.is_finite()));
        assert!(!DenseSift::check(&DenseSiftParams { size: Some(0.5), ..Default::default() }).is_empty());
        let m = MatchSet { pairs: vec![PairMatches { a: 1, b: 3, matches: Vec::new() }], across: false };
        let out =
            run_op::<DenseSift>(&DenseSiftParams::default(), vec![Some(frames), Some(Value::new(m)), None]).unwrap();
        assert_eq!(out.get::<DescriptorSeq>().unwrap().indices, vec![1, 3]);
    }

    #[test]
    fn the_pyramid_describes_on_the_keypoints_octave() {
        assert_eq!([2.0, 4.0, 7.9, 8.0, 16.0, 40.0].map(octave_for), [0, 0, 0, 1, 2, 3]);
        let frames = Value::new(synthetic_frames(1, 48, 32, None));
        let run = |pyramid| {
            let p = DenseSiftParams { size: Some(8.0), pyramid, ..Default::default() };
            let out = run_op::<DenseSift>(&p, vec![Some(frames.clone()), None, None]).unwrap();
            out.get::<DescriptorSeq>().unwrap().maps[0].clone()
        };
        let (full, octave) = (run(false), run(true));
        // On octave 1 positions are rounded to a grid of 2 px: a row of 48 pixels has at most
        // 25 different descriptors there, and (nearly) 48 at full resolution.
        let distinct = |m: &DescriptorMap| {
            let row: Vec<Vec<f32>> = (0..48).map(|x| m.get(x, 10).into_owned()).collect();
            row.iter().enumerate().filter(|(i, r)| !row[..*i].contains(r)).count()
        };
        assert!(distinct(&octave) <= 25, "{} on octave 1", distinct(&octave));
        assert!(distinct(&full) >= 40, "{} at full resolution", distinct(&full));
        // The octave's descriptors are still SIFT at the same place and scale: each is closer
        // to the full-resolution descriptor of its pixel than to a far pixel's.
        let d = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f32>();
        let (near, far) = (d(&octave.get(20, 16), &full.get(20, 16)), d(&octave.get(20, 16), &full.get(40, 6)));
        assert!(near < far, "{near} vs {far}");
    }
}
