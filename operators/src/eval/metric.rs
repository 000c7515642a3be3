//! The correspondence metrics of the paper and beyond, for one pair of descriptor images:
//! for a query pixel u_a of A with ground-truth match u_b* in B, the **false-positive
//! percentile** is the share of pixels u of B whose descriptor is closer to f_A(u_a) than
//! f_B(u_b*) is — over the whole image and over B's object mask. Ties (distances within
//! [`TIE_EPS`] of the match's) count half, so a constant descriptor scores 50 % (chance),
//! while descriptors without ties give exactly the paper's number. Also the best match
//! (nearest descriptor in all of B), its pixel error and whether it lies on the object.
//! With a mask, the image-wide percentile is also split by where the closer pixels lie: on
//! B's object, on the background within `near_px` pixels of it, or on the background beyond
//! ([`FpParts`]; the three add up to the image-wide number).
//!
//! Distances are squared Euclidean, computed as matrix products on the backend,
//! |q|² + |f|² − 2 q·f, in blocks of queries sized so that no block holds more than about
//! [`BLOCK_VALUES`] distances (never an H·W × H·W matrix).

use burn::prelude::*;
use image::GrayImage;

use super::distance::squared_distance_to;
use crate::types::DescriptorMap;

/// Two squared distances closer than this are a tie.
pub const TIE_EPS: f32 = 1e-5;

/// Distances per block of queries (about 32 MB of float32).
pub const BLOCK_VALUES: usize = 8 << 20;

/// The image-wide false-positive percentile split by where the closer pixels of B lie, each
/// in percent of B's pixels (the three add up to the image-wide percentile).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct FpParts<T = f32> {
    /// On B's object mask.
    pub object: T,
    /// On the background, within the evaluation's `near_px` of the object.
    pub near: T,
    /// On the background further away.
    pub far: T,
}

/// The result for one query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QueryResult {
    /// Query pixel in A.
    pub a: [u32; 2],
    /// Ground-truth match in B.
    pub truth: [u32; 2],
    /// False-positive percentile over the whole image of B, in percent (NaN for sparse
    /// matchers, which rank only keypoints).
    pub fp_image: f32,
    /// False-positive percentile over B's object mask, in percent (`None` without a mask).
    pub fp_object: Option<f32>,
    /// The nearest descriptor's pixel in B (first in row order among equals).
    pub best: [u32; 2],
    /// Distance in pixels between `best` and `truth`.
    pub error_px: f32,
    /// Whether `best` lies on B's object (`None` without a mask).
    pub best_on_object: Option<bool>,
    /// `fp_image` split by where the closer pixels lie (`None` without a mask).
    pub fp_parts: Option<FpParts>,
}

/// Why a pair cannot be evaluated.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MetricError {
    /// The two descriptor images differ in channels.
    #[error("descriptor images have {a} and {b} channels")]
    Channels {
        /// Channels of A.
        a: usize,
        /// Channels of B.
        b: usize,
    },
    /// A query or match lies outside its image.
    #[error("pixel ({x}, {y}) is outside the {w}×{h} descriptor image of {which}")]
    Outside {
        /// x.
        x: u32,
        /// y.
        y: u32,
        /// Image width.
        w: u32,
        /// Image height.
        h: u32,
        /// "A" or "B".
        which: &'static str,
    },
    /// The mask has another size than B.
    #[error("the object mask is {mw}×{mh}, the descriptor image of B {w}×{h}")]
    MaskSize {
        /// Mask width.
        mw: u32,
        /// Mask height.
        mh: u32,
        /// Image width.
        w: u32,
        /// Image height.
        h: u32,
    },
    /// The backend's output could not be read.
    #[error("cannot read the distances back: {0}")]
    Readback(String),
}

fn check_inside(p: [u32; 2], m: &DescriptorMap, which: &'static str) -> Result<(), MetricError> {
    if p[0] >= m.width || p[1] >= m.height {
        return Err(MetricError::Outside { x: p[0], y: p[1], w: m.width, h: m.height, which });
    }
    Ok(())
}

fn floats(t: Tensor<2>) -> Result<Vec<f32>, MetricError> {
    t.into_data().convert::<f32>().try_into_vec::<f32>().map_err(|e| MetricError::Readback(format!("{e:?}")))
}

/// Background pixels of a row-major mask (non-zero = object) within `near_px` of the
/// object, as 0/1; all zero when the mask has no object.
fn near_ring(object: &[f32], width: usize, height: usize, near_px: u32) -> Vec<f32> {
    let set: Vec<bool> = object.iter().map(|&v| v > 0.0).collect();
    let limit = f64::from(near_px).powi(2);
    match squared_distance_to(&set, width, height) {
        Some(d) => d.iter().zip(&set).map(|(&d2, &on)| f32::from(!on && d2 <= limit)).collect(),
        None => vec![0.0; object.len()],
    }
}

