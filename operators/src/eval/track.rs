//! `eval.track`: point tracking by descriptor nearest neighbours (the paper's Fig. 1).

use std::fmt::Write as _;
use std::path::PathBuf;

use descry_graph::rundir::write_atomic;
use descry_graph::{
    op_params, FileList, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};
use image::{Rgb, RgbImage};

use crate::io::{encode_video, write_image};
use crate::truth::correspondences;
use crate::types::{CoordSeq, DescriptorMap, DescriptorSeq, FrameSeq, MaskSeq};

op_params! {
    /// Params of `eval.track`.
    pub struct TrackParams {
        /// Position (in the sequence) of the frame the patch is chosen in.
        reference: usize = 0,
        /// Centre of the patch (x, y); the object's centroid in the reference mask when absent
        /// (the image centre without masks).
        point: Option<[u32; 2]> = None,
        /// Side of the square patch in pixels (5 gives the paper's 25 points).
        patch: u32 = 5,
        /// Spacing of the patch's points in pixels.
        spacing: u32 = 2,
        /// Target frames shown in tracking.png (evenly spaced).
        montage: usize = 6,
        /// Frame rate of tracking.mp4.
        fps: f64 = 5.0,
        /// Codec of the video (four characters: mp4v, MJPG).
        codec: String = "mp4v".into(),
    }
}

/// Tracks a patch through frames by nearest descriptors.
pub struct EvalTrack;

/// One target frame: which video, its index, its frame and descriptor image, its coordinates.
struct Target<'a> {
    video: &'static str,
    index: usize,
    image: &'a RgbImage,
    desc: &'a DescriptorMap,
    coords: Option<&'a crate::types::CoordMap>,
}

/// The pixel of `m` (its values as floats: `data`) nearest to descriptor `q`.
fn nearest(q: &[f32], data: &[f32], m: &DescriptorMap) -> [u32; 2] {
    let mut best = (f32::INFINITY, 0usize);
    for (i, d) in data.chunks_exact(m.dim).enumerate() {
        let dist: f32 = d.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum();
        if dist < best.0 {
            best = (dist, i);
        }
    }
    [(best.1 % m.width as usize) as u32, (best.1 / m.width as usize) as u32]
}

fn dot(img: &mut RgbImage, p: [u32; 2], r: i32, c: Rgb<u8>) {
    let (w, h) = (img.width() as i32, img.height() as i32);
    for dy in -r..=r {
        for dx in -r..=r {
            let (x, y) = (p[0] as i32 + dx, p[1] as i32 + dy);
            if dx * dx + dy * dy <= r * r && x >= 0 && y >= 0 && x < w && y < h {
                img.put_pixel(x as u32, y as u32, c);
            }
        }
    }
}

/// Colour of patch point (i, j) of an n×n patch: a 2-D colour ramp, so neighbours look alike.
fn colour(i: u32, j: u32, n: u32) -> Rgb<u8> {
    let s = |v: u32| if n <= 1 { 128 } else { (40 + 215 * v / (n - 1)) as u8 };
    Rgb([s(i), s(j), 255 - s(i) / 2])
}

fn side_by_side(a: &RgbImage, b: &RgbImage) -> RgbImage {
    let gap = 4;
    let mut out = RgbImage::from_pixel(a.width() + gap + b.width(), a.height().max(b.height()), Rgb([255, 255, 255]));
    image::imageops::overlay(&mut out, a, 0, 0);
    image::imageops::overlay(&mut out, b, (a.width() + gap).into(), 0);
    out
}

