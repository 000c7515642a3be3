//! `source.video`: frames decoded from a video file by OpenCV's FFMPEG backend.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};
use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio::{VideoCapture, CAP_FFMPEG, CAP_PROP_FPS, CAP_PROP_FRAME_COUNT};

use crate::cv::{cv_error, rgb_from_bgr};
use crate::types::{Frame, FrameSeq, SeqInfo};

op_params! {
    /// Params of `source.video`.
    pub struct VideoParams {
        /// The video file (mp4, avi, mkv … anything FFMPEG decodes); relative to the graph file.
        path: PathBuf,
        /// Target frame rate: keep every round(source fps / fps)-th frame (the paper uses 5). All frames when absent.
        fps: Option<f64> = None,
        /// Start time in seconds.
        start: f64 = 0.0,
        /// End time in seconds; the end of the video when absent.
        end: Option<f64> = None,
        /// Resize every frame to `[width, height]`.
        resize: Option<[u32; 2]> = None,
        /// Keep at most this many frames.
        max_frames: Option<usize> = None,
        /// A file that stops decoding before its end (truncated or damaged) fails the node;
        /// otherwise the frames that decoded are kept and a warning names the frame where
        /// decoding stopped.
        strict: bool = false,
    }
}

/// Decodes a video file into frames.
pub struct SourceVideo;

impl TypedOperator for SourceVideo {
    type Params = VideoParams;
    const NAME: &'static str = "source.video";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "Decodes a video file with OpenCV's FFMPEG backend (BGR converted to RGB), with frame-rate \
        subsampling, a time range, resizing and a frame limit. Decoding is tolerant: a truncated or damaged file gives \
        the frames that decode, with a warning naming the frame where decoding stopped (`strict` makes it an error); the \
        frame count the container reports is never trusted. Missing, unreadable and empty files, and files with no \
        decodable frame, are errors naming the file.";

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("frames", FrameSeq::TYPE, "the decoded frames; indices are source frame numbers")]
    }

    fn input_paths(p: &VideoParams) -> Vec<(&'static str, std::path::PathBuf)> {
        vec![("path", p.path.clone())]
    }

    fn check(p: &VideoParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if matches!(p.fps, Some(f) if !(f.is_finite() && f > 0.0)) {
            issues.push(ParamIssue::at("fps", "`fps` must be a positive frame rate"));
        }
        if !(p.start.is_finite() && p.start >= 0.0) {
            issues.push(ParamIssue::at("start", "`start` must be a time ≥ 0 in seconds"));
        }
        if matches!(p.end, Some(e) if e <= p.start) {
            issues.push(ParamIssue::at("end", "`end` must be after `start`"));
        }
        if matches!(p.resize, Some([w, h]) if w == 0 || h == 0) {
            issues.push(ParamIssue::at("resize", "width and height must be positive"));
        }
        if p.max_frames == Some(0) {
            issues.push(ParamIssue::at("max_frames", "keep at least one frame"));
        }
        issues
    }

    fn run(p: &VideoParams, _inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let path = ctx.resolve_path(&p.path);
        let (frames, fps) = decode(&path, p, ctx)?;
        let name = path.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        Ok(Outputs::new()
            .with("frames", Value::new(FrameSeq { frames, fps, info: SeqInfo { name, ..Default::default() } })))
    }
}

/// Decoding stopped at frame `i` of a file whose container reports `reported` frames, for
/// `why`: an error when `strict`, else a warning (the frames before `i` are kept).
fn stopped(path: &Path, i: usize, reported: usize, why: &str, strict: bool) -> Result<(), OpError> {
    let what =
        format!("decoding `{}` stopped at frame {i} ({why}; the file reports {reported} frames)", path.display());
    if strict {
        return Err(OpError::with_help(
            what,
            "the file is truncated or damaged: re-encode it (e.g. with ffmpeg), set `end` before the damage, or leave \
             `strict` off to keep the frames that decode",
        ));
    }
    tracing::warn!("{what}; the frames before it are kept (set `strict: true` to make this an error)");
    Ok(())
}

