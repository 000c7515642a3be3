//! `frames.degrade`: a camera's imperfections added to clean frames — lens blur, sensor
//! noise (signal-dependent shot noise and read noise) and JPEG compression — seeded per
//! frame, in parallel over frames.

use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};
use image::RgbImage;

use crate::rng::Rng;
use crate::types::{Frame, FrameSeq};

op_params! {
    /// Params of `frames.degrade`.
    pub struct DegradeParams {
        /// Gaussian lens blur, standard deviation in pixels (0 = none).
        blur: f32 = 0.0,
        /// Shot (photon) noise: each channel's variance is this many times its value, both in
        /// 8-bit levels (1.0 gives a standard deviation of 16 levels at 255; 0 = none).
        shot_noise: f32 = 0.0,
        /// Read noise: standard deviation of additive Gaussian noise in 8-bit levels, drawn
        /// per pixel and channel (0 = none).
        read_noise: f32 = 0.0,
        /// JPEG quality 1–100 of an encode/decode round trip after the noise (absent = none).
        jpeg_quality: Option<u8> = None,
        /// Noise seed; the node's seed when absent. A frame's noise depends only on this and
        /// the frame's source index, so selecting frames before or after gives the same pixels.
        seed: Option<u64> = None,
    }
}

/// Adds blur, sensor noise and compression to every frame.
pub struct FramesDegrade;

impl TypedOperator for FramesDegrade {
    type Params = DegradeParams;
    const NAME: &'static str = "frames.degrade";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Degrades every frame as a camera would, in this order: Gaussian lens blur \
        (`blur`), sensor noise — shot noise whose variance grows with the pixel value (`shot_noise`) plus \
        Gaussian read noise (`read_noise`), per pixel and channel, rounded and clipped to 8 bits — and a JPEG \
        round trip (`jpeg_quality`). The noise is seeded per frame from `seed` and the frame's source index \
        (the same on every thread count). Ground truth (masks, coordinates, flow) stays valid: no pixel moves. \
        Frames in parallel.";

    fn inputs() -> Vec<PortSpec> {
        vec![PortSpec::new("frames", FrameSeq::TYPE, "the clean frames (e.g. source.render's)")]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("frames", FrameSeq::TYPE, "the degraded frames, same size, indices and splits")]
    }

    fn check(p: &DegradeParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if !(0.0..=50.0).contains(&p.blur) {
            issues.push(
                ParamIssue::at("blur", format!("blur {} is out of range", p.blur))
                    .with_help("a standard deviation from 0 to 50 px"),
            );
        }
        if !(0.0..=100.0).contains(&p.shot_noise) {
            issues.push(
                ParamIssue::at("shot_noise", format!("shot_noise {} is out of range", p.shot_noise))
                    .with_help("a variance per level from 0 to 100"),
            );
        }
        if !(0.0..=255.0).contains(&p.read_noise) {
            issues.push(
                ParamIssue::at("read_noise", format!("read_noise {} is out of range", p.read_noise))
                    .with_help("a standard deviation from 0 to 255 levels"),
            );
        }
        if let Some(q) = p.jpeg_quality.filter(|q| !(1..=100).contains(q)) {
            issues.push(
                ParamIssue::at("jpeg_quality", format!("JPEG quality {q} is out of range"))
                    .with_help("a quality from 1 to 100"),
            );
        }
        issues
    }

    fn uses_seed(p: &DegradeParams) -> bool {
        // The node's seed only when the `seed` param is unset.
        p.seed.is_none()
    }

    fn run(p: &DegradeParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let seq = inputs.get::<FrameSeq>("frames")?;
        let seed = p.seed.unwrap_or_else(|| ctx.seed());
        let frames = ctx.map_items(&seq.frames, "degrading", |_, f| {
            let image = degrade(&f.image, p, descry_graph::seed::item_seed(seed, f.index as u64))
                .map_err(|e| OpError::failed(format!("frame {}: {e}", f.index)))?;
            Ok(Frame { index: f.index, image: Arc::new(image), split: f.split })
        })?;
        Ok(Outputs::new().with("frames", Value::new(FrameSeq { frames, fps: seq.fps, info: seq.info.clone() })))
    }
}

/// One frame through blur, noise and compression.
fn degrade(image: &RgbImage, p: &DegradeParams, seed: u64) -> Result<RgbImage, image::ImageError> {
    // `imageops::blur` treats sigma 0 as 0.8: skip it instead.
    let mut out = if p.blur > 0.0 { image::imageops::blur(image, p.blur) } else { image.clone() };
    if p.shot_noise > 0.0 || p.read_noise > 0.0 {
        let mut rng = Rng::new(seed);
        let mut normals = Normals::default();
        for v in out.iter_mut() {
            let x = f32::from(*v);
            let std = (p.shot_noise * x + p.read_noise * p.read_noise).sqrt();
            *v = (x + std * normals.next(&mut rng)).round().clamp(0.0, 255.0) as u8;
        }
    }
    if let Some(q) = p.jpeg_quality {
        let mut bytes = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, q).encode_image(&out)?;
        out = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)?.to_rgb8();
    }
    Ok(out)
}

/// Standard normal numbers by the Box–Muller transform, two per pair of uniforms.
#[derive(Default)]
struct Normals {
    spare: Option<f32>,
}

