//! What a run directory holds for the viewer: each io.write_descriptors node whose folder
//! has raw descriptors (`<index>.npy`), its frames (from the dataset folder the frames came
//! from, else the left half of `beside/<index>.png`), its colour images, and ground-truth
//! coordinate maps: the node's own `coords/<index>.npy` (written with `coords` wired), else
//! those of the dataset folder the frames came from. Also the
//! queries the page asks: descry's nearest neighbour, and the ground-truth match.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context};
use burn::prelude::Device;
use descry_operators::dataset::{Dataset, Layer};
use descry_operators::eval::metric::evaluate_pair;
use descry_operators::types::{CoordMap, DescriptorMap};

use super::super::report::run_record;

/// `truth.matches`' default tolerance, in pixel footprints.
const TOLERANCE: f32 = 1.5;

/// One described video of the run.
pub struct Video {
    /// The io.write_descriptors node.
    pub node: String,
    /// Its folder.
    dir: PathBuf,
    /// Frame indices with descriptors, ascending.
    pub indices: Vec<usize>,
    /// Size and channels.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Channels.
    pub dim: usize,
    /// The dataset folder the frames came from, if any.
    dataset: Option<Dataset>,
    /// Why there is no ground truth, or `None` when there is.
    pub no_truth: Option<String>,
}

/// The run's described videos, with loaded descriptor images kept for reuse.
pub struct Catalog {
    /// The run directory.
    pub run: PathBuf,
    /// The videos, in node order.
    pub videos: Vec<Video>,
    loaded: HashMap<(usize, usize), Arc<DescriptorMap>>,
}

/// A node's `in.<port>` source node id, from the run's resolved graph.
fn source_of<'a>(graph: &'a serde_json::Value, node: &str, port: &str) -> Option<&'a str> {
    let wire = graph["nodes"][node]["in"][port].as_str()?;
    wire.split('.').next()
}

fn npy_indices(dir: &Path) -> Vec<usize> {
    let mut v: Vec<usize> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| {
            let name = e.ok()?.file_name().into_string().ok()?;
            name.strip_suffix(".npy")?.parse().ok()
        })
        .collect();
    v.sort_unstable();
    v
}

/// The dataset folder the frames of writer `node` came from (through its `frames` wire), and
/// why there is no ground truth (`None` when its coordinate maps are there).
fn truth_source(
    graph: &serde_json::Value,
    nodes: &[&serde_json::Value],
    node: &str,
) -> (Option<Dataset>, Option<String>) {
    let source = source_of(graph, node, "frames");
    match source.and_then(|s| nodes.iter().find(|n| n["id"] == s)) {
        Some(n) if n["op"] == "source.dataset" => {
            let dir = PathBuf::from(n["params"]["dir"].as_str().unwrap_or_default());
            match Dataset::open(&dir) {
                Ok(ds) if ds.meta.has(Layer::Coords) => (Some(ds), None),
                Ok(ds) => (Some(ds), Some(format!("dataset `{}` has no coordinate maps", dir.display()))),
                Err(e) => (None, Some(format!("cannot open dataset `{}`: {e}", dir.display()))),
            }
        }
        Some(n) => (
            None,
            Some(format!(
                "the frames come from `{}` ({}), not a dataset folder",
                n["id"].as_str().unwrap_or("?"),
                n["op"].as_str().unwrap_or("?")
            )),
        ),
        None => (None, Some("the run's graph does not say where the frames came from".into())),
    }
}

