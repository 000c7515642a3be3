//! `eval.track`: point tracking by descriptor nearest neighbours (the paper's Fig. 1), with
//! the cycle error A→B→A as a quality figure that needs no ground truth.

mod draw;
pub mod result;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use descry_graph::rundir::write_atomic;
use descry_graph::{
    op_params, FileList, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};
use image::{Rgb, RgbImage};

pub use self::draw::side_by_side;
use self::draw::{dot, patch_points};
use self::result::{FrameTrack, TrackEval};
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
        /// Free-form labels of the result (`method`, `object`), shown by `report.paper`.
        tags: BTreeMap<String, String> = BTreeMap::new(),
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

impl TypedOperator for EvalTrack {
    type Params = TrackParams;
    const NAME: &'static str = "eval.track";
    const VERSION: u32 = 2;
    const DOC: &'static str = "Point tracking as in the paper's Figure 1: a patch of patch×patch points is chosen in \
        the reference frame; in every other frame (and every frame of a second video, e.g. another background) \
        each point's nearest descriptor is marked in its colour. Writes frames/<video>-<index>.png (reference | \
        target), tracking.png (a montage) and tracking.mp4 (OpenCV VideoWriter); with coordinate maps, \
        tracking.csv gives per frame the median cycle error (each mark's own nearest descriptor back in the reference \
        frame, against the point it started from: no ground truth needed) and, with coordinate maps, the mean and \
        median distance of the marks from the true positions. The `track` output pools them (track.json).";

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
        vec![
            PortSpec::optional("files", FileList::TYPE, "the written images, video and table"),
            PortSpec::optional("track", TrackEval::TYPE, "cycle errors and, with coordinate maps, errors per frame"),
        ]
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
        let data_ref = d_ref.values.to_f32();
        let reference = Reference {
            image: reference,
            desc: d_ref,
            data: &data_ref,
            coords: coord_of(coords, f_ref.index),
            queries: points.iter().map(|(pt, _)| d_ref.get(pt[0], pt[1]).into_owned()).collect(),
            points: &points,
            radius,
        };
        let results = ctx.map_items(&targets, "tracking", |_, t| track_into(&reference, t))?;
        let eval = TrackEval {
            tags: p.tags.clone(),
            points: points.len(),
            frames: results.iter().map(|(_, f)| f.clone()).collect(),
        };
        let files = write_outputs(p, ctx, &targets, &results, &eval)?;
        Ok(Outputs::new().with("files", Value::new(FileList { paths: files })).with("track", Value::new(eval)))
    }
}

/// The reference frame: its marked image, descriptors, coordinates and the patch.
struct Reference<'a> {
    image: RgbImage,
    desc: &'a DescriptorMap,
    data: &'a [f32],
    coords: Option<&'a crate::types::CoordMap>,
    queries: Vec<Vec<f32>>,
    points: &'a [([u32; 2], Rgb<u8>)],
    radius: i32,
}