impl Normals {
    fn next(&mut self, rng: &mut Rng) -> f32 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // 1 − u lies in (0, 1]: the logarithm stays finite.
        let r = (-2.0 * (1.0 - rng.unit()).ln()).sqrt();
        let t = std::f32::consts::TAU * rng.unit();
        self.spare = Some(r * t.sin());
        r * t.cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{run_op, synthetic_frames};

    fn grey(v: u8) -> RgbImage {
        RgbImage::from_pixel(64, 64, image::Rgb([v, v, v]))
    }

    fn mean_std(a: &RgbImage, b: &RgbImage) -> (f64, f64) {
        let d: Vec<f64> = a.iter().zip(b.iter()).map(|(&x, &y)| f64::from(x) - f64::from(y)).collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let var = d.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / d.len() as f64;
        (mean, var.sqrt())
    }

    #[test]
    fn defaults_leave_frames_unchanged() {
        let input = synthetic_frames(3, 16, 12, Some(5.0));
        let out = run_op::<FramesDegrade>(&DegradeParams::default(), vec![Some(Value::new(input.clone()))]).unwrap();
        let seq = out.get::<FrameSeq>().unwrap();
        for (a, b) in input.frames.iter().zip(&seq.frames) {
            assert_eq!(a.index, b.index);
            assert_eq!(a.image.as_raw(), b.image.as_raw());
        }
        assert_eq!(seq.fps, Some(5.0));
    }

    #[test]
    fn read_noise_has_the_requested_spread_and_no_bias() {
        let clean = grey(128);
        let p = DegradeParams { read_noise: 8.0, ..Default::default() };
        let (mean, std) = mean_std(&degrade(&clean, &p, 3).unwrap(), &clean);
        assert!(mean.abs() < 0.3, "mean {mean}");
        assert!((std - 8.0).abs() < 0.3, "std {std}");
    }

    #[test]
    fn shot_noise_grows_with_brightness() {
        let p = DegradeParams { shot_noise: 1.0, ..Default::default() };
        let (_, dark) = mean_std(&degrade(&grey(16), &p, 1).unwrap(), &grey(16));
        let (_, bright) = mean_std(&degrade(&grey(196), &p, 1).unwrap(), &grey(196));
        assert!((dark - 4.0).abs() < 0.3, "dark {dark}");
        assert!((bright - 14.0).abs() < 0.5, "bright {bright}");
    }

    #[test]
    fn noise_is_fixed_by_seed_and_frame_index() {
        let input = synthetic_frames(4, 16, 12, None);
        let p = DegradeParams { read_noise: 5.0, seed: Some(9), ..Default::default() };
        let run = |seq: FrameSeq| run_op::<FramesDegrade>(&p, vec![Some(Value::new(seq))]).unwrap();
        let all = run(input.clone());
        let all = all.get::<FrameSeq>().unwrap();
        // Frame 2 alone gets the noise it got among all four.
        let alone = run(FrameSeq { frames: vec![input.frames[2].clone()], ..input.clone() });
        assert_eq!(alone.get::<FrameSeq>().unwrap().frames[0].image.as_raw(), all.frames[2].image.as_raw());
        assert_ne!(all.frames[1].image.as_raw(), all.frames[2].image.as_raw());
        let other = DegradeParams { seed: Some(10), ..p.clone() };
        let again = run_op::<FramesDegrade>(&other, vec![Some(Value::new(input))]).unwrap();
        assert_ne!(again.get::<FrameSeq>().unwrap().frames[2].image.as_raw(), all.frames[2].image.as_raw());
    }

    #[test]
    fn blur_smooths_an_edge_and_keeps_flat_areas() {
        let edge =
            RgbImage::from_fn(32, 8, |x, _| if x < 16 { image::Rgb([0, 0, 0]) } else { image::Rgb([200, 200, 200]) });
        let out = degrade(&edge, &DegradeParams { blur: 2.0, ..Default::default() }, 0).unwrap();
        assert_eq!(out.get_pixel(2, 4)[0], 0);
        assert_eq!(out.get_pixel(29, 4)[0], 200);
        let (a, b) = (out.get_pixel(15, 4)[0], out.get_pixel(16, 4)[0]);
        assert!(a > 40 && a < 100 && b > 100 && b < 160, "edge {a} {b}");
    }

    #[test]
    fn jpeg_round_trip_stays_close_and_changes_pixels() {
        let clean = synthetic_frames(1, 64, 48, None).frames[0].image.clone();
        let out = degrade(&clean, &DegradeParams { jpeg_quality: Some(30), ..Default::default() }, 0).unwrap();
        assert_eq!(out.dimensions(), clean.dimensions());
        assert_ne!(out.as_raw(), clean.as_raw());
        let (mean, _) = mean_std(&out, &clean);
        assert!(mean.abs() < 4.0, "mean {mean}");
    }

    #[test]
    fn out_of_range_params_are_named() {
        let p = DegradeParams { blur: -1.0, read_noise: 300.0, jpeg_quality: Some(0), ..Default::default() };
        let names: Vec<_> = FramesDegrade::check(&p).into_iter().map(|i| i.path).collect();
        let key = |k: &str| vec![descry_graph::params::PathSeg::Key(k.into())];
        assert_eq!(names, [key("blur"), key("read_noise"), key("jpeg_quality")]);
    }
}
