//! `sample.pairs`: matches from optical flow and non-matches on the object, per frame
//! pair, with the paper's flip augmentation and optional background randomisation, in one or more
//! independent draws.

use std::collections::HashMap;
use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};
use image::{GrayImage, RgbImage};

use super::backgrounds::{randomize, BackgroundStyle, RandomizeScope};
use super::photometric::Jitter;
use super::zoom::Zoom;
use crate::rng::Rng;
use crate::types::{FlowField, FlowSeq, FrameSeq, MaskSeq, PairSamples, SamplePx, SampleSet, SampleStats};

op_params! {
    /// Params of `sample.pairs`.
    pub struct SampleParams {
        /// Match candidates drawn uniformly on the object in A per pair (before rejection).
        matches: usize = 2500,
        /// Non-matches per kept match, drawn uniformly on the object in B.
        non_matches: usize = 120,
        /// Further non-matches per kept match, drawn uniformly on B's background (Dense Object
        /// Nets' background non-matches): they push background descriptors away from the
        /// object's. 0 (the paper's recipe) draws none.
        background_non_matches: usize = 0,
        /// Smallest distance in pixels between a non-match and the true match in B.
        min_non_match_distance: f32 = 5.0,
        /// Probability of flipping B horizontally (coordinates transformed accordingly).
        flip_horizontal: f32 = 0.5,
        /// Probability of flipping B vertically.
        flip_vertical: f32 = 0.5,
        /// Replace the background of A and B by random noise (needs masks for both).
        randomize_background: bool = false,
        /// With `randomize_background`: the probability that a pair's backgrounds (with
        /// `randomize_scope: image`, each image's background) are replaced; the others keep
        /// their real ones.
        randomize_probability: f32 = 1.0,
        /// With `randomize_background`: what that probability decides on — `pair` (both
        /// images' backgrounds replaced, or neither) or `image` (A's and B's apart, so with a
        /// probability below 1 some pairs match a real background against a replaced one).
        randomize_scope: RandomizeScope = RandomizeScope::Pair,
        /// With `randomize_background`: what replaces them — `noise` (smooth colour noise) or
        /// `patterns` (a random procedural scene per image: stripes, checkers, cells,
        /// gradients, palette noise, two of them layered).
        background_style: BackgroundStyle = BackgroundStyle::Noise,
        /// With the `noise` style: the range [smallest, largest] of its feature size in pixels,
        /// drawn per image. Pixels, not a share of the frame: the default's 4–16 px is coarse at
        /// 160×120 and fine grain at 640×480 (scale it with the frame, e.g. [16, 64] there).
        noise_scale: [f32; 2] = [4.0, 16.0],
        /// Strength s of a photometric change of each training image, A and B apart (after
        /// any background replacement): brightness, contrast and saturation each scaled by a
        /// factor drawn in [1 − s, 1 + s]. 0 (the paper's recipe) changes nothing and draws
        /// nothing, so the samples are those of a run without it.
        photometric: f32 = 0.0,
        /// Strength s of a scale change of B: B's image and mask zoomed by a factor drawn
        /// log-uniformly in [1 / (1 + s), 1 + s] about its object's centroid (what comes from
        /// outside the frame is black), the flow's targets mapped alike, before anything else
        /// is drawn on B. 0 (the paper's recipe) changes nothing and draws nothing.
        scale: f32 = 0.0,
        /// Independent draws of every pair's matches, non-matches, flips and backgrounds;
        /// `train.fit` trains epoch e on draw e mod `draws`, so with as many draws as epochs
        /// no epoch sees the same samples or augmentation twice. 1 reuses one draw in every
        /// epoch. Memory and cache grow with the draws.
        draws: usize = 1,
    }
}

/// Draws training pixel pairs from flow.
pub struct SamplePairs;