impl Catalog {
    /// The catalog of run directory `run`, or an error saying why it has nothing to view.
    pub fn open(run: &Path) -> anyhow::Result<Catalog> {
        if !run.is_dir() {
            bail!("`{}` is not a folder; give a run directory written by `descry run`", run.display());
        }
        let record = run_record(run)?;
        let graph_path = run.join("graph.yaml");
        let graph: serde_json::Value = std::fs::read_to_string(&graph_path)
            .ok()
            .and_then(|t| serde_saphyr::from_str(&t).ok())
            .unwrap_or(serde_json::Value::Null);
        let nodes: Vec<&serde_json::Value> = record["nodes"].as_array().into_iter().flatten().collect();
        let writers: Vec<&str> =
            nodes.iter().filter(|n| n["op"] == "io.write_descriptors").filter_map(|n| n["id"].as_str()).collect();
        if writers.is_empty() {
            bail!(
                "run `{}` has no io.write_descriptors node, so no descriptors to view; add one (as graphs/train.yaml has)",
                run.display()
            );
        }
        let mut videos = Vec::new();
        for node in &writers {
            let dir = run.join("nodes").join(node);
            let indices = npy_indices(&dir);
            let Some(&first) = indices.first() else { continue };
            let npy = descry_operators::dataset::npy::read(&dir.join(format!("{first:06}.npy")))
                .map_err(anyhow::Error::msg)
                .with_context(|| format!("cannot read the descriptors of node `{node}`"))?;
            let [h, w, d] = npy.shape[..] else {
                bail!(
                    "`{}` is not an H×W×D descriptor image (shape {:?})",
                    dir.join(format!("{first:06}.npy")).display(),
                    npy.shape
                );
            };
            let (dataset, mut no_truth) = truth_source(&graph, &nodes, node);
            if dir.join("coords").join(format!("{first:06}.npy")).is_file() {
                no_truth = None;
            }
            videos.push(Video {
                node: node.to_string(),
                dir,
                indices,
                width: w as u32,
                height: h as u32,
                dim: d,
                dataset,
                no_truth,
            });
        }
        let unfinished: Vec<String> = nodes
            .iter()
            .filter(|n| n["op"] == "io.write_descriptors" && n["status"] != "succeeded")
            .map(|n| format!("`{}` ({})", n["id"].as_str().unwrap_or("?"), n["status"].as_str().unwrap_or("not run")))
            .collect();
        if videos.is_empty() && !unfinished.is_empty() {
            bail!(
                "run `{}` has no descriptors on disk: its io.write_descriptors nodes did not finish ({}); see its \
                 log.txt, then `descry run GRAPH --resume {}`",
                run.display(),
                unfinished.join(", "),
                run.display()
            );
        }
        if videos.is_empty() {
            bail!(
                "run `{}` has no descriptors on disk: its io.write_descriptors nodes ({}) wrote no .npy files; run the \
                 graph again with `--set {}.params.npy=true`",
                run.display(),
                writers.join(", "),
                writers[0]
            );
        }
        Ok(Catalog { run: run.to_path_buf(), videos, loaded: HashMap::new() })
    }

    /// Video `v` and the position of frame `index` in it, or an error naming what exists.
    pub fn frame(&self, v: usize, index: usize) -> anyhow::Result<(&Video, usize)> {
        let video =
            self.videos.get(v).with_context(|| format!("there is no video {v} (the run has {})", self.videos.len()))?;
        let k = video.indices.binary_search(&index).map_err(|_| {
            anyhow::anyhow!(
                "frame {index} is out of range: node `{}` has descriptors of frames {}–{} ({} frames)",
                video.node,
                video.indices[0],
                video.indices[video.indices.len() - 1],
                video.indices.len()
            )
        })?;
        Ok((video, k))
    }

    /// Descriptor image of frame `index` of video `v` (loaded once).
    pub fn descriptors(&mut self, v: usize, index: usize) -> anyhow::Result<Arc<DescriptorMap>> {
        let (video, _) = self.frame(v, index)?;
        if let Some(m) = self.loaded.get(&(v, index)) {
            return Ok(m.clone());
        }
        let path = video.dir.join(format!("{index:06}.npy"));
        let npy =
            descry_operators::dataset::npy::read(&path).map_err(|e| anyhow::anyhow!("`{}`: {e}", path.display()))?;
        if npy.shape != [video.height as usize, video.width as usize, video.dim] {
            bail!("`{}` has shape {:?}, unlike the node's other descriptor images", path.display(), npy.shape);
        }
        if npy.data.iter().any(|v| !v.is_finite()) {
            bail!("`{}` holds NaN or infinite values", path.display());
        }
        let map = Arc::new(DescriptorMap::f32(video.width, video.height, video.dim, npy.data));
        if self.loaded.len() >= 16 {
            self.loaded.clear();
        }
        self.loaded.insert((v, index), map.clone());
        Ok(map)
    }

    /// The RGB frame `index` of video `v` as PNG bytes, if the run or its dataset has it.
    pub fn frame_png(&self, v: usize, index: usize) -> anyhow::Result<Option<Vec<u8>>> {
        let (video, _) = self.frame(v, index)?;
        let image = match &video.dataset {
            Some(ds) => Some(ds.frame(index).map_err(|e| anyhow::anyhow!("{e}"))?),
            None => {
                let beside = video.dir.join("beside").join(format!("{index:06}.png"));
                match image::open(&beside) {
                    Ok(img) => Some(img.crop_imm(0, 0, video.width, video.height).to_rgb8()),
                    Err(_) => None,
                }
            }
        };
        image.map(|img| png(&image::DynamicImage::ImageRgb8(img))).transpose()
    }

    /// The colour image of frame `index` of video `v` (`<index>.png`) as PNG bytes.
    pub fn colour_png(&self, v: usize, index: usize) -> anyhow::Result<Vec<u8>> {
        let (video, _) = self.frame(v, index)?;
        let path = video.dir.join(format!("{index:06}.png"));
        std::fs::read(&path).with_context(|| format!("cannot read `{}`", path.display()))
    }

