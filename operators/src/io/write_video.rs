//! `io.write_video`: a frame sequence encoded as a video file by OpenCV's VideoWriter.

use std::path::PathBuf;

use descry_graph::{
    op_params, FileList, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use crate::types::FrameSeq;

op_params! {
    /// Params of `io.write_video`.
    pub struct WriteVideoParams {
        /// Output file; `video.<ext>` in the node's folder when absent (relative to the graph file).
        path: Option<PathBuf> = None,
        /// With `path`: replace the file there if one exists (otherwise refused).
        overwrite: bool = false,
        /// Four-character codec code: mp4v (MPEG-4, .mp4) or MJPG (.avi), as the FFMPEG build supports.
        codec: String = "mp4v".into(),
        /// Frame rate; the sequence's own (or 5) when absent.
        fps: Option<f64> = None,
        /// Encoder quality 0–100 where the codec supports it (MJPG does).
        quality: f64 = 95.0,
    }
}

/// Writes frames as a video file.
pub struct WriteVideo;

impl TypedOperator for WriteVideo {
    type Params = WriteVideoParams;
    const NAME: &'static str = "io.write_video";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "Encodes the frames as a video with OpenCV's VideoWriter (RGB converted to BGR); written \
        to a temporary name and renamed when complete.";

    fn inputs() -> Vec<PortSpec> {
        vec![PortSpec::new("frames", FrameSeq::TYPE, "the frames to encode")]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::optional("files", FileList::TYPE, "the video file")]
    }

    fn check(p: &WriteVideoParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.codec.chars().count() != 4 || !p.codec.is_ascii() {
            issues.push(ParamIssue::at("codec", "a codec is four ASCII characters, e.g. mp4v or MJPG"));
        }
        if !(0.0..=100.0).contains(&p.quality) {
            issues.push(ParamIssue::at("quality", "`quality` is between 0 and 100"));
        }
        if matches!(p.fps, Some(f) if !(f.is_finite() && f > 0.0)) {
            issues.push(ParamIssue::at("fps", "`fps` must be positive"));
        }
        issues
    }

    fn run(p: &WriteVideoParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let frames = inputs.get::<FrameSeq>("frames")?;
        let ext = if p.codec.eq_ignore_ascii_case("mjpg") { "avi" } else { "mp4" };
        let path = match &p.path {
            Some(x) => ctx.resolve_path(x),
            None => ctx.artifact_dir()?.join(format!("video.{ext}")),
        };
        if p.path.is_some() && !p.overwrite && path.exists() {
            return Err(OpError::with_help(
                format!("`{}` already exists", path.display()),
                "set `overwrite: true` on this node to replace it, or name another `path`",
            ));
        }
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| OpError::io("create", dir, e))?;
        }
        let images: Vec<&image::RgbImage> = frames.frames.iter().map(|f| f.image.as_ref()).collect();
        super::encode_video(&path, &images, p.fps.or(frames.fps).unwrap_or(5.0), &p.codec, p.quality, ctx)?;
        Ok(Outputs::new().with("files", Value::new(FileList { paths: vec![path] })))
    }
}