impl TypedOperator for SamplePairs {
    type Params = SampleParams;
    const NAME: &'static str = "sample.pairs";
    const VERSION: u32 = 1;
    // Draw d's seeds do not depend on how many draws follow.
    const GROWABLE_PARAMS: &'static [&'static str] = &["draws"];
    const DOC: &'static str = "For every flow pair (A, B): draws match candidates uniformly on A's object, maps them \
        through the flow and rejects those that leave the image, have invalid flow or land off B's object; for each \
        kept match draws non-matches uniformly on B's object away from the true match, and optionally further \
        non-matches on B's background. Augments B by random \
        horizontal/vertical flips (coordinates transformed to match), optionally randomises the backgrounds \
        (both of a pair or each image apart) and changes each image's brightness, contrast and saturation \
        (`photometric`); optionally zooms B about its object (`scale`). \
        Seeded per pair and draw (`draws`: fresh samples and augmentation for each epoch); \
        reports how many samples each rejection step removed. Frames up to 65 535 pixels a side \
        (positions are stored in 16 bits).";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("frames", FrameSeq::TYPE, "the frames"),
            PortSpec::new("masks", MaskSeq::TYPE, "object masks of the frames (from a segment.* node)"),
            PortSpec::new("flow", FlowSeq::TYPE, "flow between frame pairs (from a flow.* node or ground truth)"),
            PortSpec::optional(
                "valid",
                MaskSeq::TYPE,
                "where that flow is valid, one mask per flow pair (from the flow's node); all of it when unwired",
            ),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("samples", SampleSet::TYPE, "matches and non-matches per pair, with the augmented images")]
    }

    fn check(p: &SampleParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.matches == 0 {
            issues.push(ParamIssue::at("matches", "draw at least one match"));
        }
        if p.draws == 0 {
            issues.push(ParamIssue::at("draws", "draw the samples at least once"));
        }
        for (name, v) in [("non_matches", p.non_matches), ("background_non_matches", p.background_non_matches)] {
            if v > usize::from(u16::MAX) {
                issues.push(ParamIssue::at(
                    name,
                    format!("{v}: at most 65 535 per match (counts are stored in 16 bits)"),
                ));
            }
        }
        for (name, v) in [
            ("flip_horizontal", p.flip_horizontal),
            ("flip_vertical", p.flip_vertical),
            ("randomize_probability", p.randomize_probability),
        ] {
            if !(0.0..=1.0).contains(&v) {
                issues.push(ParamIssue::at(name, format!("`{name}` is a probability between 0 and 1")));
            }
        }
        let [lo, hi] = p.noise_scale;
        if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
            issues.push(ParamIssue::at(
                "noise_scale",
                format!("[{lo}, {hi}]: give the noise's feature sizes in pixels as [smallest, largest] with 0 < smallest ≤ largest"),
            ));
        }
        if !(0.0..1.0).contains(&p.photometric) {
            issues.push(ParamIssue::at(
                "photometric",
                format!(
                    "{}: a strength from 0 (off) up to, not including, 1 (factors in [1 − s, 1 + s])",
                    p.photometric
                ),
            ));
        }
        if !(0.0..=3.0).contains(&p.scale) {
            issues.push(ParamIssue::at(
                "scale",
                format!("{}: a strength from 0 (off) to 3 (factors in [1 / (1 + s), 1 + s])", p.scale),
            ));
        }
        if p.min_non_match_distance.is_nan() || p.min_non_match_distance < 0.0 {
            issues.push(ParamIssue::at("min_non_match_distance", "a distance ≥ 0 in pixels"));
        }
        issues
    }

    fn uses_seed(_: &SampleParams) -> bool {
        // Every draw of matches, non-matches, flips and backgrounds.
        true
    }

    fn run(p: &SampleParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let frames = inputs.get::<FrameSeq>("frames")?;
        let masks = inputs.get::<MaskSeq>("masks")?;
        let flow = inputs.get::<FlowSeq>("flow")?;
        let valid = inputs.optional::<MaskSeq>("valid")?;
        let frame_at: HashMap<usize, &RgbImage> = frames.frames.iter().map(|f| (f.index, f.image.as_ref())).collect();
        let frame_arc: HashMap<usize, &Arc<RgbImage>> = frames.frames.iter().map(|f| (f.index, &f.image)).collect();
        let mask_at: HashMap<usize, &GrayImage> =
            masks.indices.iter().copied().zip(masks.masks.iter().map(|m| m.as_ref())).collect();
        // One validity mask per flow pair, in the flow's order (a frame may start several
        // pairs, e.g. after flow.compose).
        if let Some(v) = valid {
            crate::flow::aligned(flow, v)?;
        }
        // Draw after draw; the first draw's items keep the seeds they had before `draws` existed.
        let n = flow.fields.len();
        let pairs: Vec<usize> = (0..n * p.draws).collect();
        let result = ctx.map_items(&pairs, "sampling", |k, &item| {
            let i = item % n;
            let (a, b) = (flow.from[i], flow.to[i]);
            let missing = |what: &str, idx: usize| {
                OpError::failed(format!("no {what} for frame {idx}: flow, frames and masks must cover the same frames"))
            };
            let img_a = frame_arc.get(&a).ok_or_else(|| missing("frame", a))?;
            let img_b = *frame_at.get(&b).ok_or_else(|| missing("frame", b))?;
            let mask_a = *mask_at.get(&a).ok_or_else(|| missing("mask", a))?;
            let mask_b = *mask_at.get(&b).ok_or_else(|| missing("mask", b))?;
            let field = &flow.fields[i];
            if field.width != img_b.width()
                || field.height != img_b.height()
                || mask_a.dimensions() != img_b.dimensions()
                || valid.is_some_and(|v| v.masks[i].dimensions() != img_b.dimensions())
            {
                return Err(OpError::failed(format!("frames, masks and flow of pair {a}→{b} differ in size")));
            }
            let mut rng = Rng::new(ctx.item_seed(k));
            sample_pair(p, a, b, img_a, img_b, mask_a, mask_b, field, valid.map(|v| v.masks[i].as_ref()), &mut rng)
        })?;
        check_matched(&result)?;
        Ok(Outputs::new().with("samples", Value::new(SampleSet { pairs: result, draws: p.draws })))
    }
}

