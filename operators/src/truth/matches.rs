//! `truth.matches`: ground-truth correspondences for frame pairs, from coordinate maps.

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};
use serde::{Deserialize, Serialize};

use crate::rng::Rng;
use crate::truth::correspondences;
use crate::types::{CoordSeq, MatchSet, PairMatches, PixelMatch};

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
        /// Frame distance of consecutive pairs.
        gap: usize = 1,
        /// Number of random pairs.
        count: usize = 20,
        /// Query pixels per pair, sampled on A's object; 0 queries every object pixel.
        queries: usize = 1000,
        /// Largest distance between a point and its match, in pixel footprints on the surface around the query.
        tolerance: f32 = 1.5,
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
        spatial grid over B's surface.";

    fn inputs() -> Vec<PortSpec> {
        vec![PortSpec::new("coords", CoordSeq::TYPE, "object-coordinate maps of the frames")]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("matches", MatchSet::TYPE, "per pair: query pixels of A and their matches in B")]
    }

    fn check(p: &MatchParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if p.gap == 0 {
            issues.push(ParamIssue::at("gap", "`gap` must be at least 1"));
        }
        if !(p.tolerance > 0.0 && p.tolerance.is_finite()) {
            issues.push(ParamIssue::at("tolerance", "`tolerance` must be a positive distance"));
        }
        issues
    }

    fn run(p: &MatchParams, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        let coords = inputs.get::<CoordSeq>("coords")?;
        let n = coords.maps.len();
        let mut rng = Rng::new(ctx.seed);
        let pairs: Vec<(usize, usize)> = match p.pairs {
            PairMode::Consecutive => (0..n.saturating_sub(p.gap)).map(|i| (i, i + p.gap)).collect(),
            PairMode::Random if n >= 2 => (0..p.count)
                .map(|_| {
                    let a = rng.below(n);
                    let b = (a + 1 + rng.below(n - 1)) % n;
                    (a, b)
                })
                .collect(),
            PairMode::Random => Vec::new(),
        };
        if pairs.is_empty() {
            return Err(OpError::with_help(
                format!("{n} frames give no pair"),
                "give at least two frames (more than `gap`)",
            ));
        }
        let result = ctx.map_items(&pairs, "matching", |k, &(a, b)| {
            let (ma, mb) = (&coords.maps[a], &coords.maps[b]);
            let on_object: Vec<[u32; 2]> = (0..ma.height)
                .flat_map(|y| (0..ma.width).map(move |x| [x, y]))
                .filter(|&[x, y]| ma.get(x, y).is_some())
                .collect();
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
            Ok(PairMatches { a: coords.indices[a], b: coords.indices[b], matches })
        })?;
        Ok(Outputs::new().with("matches", Value::new(MatchSet { pairs: result })))
    }
}
