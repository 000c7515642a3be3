//! `io.write_descriptors`: descriptor images as `.npy` (H×W×D float32) and as RGB PNGs
//! (the first three channels, or a PCA to three, normalised), like the paper's figures.

use std::path::PathBuf;

use descry_graph::rundir::write_atomic;
use descry_graph::{
    op_params, FileList, Inputs, NodeContext, OpError, Outputs, PortSpec, TypedOperator, TypedValue, Value,
};

use crate::types::{DescriptorMap, DescriptorSeq, FrameSeq};

op_params! {
    /// Params of `io.write_descriptors`.
    pub struct WriteDescriptorsParams {
        /// Output folder; the node's folder in the run directory when absent (relative to the graph file).
        dir: Option<PathBuf> = None,
        /// With `dir`: write into it even when it already holds files (otherwise refused).
        overwrite: bool = false,
        /// Colour images from a PCA of all descriptors to 3 components (otherwise the first three channels).
        pca: bool = true,
        /// Also write the raw descriptors as `.npy`.
        npy: bool = true,
        /// With `frames` wired: frames shown in figure.png (evenly spaced over the sequence).
        figure_frames: usize = 4,
    }
}

/// Writes descriptor images.
pub struct WriteDescriptors;

impl TypedOperator for WriteDescriptors {
    type Params = WriteDescriptorsParams;
    const NAME: &'static str = "io.write_descriptors";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Writes each descriptor image as `<index>.npy` (float32, H×W×D) and `<index>.png` (RGB: \
        a PCA of all images' descriptors to three components, or the first three channels, each normalised to 0–255 \
        over the whole sequence so colours are comparable between frames). With `frames` wired, also `figure.png`: \
        frames (top row) above their descriptor images (bottom row), like the paper's Fig. 2.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("descriptors", DescriptorSeq::TYPE, "the descriptor images"),
            PortSpec::optional("frames", FrameSeq::TYPE, "the frames described (adds figure.png)"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional("files", FileList::TYPE, "the written files")]
    }

    fn run(p: &WriteDescriptorsParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let seq = inputs.get::<DescriptorSeq>("descriptors")?;
        let dir = super::output_dir(&p.dir, p.overwrite, ctx)?;
        let basis = if p.pca { pca3(&seq.maps) } else { first3(seq.maps.first().map_or(3, |m| m.dim)) };
        // One pass converts each image to floats once (borrowed when stored as float32) for
        // both its projection and its `.npy`; the PNGs wait for the range over all images.
        let projected: Vec<(Vec<[f32; 3]>, Option<PathBuf>)> = ctx.map_items(&seq.maps, "projecting", |i, m| {
            let values = m.values.to_f32();
            let npy = if p.npy {
                let path = dir.join(format!("{:06}.npy", seq.indices[i]));
                let bytes = crate::dataset::npy::encode(&[m.height as usize, m.width as usize, m.dim], &values);
                write_atomic(&path, &bytes).map_err(|e| OpError::io("write", &path, e))?;
                Some(path)
            } else {
                None
            };
            Ok((project(&values, m.dim, &basis), npy))
        })?;
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for v in projected.iter().flat_map(|(v, _)| v) {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        let colour = |i: usize| {
            let m = &seq.maps[i];
            image::RgbImage::from_fn(m.width, m.height, |x, y| {
                let v = projected[i].0[(y * m.width + x) as usize];
                image::Rgb(std::array::from_fn(|k| {
                    let span = (hi[k] - lo[k]).max(1e-12);
                    (((v[k] - lo[k]) / span) * 255.0).round().clamp(0.0, 255.0) as u8
                }))
            })
        };
        let items: Vec<usize> = (0..seq.maps.len()).collect();
        let files = ctx.map_items(&items, "writing", |_, &i| {
            let mut written: Vec<PathBuf> = projected[i].1.iter().cloned().collect();
            let path = dir.join(format!("{:06}.png", seq.indices[i]));
            super::write_image(&path, &colour(i), image::ImageFormat::Png)?;
            written.push(path);
            Ok(written)
        })?;
        let mut files: Vec<PathBuf> = files.into_iter().flatten().collect();
        if let Some(frames) = inputs.optional::<FrameSeq>("frames")? {
            let shown = evenly_spaced(seq.maps.len(), p.figure_frames);
            let mut tiles = Vec::new();
            for &i in &shown {
                let frame = frames.frames.iter().find(|f| f.index == seq.indices[i]).ok_or_else(|| {
                    OpError::with_help(
                        format!("frame {} has a descriptor image but is not among the frames", seq.indices[i]),
                        "wire the frames the descriptors were computed from",
                    )
                })?;
                tiles.push((frame.image.as_ref().clone(), colour(i)));
            }
            let path = dir.join("figure.png");
            super::write_image(&path, &figure(&tiles), image::ImageFormat::Png)?;
            files.push(path);
        }
        Ok(Outputs::new().with("files", Value::new(FileList { paths: files })))
    }
}

/// Each descriptor (`dim` values) of `values` projected onto the three basis vectors.
fn project(values: &[f32], dim: usize, basis: &[Vec<f32>; 3]) -> Vec<[f32; 3]> {
    values.chunks(dim).map(|d| std::array::from_fn(|k| d.iter().zip(&basis[k]).map(|(a, b)| a * b).sum())).collect()
}

/// `k` positions spread evenly over 0..n (all of them when n ≤ k).
pub fn evenly_spaced(n: usize, k: usize) -> Vec<usize> {
    if n <= k || k == 0 {
        return (0..n).collect();
    }
    if k == 1 {
        return vec![0];
    }
    (0..k).map(|j| j * (n - 1) / (k - 1)).collect()
}