/// Pixels of `mask` that are set (`set`), or that are not.
fn pixels(mask: &GrayImage, set: bool) -> Vec<[u32; 2]> {
    mask.enumerate_pixels().filter(|(_, _, p)| (p.0[0] > 127) == set).map(|(x, y, _)| [x, y]).collect()
}

/// A position inside a frame of at most 65 535 pixels a side (`sample_pair` checks).
fn px([x, y]: [u32; 2]) -> SamplePx {
    [x as u16, y as u16]
}

/// `p.matches` draws of object pixels of A carried by the flow to B (and through B's zoom,
/// if any), kept when they land inside B, where the flow is valid, and on B's object (the
/// rest counted in `stats`).
fn draw_matches(
    p: &SampleParams,
    [object_a, object_b]: [&[[u32; 2]]; 2],
    (mask_b, flow, valid, zoom): (&GrayImage, &FlowField, Option<&GrayImage>, Option<&Zoom>),
    (w, h): (u32, u32),
    rng: &mut Rng,
    stats: &mut SampleStats,
) -> (Vec<SamplePx>, Vec<SamplePx>) {
    let (mut match_a, mut match_b) = (Vec::new(), Vec::new());
    if !object_a.is_empty() && !object_b.is_empty() {
        for _ in 0..p.matches {
            let [x, y] = object_a[rng.below(object_a.len())];
            stats.drawn += 1;
            let [dx, dy] = flow.get(x, y);
            let (u, v) = (x as f32 + 0.5 + dx, y as f32 + 0.5 + dy);
            let (u, v) = zoom.map_or((u, v), |z| z.map(u, v));
            if !(u >= 0.0 && v >= 0.0 && u < w as f32 && v < h as f32) {
                stats.out_of_image += 1;
                continue;
            }
            if valid.is_some_and(|m| m.get_pixel(x, y).0[0] < 128) {
                stats.invalid_flow += 1;
                continue;
            }
            let (bx, by) = (u as u32, v as u32);
            if mask_b.get_pixel(bx, by).0[0] < 128 {
                stats.off_object += 1;
                continue;
            }
            match_a.push(px([x, y]));
            match_b.push(px([bx, by]));
        }
    }
    (match_a, match_b)
}

/// For each match in B, up to `p.non_matches` object pixels and `p.background_non_matches`
/// background pixels of B (`[object, background]`) at least `min_non_match_distance` away;
/// returns the two counts per match and the pixels.
fn draw_non_matches(
    p: &SampleParams,
    match_b: &[SamplePx],
    [object_b, background_b]: [&[[u32; 2]]; 2],
    rng: &mut Rng,
    stats: &mut SampleStats,
) -> (Vec<[u16; 2]>, Vec<SamplePx>) {
    let (mut counts, mut non_b) = (Vec::with_capacity(match_b.len()), Vec::new());
    let min_d2 = p.min_non_match_distance * p.min_non_match_distance;
    for mb in match_b {
        let mut count = [0u16; 2];
        for (kind, pool, wanted) in [(0, object_b, p.non_matches), (1, background_b, p.background_non_matches)] {
            if pool.is_empty() {
                continue;
            }
            let mut drawn = 0;
            let mut tries = 0;
            while drawn < wanted && tries < 4 * wanted + 16 {
                tries += 1;
                let q = pool[rng.below(pool.len())];
                let d2 = (q[0] as f32 - mb[0] as f32).powi(2) + (q[1] as f32 - mb[1] as f32).powi(2);
                if d2 < min_d2 {
                    continue;
                }
                non_b.push(px(q));
                drawn += 1;
            }
            // `check` keeps both counts within 16 bits.
            count[kind] = drawn as u16;
        }
        stats.background_non_matches += usize::from(count[1]);
        counts.push(count);
    }
    (counts, non_b)
}