/// Tracks the patch into one target: the reference beside the marked target, and the
/// frame's cycle errors (and errors against the truth, with coordinates).
fn track_into(r: &Reference<'_>, t: &Target<'_>) -> Result<(RgbImage, FrameTrack), OpError> {
    let (w, h, dim) = (r.desc.width, r.desc.height, r.desc.dim);
    if t.desc.dim != dim || t.image.dimensions() != (t.desc.width, t.desc.height) {
        return Err(OpError::failed(format!(
            "frame {} of video {}: descriptor image {}×{}×{} does not fit the reference's {w}×{h}×{dim}",
            t.index, t.video, t.desc.width, t.desc.height, t.desc.dim
        )));
    }
    let data = t.desc.values.to_f32();
    let found: Vec<[u32; 2]> = r.queries.iter().map(|q| nearest(q, &data, t.desc)).collect();
    let mut img = t.image.clone();
    for (pt, (_, c)) in found.iter().zip(r.points) {
        dot(&mut img, *pt, r.radius, *c);
    }
    let dist =
        |a: [u32; 2], b: [u32; 2]| ((a[0] as f32 - b[0] as f32).powi(2) + (a[1] as f32 - b[1] as f32).powi(2)).sqrt();
    let cycle_px = found
        .iter()
        .zip(r.points)
        .map(|(f, (start, _))| {
            let back = nearest(&t.desc.get(f[0], f[1]), r.data, r.desc);
            dist(back, *start)
        })
        .collect();
    let truth_px = match (r.coords, t.coords) {
        (Some(a), Some(b)) => {
            let query_px: Vec<[u32; 2]> = r.points.iter().map(|(pt, _)| *pt).collect();
            Some(
                correspondences(a, b, &query_px, 1.5)
                    .iter()
                    .zip(&found)
                    .filter_map(|(truth, f)| truth.map(|g| dist(g, *f)))
                    .collect(),
            )
        }
        _ => None,
    };
    let frame = FrameTrack { video: t.video.to_string(), index: t.index, cycle_px, truth_px };
    Ok((side_by_side(&r.image, &img), frame))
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
    seq.and_then(|c| c.of_frame(i))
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

/// Writes each target's side-by-side image, the montage and video, `tracking.csv` and
/// `track.json`; returns the files.
fn write_outputs(
    p: &TrackParams,
    ctx: &NodeContext,
    targets: &[Target<'_>],
    results: &[(RgbImage, FrameTrack)],
    eval: &TrackEval,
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
    let path = dir.join("tracking.csv");
    write_atomic(&path, tracking_csv(eval).as_bytes()).map_err(|e| OpError::io("write", &path, e))?;
    files.push(path);
    let summary = eval.summary();
    tracing::info!(
        cycle_median_px = summary.cycle_median_px,
        truth_median_px = summary.truth_median_px.unwrap_or(f64::NAN),
        points = summary.points,
        frames = summary.frames,
        "tracking error"
    );
    let json = serde_json::json!({ "tags": eval.tags, "summary": summary, "frames": eval.frames });
    let text = serde_json::to_string_pretty(&json).map_err(|e| OpError::failed(e.to_string()))?;
    let path = dir.join("track.json");
    write_atomic(&path, text.as_bytes()).map_err(|e| OpError::io("write", &path, e))?;
    files.push(path);
    Ok(files)
}

/// One row per target frame: its median cycle error and, with coordinate maps, how many
/// points are visible and their mean and median error (empty where none is).
fn tracking_csv(eval: &TrackEval) -> String {
    let stats = |v: &[f32]| -> (String, String) {
        if v.is_empty() {
            return (String::new(), String::new());
        }
        let mut s = v.to_vec();
        s.sort_by(f32::total_cmp);
        (format!("{:.3}", s.iter().sum::<f32>() / s.len() as f32), format!("{:.3}", s[s.len() / 2]))
    };
    let mut csv = String::from("video,frame,points,median_cycle_px,visible,mean_error_px,median_error_px\n");
    for f in &eval.frames {
        let (_, cycle) = stats(&f.cycle_px);
        let (visible, (mean, median)) = match &f.truth_px {
            Some(v) => (v.len().to_string(), stats(v)),
            None => (String::new(), (String::new(), String::new())),
        };
        let _ = writeln!(csv, "{},{},{},{cycle},{visible},{mean},{median}", f.video, f.index, eval.points);
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_descriptor() {
        let m = DescriptorMap::f32(3, 2, 2, vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.5, 0.5, 0.2, 0.9]);
        let data = m.values.to_f32();
        assert_eq!(nearest(&[1.0, 1.0], &data, &m), [0, 1]);
        assert_eq!(nearest(&[0.2, 0.8], &data, &m), [2, 1]);
    }

    #[test]
    fn cycle_errors_come_back_to_the_start_on_distinct_descriptors() {
        // Descriptors that encode position (distinct everywhere): every cycle returns exactly;
        // a target whose descriptors are all alike sends every mark to its first pixel and
        // every point back to the reference's nearest match of that pixel.
        let positional = |w: u32, h: u32| {
            let v: Vec<f32> = (0..h).flat_map(|y| (0..w).flat_map(move |x| [x as f32, y as f32])).collect();
            DescriptorMap::f32(w, h, 2, v)
        };
        let d_ref = positional(6, 4);
        let data_ref = d_ref.values.to_f32();
        let points = patch_points([2, 2], 3, 1, (6, 4));
        let image = RgbImage::new(6, 4);
        let r = Reference {
            image: image.clone(),
            desc: &d_ref,
            data: &data_ref,
            coords: None,
            queries: points.iter().map(|(pt, _)| d_ref.get(pt[0], pt[1]).into_owned()).collect(),
            points: &points,
            radius: 1,
        };
        let same = positional(6, 4);
        let t = Target { video: "a", index: 1, image: &image, desc: &same, coords: None };
        let (tile, frame) = track_into(&r, &t).unwrap();
        assert_eq!(tile.dimensions(), (16, 4));
        assert_eq!(frame.cycle_px, vec![0.0; 9]);
        assert_eq!(frame.truth_px, None);
        let flat = DescriptorMap::f32(6, 4, 2, vec![0.0; 48]);
        let t = Target { video: "b", index: 2, image: &image, desc: &flat, coords: None };
        let (_, frame) = track_into(&r, &t).unwrap();
        // Every mark lands on (0, 0), whose descriptor [0, 0] is the reference's pixel (0, 0).
        let expected: Vec<f32> = points.iter().map(|(p, _)| ((p[0] * p[0] + p[1] * p[1]) as f32).sqrt()).collect();
        assert_eq!(frame.cycle_px, expected);
        let csv = tracking_csv(&TrackEval { tags: BTreeMap::new(), points: 9, frames: vec![frame] });
        assert!(csv.starts_with("video,frame,points,median_cycle_px,visible"), "{csv}");
        assert!(csv.contains("\nb,2,9,3.162,,,\n"), "{csv}");
        let wrong = DescriptorMap::f32(6, 4, 3, vec![0.0; 72]);
        let t = Target { video: "b", index: 3, image: &image, desc: &wrong, coords: None };
        let err = track_into(&r, &t).unwrap_err().to_string();
        assert!(err.contains("frame 3 of video b"), "{err}");
    }
}