impl TypedOperator for EvalTrack {
    type Params = TrackParams;
    const NAME: &'static str = "eval.track";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Point tracking as in the paper's Figure 1: a patch of patch×patch points is chosen in \
        the reference frame; in every other frame (and every frame of a second video, e.g. another background) \
        each point's nearest descriptor is marked in its colour. Writes frames/<video>-<index>.png (reference | \
        target), tracking.png (a montage) and tracking.mp4 (OpenCV VideoWriter); with coordinate maps, \
        tracking.csv gives each frame's mean and median distance of the marks from the true positions.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("frames", FrameSeq::TYPE, "the video holding the reference frame"),
            PortSpec::new("descriptors", DescriptorSeq::TYPE, "its descriptor images"),
            PortSpec::optional("masks", MaskSeq::TYPE, "its object masks (the patch goes to the object's centroid)"),
            PortSpec::optional("coords", CoordSeq::TYPE, "its coordinate maps (adds tracking errors)"),
            PortSpec::optional("frames_b", FrameSeq::TYPE, "a second video to track into (e.g. another background)"),
            PortSpec::optional("descriptors_b", DescriptorSeq::TYPE, "its descriptor images"),
            PortSpec::optional("coords_b", CoordSeq::TYPE, "its coordinate maps"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional("files", FileList::TYPE, "the written images, video and table")]
    }

    fn check(p: &TrackParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.patch == 0 || p.spacing == 0 {
            issues.push(ParamIssue::at("patch", "`patch` and `spacing` must be at least 1"));
        }
        if !(p.fps > 0.0 && p.fps.is_finite()) {
            issues.push(ParamIssue::at("fps", "`fps` must be positive"));
        }
        if p.codec.chars().count() != 4 || !p.codec.is_ascii() {
            issues.push(ParamIssue::at("codec", "a codec is four ASCII characters, e.g. mp4v or MJPG"));
        }
        issues
    }

    fn run(p: &TrackParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let frames = inputs.get::<FrameSeq>("frames")?;
        let desc = inputs.get::<DescriptorSeq>("descriptors")?;
        let masks = inputs.optional::<MaskSeq>("masks")?;
        let coords = inputs.optional::<CoordSeq>("coords")?;
        let (frames_b, desc_b) =
            (inputs.optional::<FrameSeq>("frames_b")?, inputs.optional::<DescriptorSeq>("descriptors_b")?);
        if frames_b.is_some() != desc_b.is_some() {
            return Err(OpError::with_help(
                "a second video needs both `frames_b` and `descriptors_b`",
                "wire both, or neither",
            ));
        }
        let coords_b = inputs.optional::<CoordSeq>("coords_b")?;
        let f_ref = frames.frames.get(p.reference).ok_or_else(|| {
            OpError::with_help(
                format!("reference {} is beyond the {} frames", p.reference, frames.len()),
                "choose a position within the sequence",
            )
        })?;
        let d_ref = &desc.maps[lookup_desc(desc, f_ref.index)?];
        let (w, h) = (d_ref.width, d_ref.height);
        if f_ref.image.dimensions() != (w, h) {
            return Err(OpError::failed(format!(
                "frames are {}×{}, descriptor images {w}×{h}",
                f_ref.image.width(),
                f_ref.image.height()
            )));
        }
        let centre = patch_centre(p.point, masks, f_ref.index, (w, h))?;
        if centre[0] >= w || centre[1] >= h {
            return Err(OpError::failed(format!("point ({}, {}) is outside the {w}×{h} frame", centre[0], centre[1])));
        }
        let points = patch_points(centre, p.patch, p.spacing, (w, h));
        let radius = (w / 160).max(1) as i32;
        let mut reference = f_ref.image.as_ref().clone();
        for (pt, c) in &points {
            dot(&mut reference, *pt, radius, *c);
        }

        let mut targets = video_targets("a", frames, desc, coords, Some(f_ref.index))?;
        if let (Some(fb), Some(db)) = (frames_b, desc_b) {
            targets.extend(video_targets("b", fb, db, coords_b, None)?);
        }
        let ref_coords = coord_of(coords, f_ref.index);
        let queries: Vec<Vec<f32>> = points.iter().map(|(pt, _)| d_ref.get(pt[0], pt[1]).into_owned()).collect();
        let query_px: Vec<[u32; 2]> = points.iter().map(|(pt, _)| *pt).collect();
        let results = ctx.map_items(&targets, "tracking", |_, t| {
            if t.desc.dim != d_ref.dim || t.image.dimensions() != (t.desc.width, t.desc.height) {
                return Err(OpError::failed(format!(
                    "frame {} of video {}: descriptor image {}×{}×{} does not fit the reference's {w}×{h}×{}",
                    t.index, t.video, t.desc.width, t.desc.height, t.desc.dim, d_ref.dim
                )));
            }
            let data = t.desc.values.to_f32();
            let found: Vec<[u32; 2]> = queries.iter().map(|q| nearest(q, &data, t.desc)).collect();
            let mut img = t.image.clone();
            for (pt, (_, c)) in found.iter().zip(&points) {
                dot(&mut img, *pt, radius, *c);
            }
            let errors: Option<Vec<f32>> = match (ref_coords, t.coords) {
                (Some(a), Some(b)) => Some(
                    correspondences(a, b, &query_px, 1.5)
                        .iter()
                        .zip(&found)
                        .filter_map(|(truth, f)| {
                            truth.map(|g| {
                                ((g[0] as f32 - f[0] as f32).powi(2) + (g[1] as f32 - f[1] as f32).powi(2)).sqrt()
                            })
                        })
                        .collect(),
                ),
                _ => None,
            };
            Ok((side_by_side(&reference, &img), errors))
        })?;

        let files = write_outputs(p, ctx, &targets, &results, points.len())?;
        Ok(Outputs::new().with("files", Value::new(FileList { paths: files })))
    }
}

