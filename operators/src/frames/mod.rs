//! Frame-sequence transforms: operators from frames to frames.

pub mod degrade;
pub mod mask;
pub mod resize;
pub mod select;

use descry_graph::ParamIssue;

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