    /// descry's nearest neighbour in frame `b` of pixel `p` of frame `a` (the evaluation's
    /// own code: first in row order among equals).
    pub fn best_match(&mut self, v: usize, a: usize, b: usize, p: [u32; 2]) -> anyhow::Result<[u32; 2]> {
        let (fa, fb) = (self.descriptors(v, a)?, self.descriptors(v, b)?);
        if p[0] >= fa.width || p[1] >= fa.height {
            bail!("pixel ({}, {}) is outside the {}×{} frame", p[0], p[1], fa.width, fa.height);
        }
        let found =
            evaluate_pair(&fa, &fb, &[(p, [0, 0])], None, 0, &Device::flex()).map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(found.first().map(|q| q.best).unwrap_or(p))
    }

    /// The ground-truth match in frame `b` of pixel `p` of frame `a`: `Ok(None)` when the
    /// point is off the object or hidden in B; an error when the run has no ground truth.
    pub fn truth(&self, v: usize, a: usize, b: usize, p: [u32; 2]) -> anyhow::Result<Option<[u32; 2]>> {
        let (video, _) = self.frame(v, a)?;
        self.frame(v, b)?;
        if let Some(why) = &video.no_truth {
            bail!("no ground truth: {why}");
        }
        let (ca, cb) = (coords(video, a)?, coords(video, b)?);
        Ok(descry_operators::truth::correspondences(&ca, &cb, &[p], TOLERANCE)[0])
    }
}

/// Coordinate map of frame `index`: the node's own `coords/` copy, else the dataset's.
fn coords(video: &Video, index: usize) -> anyhow::Result<CoordMap> {
    let own = video.dir.join("coords").join(format!("{index:06}.npy"));
    if own.is_file() {
        let npy =
            descry_operators::dataset::npy::read(&own).map_err(|e| anyhow::anyhow!("`{}`: {e}", own.display()))?;
        if npy.shape != [video.height as usize, video.width as usize, 3] {
            bail!("`{}` has shape {:?}, not {}×{}×3", own.display(), npy.shape, video.height, video.width);
        }
        return Ok(CoordMap { width: video.width, height: video.height, data: npy.data });
    }
    match &video.dataset {
        Some(ds) => ds.coords(index).map_err(|e| anyhow::anyhow!("{e}")),
        None => bail!("no coordinate map of frame {index}"),
    }
}

/// An image as PNG bytes.
fn png(img: &image::DynamicImage) -> anyhow::Result<Vec<u8>> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).context("cannot encode a PNG")?;
    Ok(out.into_inner())
}

/// `v` as IEEE 754 half precision (round to nearest even; overflow to infinity).
pub fn f16_bits(v: f32) -> u16 {
    let x = v.to_bits();
    let sign = ((x >> 16) & 0x8000) as u16;
    let exp = ((x >> 23) & 0xff) as i32;
    let mant = x & 0x7f_ffff;
    if exp == 0xff {
        return sign | 0x7c00 | if mant != 0 { 0x200 } else { 0 };
    }
    let e = exp - 127 + 15;
    if e >= 0x1f {
        return sign | 0x7c00;
    }
    if e <= 0 {
        if e < -10 {
            return sign;
        }
        let m = mant | 0x80_0000;
        let shift = (14 - e) as u32;
        let half = 1u32 << (shift - 1);
        let rest = m & ((1 << shift) - 1);
        let mut h = m >> shift;
        if rest > half || (rest == half && h & 1 == 1) {
            h += 1;
        }
        return sign | h as u16;
    }
    let mut h = ((e as u32) << 10) | (mant >> 13);
    let rest = mant & 0x1fff;
    if rest > 0x1000 || (rest == 0x1000 && h & 1 == 1) {
        h += 1;
    }
    sign | h as u16
}

/// `v` back from half precision.
pub fn f16_value(h: u16) -> f32 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1f);
    let mant = f32::from(h & 0x3ff);
    sign * match exp {
        0 => mant * 2f32.powi(-24),
        0x1f => {
            if mant == 0.0 {
                f32::INFINITY
            } else {
                f32::NAN
            }
        }
        _ => (1.0 + mant / 1024.0) * 2f32.powi(exp - 15),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_precision_rounds_to_nearest() {
        for (v, bits) in
            [(0.0f32, 0u16), (1.0, 0x3c00), (-2.0, 0xc000), (0.5, 0x3800), (65504.0, 0x7bff), (1e6, 0x7c00)]
        {
            assert_eq!(f16_bits(v), bits, "{v}");
        }
        assert_eq!(f16_bits(5.96e-8), 1, "the smallest subnormal");
        for i in 0..2000 {
            let v = (i as f32 / 1000.0 - 1.0) * 0.999;
            let back = f16_value(f16_bits(v));
            assert!((back - v).abs() <= v.abs() * 2f32.powi(-11) + 1e-7, "{v} → {back}");
        }
    }
}
