//! Segmentation of the dominant object: one family with the same ports (`frames`,
//! optional `truth` → `masks`), swappable by editing `op:`. When `truth` is wired, every
//! segmenter reports its mean IoU against it (log and `iou.json` in its folder). Shared
//! here: the ports, IoU, and the clean-up (morphology, largest component, hole filling).

pub mod deeplab;
pub mod motion;
pub mod onnx;
pub mod truth;

use std::sync::Arc;

use descry_graph::{NodeContext, OpError, Outputs, PortSpec, TypedValue, Value};
use image::GrayImage;
use opencv::core::{Mat, Point, Scalar, Size, BORDER_CONSTANT, CV_32S};
use opencv::prelude::*;

use crate::cv::cv_error;
use crate::types::{FrameSeq, MaskSeq};

/// The input ports of every segmenter.
pub fn inputs() -> Vec<PortSpec> {
    vec![
        PortSpec::new("frames", FrameSeq::TYPE, "the frames to segment"),
        PortSpec::optional(
            "truth",
            MaskSeq::TYPE,
            "ground-truth masks: the result of segment.truth, an IoU reference for the others",
        ),
    ]
}

/// The output ports of every segmenter.
pub fn outputs() -> Vec<PortSpec> {
    vec![PortSpec::new("masks", MaskSeq::TYPE, "one mask per frame, 255 on the dominant object")]
}