fn decode(path: &Path, p: &VideoParams, ctx: &NodeContext) -> Result<(Vec<Frame>, Option<f64>), OpError> {
    if let Err(e) = descry_graph::files::regular(path) {
        return Err(OpError::with_help(
            format!("cannot read the video: {e}"),
            "set `path` to a video file (relative paths start at the graph file's folder)",
        ));
    }
    let mut cap = VideoCapture::from_file(path.to_string_lossy().as_ref(), CAP_FFMPEG)
        .map_err(|e| cv_error("open the video", e))?;
    if !cap.is_opened().map_err(|e| cv_error("open the video", e))? {
        return Err(OpError::with_help(
            format!("cannot open `{}` as a video", path.display()),
            "it is not a video file, its codec is not supported by OpenCV's FFMPEG backend, or it was cut short before \
             its index (an MP4 keeps its index at the end unless written with `-movflags faststart`)",
        ));
    }
    let src_fps = cap.get(CAP_PROP_FPS).unwrap_or(0.0);
    let src_fps = (src_fps.is_finite() && src_fps > 0.0).then_some(src_fps);
    let reported = cap.get(CAP_PROP_FRAME_COUNT).unwrap_or(0.0).max(0.0) as usize;
    let step = match (p.fps, src_fps) {
        (Some(want), Some(have)) => ((have / want).round() as usize).max(1),
        _ => 1,
    };
    let time = |i: usize| src_fps.map_or(0.0, |f| i as f64 / f);
    let bar = ctx.progress(reported, "decoding");
    let mut frames = Vec::new();
    let mut size = None;
    let mut mat = Mat::default();
    let mut i = 0usize;
    loop {
        ctx.check_cancelled()?;
        if p.end.is_some_and(|e| time(i) >= e) || p.max_frames.is_some_and(|m| frames.len() >= m) {
            break;
        }
        let wanted = time(i) >= p.start && i.is_multiple_of(step);
        let ok = match if wanted { cap.read(&mut mat) } else { cap.grab() } {
            Ok(ok) => ok,
            Err(e) => {
                stopped(path, i, reported, &format!("OpenCV: {}", e.message), p.strict)?;
                break;
            }
        };
        if !ok {
            // The container's frame count is an estimate: a stream ending well before it
            // is damaged or truncated, one ending near it is not worth a word.
            if reported > 0 && i + 2 < reported && i < reported.saturating_mul(9) / 10 {
                stopped(path, i, reported, "the stream ended", p.strict)?;
            }
            break;
        }
        bar.inc(1);
        if wanted {
            let rgb = rgb_from_bgr(&mat)?;
            let rgb = match p.resize {
                Some([w, h]) if rgb.dimensions() != (w, h) => {
                    image::imageops::resize(&rgb, w, h, image::imageops::FilterType::Triangle)
                }
                _ => rgb,
            };
            match size {
                None => size = Some(rgb.dimensions()),
                Some(s) if s != rgb.dimensions() => {
                    return Err(OpError::with_help(
                        format!(
                            "frame {i} of `{}` is {}×{}, earlier frames are {}×{}",
                            path.display(),
                            rgb.width(),
                            rgb.height(),
                            s.0,
                            s.1
                        ),
                        "set `resize` to give every frame one size",
                    ));
                }
                _ => {}
            }
            frames.push(Frame { index: i, image: Arc::new(rgb), split: None });
        }
        i += 1;
    }
    bar.finish_and_clear();
    if frames.is_empty() {
        return Err(OpError::with_help(
            format!("`{}` has no decodable frames in the selected range", path.display()),
            "check the file, and `start`/`end`",
        ));
    }
    Ok((frames, src_fps.map(|f| f / step as f64)))
}
