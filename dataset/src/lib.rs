//! Dataset format v1 (see `docs/dataset-format.md`): a folder with `meta.yaml` and one
//! sub-folder per layer — `frames/` (PNG, required), `masks/` (PNG), `coords/` (float32
//! `.npy`, H×W×3), `flow/` (`.flo`, frame i → i+1) and `valid/` (PNG, validity of flow i).
//!
//! [`Dataset::open`] validates `meta.yaml` and the presence of every declared layer; each
//! per-frame reader validates sizes, dtypes and magic numbers, naming the file on error.
//! [`DatasetWriter`] writes files atomically and `meta.yaml` last, so a folder without
//! `meta.yaml` is never mistaken for a complete dataset.

pub mod flo;
pub mod npy;

use std::fmt;
use std::path::{Path, PathBuf};

use descry_graph::rundir::write_atomic;
use image::{GrayImage, RgbImage};
use serde::{Deserialize, Serialize};

use descry_vision::{CoordMap, FlowField, Split};

/// The dataset format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// One kind of per-frame file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Layer {
    /// RGB frames, `frames/000000.png`.
    Frames,
    /// Object masks, `masks/000000.png`.
    Masks,
    /// Object-coordinate maps, `coords/000000.npy`.
    Coords,
    /// Forward flow to the next frame, `flow/000000.flo`.
    Flow,
    /// Validity of that flow, `valid/000000.png`.
    Valid,
}

impl Layer {
    /// Folder name of the layer.
    pub fn dir(self) -> &'static str {
        match self {
            Layer::Frames => "frames",
            Layer::Masks => "masks",
            Layer::Coords => "coords",
            Layer::Flow => "flow",
            Layer::Valid => "valid",
        }
    }

    /// File extension of the layer.
    pub fn ext(self) -> &'static str {
        match self {
            Layer::Frames | Layer::Masks | Layer::Valid => "png",
            Layer::Coords => "npy",
            Layer::Flow => "flo",
        }
    }

    /// Number of files the layer has in a dataset of `frames` frames (flow has one fewer).
    pub fn file_count(self, frames: usize) -> usize {
        match self {
            Layer::Flow | Layer::Valid => frames.saturating_sub(1),
            _ => frames,
        }
    }
}

impl fmt::Display for Layer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.dir())
    }
}

pub use descry_vision::Intrinsics;

/// Contents of `meta.yaml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetMeta {
    /// Format version (1).
    pub format: u32,
    /// Name of the video.
    pub name: String,
    /// Frames per second, when known.
    #[serde(default)]
    pub fps: Option<f64>,
    /// Frame size `[width, height]`.
    pub size: [u32; 2],
    /// Number of frames.
    pub frames: usize,
    /// The object shown, when known.
    #[serde(default)]
    pub object: Option<String>,
    /// The background, when known.
    #[serde(default)]
    pub background: Option<String>,
    /// Split of each frame (`train`/`test`), one entry per frame; empty when unsplit.
    #[serde(default)]
    pub split: Vec<Split>,
    /// Layers present besides `frames`.
    #[serde(default)]
    pub layers: Vec<Layer>,
    /// Camera intrinsics, when known.
    #[serde(default)]
    pub camera: Option<Intrinsics>,
    /// What made the dataset (free text).
    #[serde(default)]
    pub generator: Option<String>,
}

impl DatasetMeta {
    /// True when `layer` is present (`frames` always is).
    pub fn has(&self, layer: Layer) -> bool {
        layer == Layer::Frames || self.layers.contains(&layer)
    }
}

/// A problem with a dataset, always naming the file concerned.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file could not be read or written.
    #[error("cannot {action} `{}`: {source}", path.display())]
    Io {
        /// What was attempted.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// `meta.yaml` is malformed.
    #[error("{}:{line}:{col}: {message}", path.display())]
    Meta {
        /// Path of `meta.yaml`.
        path: PathBuf,
        /// 1-based line (0 when unknown).
        line: u32,
        /// 1-based column.
        col: u32,
        /// What is wrong.
        message: String,
    },
    /// The folder lacks a layer that is needed.
    #[error("dataset `{}` has no `{layer}` layer, which {needed_by}", dir.display())]
    MissingLayer {
        /// Dataset folder.
        dir: PathBuf,
        /// The layer.
        layer: Layer,
        /// Who needs it.
        needed_by: String,
    },
    /// A file's content is wrong (size, dtype, magic number …).
    #[error("`{}`: {message}", path.display())]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Line and column (1-based) of top-level key `key` in `meta.yaml`'s text; (1, 1) when it
/// is not written there.
fn key_position(text: &str, key: &str) -> (u32, u32) {
    let prefix = format!("{key}:");
    text.lines().position(|l| l.starts_with(&prefix)).map_or((1, 1), |i| (i as u32 + 1, 1))
}

/// An opened (validated) dataset folder.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// The folder.
    pub dir: PathBuf,
    /// Its `meta.yaml`.
    pub meta: DatasetMeta,
}