/// Position of frame `i`'s image in `seq`, or an error naming the frame.
fn lookup_desc(seq: &DescriptorSeq, i: usize) -> Result<usize, OpError> {
    seq.indices
        .iter()
        .position(|&j| j == i)
        .ok_or_else(|| OpError::with_help(format!("frame {i} has no descriptor image"), "describe the same frames"))
}

/// The coordinate map of frame `i`, if the sequence has one.
fn coord_of(seq: Option<&CoordSeq>, i: usize) -> Option<&crate::types::CoordMap> {
    seq.and_then(|c| c.indices.iter().position(|&j| j == i).map(|k| c.maps[k].as_ref()))
}

/// Every frame of one video to track into (all but `skip`, the reference).
fn video_targets<'a>(
    video: &'static str,
    frames: &'a FrameSeq,
    desc: &'a DescriptorSeq,
    coords: Option<&'a CoordSeq>,
    skip: Option<usize>,
) -> Result<Vec<Target<'a>>, OpError> {
    frames
        .frames
        .iter()
        .filter(|f| Some(f.index) != skip)
        .map(|f| {
            Ok(Target {
                video,
                index: f.index,
                image: &f.image,
                desc: &desc.maps[lookup_desc(desc, f.index)?],
                coords: coord_of(coords, f.index),
            })
        })
        .collect()
}

/// The patch's centre: `point`, else the object pixel nearest to the mask's centroid in the
/// reference frame, else the frame's centre.
fn patch_centre(
    point: Option<[u32; 2]>,
    masks: Option<&MaskSeq>,
    reference: usize,
    (w, h): (u32, u32),
) -> Result<[u32; 2], OpError> {
    Ok(match (point, masks) {
        (Some(pt), _) => pt,
        (None, Some(m)) => {
            let k = m
                .indices
                .iter()
                .position(|&j| j == reference)
                .ok_or_else(|| OpError::failed(format!("the reference frame {reference} has no mask")))?;
            let on: Vec<(u32, u32)> =
                m.masks[k].enumerate_pixels().filter(|(_, _, v)| v.0[0] > 127).map(|(x, y, _)| (x, y)).collect();
            if on.is_empty() {
                return Err(OpError::with_help(
                    format!("the reference frame {reference} shows no object"),
                    "choose another `reference` or give `point`",
                ));
            }
            let n = on.len() as u64;
            let sx: u64 = on.iter().map(|p| u64::from(p.0)).sum();
            let sy: u64 = on.iter().map(|p| u64::from(p.1)).sum();
            // The object pixel nearest to the centroid (the centroid may be off the object).
            let (cx, cy) = ((sx / n) as i64, (sy / n) as i64);
            let best = on
                .iter()
                .min_by_key(|(x, y)| (i64::from(*x) - cx).pow(2) + (i64::from(*y) - cy).pow(2))
                .copied()
                .unwrap_or((cx as u32, cy as u32));
            [best.0, best.1]
        }
        (None, None) => [w / 2, h / 2],
    })
}

/// The `patch × patch` points `spacing` apart around `centre` that fall inside the frame,
/// each with its colour.
fn patch_points(centre: [u32; 2], patch: u32, spacing: u32, (w, h): (u32, u32)) -> Vec<([u32; 2], Rgb<u8>)> {
    let half = (patch as i64 - 1) / 2;
    let mut points: Vec<([u32; 2], Rgb<u8>)> = Vec::new();
    for j in 0..patch {
        for i in 0..patch {
            let x = centre[0] as i64 + (i64::from(i) - half) * i64::from(spacing);
            let y = centre[1] as i64 + (i64::from(j) - half) * i64::from(spacing);
            if x >= 0 && y >= 0 && x < w as i64 && y < h as i64 {
                points.push(([x as u32, y as u32], colour(i, j, patch)));
            }
        }
    }
    points
}

