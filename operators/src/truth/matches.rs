//! `truth.matches`: ground-truth correspondences for frame pairs, from coordinate maps.

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};
use serde::{Deserialize, Serialize};

use crate::rng::Rng;
use crate::truth::correspondences;
use crate::types::{CoordSeq, KeypointSeq, MatchSet, PairMatches, PixelMatch, Split};

/// How frame pairs are chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PairMode {
    /// (i, i + gap) for every i.
    #[default]
    Consecutive,
    /// `count` random pairs of distinct frames.
    Random,
}

op_params! {
    /// Params of `truth.matches`.
    pub struct MatchParams {
        /// How pairs are chosen: consecutive or random.
        pairs: PairMode = PairMode::Consecutive,
        /// Frame distance of consecutive pairs (0 pairs equal positions of two videos, with `coords_b`).
        gap: usize = 1,
        /// Number of random pairs.
        count: usize = 20,
        /// Query pixels per pair, sampled on A's object; 0 queries every object pixel.
        queries: usize = 1000,
        /// Largest distance between a point and its match, in pixel footprints on the surface around the query.
        tolerance: f32 = 1.5,
        /// Frames A are drawn from: any, train or test (the source's split of each frame).
        a_split: SplitChoice = SplitChoice::Any,
        /// Frames B are drawn from: any, train or test.
        b_split: SplitChoice = SplitChoice::Any,
    }
}

/// A split filter for the frames of pairs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitChoice {
    /// Every frame.
    #[default]
    Any,
    /// Frames of the train split.
    Train,
    /// Frames of the test split.
    Test,
}

impl SplitChoice {
    fn keeps(self, split: Option<Split>) -> bool {
        match self {
            SplitChoice::Any => true,
            SplitChoice::Train => split == Some(Split::Train),
            SplitChoice::Test => split == Some(Split::Test),
        }
    }
}

/// The positions (in A's and B's sequences) of the frame pairs to match.
fn choose_pairs(p: &MatchParams, ca: &[usize], cb: &[usize], across: bool, rng: &mut Rng) -> Vec<(usize, usize)> {
    match p.pairs {
        PairMode::Consecutive => {
            let gap = p.gap;
            ca.iter().filter_map(|&a| cb.contains(&(a + gap)).then_some((a, a + gap))).collect()
        }
        PairMode::Random if !across && ca == cb => {
            let m = ca.len();
            if m < 2 {
                return Vec::new();
            }
            (0..p.count)
                .map(|_| {
                    let a = rng.below(m);
                    let b = (a + 1 + rng.below(m - 1)) % m;
                    (ca[a], ca[b])
                })
                .collect()
        }
        PairMode::Random => {
            if ca.is_empty() || cb.is_empty() || (!across && cb.len() == 1 && ca == cb) {
                return Vec::new();
            }
            let mut pairs = Vec::with_capacity(p.count);
            while pairs.len() < p.count {
                let a = ca[rng.below(ca.len())];
                let b = cb[rng.below(cb.len())];
                if across || a != b {
                    pairs.push((a, b));
                } else if cb.len() == 1 && ca.len() == 1 {
                    break;
                }
            }
            pairs
        }
    }
}

/// Exact correspondences between frame pairs.
pub struct TruthMatches;