impl Dataset {
    /// Reads and checks `meta.yaml`, and that every declared layer has all its files.
    pub fn open(dir: &Path) -> Result<Self, DatasetError> {
        let meta_path = dir.join("meta.yaml");
        if !dir.is_dir() {
            let source = match descry_graph::files::regular(dir) {
                Ok(_) => std::io::Error::new(std::io::ErrorKind::InvalidInput, "it is a file, not a dataset folder"),
                Err(e) => e,
            };
            return Err(DatasetError::Io { action: "open the dataset folder", path: dir.to_path_buf(), source });
        }
        let text = descry_graph::files::read_text(&meta_path, 64 << 20).map_err(|source| DatasetError::Io {
            action: "read",
            path: meta_path.clone(),
            source,
        })?;
        let meta: DatasetMeta = serde_saphyr::from_str(&text).map_err(|e| {
            let (line, col) = e.location().map(|l| (l.line() as u32, l.column() as u32)).unwrap_or((0, 0));
            let message = e.without_snippet().to_string();
            let message = message
                .split_once(": ")
                .filter(|(h, _)| h.contains("line"))
                .map_or(message.clone(), |(_, m)| m.to_string());
            DatasetError::Meta { path: meta_path.clone(), line, col, message }
        })?;
        let bad_at = |key: &str, message: String| {
            let (line, col) = key_position(&text, key);
            DatasetError::Meta { path: meta_path.clone(), line, col, message }
        };
        if meta.format != FORMAT_VERSION {
            return Err(bad_at(
                "format",
                format!("dataset format {} is not supported (this descry reads format {FORMAT_VERSION})", meta.format),
            ));
        }
        if meta.frames == 0 {
            return Err(bad_at("frames", "`frames` is 0: a dataset needs at least one frame".into()));
        }
        if meta.size[0] == 0 || meta.size[1] == 0 {
            return Err(bad_at("size", format!("`size` {:?} has a zero side", meta.size)));
        }
        if !meta.split.is_empty() && meta.split.len() != meta.frames {
            return Err(bad_at(
                "split",
                format!("`split` has {} entries for {} frames", meta.split.len(), meta.frames),
            ));
        }
        let ds = Dataset { dir: dir.to_path_buf(), meta };
        for layer in std::iter::once(Layer::Frames).chain(ds.meta.layers.iter().copied()) {
            for i in 0..layer.file_count(ds.meta.frames) {
                let p = ds.path(layer, i);
                if let Err(e) = descry_graph::files::regular(&p) {
                    let count = layer.file_count(ds.meta.frames);
                    let message = match e.kind() {
                        std::io::ErrorKind::NotFound => format!("missing: meta.yaml declares {count} `{layer}` files"),
                        _ => e.to_string(),
                    };
                    return Err(DatasetError::BadFile { path: p, message });
                }
            }
        }
        Ok(ds)
    }

    /// Path of file `i` of `layer`.
    pub fn path(&self, layer: Layer, i: usize) -> PathBuf {
        self.dir.join(layer.dir()).join(format!("{i:06}.{}", layer.ext()))
    }

    /// Errors unless every layer in `needed` is present; `needed_by` names the asker.
    pub fn require(&self, needed: &[Layer], needed_by: &str) -> Result<(), DatasetError> {
        match needed.iter().find(|l| !self.meta.has(**l)) {
            Some(&layer) => {
                Err(DatasetError::MissingLayer { dir: self.dir.clone(), layer, needed_by: needed_by.to_string() })
            }
            None => Ok(()),
        }
    }

    fn check_size(&self, path: &Path, w: u32, h: u32) -> Result<(), DatasetError> {
        if [w, h] != self.meta.size {
            return Err(DatasetError::BadFile {
                path: path.to_path_buf(),
                message: format!("is {w}×{h}, but meta.yaml says {}×{}", self.meta.size[0], self.meta.size[1]),
            });
        }
        Ok(())
    }

    fn image(&self, layer: Layer, i: usize) -> Result<image::DynamicImage, DatasetError> {
        let path = self.path(layer, i);
        let img = image::open(&path)
            .map_err(|e| DatasetError::BadFile { path: path.clone(), message: format!("cannot decode: {e}") })?;
        self.check_size(&path, img.width(), img.height())?;
        Ok(img)
    }

