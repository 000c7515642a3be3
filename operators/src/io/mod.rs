//! Writers: operators that put results on disk.

pub mod write_dataset;
pub mod write_descriptors;
pub mod write_images;
pub mod write_masks;
pub mod write_video;

use std::path::Path;

use descry_graph::rundir::write_atomic;
use descry_graph::OpError;

/// The folder a writer writes into: the node's folder in the run directory, or `dir` when
/// a param names one (relative to the graph file). A named folder that already holds files
/// is refused unless `overwrite` is set, so a writer never mixes its files into an earlier
/// run's or a user's folder unasked.
pub fn output_dir(
    dir: &Option<std::path::PathBuf>,
    overwrite: bool,
    ctx: &descry_graph::NodeContext,
) -> Result<std::path::PathBuf, OpError> {
    let Some(d) = dir else { return Ok(ctx.artifact_dir()?.to_path_buf()) };
    let dir = ctx.resolve_path(d);
    let holds_files = std::fs::read_dir(&dir).map(|mut e| e.next().is_some()).unwrap_or(false);
    if holds_files && !overwrite {
        return Err(OpError::with_help(
            format!("the output folder `{}` already holds files", dir.display()),
            "set `overwrite: true` on this node to write over them, name another `dir`, or leave `dir` out to \
             write into the run directory",
        ));
    }
    Ok(dir)
}

/// Refuses a file-name prefix that is a path (a separator, `..`): files stay in their folder.
pub fn check_prefix(prefix: &str) -> Vec<descry_graph::ParamIssue> {
    if prefix.contains(['/', '\\']) || prefix.contains("..") {
        vec![descry_graph::ParamIssue::at(
            "prefix",
            format!("`prefix` {prefix:?} is a path; it must be a file-name prefix (no `/`, `\\` or `..`)"),
        )]
    } else {
        Vec::new()
    }
}

/// Encodes `img` in `format` and writes it to `path` atomically.
pub fn write_image<P, C>(path: &Path, img: &image::ImageBuffer<P, C>, format: image::ImageFormat) -> Result<(), OpError>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), format)
        .map_err(|e| OpError::failed(format!("cannot encode `{}`: {e}", path.display())))?;
    write_atomic(path, &bytes).map_err(|e| OpError::io("write", path, e))
}

/// Encodes `images` (all of the first one's size) as a video at `path` with OpenCV's
/// VideoWriter: `codec` is a four-character code (mp4v, MJPG), `quality` 0–100 where the
/// codec has one. Written to a temporary name and renamed, so a file at `path` is complete.
pub fn encode_video(
    path: &Path,
    images: &[&image::RgbImage],
    fps: f64,
    codec: &str,
    quality: f64,
    ctx: &descry_graph::NodeContext,
) -> Result<(), OpError> {
    use opencv::prelude::*;
    let c: Vec<char> = codec.chars().collect();
    if c.len() != 4 {
        return Err(OpError::failed(format!("codec `{codec}` is not four characters (e.g. mp4v, MJPG)")));
    }
    let Some(first) = images.first() else {
        return Err(OpError::failed(format!("no frames to encode into `{}`", path.display())));
    };
    let (w, h) = first.dimensions();
    let ext = path.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_else(|| "mp4".into());
    let tmp = path.with_extension(format!("tmp-{}.{ext}", std::process::id()));
    let fourcc = opencv::videoio::VideoWriter::fourcc(c[0], c[1], c[2], c[3])
        .map_err(|e| crate::cv::cv_error("make a codec code", e))?;
    let mut writer = opencv::videoio::VideoWriter::new(
        tmp.to_string_lossy().as_ref(),
        fourcc,
        fps,
        opencv::core::Size::new(w as i32, h as i32),
        true,
    )
    .map_err(|e| crate::cv::cv_error("create the video writer", e))?;
    if writer.is_opened().map_err(|e| crate::cv::cv_error("create the video writer", e))? {
        // Codecs without a quality setting ignore it.
        let _ = writer.set(opencv::videoio::VIDEOWRITER_PROP_QUALITY, quality);
    } else {
        return Err(OpError::with_help(
            format!("OpenCV cannot write `{}` with codec {codec}", path.display()),
            "try codec MJPG with an .avi file",
        ));
    }
    for img in images {
        ctx.check_cancelled()?;
        if img.dimensions() != (w, h) {
            return Err(OpError::failed(format!(
                "frames of `{}` differ in size ({}×{} and {w}×{h})",
                path.display(),
                img.width(),
                img.height()
            )));
        }
        writer.write(&crate::cv::bgr_from_rgb(img)?).map_err(|e| crate::cv::cv_error("encode a frame", e))?;
    }
    writer.release().map_err(|e| crate::cv::cv_error("finish the video", e))?;
    std::fs::rename(&tmp, path).map_err(|e| OpError::io("rename", &tmp, e))
}