/// Frames over descriptor images, one column per pair, 4-pixel white gaps.
fn figure(tiles: &[(image::RgbImage, image::RgbImage)]) -> image::RgbImage {
    const GAP: u32 = 4;
    let w: u32 = tiles.iter().map(|(f, _)| f.width()).max().unwrap_or(0);
    let h: u32 = tiles.iter().map(|(f, d)| f.height().max(d.height())).max().unwrap_or(0);
    let n = tiles.len() as u32;
    let mut out = image::RgbImage::from_pixel((w + GAP) * n.max(1) - GAP, 2 * h + GAP, image::Rgb([255, 255, 255]));
    for (k, (f, d)) in tiles.iter().enumerate() {
        let x = k as u32 * (w + GAP);
        image::imageops::overlay(&mut out, f, x.into(), 0);
        image::imageops::overlay(&mut out, d, x.into(), (h + GAP).into());
    }
    out
}

/// The unit vectors of the first three channels (zero rows when D < 3).
fn first3(dim: usize) -> [Vec<f32>; 3] {
    std::array::from_fn(|k| (0..dim).map(|j| if j == k { 1.0 } else { 0.0 }).collect())
}

/// The top three principal directions of all descriptors (power iteration with deflation
/// on the D×D covariance of a subsample), deterministic.
fn pca3(maps: &[std::sync::Arc<DescriptorMap>]) -> [Vec<f32>; 3] {
    let dim = maps.first().map_or(3, |m| m.dim);
    if dim <= 3 {
        return first3(dim);
    }
    let total: usize = maps.iter().map(|m| m.values.len() / dim).sum();
    let stride = (total / 50_000).max(1);
    // Every `stride`-th pixel of all maps in turn (only those descriptors converted to floats).
    let mut picked = Vec::new();
    let (mut next, mut base) = (0usize, 0usize);
    for m in maps {
        let pixels = m.values.len() / dim;
        while next < base + pixels {
            let i = next - base;
            picked.extend_from_slice(&m.values.f32s(i * dim..(i + 1) * dim));
            next += stride;
        }
        base += pixels;
    }
    let mut mean = vec![0.0f64; dim];
    let mut n = 0.0f64;
    let samples = || picked.chunks_exact(dim);
    for d in samples() {
        for (a, v) in mean.iter_mut().zip(d) {
            *a += f64::from(*v);
        }
        n += 1.0;
    }
    mean.iter_mut().for_each(|a| *a /= n.max(1.0));
    let mut cov = vec![vec![0.0f64; dim]; dim];
    for d in samples() {
        for i in 0..dim {
            let di = f64::from(d[i]) - mean[i];
            for j in 0..dim {
                cov[i][j] += di * (f64::from(d[j]) - mean[j]);
            }
        }
    }
    let mut basis: Vec<Vec<f64>> = Vec::new();
    for k in 0..3 {
        let mut v: Vec<f64> = (0..dim).map(|i| if i == k { 1.0 } else { 0.1 }).collect();
        for _ in 0..100 {
            let mut w: Vec<f64> = (0..dim).map(|i| (0..dim).map(|j| cov[i][j] * v[j]).sum()).collect();
            for b in &basis {
                let dot: f64 = w.iter().zip(b).map(|(a, c)| a * c).sum();
                w.iter_mut().zip(b).for_each(|(a, c)| *a -= dot * c);
            }
            let norm = w.iter().map(|a| a * a).sum::<f64>().sqrt();
            if norm < 1e-20 {
                break;
            }
            v = w.into_iter().map(|a| a / norm).collect();
        }
        basis.push(v);
    }
    std::array::from_fn(|k| basis[k].iter().map(|&a| a as f32).collect())
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::types::{DescriptorValues, Precision};

    /// The same descriptors stored as float32, float16 and bytes, written to three folders.
    #[test]
    fn every_storage_writes_its_values_as_float32() {
        let (w, h, dim) = (5u32, 4u32, 6usize);
        let n = (w * h) as usize * dim;
        let bytes: Vec<u8> = (0..n).map(|i| (i * 37 % 251) as u8).collect();
        let scale = 1.0 / 512.0;
        let floats: Vec<f32> = bytes.iter().map(|&b| b as f32 * scale).collect();
        let storages = [
            DescriptorValues::F32(floats.clone()),
            DescriptorValues::from_f32(floats.clone(), Precision::F16),
            DescriptorValues::U8 { bytes, scale },
        ];
        let mut pngs = Vec::new();
        for values in storages {
            let expected = values.to_f32().into_owned();
            let map = Arc::new(DescriptorMap { width: w, height: h, dim, values });
            let seq = DescriptorSeq { indices: vec![3, 7], maps: vec![map.clone(), map] };
            let out = tempfile::tempdir().unwrap();
            let params = WriteDescriptorsParams { dir: Some(out.path().to_path_buf()), ..Default::default() };
            let value = crate::testing::run_op::<WriteDescriptors>(&params, vec![Some(Value::new(seq)), None]).unwrap();
            let files = value.get::<FileList>().unwrap();
            let names: Vec<String> =
                files.paths.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
            assert_eq!(names, ["000003.npy", "000003.png", "000007.npy", "000007.png"]);
            let npy = crate::dataset::npy::read(&out.path().join("000007.npy")).unwrap();
            assert_eq!(npy.shape, [h as usize, w as usize, dim]);
            assert_eq!(npy.data, expected);
            pngs.push(std::fs::read(out.path().join("000003.png")).unwrap());
        }
        // The bytes are exact in float16 too (multiples of 1/512 below 1/2), so all three
        // storages colour the same.
        assert_eq!(pngs[0], pngs[1]);
        assert_eq!(pngs[0], pngs[2]);
    }
}