    /// Frame `i`.
    pub fn frame(&self, i: usize) -> Result<RgbImage, DatasetError> {
        Ok(self.image(Layer::Frames, i)?.to_rgb8())
    }

    /// Mask `i` (or validity mask `i` with `Layer::Valid`).
    pub fn mask(&self, layer: Layer, i: usize) -> Result<GrayImage, DatasetError> {
        Ok(self.image(layer, i)?.to_luma8())
    }

    /// Object-coordinate map `i`.
    pub fn coords(&self, i: usize) -> Result<CoordMap, DatasetError> {
        let path = self.path(Layer::Coords, i);
        let arr = npy::read(&path).map_err(|message| DatasetError::BadFile { path: path.clone(), message })?;
        let [w, h] = self.meta.size;
        if arr.shape != [h as usize, w as usize, 3] {
            return Err(DatasetError::BadFile {
                path,
                message: format!("has shape {:?}, expected [{h}, {w}, 3] (height, width, xyz)", arr.shape),
            });
        }
        Ok(CoordMap { width: w, height: h, data: arr.data })
    }

    /// Flow field `i` (frame i → i+1).
    pub fn flow(&self, i: usize) -> Result<FlowField, DatasetError> {
        let path = self.path(Layer::Flow, i);
        let bytes = descry_graph::files::read(&path, u64::MAX).map_err(|source| DatasetError::Io {
            action: "read",
            path: path.clone(),
            source,
        })?;
        let flow = flo::decode(&bytes).map_err(|message| DatasetError::BadFile { path: path.clone(), message })?;
        self.check_size(&path, flow.width, flow.height)?;
        Ok(flow)
    }
}

/// Writes a dataset folder file by file; `meta.yaml` is written by [`DatasetWriter::finish`].
pub struct DatasetWriter {
    dir: PathBuf,
}

impl DatasetWriter {
    /// Prepares `dir` (created if needed).
    pub fn create(dir: &Path) -> Result<Self, DatasetError> {
        std::fs::create_dir_all(dir).map_err(|source| DatasetError::Io {
            action: "create",
            path: dir.into(),
            source,
        })?;
        Ok(DatasetWriter { dir: dir.to_path_buf() })
    }

    fn path(&self, layer: Layer, i: usize) -> PathBuf {
        self.dir.join(layer.dir()).join(format!("{i:06}.{}", layer.ext()))
    }

    /// Removes what an earlier dataset in the folder holds (`meta.yaml` first, so the
    /// folder is never a complete dataset with missing files; then the layer folders), so
    /// that none of its files outlives the new dataset. Other files are left alone.
    pub fn clear(&self) -> Result<(), DatasetError> {
        let io = |path: PathBuf| move |source| DatasetError::Io { action: "remove", path, source };
        let meta = self.dir.join("meta.yaml");
        if meta.exists() {
            std::fs::remove_file(&meta).map_err(io(meta.clone()))?;
        }
        for layer in [Layer::Frames, Layer::Masks, Layer::Coords, Layer::Flow, Layer::Valid] {
            let d = self.dir.join(layer.dir());
            if d.is_dir() {
                std::fs::remove_dir_all(&d).map_err(io(d.clone()))?;
            }
        }
        Ok(())
    }

    fn put(&self, path: PathBuf, bytes: &[u8]) -> Result<(), DatasetError> {
        write_atomic(&path, bytes).map_err(|source| DatasetError::Io { action: "write", path, source })
    }

    fn png(&self, layer: Layer, i: usize, img: image::DynamicImage) -> Result<(), DatasetError> {
        let path = self.path(layer, i);
        let mut bytes = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
            .map_err(|e| DatasetError::BadFile { path: path.clone(), message: format!("cannot encode: {e}") })?;
        self.put(path, &bytes)
    }

    /// Writes frame `i`.
    pub fn frame(&self, i: usize, img: &RgbImage) -> Result<(), DatasetError> {
        self.png(Layer::Frames, i, image::DynamicImage::ImageRgb8(img.clone()))
    }

    /// Writes mask `i` of `layer` (`Masks` or `Valid`).
    pub fn mask(&self, layer: Layer, i: usize, img: &GrayImage) -> Result<(), DatasetError> {
        self.png(layer, i, image::DynamicImage::ImageLuma8(img.clone()))
    }

    /// Writes coordinate map `i`.
    pub fn coords(&self, i: usize, map: &CoordMap) -> Result<(), DatasetError> {
        self.put(self.path(Layer::Coords, i), &npy::encode(&[map.height as usize, map.width as usize, 3], &map.data))
    }

