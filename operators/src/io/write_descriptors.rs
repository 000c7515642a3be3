//! `io.write_descriptors`: descriptor images as `.npy` (H×W×D float32) and as RGB PNGs
//! (the first three channels, or a PCA to three, normalised), like the paper's figures;
//! with masks, the PCA and the colour range come from the object's pixels alone.

use std::path::PathBuf;

use descry_graph::rundir::write_atomic;
use descry_graph::{
    op_params, FileList, Inputs, NodeContext, OpError, Outputs, PortSpec, TypedOperator, TypedValue, Value,
};

use image::GrayImage;

use crate::types::{CoordSeq, DescriptorMap, DescriptorSeq, FrameSeq, MaskSeq};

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
        /// With `frames` wired: also each frame beside its descriptor image, as
        /// `beside/<index>.png` and the video `descriptors.mp4`.
        beside: bool = true,
        /// Frame rate of `descriptors.mp4`.
        fps: f64 = 5.0,
    }
}

/// Writes descriptor images.
pub struct WriteDescriptors;

impl TypedOperator for WriteDescriptors {
    type Params = WriteDescriptorsParams;
    const NAME: &'static str = "io.write_descriptors";
    const VERSION: u32 = 3;
    const DOC: &'static str = "Writes each descriptor image as `<index>.npy` (float32, H×W×D) and `<index>.png` (RGB: \
        a PCA of all images' descriptors to three components, or the first three channels, each normalised to 0–255 \
        over the whole sequence so colours are comparable between frames). With `masks` wired, the PCA is fitted on \
        the object's pixels and the colours span the object's range, so the colours tell the object's parts apart; \
        background pixels are drawn dimmed. With `frames` wired, also `figure.png`: frames (top row) above their \
        descriptor images (bottom row), like the paper's Fig. 2, and (`beside`) every frame beside its descriptor \
        image as `beside/<index>.png` and `descriptors.mp4`. With `coords` wired, also each described frame's \
        object-coordinate map as `coords/<index>.npy` (float32, H×W×3, NaN off the object), from which `descry view` \
        draws ground-truth matches.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new("descriptors", DescriptorSeq::TYPE, "the descriptor images"),
            PortSpec::optional("frames", FrameSeq::TYPE, "the frames described (adds figure.png)"),
            PortSpec::optional(
                "masks",
                MaskSeq::TYPE,
                "object masks of the frames (PCA and colours fitted on the object)",
            ),
            PortSpec::optional(
                "coords",
                CoordSeq::TYPE,
                "object-coordinate maps of the frames (written beside, for the viewer's ground truth)",
            ),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional("files", FileList::TYPE, "the written files")]
    }

    fn check(p: &WriteDescriptorsParams) -> Vec<descry_graph::ParamIssue> {
        let mut issues = Vec::new();
        if !(p.fps > 0.0 && p.fps.is_finite()) {
            issues.push(descry_graph::ParamIssue::at("fps", "`fps` must be positive"));
        }
        issues
    }

    fn run(p: &WriteDescriptorsParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let seq = inputs.get::<DescriptorSeq>("descriptors")?;
        let dir = super::output_dir(&p.dir, p.overwrite, ctx)?;
        let masks = object_masks(seq, inputs.optional::<MaskSeq>("masks")?)?;
        let basis = if p.pca { pca3(&seq.maps, &masks) } else { first3(seq.maps.first().map_or(3, |m| m.dim)) };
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
        let (lo, hi) = colour_range(&projected, &masks, seq);
        let colour = |i: usize| {
            let m = &seq.maps[i];
            image::RgbImage::from_fn(m.width, m.height, |x, y| {
                let v = projected[i].0[(y * m.width + x) as usize];
                // Background pixels at a third of their colour when masks were given.
                let dim = if on_object(masks[i], m.width, (y * m.width + x) as usize) { 1.0 } else { 1.0 / 3.0 };
                image::Rgb(std::array::from_fn(|k| {
                    let span = (hi[k] - lo[k]).max(1e-12);
                    (((v[k] - lo[k]) / span).clamp(0.0, 1.0) * 255.0 * dim).round() as u8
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
            files.extend(frame_outputs(p, frames, seq, &colour, &dir, ctx)?);
        }
        if let Some(coords) = inputs.optional::<CoordSeq>("coords")? {
            files.extend(write_coords(coords, seq, &dir)?);
        }
        Ok(Outputs::new().with("files", Value::new(FileList { paths: files })))
    }
}

/// `coords/<index>.npy` for each described frame: its coordinate map (an error naming a
/// frame without one, or one of another size).
fn write_coords(coords: &CoordSeq, seq: &DescriptorSeq, dir: &std::path::Path) -> Result<Vec<PathBuf>, OpError> {
    let sub = dir.join("coords");
    std::fs::create_dir_all(&sub).map_err(|e| OpError::io("create", &sub, e))?;
    let mut files = Vec::with_capacity(seq.maps.len());
    for (m, &index) in seq.maps.iter().zip(&seq.indices) {
        let c = coords.of_frame(index).ok_or_else(|| {
            OpError::with_help(
                format!("frame {index} has a descriptor image but no coordinate map"),
                "wire the coordinate maps of the frames described",
            )
        })?;
        if (c.width, c.height) != (m.width, m.height) {
            return Err(OpError::failed(format!(
                "frame {index}: the coordinate map is {}×{}, its descriptor image {}×{}",
                c.width, c.height, m.width, m.height
            )));
        }
        let path = sub.join(format!("{index:06}.npy"));
        let bytes = crate::dataset::npy::encode(&[c.height as usize, c.width as usize, 3], &c.data);
        write_atomic(&path, &bytes).map_err(|e| OpError::io("write", &path, e))?;
        files.push(path);
    }
    Ok(files)
}

/// With the frames: figure.png and (`beside`) each frame beside its descriptor image as a
/// PNG and as `descriptors.mp4`. `colour(i)` draws descriptor image `i`.
fn frame_outputs(
    p: &WriteDescriptorsParams,
    frames: &FrameSeq,
    seq: &DescriptorSeq,
    colour: &(dyn Fn(usize) -> image::RgbImage + Sync),
    dir: &std::path::Path,
    ctx: &NodeContext,
) -> Result<Vec<PathBuf>, OpError> {
    let frame_of = |i: usize| {
        frames.frames.iter().find(|f| f.index == seq.indices[i]).ok_or_else(|| {
            OpError::with_help(
                format!("frame {} has a descriptor image but is not among the frames", seq.indices[i]),
                "wire the frames the descriptors were computed from",
            )
        })
    };
    let mut files = Vec::new();
    let mut tiles = Vec::new();
    for i in evenly_spaced(seq.maps.len(), p.figure_frames) {
        tiles.push((frame_of(i)?.image.as_ref().clone(), colour(i)));
    }
    let path = dir.join("figure.png");
    super::write_image(&path, &figure(&tiles), image::ImageFormat::Png)?;
    files.push(path);
    if !p.beside || seq.maps.is_empty() {
        return Ok(files);
    }
    let beside_dir = dir.join("beside");
    std::fs::create_dir_all(&beside_dir).map_err(|e| OpError::io("create", &beside_dir, e))?;
    let items: Vec<usize> = (0..seq.maps.len()).collect();
    let pairs = ctx.map_items(&items, "frames beside descriptors", |_, &i| {
        let img = crate::eval::track::side_by_side(&frame_of(i)?.image, &colour(i));
        let path = beside_dir.join(format!("{:06}.png", seq.indices[i]));
        super::write_image(&path, &img, image::ImageFormat::Png)?;
        Ok((img, path))
    })?;
    let path = dir.join("descriptors.mp4");
    let images: Vec<&image::RgbImage> = pairs.iter().map(|(img, _)| img).collect();
    super::encode_video(&path, &images, p.fps, "mp4v", 95.0, ctx)?;
    files.extend(pairs.into_iter().map(|(_, p)| p));
    files.push(path);
    Ok(files)
}

/// Per descriptor image, its object mask when masks are wired (`None` for every image when
/// they are not); a descriptor image whose frame has no mask, or a mask of another size, is
/// an error naming the frame.
fn object_masks<'a>(seq: &DescriptorSeq, masks: Option<&'a MaskSeq>) -> Result<Vec<Option<&'a GrayImage>>, OpError> {
    let Some(masks) = masks else { return Ok(vec![None; seq.maps.len()]) };
    seq.indices
        .iter()
        .zip(&seq.maps)
        .map(|(&index, m)| {
            let mask = masks.mask_of(index).ok_or_else(|| {
                OpError::with_help(
                    format!("frame {index} has a descriptor image but no mask"),
                    "wire the masks of the frames the descriptors were computed from",
                )
            })?;
            if mask.dimensions() != (m.width, m.height) {
                return Err(OpError::failed(format!(
                    "the mask of frame {index} is {}×{}, its descriptor image {}×{}",
                    mask.width(),
                    mask.height(),
                    m.width,
                    m.height
                )));
            }
            Ok(Some(mask))
        })
        .collect()
}

/// Whether pixel `i` (row-major, rows of `width`) lies on the object: always without a mask.
fn on_object(mask: Option<&GrayImage>, width: u32, i: usize) -> bool {
    mask.is_none_or(|m| m.get_pixel(i as u32 % width, i as u32 / width).0[0] > 127)
}

/// The range of each projected component over every image's object pixels (all pixels
/// without masks, or when no image has an object pixel).
fn colour_range(
    projected: &[(Vec<[f32; 3]>, Option<PathBuf>)],
    masks: &[Option<&GrayImage>],
    seq: &DescriptorSeq,
) -> ([f32; 3], [f32; 3]) {
    let range = |object_only: bool| {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for (i, (values, _)) in projected.iter().enumerate() {
            for (j, v) in values.iter().enumerate() {
                if object_only && !on_object(masks[i], seq.maps[i].width, j) {
                    continue;
                }
                for k in 0..3 {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
        }
        (lo, hi)
    };
    let (lo, hi) = range(true);
    if lo[0].is_finite() {
        (lo, hi)
    } else {
        range(false)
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

/// The descriptors of every `stride`-th chosen pixel of all maps in turn (only those
/// converted to floats), about 50 000 of them: the object's pixels when `object_only`.
fn sample_pixels(
    maps: &[std::sync::Arc<DescriptorMap>],
    masks: &[Option<&GrayImage>],
    dim: usize,
    object_only: bool,
) -> Vec<f32> {
    let chosen = |k: usize, i: usize| !object_only || on_object(masks[k], maps[k].width, i);
    let total: usize =
        maps.iter().enumerate().map(|(k, m)| (0..m.values.len() / dim).filter(|&i| chosen(k, i)).count()).sum();
    let stride = (total / 50_000).max(1);
    let mut picked = Vec::new();
    let mut seen = 0usize;
    for (k, m) in maps.iter().enumerate() {
        for i in (0..m.values.len() / dim).filter(|&i| chosen(k, i)) {
            if seen.is_multiple_of(stride) {
                picked.extend_from_slice(&m.values.f32s(i * dim..(i + 1) * dim));
            }
            seen += 1;
        }
    }
    picked
}

/// The unit vectors of the first three channels (zero rows when D < 3).
fn first3(dim: usize) -> [Vec<f32>; 3] {
    std::array::from_fn(|k| (0..dim).map(|j| if j == k { 1.0 } else { 0.0 }).collect())
}

/// The top three principal directions of the descriptors on the object (of all of them
/// without masks, or when no image has an object pixel): power iteration with deflation on
/// the D×D covariance of a subsample, deterministic.
fn pca3(maps: &[std::sync::Arc<DescriptorMap>], masks: &[Option<&GrayImage>]) -> [Vec<f32>; 3] {
    let dim = maps.first().map_or(3, |m| m.dim);
    if dim <= 3 {
        return first3(dim);
    }
    let mut picked = sample_pixels(maps, masks, dim, true);
    if picked.is_empty() {
        picked = sample_pixels(maps, masks, dim, false);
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
            let value =
                crate::testing::run_op::<WriteDescriptors>(&params, vec![Some(Value::new(seq)), None, None]).unwrap();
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

    #[test]
    fn masks_fit_the_colours_to_the_object() {
        // Left half object: descriptors vary along channel 3 only. Right half background:
        // a much larger spread along channel 0. Fitted on everything, the first component is
        // the background's; fitted on the object, the object spans the whole colour range.
        let (w, h, dim) = (8u32, 4u32, 4usize);
        let mut values = Vec::new();
        for _y in 0..h {
            for x in 0..w {
                let d = if x < 4 { [0.1, 0.0, 0.0, x as f32 * 0.1] } else { [(x as f32 - 5.5) * 3.0, 0.0, 0.0, 0.0] };
                values.extend_from_slice(&d);
            }
        }
        let map = Arc::new(DescriptorMap::f32(w, h, dim, values));
        let seq = DescriptorSeq { indices: vec![2], maps: vec![map] };
        let mask = GrayImage::from_fn(w, h, |x, _| image::Luma([if x < 4 { 255 } else { 0 }]));
        let masks = MaskSeq { indices: vec![2], masks: vec![Arc::new(mask)] };
        let red_spread = |masked: bool| {
            let out = tempfile::tempdir().unwrap();
            let params =
                WriteDescriptorsParams { dir: Some(out.path().to_path_buf()), npy: false, ..Default::default() };
            let m = masked.then(|| Value::new(masks.clone()));
            crate::testing::run_op::<WriteDescriptors>(&params, vec![Some(Value::new(seq.clone())), None, m]).unwrap();
            let png = image::open(out.path().join("000002.png")).unwrap().to_rgb8();
            let object: Vec<u8> = (0..4).map(|x| png.get_pixel(x, 1).0[0]).collect();
            let background = (4..8).map(|x| png.get_pixel(x, 1).0.into_iter().max().unwrap()).max().unwrap();
            (object.iter().max().unwrap() - object.iter().min().unwrap(), background)
        };
        let (spread, _) = red_spread(false);
        assert!(spread < 40, "fitted on the background too, the object is one colour: {spread}");
        let (spread, background) = red_spread(true);
        assert_eq!(spread, 255, "fitted on the object, it spans the range");
        assert!(background <= 85, "background dimmed: {background}");
        // A descriptor image without a mask is refused, naming the frame.
        let other = MaskSeq { indices: vec![3], masks: masks.masks.clone() };
        let out = tempfile::tempdir().unwrap();
        let params = WriteDescriptorsParams { dir: Some(out.path().to_path_buf()), ..Default::default() };
        let err = crate::testing::run_op::<WriteDescriptors>(
            &params,
            vec![Some(Value::new(seq.clone())), None, Some(Value::new(other))],
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("frame 2 has a descriptor image but no mask"), "{err}");
    }
}