#[allow(clippy::too_many_arguments)]
fn sample_pair(
    p: &SampleParams,
    a: usize,
    b: usize,
    img_a: &Arc<RgbImage>,
    img_b: &RgbImage,
    mask_a: &GrayImage,
    mask_b: &GrayImage,
    flow: &FlowField,
    valid: Option<&GrayImage>,
    rng: &mut Rng,
) -> Result<PairSamples, OpError> {
    let (w, h) = img_b.dimensions();
    if w > u32::from(u16::MAX) || h > u32::from(u16::MAX) {
        return Err(OpError::failed(format!(
            "frames of {w}×{h} pixels: sample.pairs takes frames up to 65 535 pixels a side (it stores sample positions in 16 bits); resize the frames"
        )));
    }
    // The zoom comes first (and draws nothing without `scale`): everything below sees the
    // zoomed B.
    let zoom = Zoom::draw(p.scale, mask_b, rng);
    let zoomed = zoom.map(|z| (z.image(img_b), z.mask(mask_b)));
    let (img_b, mask_b) = zoomed.as_ref().map_or((img_b, mask_b), |(i, m)| (i, m));
    let object_a = pixels(mask_a, true);
    let object_b = pixels(mask_b, true);
    let background_b = if p.background_non_matches > 0 { pixels(mask_b, false) } else { Vec::new() };
    let mut stats = SampleStats::default();
    let (match_a, mut match_b) =
        draw_matches(p, [&object_a, &object_b], (mask_b, flow, valid, zoom.as_ref()), (w, h), rng, &mut stats);
    let (counts, mut non_b) = draw_non_matches(p, &match_b, [&object_b, &background_b], rng, &mut stats);
    stats.matches = match_a.len();
    stats.non_matches = non_b.len();
    // Augmentation of B: flips transform B's coordinates; the images are transformed alike.
    let flipped = [rng.unit() < p.flip_horizontal, rng.unit() < p.flip_vertical];
    let [last_x, last_y] = px([w - 1, h - 1]);
    let flip = |c: &mut SamplePx| {
        if flipped[0] {
            c[0] = last_x - c[0];
        }
        if flipped[1] {
            c[1] = last_y - c[1];
        }
    };
    match_b.iter_mut().for_each(flip);
    non_b.iter_mut().for_each(flip);
    let mut b_img = img_b.clone();
    let mut mask_b_aug = mask_b.clone();
    if flipped[0] {
        image::imageops::flip_horizontal_in_place(&mut b_img);
        image::imageops::flip_horizontal_in_place(&mut mask_b_aug);
    }
    if flipped[1] {
        image::imageops::flip_vertical_in_place(&mut b_img);
        image::imageops::flip_vertical_in_place(&mut mask_b_aug);
    }
    // A probability of 1 draws nothing, so such runs keep the random stream they had before
    // the param existed (and both scopes replace both backgrounds alike).
    let mut draw = || p.randomize_probability >= 1.0 || rng.unit() < p.randomize_probability;
    let [replace_a, replace_b] = match (p.randomize_background, p.randomize_scope) {
        (false, _) => [false, false],
        (true, RandomizeScope::Pair) => [draw(); 2],
        (true, RandomizeScope::Image) => [draw(), draw()],
    };
    let jitter = p.photometric > 0.0;
    // A's own copy, made only when something changes it.
    let mut own_a = (replace_a || jitter).then(|| img_a.as_ref().clone());
    if let (true, Some(img)) = (replace_a, own_a.as_mut()) {
        randomize(img, mask_a, p.background_style, p.noise_scale, rng);
    }
    if replace_b {
        randomize(&mut b_img, &mask_b_aug, p.background_style, p.noise_scale, rng);
    }
    // Drawn last, and only when asked for: every draw above is the same with it or without.
    if let (true, Some(img)) = (jitter, own_a.as_mut()) {
        Jitter::draw(p.photometric, rng).apply(img);
        Jitter::draw(p.photometric, rng).apply(&mut b_img);
    }
    let image_a = own_a.map(Arc::new).unwrap_or_else(|| img_a.clone());
    Ok(PairSamples {
        a,
        b,
        image_a,
        image_b: Arc::new(b_img),
        flipped,
        match_a,
        match_b,
        non_match_counts: counts,
        non_match_b: non_b,
        stats,
    })
}

