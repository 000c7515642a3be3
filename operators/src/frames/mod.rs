//! Frame-sequence transforms: operators from frames to frames.

pub mod degrade;
pub mod mask;
pub mod resize;
pub mod select;

use descry_graph::{OpError, ParamIssue};
use image::GrayImage;

use crate::types::{FrameSeq, MaskSeq};

/// Checks of a `start..end` range with a stride, shared by every operator that selects
/// frames (`frames.select`, `source.images`, `source.dataset`).
pub fn range_issues(start: usize, end: Option<usize>, step: usize) -> Vec<ParamIssue> {
    let mut issues = Vec::new();
    if step == 0 {
        issues.push(ParamIssue::at("step", "`step` must be at least 1"));
    }
    if let Some(end) = end.filter(|&e| e <= start) {
        issues.push(ParamIssue::at("end", format!("`end` ({end}) must be greater than `start` ({start})")));
    }
    issues
}

/// Each frame's mask, found by frame index (the masks may cover more frames: a segmenter run
/// on the whole video, the frames a part of it), shared by every operator that applies masks
/// to frames (`frames.mask`, the flow family's `masked`); a frame without a mask, or with one
/// of another size, is an error naming the frame.
pub fn masks_of_frames<'a>(frames: &FrameSeq, masks: &'a MaskSeq) -> Result<Vec<&'a GrayImage>, OpError> {
    frames
        .frames
        .iter()
        .map(|f| {
            let mask = masks.mask_of(f.index).ok_or_else(|| {
                OpError::with_help(
                    format!("frame {} has no mask ({} masks for {} frames)", f.index, masks.masks.len(), frames.len()),
                    "wire masks of the same frames (from a segment.* node on them or on the whole video)",
                )
            })?;
            if mask.dimensions() != f.image.dimensions() {
                return Err(OpError::failed(format!(
                    "the mask of frame {} and the frame differ in size: {}×{} and {}×{}",
                    f.index,
                    mask.width(),
                    mask.height(),
                    f.image.width(),
                    f.image.height()
                )));
            }
            Ok(mask)
        })
        .collect()
}
