//! The `track-eval` value: per tracked frame, how far each point's mark lies from where it
//! came back (the cycle A→B→A, no ground truth needed) and, with coordinate maps, from the
//! true position; and its statistics.

use std::collections::BTreeMap;

use descry_graph::value::{PortValue, TypedValue, ValueType};
use serde::Serialize;

/// One target frame of a tracking run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameTrack {
    /// Which video: `a` (the reference's) or `b` (the second).
    pub video: String,
    /// Source index of the frame.
    pub index: usize,
    /// Per patch point: the distance (px) between the point and where its mark's own nearest
    /// descriptor in the reference frame lies.
    pub cycle_px: Vec<f32>,
    /// Per patch point visible in this frame: the distance (px) of its mark from the true
    /// position (coordinate maps only).
    pub truth_px: Option<Vec<f32>>,
}

/// The statistics of a tracking run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrackSummary {
    /// Points in the patch.
    pub points: usize,
    /// Target frames.
    pub frames: usize,
    /// Median cycle error over every point of every frame (px).
    pub cycle_median_px: f64,
    /// Mean of the same (px).
    pub cycle_mean_px: f64,
    /// Share of points that come back within 1 px (%).
    pub cycle_within_1: f64,
    /// Share of points that come back within 3 px (%).
    pub cycle_within_3: f64,
    /// Median distance of the marks from the true positions (px), with coordinate maps.
    pub truth_median_px: Option<f64>,
    /// Share of visible points marked within 10 px of the true position (%).
    pub truth_within_10: Option<f64>,
}

/// The result of `eval.track`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrackEval {
    /// Free-form labels (`method`, `object`), shown by `report.paper`.
    pub tags: BTreeMap<String, String>,
    /// Points in the patch.
    pub points: usize,
    /// One entry per target frame.
    pub frames: Vec<FrameTrack>,
}

fn median(v: &mut [f32]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f32::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        f64::from(v[n / 2])
    } else {
        0.5 * (f64::from(v[n / 2 - 1]) + f64::from(v[n / 2]))
    }
}

fn share_within(v: &[f32], k: f32) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    100.0 * v.iter().filter(|&&e| e <= k).count() as f64 / v.len() as f64
}

impl TrackEval {
    /// Statistics pooled over every point of every target frame.
    pub fn summary(&self) -> TrackSummary {
        let mut cycle: Vec<f32> = self.frames.iter().flat_map(|f| f.cycle_px.iter().copied()).collect();
        let truth: Option<Vec<f32>> = self
            .frames
            .iter()
            .any(|f| f.truth_px.is_some())
            .then(|| self.frames.iter().filter_map(|f| f.truth_px.as_ref()).flatten().copied().collect());
        let cycle_mean_px = if cycle.is_empty() {
            f64::NAN
        } else {
            cycle.iter().map(|&e| f64::from(e)).sum::<f64>() / cycle.len() as f64
        };
        TrackSummary {
            points: self.points,
            frames: self.frames.len(),
            cycle_within_1: share_within(&cycle, 1.0),
            cycle_within_3: share_within(&cycle, 3.0),
            cycle_median_px: median(&mut cycle),
            cycle_mean_px,
            truth_within_10: truth.as_ref().map(|t| share_within(t, 10.0)),
            truth_median_px: truth.map(|mut t| median(&mut t)),
        }
    }
}

impl PortValue for TrackEval {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let s = self.summary();
        let truth = match (s.truth_median_px, s.truth_within_10) {
            (Some(m), Some(w)) => format!(", error to the truth median {m:.1} px (≤ 10 px {w:.0} %)"),
            _ => String::new(),
        };
        format!(
            "tracking: {} points in {} frames, cycle error A→B→A median {:.1} px (≤ 1 px {:.0} %, ≤ 3 px {:.0} %){truth}",
            s.points, s.frames, s.cycle_median_px, s.cycle_within_1, s.cycle_within_3
        )
    }
}

impl TypedValue for TrackEval {
    const TYPE: ValueType = ValueType {
        name: "track-eval",
        doc: "points tracked through frames by nearest descriptor: cycle errors A→B→A and, with ground truth, errors",
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pooled_statistics_and_the_summary_line() {
        let frame = |cycle: Vec<f32>, truth: Option<Vec<f32>>| FrameTrack {
            video: "a".into(),
            index: 1,
            cycle_px: cycle,
            truth_px: truth,
        };
        let e = TrackEval {
            tags: BTreeMap::new(),
            points: 2,
            frames: vec![frame(vec![0.0, 2.0], Some(vec![1.0])), frame(vec![4.0, 10.0], Some(vec![20.0, 3.0]))],
        };
        let s = e.summary();
        assert_eq!((s.points, s.frames), (2, 2));
        assert_eq!((s.cycle_median_px, s.cycle_mean_px), (3.0, 4.0));
        assert_eq!((s.cycle_within_1, s.cycle_within_3), (25.0, 50.0));
        assert_eq!(s.truth_median_px, Some(3.0));
        assert!((s.truth_within_10.unwrap() - 200.0 / 3.0).abs() < 1e-9);
        let text = PortValue::summary(&e);
        assert!(text.contains("cycle error A→B→A median 3.0 px (≤ 1 px 25 %, ≤ 3 px 50 %)"), "{text}");
        assert!(text.contains("error to the truth median 3.0 px"), "{text}");
        let no_truth = TrackEval { frames: vec![frame(vec![1.0], None)], ..e };
        assert_eq!(no_truth.summary().truth_median_px, None);
        assert!(!PortValue::summary(&no_truth).contains("truth"));
    }
}