/// Refuses samples with no match in any pair (the flow gave no valid match on the object),
/// saying where the drawn candidates went, and warns of the pairs without one, naming them.
fn check_matched(pairs: &[PairSamples]) -> Result<(), OpError> {
    let unmatched: Vec<String> =
        pairs.iter().filter(|s| s.match_a.is_empty()).map(|s| format!("{}→{}", s.a, s.b)).collect();
    if unmatched.is_empty() {
        return Ok(());
    }
    if unmatched.len() == pairs.len() {
        let sum = |f: fn(&PairSamples) -> usize| pairs.iter().map(f).sum::<usize>();
        return Err(OpError::with_help(
            format!(
                "no valid match in any of the {} frame pairs: of {} candidates drawn, {} left the image, {} had \
                 invalid flow (forward–backward check, occlusion) and {} landed off the object",
                pairs.len(),
                sum(|s| s.stats.drawn),
                sum(|s| s.stats.out_of_image),
                sum(|s| s.stats.invalid_flow),
                sum(|s| s.stats.off_object)
            ),
            "check the masks (an object in every frame?) and the flow (pairs too far apart, or a fb_check too strict)",
        ));
    }
    let shown = crate::listing::listed(&unmatched, 10);
    tracing::warn!("no valid match in pair(s) {shown} ({} of {}): they do not train", unmatched.len(), pairs.len());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_without_a_match_in_any_pair_are_refused() {
        let img = Arc::new(RgbImage::new(4, 3));
        let pair = |a: usize, matched: bool| PairSamples {
            a,
            b: a + 1,
            image_a: img.clone(),
            image_b: img.clone(),
            flipped: [false, false],
            match_a: if matched { vec![[1, 1]] } else { Vec::new() },
            match_b: if matched { vec![[2, 2]] } else { Vec::new() },
            non_match_counts: if matched { vec![[0, 0]] } else { Vec::new() },
            non_match_b: Vec::new(),
            stats: SampleStats { drawn: 10, out_of_image: 2, invalid_flow: 7, off_object: 1, ..Default::default() },
        };
        let err = check_matched(&[pair(0, false), pair(1, false)]).unwrap_err().to_string();
        assert!(err.contains("no valid match in any of the 2 frame pairs: of 20 candidates drawn, 4 left the image, 14 had invalid flow"), "{err}");
        assert!(check_matched(&[pair(0, false), pair(1, true)]).is_ok(), "one pair without: a warning");
    }

    fn disk(w: u32, h: u32, cx: f32, cy: f32, r: f32) -> GrayImage {
        GrayImage::from_fn(w, h, |x, y| {
            image::Luma([if (x as f32 - cx).powi(2) + (y as f32 - cy).powi(2) < r * r { 255 } else { 0 }])
        })
    }

    /// A sample position as the image crate's coordinates.
    fn wide(p: SamplePx) -> [u32; 2] {
        [p[0].into(), p[1].into()]
    }

    #[test]
    fn frames_wider_than_sixteen_bit_positions_are_refused() {
        let (w, h) = (65_536, 1);
        let img = Arc::new(RgbImage::new(w, h));
        let mask = GrayImage::from_pixel(w, h, image::Luma([255]));
        let flow = FlowField::zeros(w, h);
        let p = SampleParams { matches: 4, ..Default::default() };
        let err = sample_pair(&p, 0, 1, &img, &img, &mask, &mask, &flow, None, &mut Rng::new(1)).unwrap_err();
        assert!(err.to_string().contains("65536×1") && err.to_string().contains("65 535"), "{err}");
    }

    #[test]
    fn non_match_counts_beyond_sixteen_bits_are_refused() {
        let p = SampleParams { non_matches: 65_536, background_non_matches: 65_535, ..Default::default() };
        let issues: Vec<String> = SamplePairs::check(&p).iter().map(|i| format!("{i:?}")).collect();
        assert_eq!(issues.len(), 1, "{issues:?}");
        assert!(issues[0].contains("non_matches") && issues[0].contains("65 535"), "{issues:?}");
    }

    #[test]
    fn matches_lie_on_both_objects_and_flips_transform_coordinates() {
        let (w, h) = (64, 48);
        let img = Arc::new(RgbImage::from_fn(w, h, |x, y| image::Rgb([x as u8 * 3, y as u8 * 5, 7])));
        let (ma, mb) = (disk(w, h, 30.0, 24.0, 10.0), disk(w, h, 34.0, 24.0, 10.0));
        let mut flow = FlowField::zeros(w, h);
        for i in 0..(w * h) as usize {
            flow.data[2 * i] = 4.0;
        }
        for (fh, fv) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
            let p = SampleParams {
                matches: 300,
                non_matches: 5,
                flip_horizontal: fh,
                flip_vertical: fv,
                ..Default::default()
            };
            let s = sample_pair(&p, 0, 1, &img, &img, &ma, &mb, &flow, None, &mut Rng::new(3)).unwrap();
            assert_eq!(s.flipped, [fh == 1.0, fv == 1.0]);
            assert!(s.stats.matches > 250, "{:?}", s.stats);
            assert_eq!(
                s.stats.drawn,
                s.stats.matches + s.stats.out_of_image + s.stats.invalid_flow + s.stats.off_object
            );
            let unflip = |c: [u32; 2]| {
                [if s.flipped[0] { w - 1 - c[0] } else { c[0] }, if s.flipped[1] { h - 1 - c[1] } else { c[1] }]
            };
            for (a, b) in s.match_a.iter().zip(&s.match_b) {
                let (a, b) = (&wide(*a), &wide(*b));
                assert_eq!(ma.get_pixel(a[0], a[1]).0[0], 255, "match on A's object");
                let b0 = unflip(*b);
                assert_eq!(b0, [a[0] + 4, a[1]], "mapped through the flow");
                // The augmented image B shows at b what the original B shows at b0.
                assert_eq!(s.image_b.get_pixel(b[0], b[1]), img.get_pixel(b0[0], b0[1]));
            }
            for (a, b, _) in s.non_matches() {
                let (a, b) = (&wide(a), &wide(b));
                let b0 = unflip(*b);
                assert_eq!(mb.get_pixel(b0[0], b0[1]).0[0], 255, "non-match on B's object");
                let d2 = (b0[0] as f32 - (a[0] + 4) as f32).powi(2) + (b0[1] as f32 - a[1] as f32).powi(2);
                assert!(d2 >= 25.0);
            }
        }
    }

    #[test]
    fn background_non_matches_lie_off_b_object_and_leave_object_sampling_unchanged() {
        let (w, h) = (64, 48);
        let img = Arc::new(RgbImage::new(w, h));
        let (ma, mb) = (disk(w, h, 30.0, 24.0, 10.0), disk(w, h, 32.0, 24.0, 10.0));
        let mut flow = FlowField::zeros(w, h);
        for i in 0..(w * h) as usize {
            flow.data[2 * i] = 2.0;
        }
        let base = SampleParams {
            matches: 200,
            non_matches: 4,
            flip_horizontal: 0.0,
            flip_vertical: 0.0,
            ..Default::default()
        };
        let with_bg = SampleParams { background_non_matches: 3, ..base.clone() };
        let plain = sample_pair(&base, 0, 1, &img, &img, &ma, &mb, &flow, None, &mut Rng::new(5)).unwrap();
        let s = sample_pair(&with_bg, 0, 1, &img, &img, &ma, &mb, &flow, None, &mut Rng::new(5)).unwrap();
        assert_eq!(plain.stats.background_non_matches, 0);
        assert_eq!(s.match_a, plain.match_a, "matches do not depend on the background draws");
        assert_eq!(s.stats.non_matches, s.stats.matches * 7, "{:?}", s.stats);
        assert_eq!(s.stats.background_non_matches, s.stats.matches * 3);
        let on_b = |q: &SamplePx| mb.get_pixel(q[0].into(), q[1].into()).0[0] == 255;
        // Per match: its 4 object non-matches, then its 3 background ones.
        assert!(s.non_match_counts.iter().all(|&c| c == [4, 3]), "{:?}", s.non_match_counts);
        assert_eq!(s.non_matches().count(), s.non_match_b.len());
        for (k, (a, q, on_background)) in s.non_matches().enumerate() {
            assert_eq!(a, s.match_a[k / 7], "each non-match starts from its match in A");
            assert_eq!(on_b(&q), k % 7 < 4, "non-match {k} at {q:?}");
            assert_eq!(on_background, k % 7 >= 4, "non-match {k} is flagged where it lies");
        }
    }

    /// A flat green frame with a disk for the object, as A and B of a still pair.
    fn flat_pair() -> (Arc<RgbImage>, GrayImage) {
        let (w, h) = (48, 32);
        (Arc::new(RgbImage::from_pixel(w, h, image::Rgb([10, 200, 30]))), disk(w, h, 24.0, 16.0, 8.0))
    }

    /// Samples `flat_pair` (no flips) with its backgrounds randomised as asked.
    fn randomised(probability: f32, style: BackgroundStyle, scope: RandomizeScope, seed: u64) -> PairSamples {
        let (img, mask) = flat_pair();
        let p = SampleParams {
            matches: 50,
            flip_horizontal: 0.0,
            flip_vertical: 0.0,
            randomize_background: true,
            randomize_probability: probability,
            randomize_scope: scope,
            background_style: style,
            ..Default::default()
        };
        let flow = FlowField::zeros(img.width(), img.height());
        sample_pair(&p, 0, 1, &img, &img, &mask, &mask, &flow, None, &mut Rng::new(seed)).unwrap()
    }

    #[test]
    fn background_randomisation_keeps_the_object_and_follows_its_probability() {
        let (img, mask) = flat_pair();
        let run = |probability, style, seed| randomised(probability, style, RandomizeScope::Pair, seed);
        let changed = |s: &PairSamples| s.image_a.as_ref() != img.as_ref() || s.image_b.as_ref() != img.as_ref();
        for style in [BackgroundStyle::Noise, BackgroundStyle::Patterns] {
            let always = run(1.0, style, 2);
            assert!(changed(&always), "{style:?}");
            for (x, y, px) in always.image_b.enumerate_pixels() {
                if mask.get_pixel(x, y).0[0] == 255 {
                    assert_eq!(px, img.get_pixel(x, y), "{style:?}: the object is kept");
                }
            }
            assert!((0..20).all(|seed| !changed(&run(0.0, style, seed))), "probability 0 keeps every background");
            let some = (0..40).filter(|&seed| changed(&run(0.5, style, seed))).count();
            assert!((8..=32).contains(&some), "{style:?}: {some} of 40 pairs randomised at probability 0.5");
        }
        // The style changes the pictures only: the samples are drawn before the backgrounds.
        let (noise, patterns) = (run(1.0, BackgroundStyle::Noise, 4), run(1.0, BackgroundStyle::Patterns, 4));
        assert_ne!(noise.image_b, patterns.image_b);
        assert_eq!((noise.match_a, noise.match_b), (patterns.match_a, patterns.match_b));
        assert_eq!((noise.non_match_counts, noise.non_match_b), (patterns.non_match_counts, patterns.non_match_b));
    }

    #[test]
    fn a_frame_paired_with_itself_differs_only_by_its_backgrounds() {
        // flow.compose's gap 0: `randomised` samples one frame against itself with zero flow.
        let (_, mask) = flat_pair();
        let s = randomised(1.0, BackgroundStyle::Noise, RandomizeScope::Pair, 5);
        assert!(s.stats.matches > 40, "{:?}", s.stats);
        assert_eq!(s.match_a, s.match_b, "every match is the pixel itself");
        let mut background_differs = false;
        for (x, y, pa) in s.image_a.enumerate_pixels() {
            let pb = s.image_b.get_pixel(x, y);
            if mask.get_pixel(x, y).0[0] == 255 {
                assert_eq!(pa, pb, "the object is the same at ({x}, {y})");
            } else {
                background_differs |= pa != pb;
            }
        }
        assert!(background_differs, "A and B get backgrounds of their own");
    }

    #[test]
    fn the_image_scope_decides_for_a_and_b_apart() {
        let (img, _) = flat_pair();
        let run = |probability, scope, seed| randomised(probability, BackgroundStyle::Noise, scope, seed);
        let replaced = |s: &PairSamples| [s.image_a.as_ref() != img.as_ref(), s.image_b.as_ref() != img.as_ref()];
        let mut seen = std::collections::BTreeMap::new();
        for seed in 0..60 {
            *seen.entry(replaced(&run(0.5, RandomizeScope::Image, seed))).or_insert(0) += 1;
            let pair = replaced(&run(0.5, RandomizeScope::Pair, seed));
            assert_eq!(pair[0], pair[1], "seed {seed}: the pair scope replaces both or neither");
        }
        assert_eq!(seen.len(), 4, "every combination of A and B occurs: {seen:?}");
        assert!(seen.values().all(|&n| n >= 5), "{seen:?}");
        // At probability 1 nothing is drawn: both scopes give the same pair, image for image.
        let (pair, image) = (run(1.0, RandomizeScope::Pair, 3), run(1.0, RandomizeScope::Image, 3));
        assert_eq!((pair.image_a, pair.image_b), (image.image_a, image.image_b));
    }

    #[test]
    fn a_zoomed_b_keeps_every_match_on_the_same_surface_point() {
        // Colour encodes position, so a match is right when B's zoomed image shows at the
        // match the colour A has at its pixel (to within interpolation).
        let (w, h) = (64, 48);
        let img = Arc::new(RgbImage::from_fn(w, h, |x, y| image::Rgb([x as u8 * 4, y as u8 * 5, 100])));
        let mask = disk(w, h, 30.0, 22.0, 14.0);
        let flow = FlowField::zeros(w, h);
        let run = |scale, seed| {
            let p = SampleParams {
                matches: 200,
                non_matches: 4,
                flip_horizontal: 0.0,
                flip_vertical: 0.0,
                scale,
                ..Default::default()
            };
            sample_pair(&p, 0, 1, &img, &img, &mask, &mask, &flow, None, &mut Rng::new(seed)).unwrap()
        };
        // Without a scale (the default) B is left as it is: zero flow keeps every match in place.
        assert_eq!(SampleParams::default().scale, 0.0);
        let plain = run(0.0, 4);
        assert_eq!(plain.image_b.as_ref(), img.as_ref());
        assert_eq!(plain.match_a, plain.match_b);
        let mut moved = 0;
        for seed in 0..6 {
            let z = run(0.5, seed);
            assert!(!z.match_a.is_empty());
            for (a, b) in z.match_a.iter().zip(&z.match_b) {
                let want = img.get_pixel(a[0].into(), a[1].into()).0;
                let got = z.image_b.get_pixel(b[0].into(), b[1].into()).0;
                // One pixel of A spans up to 1.5 pixels of B: allow a pixel's colour step each way.
                assert!((i32::from(want[0]) - i32::from(got[0])).abs() <= 8, "{a:?} → {b:?}: {want:?} vs {got:?}");
                assert!((i32::from(want[1]) - i32::from(got[1])).abs() <= 10, "{a:?} → {b:?}: {want:?} vs {got:?}");
                moved += usize::from(a != b);
            }
        }
        assert!(moved > 100, "the zoom moved the matches ({moved})");
        let p = SampleParams { scale: 4.0, ..Default::default() };
        let issues: Vec<String> = SamplePairs::check(&p).iter().map(|i| format!("{i:?}")).collect();
        assert!(issues.len() == 1 && issues[0].contains("scale"), "{issues:?}");
    }

    #[test]
    fn photometric_changes_pixels_only_and_each_image_apart() {
        let (w, h) = (48, 32);
        let img = Arc::new(RgbImage::from_fn(w, h, |x, y| image::Rgb([40 + x as u8 * 3, 60 + y as u8 * 4, 120])));
        let mask = disk(w, h, 24.0, 16.0, 8.0);
        let flow = FlowField::zeros(w, h);
        let run = |photometric, randomize_background| {
            let p = SampleParams {
                matches: 60,
                non_matches: 3,
                background_non_matches: 2,
                randomize_background,
                randomize_probability: 0.5,
                photometric,
                ..Default::default()
            };
            sample_pair(&p, 0, 1, &img, &img, &mask, &mask, &flow, None, &mut Rng::new(6)).unwrap()
        };
        for randomize_background in [false, true] {
            let (plain, jittered) = (run(0.0, randomize_background), run(0.3, randomize_background));
            // Every sample, flip and background draw is the run's without it.
            assert_eq!((&plain.match_a, &plain.match_b), (&jittered.match_a, &jittered.match_b));
            assert_eq!(
                (&plain.non_match_counts, &plain.non_match_b),
                (&jittered.non_match_counts, &jittered.non_match_b)
            );
            assert_eq!(plain.flipped, jittered.flipped);
            assert_ne!(plain.image_a, jittered.image_a);
            assert_ne!(plain.image_b, jittered.image_b);
            // A's and B's changes are drawn apart: the same pixel no longer reads the same.
            let ratio = |s: &PairSamples, p: &PairSamples, pick: fn(&PairSamples) -> &RgbImage| {
                f32::from(pick(s).get_pixel(24, 16).0[2]) / f32::from(pick(p).get_pixel(24, 16).0[2])
            };
            let (ra, rb) =
                (ratio(&jittered, &plain, |s| s.image_a.as_ref()), ratio(&jittered, &plain, |s| s.image_b.as_ref()));
            assert!((ra - rb).abs() > 1e-3, "A and B changed alike: {ra} {rb}");
        }
        let p = SampleParams { photometric: 1.0, ..Default::default() };
        let issues: Vec<String> = SamplePairs::check(&p).iter().map(|i| format!("{i:?}")).collect();
        assert!(issues.len() == 1 && issues[0].contains("photometric"), "{issues:?}");
    }

    #[test]
    fn every_draw_samples_afresh_and_the_first_is_the_single_draw() {
        use crate::testing::{run_op, synthetic_frames};
        use descry_graph::PortValue;
        let (w, h) = (48, 36);
        let frames = synthetic_frames(3, w, h, None);
        let mask = Arc::new(disk(w, h, 24.0, 18.0, 12.0));
        let masks = MaskSeq { indices: vec![0, 1, 2], masks: vec![mask.clone(), mask.clone(), mask] };
        let flow = FlowSeq {
            from: vec![0, 1],
            to: vec![1, 2],
            fields: vec![Arc::new(FlowField::zeros(w, h)), Arc::new(FlowField::zeros(w, h))],
        };
        let sample = |draws: usize| {
            let p = SampleParams {
                matches: 200,
                non_matches: 3,
                randomize_background: true,
                randomize_probability: 0.5,
                draws,
                ..Default::default()
            };
            let inputs = [Value::new(frames.clone()), Value::new(masks.clone()), Value::new(flow.clone())];
            let out = run_op::<SamplePairs>(&p, inputs.into_iter().map(Some).chain([None]).collect()).unwrap();
            out.get::<SampleSet>().unwrap().clone()
        };
        let (one, two, three) = (sample(1), sample(2), sample(3));
        assert_eq!((one.pairs.len(), one.draws, three.pairs.len(), three.draws), (2, 1, 6, 3));
        assert!(three.summary().starts_with("2 pairs × 3 draws,"), "{}", three.summary());
        // Draw d is the same whatever the count (what `draws` being growable promises).
        for (fewer, d) in [(&one, 0), (&two, 0), (&two, 1)] {
            for (x, y) in fewer.draw(d).iter().zip(three.draw(d)) {
                assert_eq!(
                    (x.match_a.clone(), x.non_match_b.clone(), x.flipped),
                    (y.match_a.clone(), y.non_match_b.clone(), y.flipped)
                );
                assert_eq!(x.image_b, y.image_b);
            }
        }
        for d in 1..3 {
            for (k, (x, y)) in three.draw(0).iter().zip(three.draw(d)).enumerate() {
                assert_eq!((x.a, x.b), (y.a, y.b), "draw {d} covers the same frame pairs in the same order");
                assert_ne!(x.match_a, y.match_a, "draw {d} of pair {k} drew the same matches");
            }
        }
    }

    #[test]
    fn rejection_steps_are_counted() {
        let (w, h) = (32, 32);
        let img = Arc::new(RgbImage::new(w, h));
        let all = GrayImage::from_pixel(w, h, image::Luma([255]));
        let mut flow = FlowField::zeros(w, h);
        for i in 0..(w * h) as usize {
            flow.data[2 * i] = 20.0; // half the pixels leave the image
        }
        let mut valid = GrayImage::from_pixel(w, h, image::Luma([255]));
        for y in 0..h {
            valid.put_pixel(0, y, image::Luma([0]));
        }
        let p = SampleParams { matches: 2000, non_matches: 1, ..Default::default() };
        let s = sample_pair(&p, 0, 1, &img, &img, &all, &all, &flow, Some(&valid), &mut Rng::new(1)).unwrap();
        assert!(s.stats.out_of_image > 800, "{:?}", s.stats);
        assert!(s.stats.invalid_flow > 0, "{:?}", s.stats);
        assert_eq!(s.stats.off_object, 0);
    }
}
