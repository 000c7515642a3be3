//! The tracked-points section of results.md: one row per `eval.track` result.

use std::fmt::Write as _;

use crate::eval::track::result::TrackEval;

fn cell(v: Option<f64>, unit: &str) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.1}{unit}"),
        _ => "—".into(),
    }
}

/// A markdown section for the tracking results (empty without any).
pub fn tracks_markdown(tracks: &[&TrackEval]) -> String {
    if tracks.is_empty() {
        return String::new();
    }
    let mut out = String::from(
        "\n## Tracked points (paper Fig. 1)\n\nA patch of points chosen in one frame, found in every other frame by \
         nearest descriptor. Cycle error: how far each mark's own nearest descriptor back in the reference frame \
         lies from the point it started from (A→B→A; no ground truth needed). Error: the marks' distance from \
         the true positions, where coordinate maps were given.\n\n\
         | method | object | points | frames | cycle error, median | cycle ≤ 1 px | cycle ≤ 3 px | error, median | error ≤ 10 px |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for t in tracks {
        let s = t.summary();
        let tag = |k: &str| t.tags.get(k).cloned().unwrap_or_else(|| "—".into());
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            tag("method"),
            tag("object"),
            s.points,
            s.frames,
            cell(Some(s.cycle_median_px), " px"),
            cell(Some(s.cycle_within_1), " %"),
            cell(Some(s.cycle_within_3), " %"),
            cell(s.truth_median_px, " px"),
            cell(s.truth_within_10, " %"),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::track::result::FrameTrack;

    #[test]
    fn one_row_per_tracking_result() {
        assert_eq!(tracks_markdown(&[]), "");
        let t = TrackEval {
            tags: [("method".to_string(), "ours".to_string())].into_iter().collect(),
            points: 1,
            frames: vec![FrameTrack { video: "a".into(), index: 3, cycle_px: vec![2.0], truth_px: None }],
        };
        let md = tracks_markdown(&[&t]);
        assert!(md.contains("| ours | — | 1 | 1 | 2.0 px | 0.0 % | 100.0 % | — | — |"), "{md}");
    }
}