/// Writes each target's side-by-side image, the montage and video, and (with ground
/// truth) `tracking.csv`; returns the files.
fn write_outputs(
    p: &TrackParams,
    ctx: &NodeContext,
    targets: &[Target<'_>],
    results: &[(RgbImage, Option<Vec<f32>>)],
    n_points: usize,
) -> Result<Vec<PathBuf>, OpError> {
    let dir = ctx.artifact_dir()?;
    let frames_dir = dir.join("frames");
    std::fs::create_dir_all(&frames_dir).map_err(|e| OpError::io("create", &frames_dir, e))?;
    let mut files: Vec<PathBuf> = Vec::new();
    for (t, (img, _)) in targets.iter().zip(results) {
        let path = frames_dir.join(format!("{}-{:06}.png", t.video, t.index));
        write_image(&path, img, image::ImageFormat::Png)?;
        files.push(path);
    }
    if !results.is_empty() {
        let shown = crate::io::write_descriptors::evenly_spaced(results.len(), p.montage);
        let tiles: Vec<&RgbImage> = shown.iter().map(|&k| &results[k].0).collect();
        let (tw, th) = tiles[0].dimensions();
        let mut montage = RgbImage::from_pixel(tw, (th + 4) * tiles.len() as u32 - 4, Rgb([255, 255, 255]));
        for (k, t) in tiles.iter().enumerate() {
            image::imageops::overlay(&mut montage, *t, 0, (k as u32 * (th + 4)).into());
        }
        let path = dir.join("tracking.png");
        write_image(&path, &montage, image::ImageFormat::Png)?;
        files.push(path);
        let ext = if p.codec.eq_ignore_ascii_case("mjpg") { "avi" } else { "mp4" };
        let path = dir.join(format!("tracking.{ext}"));
        let images: Vec<&RgbImage> = results.iter().map(|(img, _)| img).collect();
        encode_video(&path, &images, p.fps, &p.codec, 95.0, ctx)?;
        files.push(path);
    }
    if results.iter().any(|(_, e)| e.is_some()) {
        let mut csv = String::from("video,frame,points,visible,mean_error_px,median_error_px\n");
        let mut all = Vec::new();
        for (t, (_, e)) in targets.iter().zip(results) {
            let Some(e) = e else { continue };
            let mut v = e.clone();
            v.sort_by(f32::total_cmp);
            // No point of the patch visible in this frame: the error columns stay empty.
            let (mean, median) = if v.is_empty() {
                (String::new(), String::new())
            } else {
                (format!("{:.3}", v.iter().sum::<f32>() / v.len() as f32), format!("{:.3}", v[v.len() / 2]))
            };
            let _ = writeln!(csv, "{},{},{},{},{mean},{median}", t.video, t.index, n_points, v.len());
            all.extend(v);
        }
        all.sort_by(f32::total_cmp);
        tracing::info!(
            median_error_px = all.get(all.len() / 2).copied().unwrap_or(f32::NAN),
            points = all.len(),
            "tracking error"
        );
        let path = dir.join("tracking.csv");
        write_atomic(&path, csv.as_bytes()).map_err(|e| OpError::io("write", &path, e))?;
        files.push(path);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_descriptor_and_colours() {
        let m = DescriptorMap::f32(3, 2, 2, vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.5, 0.5, 0.2, 0.9]);
        let data = m.values.to_f32();
        assert_eq!(nearest(&[1.0, 1.0], &data, &m), [0, 1]);
        assert_eq!(nearest(&[0.2, 0.8], &data, &m), [2, 1]);
        assert_ne!(colour(0, 0, 5), colour(4, 4, 5));
        let mut img = RgbImage::new(5, 5);
        dot(&mut img, [0, 0], 1, Rgb([9, 9, 9]));
        assert_eq!(img.get_pixel(1, 0).0, [9, 9, 9]);
        assert_eq!(img.get_pixel(1, 1).0, [0, 0, 0], "radius 1 is a plus shape");
    }
}