/// Intersection over union of two masks (1 when both are empty).
pub fn iou(a: &GrayImage, b: &GrayImage) -> f64 {
    let (mut inter, mut union) = (0u64, 0u64);
    for (p, q) in a.pixels().zip(b.pixels()) {
        let (x, y) = (p.0[0] > 127, q.0[0] > 127);
        inter += u64::from(x && y);
        union += u64::from(x || y);
    }
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

/// Refuses masks with no object pixel in any frame, and warns of the frames without one
/// (sampling draws matches and non-matches only on the object), naming them.
fn check_found(masks: &[GrayImage], frames: &FrameSeq) -> Result<(), OpError> {
    let empty: Vec<usize> = masks
        .iter()
        .zip(&frames.frames)
        .filter(|(m, _)| m.as_raw().iter().all(|&v| v == 0))
        .map(|(_, f)| f.index)
        .collect();
    if empty.is_empty() {
        return Ok(());
    }
    if empty.len() == masks.len() {
        return Err(OpError::with_help(
            format!("the segmenter found no object in any of the {} frames", masks.len()),
            "check the frames and the segmenter's params (model, input size, threshold), or try another segmenter",
        ));
    }
    tracing::warn!(
        "no object found in frame(s) {} ({} of {}): nothing is sampled there",
        crate::listing::listed(&empty, 10),
        empty.len(),
        masks.len()
    );
    Ok(())
}

/// Packs masks as the `masks` output (refusing masks that are empty in every frame); with
/// `truth`, logs and records the mean IoU.
pub fn finish(
    masks: Vec<GrayImage>,
    frames: &FrameSeq,
    truth: Option<&MaskSeq>,
    ctx: &NodeContext,
) -> Result<Outputs, OpError> {
    check_found(&masks, frames)?;
    if let Some(t) = truth {
        // Each frame's truth by frame index (the truth may cover more frames, e.g. a whole
        // video whose train half is segmented).
        let paired: Option<Vec<(&GrayImage, &GrayImage)>> = masks
            .iter()
            .zip(&frames.frames)
            .map(|(m, f)| t.indices.iter().position(|&i| i == f.index).map(|k| (m, t.masks[k].as_ref())))
            .collect();
        match paired {
            Some(pairs) if pairs.iter().all(|(m, t)| m.dimensions() == t.dimensions()) => {
                let ious: Vec<f64> = pairs.iter().map(|(m, t)| iou(m, t)).collect();
                let mean = ious.iter().sum::<f64>() / ious.len().max(1) as f64;
                tracing::info!(mean_iou = format_args!("{mean:.4}"), "segmentation vs truth");
                let json = serde_json::json!({"mean_iou": mean, "per_frame": ious});
                let path = ctx.artifact_dir()?.join("iou.json");
                descry_graph::rundir::write_atomic(&path, json.to_string().as_bytes())
                    .map_err(|e| OpError::io("write", &path, e))?;
            }
            _ => tracing::warn!(
                masks = masks.len(),
                truth = t.masks.len(),
                "the truth lacks some frames' masks, or has another size; no IoU"
            ),
        }
    }
    let indices = frames.frames.iter().map(|f| f.index).collect();
    Ok(Outputs::new().with("masks", Value::new(MaskSeq { indices, masks: masks.into_iter().map(Arc::new).collect() })))
}

/// Mask clean-up options.
#[derive(Clone, Copy, Debug)]
pub struct Cleanup {
    /// Radius of the opening (removes specks); 0 = none.
    pub open_radius: i32,
    /// Radius of the closing (bridges gaps); 0 = none.
    pub close_radius: i32,
    /// Keep only the largest connected component.
    pub largest_component: bool,
    /// Fill holes inside the object.
    pub fill_holes: bool,
}

impl Cleanup {
    /// No morphology: only the largest component and/or hole filling (for network masks).
    pub fn components(largest_component: bool, fill_holes: bool) -> Self {
        Cleanup { open_radius: 0, close_radius: 0, largest_component, fill_holes }
    }
}

/// Opening, closing, largest component and hole filling of a binary mask (OpenCV).
pub fn clean(mask: &GrayImage, c: &Cleanup) -> Result<GrayImage, OpError> {
    let (w, h) = mask.dimensions();
    let mut m = Mat::new_rows_cols_with_bytes::<u8>(h as i32, w as i32, mask.as_raw())
        .map_err(|e| cv_error("wrap a mask", e))?
        .clone_pointee();
    for (op, r) in [(opencv::imgproc::MORPH_OPEN, c.open_radius), (opencv::imgproc::MORPH_CLOSE, c.close_radius)] {
        if r > 0 {
            let k = opencv::imgproc::get_structuring_element(
                opencv::imgproc::MORPH_ELLIPSE,
                Size::new(2 * r + 1, 2 * r + 1),
                Point::new(-1, -1),
            )
            .map_err(|e| cv_error("make a structuring element", e))?;
            let mut out = Mat::default();
            opencv::imgproc::morphology_ex(
                &m,
                &mut out,
                op,
                &k,
                Point::new(-1, -1),
                1,
                BORDER_CONSTANT,
                Scalar::all(0.0),
            )
            .map_err(|e| cv_error("apply morphology", e))?;
            m = out;
        }
    }
    let mut bytes: Vec<u8> = m.data_bytes().map_err(|e| cv_error("read a mask", e))?.to_vec();
    if c.largest_component {
        let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
        let n =
            opencv::imgproc::connected_components_with_stats(&m, &mut labels, &mut stats, &mut centroids, 8, CV_32S)
                .map_err(|e| cv_error("label components", e))?;
        if n > 1 {
            let area = |l: i32| stats.at_2d::<i32>(l, opencv::imgproc::CC_STAT_AREA).copied().unwrap_or(0);
            let best = (1..n).max_by_key(|&l| (area(l), -l)).unwrap_or(1);
            let labels: &[i32] = labels.data_typed().map_err(|e| cv_error("read labels", e))?;
            for (b, &l) in bytes.iter_mut().zip(labels) {
                *b = if l == best { 255 } else { 0 };
            }
        }
    }
    if c.fill_holes {
        fill_holes(&mut bytes, w as usize, h as usize);
    }
    Ok(GrayImage::from_raw(w, h, bytes).expect("size is unchanged"))
}

/// Sets every background pixel not connected to the image border (4-connectivity).
fn fill_holes(mask: &mut [u8], w: usize, h: usize) {
    let mut outside = vec![false; w * h];
    let mut stack: Vec<usize> =
        (0..w).flat_map(|x| [x, (h - 1) * w + x]).chain((0..h).flat_map(|y| [y * w, y * w + w - 1])).collect();
    while let Some(i) = stack.pop() {
        if outside[i] || mask[i] > 127 {
            continue;
        }
        outside[i] = true;
        let (x, y) = (i % w, i / w);
        if x > 0 {
            stack.push(i - 1);
        }
        if x + 1 < w {
            stack.push(i + 1);
        }
        if y > 0 {
            stack.push(i - w);
        }
        if y + 1 < h {
            stack.push(i + w);
        }
    }
    for (m, o) in mask.iter_mut().zip(outside) {
        if !o {
            *m = 255;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masks_empty_in_every_frame_are_refused() {
        let frames = crate::testing::synthetic_frames(3, 4, 4, None);
        let empty = || GrayImage::new(4, 4);
        let one = GrayImage::from_fn(4, 4, |x, y| image::Luma([if x == 1 && y == 2 { 255 } else { 0 }]));
        let err = check_found(&[empty(), empty(), empty()], &frames).unwrap_err().to_string();
        assert!(err.contains("found no object in any of the 3 frames"), "{err}");
        assert!(
            check_found(&[empty(), one.clone(), empty()], &frames).is_ok(),
            "some frames with an object: a warning"
        );
        assert!(check_found(&[one.clone(), one.clone(), one], &frames).is_ok());
    }

    #[test]
    fn cleanup_keeps_the_largest_blob_without_holes() {
        let mut m = GrayImage::new(40, 30);
        for y in 5..25 {
            for x in 5..25 {
                if !(12..16).contains(&x) || !(12..16).contains(&y) {
                    m.put_pixel(x, y, image::Luma([255]));
                }
            }
        }
        m.put_pixel(35, 3, image::Luma([255]));
        let c = Cleanup { open_radius: 0, close_radius: 0, largest_component: true, fill_holes: true };
        let out = clean(&m, &c).unwrap();
        assert_eq!(out.get_pixel(35, 3).0[0], 0, "speck removed");
        assert_eq!(out.get_pixel(13, 13).0[0], 255, "hole filled");
        assert_eq!(out.pixels().filter(|p| p.0[0] == 255).count(), 400);
        assert!((iou(&out, &out) - 1.0).abs() < 1e-12);
    }
}