    /// Writes flow field `i`.
    pub fn flow(&self, i: usize, flow: &FlowField) -> Result<(), DatasetError> {
        self.put(self.path(Layer::Flow, i), &flo::encode(flow))
    }

    /// Writes `meta.yaml`, completing the dataset.
    pub fn finish(self, meta: &DatasetMeta) -> Result<Dataset, DatasetError> {
        let text = serde_saphyr::to_string(meta).map_err(|e| DatasetError::BadFile {
            path: self.dir.join("meta.yaml"),
            message: format!("cannot serialise: {e}"),
        })?;
        let text = format!("# descry dataset, format {FORMAT_VERSION} (docs/dataset-format.md)\n{text}");
        self.put(self.dir.join("meta.yaml"), text.as_bytes())?;
        Dataset::open(&self.dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(frames: usize, layers: Vec<Layer>) -> DatasetMeta {
        DatasetMeta {
            format: 1,
            name: "t".into(),
            fps: Some(5.0),
            size: [4, 3],
            frames,
            object: None,
            background: None,
            split: vec![],
            layers,
            camera: None,
            generator: None,
        }
    }

    #[test]
    fn write_then_read_every_layer() {
        let dir = tempfile::tempdir().unwrap();
        let w = DatasetWriter::create(dir.path()).unwrap();
        let frame = RgbImage::from_fn(4, 3, |x, y| image::Rgb([x as u8 * 10, y as u8 * 20, 7]));
        let mask = GrayImage::from_fn(4, 3, |x, _| image::Luma([if x > 1 { 255 } else { 0 }]));
        let mut coords = CoordMap { width: 4, height: 3, data: vec![f32::NAN; 36] };
        coords.data[3..6].copy_from_slice(&[0.1, 0.2, 0.3]);
        let flow = FlowField { width: 4, height: 3, data: (0..24).map(|i| i as f32).collect() };
        for i in 0..2 {
            w.frame(i, &frame).unwrap();
            w.mask(Layer::Masks, i, &mask).unwrap();
            w.coords(i, &coords).unwrap();
        }
        w.flow(0, &flow).unwrap();
        w.mask(Layer::Valid, 0, &mask).unwrap();
        let ds = w.finish(&meta(2, vec![Layer::Masks, Layer::Coords, Layer::Flow, Layer::Valid])).unwrap();
        assert_eq!(ds.frame(1).unwrap(), frame);
        assert_eq!(ds.mask(Layer::Masks, 0).unwrap(), mask);
        let c = ds.coords(1).unwrap();
        assert_eq!(c.get(1, 0), Some([0.1, 0.2, 0.3]));
        assert_eq!(c.get(0, 0), None);
        assert_eq!(ds.flow(0).unwrap(), flow);
    }

    #[test]
    fn problems_name_their_files() {
        let dir = tempfile::tempdir().unwrap();
        let w = DatasetWriter::create(dir.path()).unwrap();
        w.frame(0, &RgbImage::new(4, 3)).unwrap();
        w.frame(1, &RgbImage::new(5, 3)).unwrap();
        let ds = w.finish(&meta(2, vec![])).unwrap();
        let e = ds.frame(1).unwrap_err().to_string();
        assert!(e.contains("frames/000001.png") && e.contains("is 5×3, but meta.yaml says 4×3"), "{e}");
        let e = ds.require(&[Layer::Flow], "sample.pairs needs flow").unwrap_err().to_string();
        assert!(e.contains("has no `flow` layer"), "{e}");

        std::fs::write(dir.path().join("meta.yaml"), "format: 1\nname: t\nsize: [4, 3]\nframes: 2\nlayers: [coords]\n")
            .unwrap();
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("coords/000000.npy") && e.contains("missing"), "{e}");

        std::fs::write(dir.path().join("meta.yaml"), "format: 1\nname: t\nsize: [4, 3]\nframs: 2\n").unwrap();
        let e = Dataset::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("meta.yaml:4:1") && e.contains("frams"), "{e}");

        std::fs::create_dir_all(dir.path().join("coords")).unwrap();
        std::fs::write(dir.path().join("coords/000000.npy"), npy::encode(&[3, 4, 2], &[0.0; 24])).unwrap();
        std::fs::write(dir.path().join("coords/000001.npy"), b"junk").unwrap();
        std::fs::write(dir.path().join("meta.yaml"), "format: 1\nname: t\nsize: [4, 3]\nframes: 2\nlayers: [coords]\n")
            .unwrap();
        let ds = Dataset::open(dir.path()).unwrap();
        assert!(ds.coords(0).unwrap_err().to_string().contains("expected [3, 4, 3]"));
        assert!(ds.coords(1).unwrap_err().to_string().contains("coords/000001.npy"));
    }
}
