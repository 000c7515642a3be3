//! `source.images`: a folder of PNG/JPEG frames, in file-name order.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use crate::types::{Frame, FrameSeq, SeqInfo};

op_params! {
    /// Params of `source.images`.
    pub struct ImagesParams {
        /// Folder holding the frames; relative paths are relative to the graph file.
        dir: PathBuf,
        /// File extensions to read (case-insensitive).
        extensions: Vec<String> = vec!["png".into(), "jpg".into(), "jpeg".into()],
        /// Index (in sorted file order) of the first frame to read.
        start: usize = 0,
        /// Index one past the last frame to read; all frames when absent.
        end: Option<usize> = None,
        /// Read every `step`-th frame.
        step: usize = 1,
        /// Frame rate of the sequence, if known (recorded with the frames).
        fps: Option<f64> = None,
    }
}

/// Reads every image file of a folder as one frame sequence.
pub struct SourceImages;

impl TypedOperator for SourceImages {
    type Params = ImagesParams;
    const NAME: &'static str = "source.images";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Reads a folder of PNG/JPEG frames as a frame sequence, sorted by file name \
        (zero-pad the numbers: 000001.png). All frames must have the same size; files are decoded in parallel.";

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("frames", FrameSeq::TYPE, "the frames, in file-name order")]
    }

    fn input_paths(p: &ImagesParams) -> Vec<(&'static str, std::path::PathBuf)> {
        vec![("dir", p.dir.clone())]
    }

    fn check(p: &ImagesParams) -> Vec<ParamIssue> {
        let mut issues = crate::frames::range_issues(p.start, p.end, p.step);
        if matches!(p.fps, Some(f) if !(f.is_finite() && f > 0.0)) {
            issues.push(ParamIssue::at("fps", "`fps` must be a positive number"));
        }
        if p.extensions.is_empty() {
            issues.push(ParamIssue::at("extensions", "give at least one file extension, e.g. [png]"));
        }
        issues
    }

    fn run(p: &ImagesParams, _inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let dir = ctx.resolve_path(&p.dir);
        let files = list_images(&dir, &p.extensions)?;
        let total = files.len();
        let end = p.end.unwrap_or(total).min(total);
        let chosen: Vec<(usize, PathBuf)> =
            files.into_iter().enumerate().take(end).skip(p.start).step_by(p.step).collect();
        if chosen.is_empty() {
            return Err(OpError::with_help(
                format!("no frames selected in `{}`: {total} image files, start {}, end {end}", dir.display(), p.start),
                "lower `start` or raise `end`",
            ));
        }
        let images = ctx.map_items(&chosen, "decoding", |_, (_, path)| decode(path))?;
        let (w, h) = images[0].dimensions();
        for (img, (_, path)) in images.iter().zip(&chosen) {
            if img.dimensions() != (w, h) {
                return Err(OpError::with_help(
                    format!(
                        "`{}` is {}×{}, but the first frame `{}` is {w}×{h}",
                        path.display(),
                        img.width(),
                        img.height(),
                        chosen[0].1.display()
                    ),
                    "all frames of a sequence must have the same size",
                ));
            }
        }
        let frames = images
            .into_iter()
            .zip(chosen)
            .map(|(image, (index, _))| Frame { index, image: Arc::new(image), split: None })
            .collect();
        let fps = p.fps.map(|f| f / p.step as f64);
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let info = SeqInfo { name, ..Default::default() };
        Ok(Outputs::new().with("frames", Value::new(FrameSeq { frames, fps, info })))
    }
}

/// Image files of `dir` with one of `extensions`, sorted by name.
fn list_images(dir: &Path, extensions: &[String]) -> Result<Vec<PathBuf>, OpError> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            OpError::with_help(
                format!("frame folder `{}` does not exist", dir.display()),
                "set `dir` to a folder of frames (relative paths start at the graph file's folder)",
            )
        } else if dir.exists() && !dir.is_dir() {
            OpError::with_help(
                format!("`{}` is a file, not a folder of frames", dir.display()),
                "set `dir` to a folder of frames; a video file is read by `source.video`",
            )
        } else {
            OpError::io("list", dir, e)
        }
    })?;
    let wanted: Vec<String> = extensions.iter().map(|e| e.trim_start_matches('.').to_ascii_lowercase()).collect();
    let mut files = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| OpError::io("list", dir, e))?.path();
        let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
        if !ext.is_some_and(|e| wanted.contains(&e)) || path.is_dir() {
            continue;
        }
        // A FIFO or a device named like a frame is refused, never read (it could block).
        descry_graph::files::regular(&path).map_err(|e| OpError::failed(e.to_string()))?;
        files.push(path);
    }
    if files.is_empty() {
        return Err(OpError::with_help(
            format!("`{}` holds no image files with extension {}", dir.display(), wanted.join(", ")),
            "put PNG or JPEG frames there, or change `extensions`",
        ));
    }
    files.sort();
    Ok(files)
}

fn decode(path: &Path) -> Result<image::RgbImage, OpError> {
    let reader = image::ImageReader::open(path)
        .map_err(|e| OpError::io("open", path, e))?
        .with_guessed_format()
        .map_err(|e| OpError::io("read", path, e))?;
    let img = reader.decode().map_err(|e| {
        OpError::with_help(format!("cannot decode `{}`: {e}", path.display()), "the file is corrupt or not an image")
    })?;
    Ok(img.to_rgb8())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{frames_folder, run_op};

    #[test]
    fn reads_sorted_frames_with_range_and_step() {
        let dir = frames_folder(6, 8, 6);
        let params = ImagesParams { dir: dir.path().into(), start: 1, step: 2, fps: Some(10.0), ..Default::default() };
        let out = run_op::<SourceImages>(&params, vec![]).unwrap();
        let seq = out.get::<FrameSeq>().unwrap();
        assert_eq!(seq.frames.iter().map(|f| f.index).collect::<Vec<_>>(), vec![1, 3, 5]);
        assert_eq!(seq.size(), (8, 6));
        assert_eq!(seq.fps, Some(5.0));
    }

    #[test]
    fn clear_errors_for_missing_empty_corrupt_and_mismatched() {
        let missing = ImagesParams { dir: "/nonexistent/frames".into(), ..Default::default() };
        let e = run_op::<SourceImages>(&missing, vec![]).unwrap_err().to_string();
        assert!(e.contains("does not exist"), "{e}");

        let empty = tempfile::tempdir().unwrap();
        let e = run_op::<SourceImages>(&ImagesParams { dir: empty.path().into(), ..Default::default() }, vec![])
            .unwrap_err()
            .to_string();
        assert!(e.contains("holds no image files"), "{e}");

        let dir = frames_folder(2, 8, 6);
        std::fs::write(dir.path().join("000002.png"), b"not a png").unwrap();
        let e = run_op::<SourceImages>(&ImagesParams { dir: dir.path().into(), ..Default::default() }, vec![])
            .unwrap_err()
            .to_string();
        assert!(e.contains("000002.png") && e.contains("cannot decode"), "{e}");

        let dir = frames_folder(2, 8, 6);
        image::RgbImage::new(4, 4).save(dir.path().join("000009.png")).unwrap();
        let e = run_op::<SourceImages>(&ImagesParams { dir: dir.path().into(), ..Default::default() }, vec![])
            .unwrap_err()
            .to_string();
        assert!(e.contains("000009.png` is 4×4"), "{e}");
    }

    #[test]
    fn bad_params_are_reported() {
        let p = ImagesParams { step: 0, start: 3, end: Some(2), ..Default::default() };
        let issues = SourceImages::check(&p);
        assert_eq!(issues.len(), 2);
    }
}
