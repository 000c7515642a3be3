//! A sampled pair's pixels as the flat indices the contrastive loss gathers by.

use crate::learn::loss::SampleIndices;
use crate::types::{PairSamples, SamplePx};

/// The flat indices (y · width + x) of a sampled pair's matches and non-matches, for images
/// of width `width`; non-matches in the order of [`PairSamples::non_matches`].
pub fn sample_indices(p: &PairSamples, width: u32) -> SampleIndices {
    let index = |[x, y]: SamplePx| i64::from(y) * i64::from(width) + i64::from(x);
    let flat = |v: &[SamplePx]| v.iter().copied().map(index).collect();
    let n = p.non_match_b.len();
    let (mut non_match_a, mut non_match_b, mut non_match_background) =
        (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    for (a, b, on_background) in p.non_matches() {
        non_match_a.push(index(a));
        non_match_b.push(index(b));
        non_match_background.push(on_background);
    }
    SampleIndices {
        match_a: flat(&p.match_a),
        match_b: flat(&p.match_b),
        non_match_a,
        non_match_b,
        non_match_background,
    }
}