impl TypedOperator for TruthMatches {
    type Params = MatchParams;
    const NAME: &'static str = "truth.matches";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Finds, for query pixels of frame A, the pixel of frame B that sees the nearest surface \
        point (object coordinates), for any pair of frames — not only consecutive ones. Points farther than \
        `tolerance` pixel footprints from every point seen in B are marked not visible. Pairs are processed in parallel, each with a \
        spatial grid over B's surface. With `coords_b`, B frames come from a second video of the same object (the \
        paper's different-background pairs); `a_split`/`b_split` draw A and B from the train or test split \
        (Train-Train, Train-Test, Test-Test); with `keypoints`, the queries are A's keypoints on the object.";

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::new(
                "coords",
                CoordSeq::TYPE,
                "object-coordinate maps of the frames (A's, and B's without coords_b)",
            ),
            PortSpec::optional(
                "coords_b",
                CoordSeq::TYPE,
                "coordinate maps of a second video of the object: B frames come from it (pairs across videos)",
            ),
            PortSpec::optional(
                "keypoints",
                KeypointSeq::TYPE,
                "keypoints of A's frames: the queries are A's keypoints on the object instead of random pixels",
            ),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("matches", MatchSet::TYPE, "per pair: query pixels of A and their matches in B")]
    }

    fn check(p: &MatchParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();

        if !(p.tolerance > 0.0 && p.tolerance.is_finite()) {
            issues.push(ParamIssue::at("tolerance", "`tolerance` must be a positive distance"));
        }
        issues
    }

    fn uses_seed(_: &MatchParams) -> bool {
        // Random pairs and query subsets.
        true
    }

    fn run(p: &MatchParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let coords = inputs.get::<CoordSeq>("coords")?;
        let other = inputs.optional::<CoordSeq>("coords_b")?;
        let keypoints = inputs.optional::<KeypointSeq>("keypoints")?;
        let across = other.is_some();
        let coords_b = other.unwrap_or(coords);
        if p.gap == 0 && !across && p.pairs == PairMode::Consecutive {
            return Err(OpError::with_help(
                "`gap: 0` pairs every frame with itself",
                "use `gap` ≥ 1, or wire `coords_b` to pair frames of two videos at equal positions",
            ));
        }
        let candidates = |seq: &CoordSeq, choice: SplitChoice| -> Vec<usize> {
            (0..seq.maps.len()).filter(|&k| choice.keeps(seq.split(k))).collect()
        };
        let (ca, cb) = (candidates(coords, p.a_split), candidates(coords_b, p.b_split));
        let mut rng = Rng::new(ctx.seed());
        let pairs = choose_pairs(p, &ca, &cb, across, &mut rng);
        if pairs.is_empty() {
            return Err(OpError::with_help(
                format!(
                    "no frame pair: {} frames of A ({:?} split), {} of B ({:?} split), {:?} pairs with gap {}",
                    ca.len(),
                    p.a_split,
                    cb.len(),
                    p.b_split,
                    p.pairs,
                    p.gap
                ),
                "give at least two frames (more than `gap`); split filters need a source that records splits \
                 (source.render, source.dataset)",
            ));
        }
        let keypoint_frames = keypoints.map(|k| {
            k.indices.iter().zip(&k.frames).map(|(&i, f)| (i, f.clone())).collect::<std::collections::HashMap<_, _>>()
        });
        let result = ctx.map_items(&pairs, "matching", |k, &(a, b)| {
            let (ma, mb) = (&coords.maps[a], &coords_b.maps[b]);
            let on_object: Vec<[u32; 2]> = match &keypoint_frames {
                None => (0..ma.height)
                    .flat_map(|y| (0..ma.width).map(move |x| [x, y]))
                    .filter(|&[x, y]| ma.get(x, y).is_some())
                    .collect(),
                Some(frames) => {
                    let list = frames.get(&coords.indices[a]).ok_or_else(|| {
                        OpError::with_help(
                            format!("frame {} has no keypoints", coords.indices[a]),
                            "detect keypoints on the frames the coordinate maps belong to",
                        )
                    })?;
                    let mut px: Vec<[u32; 2]> = list
                        .iter()
                        .map(|kp| kp.pixel(ma.width, ma.height))
                        .filter(|&[x, y]| ma.get(x, y).is_some())
                        .collect();
                    px.sort_unstable_by_key(|&[x, y]| (y, x));
                    px.dedup();
                    px
                }
            };
            let queries: Vec<[u32; 2]> = if p.queries == 0 || p.queries >= on_object.len() {
                on_object
            } else {
                let mut r = Rng::new(ctx.item_seed(k));
                let mut idx = r.sample_indices(on_object.len(), p.queries);
                idx.sort_unstable();
                idx.into_iter().map(|i| on_object[i]).collect()
            };
            let found = correspondences(ma, mb, &queries, p.tolerance);
            let matches = queries.into_iter().zip(found).map(|(a, b)| PixelMatch { a, b }).collect();
            Ok(PairMatches { a: coords.indices[a], b: coords_b.indices[b], matches })
        })?;
        Ok(Outputs::new().with("matches", Value::new(MatchSet { pairs: result, across })))
    }
}