/// The pair's descriptor images share a channel count, B's mask has B's size, and every
/// query and its match lie inside their images.
fn check_pair(
    fa: &DescriptorMap,
    fb: &DescriptorMap,
    queries: &[([u32; 2], [u32; 2])],
    mask_b: Option<&GrayImage>,
) -> Result<(), MetricError> {
    if fa.dim != fb.dim {
        return Err(MetricError::Channels { a: fa.dim, b: fb.dim });
    }
    if let Some(m) = mask_b {
        if m.dimensions() != (fb.width, fb.height) {
            return Err(MetricError::MaskSize { mw: m.width(), mh: m.height(), w: fb.width, h: fb.height });
        }
    }
    for &(a, b) in queries {
        check_inside(a, fa, "A")?;
        check_inside(b, fb, "B")?;
    }
    Ok(())
}

/// Evaluates `queries` (pixel of A, ground-truth pixel of B) between descriptor images
/// `fa` and `fb`; `mask_b` (non-zero = object) adds the object-mask variants and splits the
/// image-wide percentile at `near_px` pixels from the object ([`FpParts`]).
pub fn evaluate_pair(
    fa: &DescriptorMap,
    fb: &DescriptorMap,
    queries: &[([u32; 2], [u32; 2])],
    mask_b: Option<&GrayImage>,
    near_px: u32,
    device: &Device,
) -> Result<Vec<QueryResult>, MetricError> {
    check_pair(fa, fb, queries, mask_b)?;
    if queries.is_empty() {
        return Ok(Vec::new());
    }
    let (w, d) = (fb.width as usize, fb.dim);
    let hw = w * fb.height as usize;
    let feats = Tensor::<2>::from_data(TensorData::new(fb.values.to_f32().into_owned(), [hw, d]), device);
    let norms = feats.clone().powf_scalar(2.0).sum_dim(1).reshape([1, hw]);
    let feats_t = feats.transpose();
    let mask_values: Option<Vec<f32>> = mask_b.map(|m| m.as_raw().iter().map(|&v| f32::from(v > 0)).collect());
    let mask = mask_values.as_ref().map(|v| Tensor::<2>::from_data(TensorData::new(v.clone(), [1, hw]), device));
    let near_values = mask_values.as_ref().map(|v| near_ring(v, w, fb.height as usize, near_px));
    let near = near_values.as_ref().map(|v| Tensor::<2>::from_data(TensorData::new(v.clone(), [1, hw]), device));
    let object_pixels = mask_values.as_ref().map(|v| v.iter().sum::<f32>());
    let block = (BLOCK_VALUES / hw).clamp(1, 1024);
    // Percent per pixel of B other than the match itself, for the split.
    let percent = 100.0 / (hw as f32 - 1.0).max(1.0);
    let mut out = Vec::with_capacity(queries.len());
    for chunk in queries.chunks(block) {
        let q = chunk.len();
        let mut values = Vec::with_capacity(q * d);
        for &(a, _) in chunk {
            values.extend_from_slice(&fa.get(a[0], a[1]));
        }
        let qs = Tensor::<2>::from_data(TensorData::new(values, [q, d]), device);
        let q_norms = qs.clone().powf_scalar(2.0).sum_dim(1);
        let dist =
            qs.matmul(feats_t.clone()).mul_scalar(-2.0) + q_norms.expand([q, hw]) + norms.clone().expand([q, hw]);
        let truth: Vec<i64> = chunk.iter().map(|&(_, b)| b[1] as i64 * w as i64 + b[0] as i64).collect();
        let truth_idx = Tensor::<1, Int>::from_ints(truth.as_slice(), device).reshape([q, 1]);
        let at_truth = dist.clone().gather(1, truth_idx).expand([q, hw]);
        let diff = dist.clone() - at_truth;
        let closer = diff.clone().lower_elem(-TIE_EPS).float();
        let ties = diff.abs().lower_equal_elem(TIE_EPS).float();
        // The match itself is always a tie with itself: it is not a false positive.
        let score = closer + ties.mul_scalar(0.5);
        let image_counts = floats(score.clone().sum_dim(1))?;
        let object_counts = match &mask {
            Some(m) => Some(floats((score.clone() * m.clone().expand([q, hw])).sum_dim(1))?),
            None => None,
        };
        let near_counts = match &near {
            Some(m) => Some(floats((score * m.clone().expand([q, hw])).sum_dim(1))?),
            None => None,
        };
        let best: Vec<i64> = dist
            .argmin(1)
            .into_data()
            .convert::<i64>()
            .try_into_vec::<i64>()
            .map_err(|e| MetricError::Readback(format!("{e:?}")))?;
        for (k, &(a, t)) in chunk.iter().enumerate() {
            let best_px = [(best[k] as usize % w) as u32, (best[k] as usize / w) as u32];
            let error_px =
                ((best_px[0] as f32 - t[0] as f32).powi(2) + (best_px[1] as f32 - t[1] as f32).powi(2)).sqrt();
            let on_mask = |p: [u32; 2]| mask_values.as_ref().map(|v| v[p[1] as usize * w + p[0] as usize] > 0.0);
            let fp_image = 100.0 * (image_counts[k] - 0.5) / (hw as f32 - 1.0).max(1.0);
            let fp_object = object_counts.as_ref().zip(object_pixels).map(|(c, n)| {
                // The match counts as a half tie only where it lies on the mask.
                let own = if on_mask(t) == Some(true) { 0.5 } else { 0.0 };
                let others = if own > 0.0 { n - 1.0 } else { n };
                100.0 * (c[k] - own) / others.max(1.0)
            });
            // The match's own half tie is taken from the part it lies in.
            let fp_parts =
                object_counts.as_ref().zip(near_counts.as_ref()).zip(near_values.as_ref()).map(|((oc, nc), ring)| {
                    let at = t[1] as usize * w + t[0] as usize;
                    let own = |here: bool| if here { 0.5 } else { 0.0 };
                    let (on_object, on_ring) = (on_mask(t) == Some(true), ring[at] > 0.0);
                    let object = percent * (oc[k] - own(on_object));
                    let near = percent * (nc[k] - own(on_ring));
                    let far = percent * (image_counts[k] - oc[k] - nc[k] - own(!on_object && !on_ring));
                    FpParts { object, near, far }
                });
            out.push(QueryResult {
                a,
                truth: t,
                fp_image,
                fp_object,
                best: best_px,
                error_px,
                best_on_object: on_mask(best_px),
                fp_parts,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::{DescriptorValues, Precision};

    const NEAR: u32 = 2;

    fn map(w: u32, h: u32, d: usize, f: impl Fn(u32, u32) -> Vec<f32>) -> DescriptorMap {
        let mut data = Vec::new();
        for y in 0..h {
            for x in 0..w {
                data.extend(f(x, y));
            }
        }
        DescriptorMap::f32(w, h, d, data)
    }

    fn all_queries(w: u32, h: u32) -> Vec<([u32; 2], [u32; 2])> {
        (0..h).flat_map(|y| (0..w).map(move |x| ([x, y], [x, y]))).collect()
    }

    #[test]
    fn identity_descriptors_give_zero_and_exact_matches() {
        // Unique descriptors per pixel (a coordinate embedding), identical in A and B.
        let f = map(20, 12, 3, |x, y| vec![x as f32 / 20.0, y as f32 / 12.0, 0.3]);
        let r = evaluate_pair(&f, &f, &all_queries(20, 12), None, NEAR, &Device::flex()).unwrap();
        assert!(r.iter().all(|q| q.fp_image == 0.0 && q.error_px == 0.0 && q.best == q.truth), "{:?}", r[5]);
    }

    #[test]
    fn constant_descriptors_score_chance_by_the_tie_rule() {
        let f = map(16, 8, 4, |_, _| vec![0.5; 4]);
        let mask = GrayImage::from_fn(16, 8, |x, _| image::Luma([if x < 8 { 255 } else { 0 }]));
        let r =
            evaluate_pair(&f, &f, &[([3, 3], [9, 4]), ([1, 1], [2, 2])], Some(&mask), NEAR, &Device::flex()).unwrap();
        for q in &r {
            assert!((q.fp_image - 50.0).abs() < 1e-3, "{q:?}");
            assert!((q.fp_object.unwrap() - 50.0).abs() < 1e-3, "{q:?}");
            assert_eq!(q.best, [0, 0], "first in row order among equals");
        }
        assert_eq!(r[0].best_on_object, Some(true));
    }

    #[test]
    fn every_storage_precision_is_scored_from_its_values() {
        let (w, h, d) = (12u32, 9u32, 4usize);
        let bytes: Vec<u8> = (0..w * h * d as u32).map(|i| (i.wrapping_mul(2654435761) >> 24) as u8).collect();
        let scale = 1.0 / 512.0;
        let as_bytes = DescriptorMap { width: w, height: h, dim: d, values: DescriptorValues::U8 { bytes, scale } };
        let floats = as_bytes.values.to_f32().into_owned();
        let as_f32 = DescriptorMap::f32(w, h, d, floats.clone());
        let as_f16 =
            DescriptorMap { width: w, height: h, dim: d, values: DescriptorValues::from_f32(floats, Precision::F16) };
        let q = all_queries(w, h);
        let dev = Device::flex();
        let r32 = evaluate_pair(&as_f32, &as_f32, &q, None, NEAR, &dev).unwrap();
        // Bytes × 2⁻⁹ are exact in float32 and in float16 (8 significant bits): the same scores.
        assert_eq!(evaluate_pair(&as_bytes, &as_bytes, &q, None, NEAR, &dev).unwrap(), r32);
        assert_eq!(evaluate_pair(&as_f16, &as_bytes, &q, None, NEAR, &dev).unwrap(), r32);
    }

    #[test]
    fn shuffled_descriptors_score_about_half() {
        // B's descriptors are A's, with pixels permuted at random: the truth's descriptor is
        // then an arbitrary one, about half of the image is closer.
        let (w, h) = (32u32, 24u32);
        let fa = map(w, h, 8, |x, y| {
            let mut r = crate::rng::Rng::new(u64::from(y * w + x) + 1);
            (0..8).map(|_| r.unit() - 0.5).collect()
        });
        let n = (w * h) as usize;
        let mut perm: Vec<usize> = (0..n).collect();
        let mut r = crate::rng::Rng::new(9);
        for i in (1..n).rev() {
            perm.swap(i, r.below(i + 1));
        }
        let a = fa.values.to_f32();
        let mut data = a.to_vec();
        for (i, &p) in perm.iter().enumerate() {
            data[i * 8..(i + 1) * 8].copy_from_slice(&a[p * 8..(p + 1) * 8]);
        }
        let fb = DescriptorMap::f32(w, h, 8, data);
        let r = evaluate_pair(&fa, &fb, &all_queries(w, h), None, NEAR, &Device::flex()).unwrap();
        let mean = r.iter().map(|q| q.fp_image as f64).sum::<f64>() / r.len() as f64;
        assert!((mean - 50.0).abs() < 3.0, "mean {mean}");
    }

    #[test]
    fn counts_closer_pixels_exactly_over_image_and_object() {
        // 1-D descriptors: pixel i of B has value i; the query (value 2.2) has truth pixel 5.
        // |v − 2.2| < 2.8 for v = 0..4: 5 closer pixels of 9 others.
        let fb = map(10, 1, 1, |x, _| vec![x as f32]);
        let fa = map(1, 1, 1, |_, _| vec![2.2]);
        let mask = GrayImage::from_fn(10, 1, |x, _| image::Luma([if (3..8).contains(&x) { 1 } else { 0 }]));
        let r = evaluate_pair(&fa, &fb, &[([0, 0], [5, 0])], Some(&mask), NEAR, &Device::flex()).unwrap();
        assert!((r[0].fp_image - 100.0 * 5.0 / 9.0).abs() < 1e-3, "{:?}", r[0]);
        // On the mask (3..8, truth 5 on it): closer are 3 and 4, of 4 others.
        assert!((r[0].fp_object.unwrap() - 50.0).abs() < 1e-3, "{:?}", r[0]);
        assert_eq!((r[0].best, r[0].error_px, r[0].best_on_object), ([2, 0], 3.0, Some(false)));
        // Split at NEAR = 2 px: object 3, 4; background within 2 px 1, 2; beyond 0.
        let parts = r[0].fp_parts.unwrap();
        let ninth = 100.0 / 9.0;
        for (got, want) in [(parts.object, 2.0 * ninth), (parts.near, 2.0 * ninth), (parts.far, ninth)] {
            assert!((got - want).abs() < 1e-3, "{parts:?}");
        }
        assert!((parts.object + parts.near + parts.far - r[0].fp_image).abs() < 1e-4);
    }

    #[test]
    fn blocks_do_not_change_results_and_bad_input_is_named() {
        let f = map(40, 30, 2, |x, y| vec![(x as f32 * 0.37).sin(), (y as f32 * 0.21).cos()]);
        let q: Vec<_> = (0..300u32).map(|i| ([i % 40, i / 40 % 30], [(i * 7) % 40, (i * 3) % 30])).collect();
        let whole = evaluate_pair(&f, &f, &q, None, NEAR, &Device::flex()).unwrap();
        let parts: Vec<_> =
            q.chunks(7).flat_map(|c| evaluate_pair(&f, &f, c, None, NEAR, &Device::flex()).unwrap()).collect();
        assert_eq!(whole, parts);
        let e = evaluate_pair(&f, &f, &[([40, 0], [0, 0])], None, NEAR, &Device::flex()).unwrap_err();
        assert_eq!(e.to_string(), "pixel (40, 0) is outside the 40×30 descriptor image of A");
    }
}
