//! The OpenCV SIFT calls shared by the baselines: descriptors at given keypoints, and
//! detection with descriptors.

use descry_graph::OpError;
use image::GrayImage;
use opencv::core::{KeyPoint, Mat, Vector};
use opencv::features2d::SIFT;
use opencv::prelude::*;

use crate::cv::{cv_error, gray_mat};
use crate::types::{DescriptorValues, Keypoint};

/// OpenCV's SIFT descriptors are unit vectors scaled by this (then saturated to 0…255).
pub const SIFT_SCALE: f32 = 512.0;

/// SIFT detector settings (OpenCV's `SIFT::create` arguments).
#[derive(Clone, Copy, Debug)]
pub struct SiftSettings {
    /// Keep at most this many keypoints (0 = all).
    pub features: i32,
    /// Layers per octave.
    pub octave_layers: i32,
    /// Contrast threshold.
    pub contrast_threshold: f64,
    /// Edge threshold.
    pub edge_threshold: f64,
    /// Blur of the base image.
    pub sigma: f64,
}

impl Default for SiftSettings {
    fn default() -> Self {
        SiftSettings { features: 0, octave_layers: 3, contrast_threshold: 0.04, edge_threshold: 10.0, sigma: 1.6 }
    }
}

fn create(s: &SiftSettings) -> Result<opencv::core::Ptr<SIFT>, OpError> {
    SIFT::create(s.features, s.octave_layers, s.contrast_threshold, s.edge_threshold, s.sigma)
        .map_err(|e| cv_error("create a SIFT extractor", e))
}

/// OpenCV's descriptor rows as it wrote them (unit vectors × [`SIFT_SCALE`]).
fn raw_rows(desc: &Mat, n: usize) -> Result<&[f32], OpError> {
    if n == 0 {
        return Ok(&[]);
    }
    let data: &[f32] = desc.data_typed().map_err(|e| cv_error("read SIFT descriptors", e))?;
    if data.len() != n * 128 {
        return Err(OpError::failed(format!(
            "OpenCV returned {} SIFT values for {n} keypoints (expected {})",
            data.len(),
            n * 128
        )));
    }
    Ok(data)
}

/// The smallest keypoint diameter [`describe_at`] accepts: OpenCV 4.6's SIFT corrupts
/// memory for keypoints below about 0.9 px (a double free, measured).
pub const MIN_SIZE: f32 = 1.0;

/// SIFT descriptors (128 values each, unit length) of `gray` at pixel centres `points`,
/// all with keypoint diameter `size` and orientation `angle` (degrees), computed on
/// Gaussian-pyramid octave `octave` (0 = the full-resolution image; octave o samples an image
/// 2^o times smaller, where OpenCV rounds each point to that image's pixel grid). OpenCV
/// keeps every given keypoint, so row k belongs to `points[k]`. Stored as OpenCV's bytes (exact, a
/// quarter of the memory of floats) when its values are whole numbers 0…255, as they are in
/// OpenCV 4.6; as floats otherwise.
pub fn describe_at(
    gray: &GrayImage,
    points: &[[f32; 2]],
    size: f32,
    angle: f32,
    octave: u8,
) -> Result<DescriptorValues, OpError> {
    if !(size >= MIN_SIZE && size.is_finite()) {
        return Err(OpError::failed(format!("SIFT keypoint size {size} is below {MIN_SIZE} px")));
    }
    let mut kps: Vector<KeyPoint> = points
        .iter()
        .map(|p| KeyPoint::new_coords(p[0], p[1], size, angle, 0.0, i32::from(octave), -1))
        .collect::<Result<_, _>>()
        .map_err(|e| cv_error("make keypoints", e))?;
    let n = kps.len();
    let mut desc = Mat::default();
    let img = gray_mat(gray)?;
    create(&SiftSettings::default())?
        .compute(&img, &mut kps, &mut desc)
        .map_err(|e| cv_error("compute SIFT descriptors", e))?;
    if kps.len() != n {
        return Err(OpError::failed(format!("OpenCV dropped {} of {n} SIFT keypoints", n - kps.len())));
    }
    let raw = raw_rows(&desc, n)?;
    let whole = raw.iter().all(|&v| v == v.round() && (0.0..=255.0).contains(&v));
    Ok(if whole {
        DescriptorValues::U8 { bytes: raw.iter().map(|&v| v as u8).collect(), scale: 1.0 / SIFT_SCALE }
    } else {
        DescriptorValues::F32(raw.iter().map(|v| v / SIFT_SCALE).collect())
    })
}

/// SIFT keypoints of `gray` (inside `mask` where given: non-zero = searched) with their
/// descriptors (unit length).
pub fn detect(gray: &GrayImage, mask: Option<&GrayImage>, s: &SiftSettings) -> Result<Vec<Keypoint>, OpError> {
    let img = gray_mat(gray)?;
    let mut kps: Vector<KeyPoint> = Vector::new();
    let mut desc = Mat::default();
    let mut sift = create(s)?;
    match mask {
        Some(m) => {
            let m = gray_mat(m)?;
            sift.detect_and_compute(&img, &m, &mut kps, &mut desc, false)
        }
        None => sift.detect_and_compute(&img, &opencv::core::no_array(), &mut kps, &mut desc, false),
    }
    .map_err(|e| cv_error("detect SIFT keypoints", e))?;
    let values: Vec<f32> = raw_rows(&desc, kps.len())?.iter().map(|v| v / SIFT_SCALE).collect();
    Ok(kps
        .iter()
        .zip(values.chunks_exact(128))
        .map(|(k, d)| Keypoint {
            x: k.pt().x,
            y: k.pt().y,
            size: k.size(),
            angle: k.angle(),
            response: k.response(),
            descriptor: d.to_vec(),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn textured(w: u32, h: u32, shift: u32) -> GrayImage {
        GrayImage::from_fn(w, h, |x, y| {
            let (x, y) = (x + shift, y);
            let v = ((x * 37) ^ (y * 91)).wrapping_mul(2654435761u32.wrapping_add(x / 7 + y / 5)) >> 24;
            image::Luma([((v + (x / 9 + y / 11) * 40) & 255) as u8])
        })
    }

    #[test]
    fn dense_descriptors_are_unit_vectors_one_per_point() {
        let g = textured(64, 48, 0);
        let pts: Vec<[f32; 2]> = (0..48).flat_map(|y| (0..64).map(move |x| [x as f32, y as f32])).collect();
        let values = describe_at(&g, &pts, 6.0, 0.0, 0).unwrap();
        assert!(matches!(values, DescriptorValues::U8 { .. }), "OpenCV 4.6's values are whole bytes");
        let d = values.to_f32();
        assert_eq!(d.len(), pts.len() * 128);
        for row in d.chunks_exact(128).step_by(97) {
            let n: f32 = row.iter().map(|v| v * v).sum::<f32>().sqrt();
            assert!((n - 1.0).abs() < 0.05, "norm {n}");
        }
    }

    #[test]
    fn a_shifted_image_has_matching_descriptors_at_shifted_points() {
        let (a, b) = (textured(80, 60, 0), textured(80, 60, 5));
        let pa = [[40.0, 30.0]];
        let pb: Vec<[f32; 2]> = (20..60).map(|x| [x as f32, 30.0]).collect();
        let da = describe_at(&a, &pa, 8.0, 0.0, 0).unwrap().to_f32().into_owned();
        let db = describe_at(&b, &pb, 8.0, 0.0, 0).unwrap().to_f32().into_owned();
        let dist = |r: &[f32]| r.iter().zip(&da).map(|(x, y)| (x - y).powi(2)).sum::<f32>();
        let best = db.chunks_exact(128).enumerate().min_by(|x, y| dist(x.1).total_cmp(&dist(y.1))).unwrap().0;
        assert_eq!(pb[best][0], 35.0, "A's x = 40 is B's x = 35");
    }

    #[test]
    fn detection_respects_the_mask() {
        let g = textured(96, 96, 0);
        let all = detect(&g, None, &SiftSettings::default()).unwrap();
        assert!(all.len() > 10, "{} keypoints", all.len());
        let mask = GrayImage::from_fn(96, 96, |x, _| image::Luma([if x < 48 { 255 } else { 0 }]));
        let left = detect(&g, Some(&mask), &SiftSettings::default()).unwrap();
        assert!(!left.is_empty() && left.len() < all.len());
        assert!(left.iter().all(|k| k.x < 49.0), "every keypoint inside the mask");
        assert!(left.iter().all(|k| k.descriptor.len() == 128));
    }
}
