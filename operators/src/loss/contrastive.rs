//! `loss.contrastive`: the paper's pixelwise contrastive loss, as a value for `train.fit`.

use descry_graph::cache::{ByteReader, ByteWriter, CodecError, ValueCodec};
use descry_graph::value::{PortValue, TypedValue, ValueType};
use descry_graph::{op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, Value};

use crate::learn::loss::{ContrastiveLoss, SoftmaxTerm};
use crate::types::codec;

op_params! {
    /// Params of `loss.contrastive`.
    pub struct ContrastiveParams {
        /// Margin M: non-matches closer than M in descriptor space are pushed apart.
        margin: f32 = 0.5,
        /// Average the non-match term over hard negatives only (Dense Object Nets) instead of all.
        hard_negatives: bool = false,
        /// Weight of the non-match term relative to the match term.
        non_match_weight: f32 = 1.0,
        /// Unset (the paper's recipe): one mean over all non-matches. A number w: the
        /// non-match term is the mean over the non-matches on the object plus w times the mean
        /// over those on the background (`sample.pairs`' `background_non_matches`), each over
        /// its own hard negatives with `hard_negatives` (Dense Object Nets' split).
        background_weight: Option<f32> = None,
        /// Unset: every non-match has `margin`. A distance: the margin of the non-matches on
        /// the background (`sample.pairs`' `background_non_matches`), e.g. larger than
        /// `margin`, to push the background's descriptors further from the object's than the
        /// object's own non-matches are pushed.
        background_margin: Option<f32> = None,
        /// Weight of the softmax term: for each query match, −log of the true match's share of
        /// a softmax of −D²/τ over every pixel of B (the cross-entropy form of the
        /// false-positive percentile; all of B's pixels at once, where the non-match term sees
        /// a sample). 0 (the paper's recipe) adds no term and computes nothing.
        softmax_weight: f32 = 0.0,
        /// With `softmax_weight`: matches per pair used as its queries (evenly spaced through
        /// the pair's matches). Memory per pair: queries × B's pixels × a few floats (128 at
        /// 640×480: about 160 MB a copy).
        softmax_queries: usize = 128,
        /// With `softmax_weight`: the temperature τ, in squared descriptor distance (unit
        /// descriptors lie 0–4 apart); smaller makes the term sharper.
        softmax_temperature: f32 = 0.1,
    }
}

/// The loss a `train.fit` node minimises.
pub struct LossValue(pub ContrastiveLoss);

impl PortValue for LossValue {
    fn value_type(&self) -> ValueType {
        Self::TYPE
    }
    fn summary(&self) -> String {
        let l = &self.0;
        let negatives = if l.hard_negatives { "hard" } else { "all" };
        let mut text = format!("contrastive loss, margin {}, {negatives} negatives", l.margin);
        if let Some(w) = l.background_weight {
            text.push_str(&format!(", background ones × {w} apart"));
        }
        if let Some(m) = l.background_margin {
            text.push_str(&format!(", background margin {m}"));
        }
        if let Some(t) = l.softmax {
            text.push_str(&format!(
                ", softmax over B × {} ({} queries a pair, τ {})",
                t.weight, t.queries, t.temperature
            ));
        }
        text
    }
}

impl TypedValue for LossValue {
    const TYPE: ValueType = ValueType { name: "loss", doc: "a training loss and its settings" };
}

/// Cache codec of [`LossValue`]: the settings as JSON.
pub fn loss_codec() -> std::sync::Arc<dyn ValueCodec> {
    codec::from_fns(1, put_loss, get_loss)
}

fn put_loss(v: &LossValue, w: &mut ByteWriter) {
    w.str(&serde_json::to_string(&v.0).unwrap_or_default());
}

fn get_loss(r: &mut ByteReader<'_>) -> Result<LossValue, CodecError> {
    serde_json::from_str(&r.str()?).map(LossValue).map_err(|e| CodecError(format!("loss settings: {e}")))
}

/// Declares the pixelwise contrastive loss.
pub struct LossContrastive;

impl TypedOperator for LossContrastive {
    type Params = ContrastiveParams;
    const NAME: &'static str = "loss.contrastive";
    const VERSION: u32 = 1;
    const DOC: &'static str = "The pixelwise contrastive loss: D² averaged over matches plus max(0, M − D)² averaged \
        over non-matches (or over the hard negatives only; optionally the background non-matches \
        averaged apart with their own weight, and with a margin of their own), D the Euclidean distance of descriptors gathered at the \
        sample pixels on the backend; optionally plus a softmax term that ranks each query's true match against every pixel \
        of B (`softmax_weight`). Wire it into `train.fit`.";

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("loss", LossValue::TYPE, "the loss with its settings")]
    }

    fn check(p: &ContrastiveParams) -> Vec<ParamIssue> {
        let mut issues = Vec::new();
        if !(p.margin.is_finite() && p.margin > 0.0) {
            issues.push(ParamIssue::at("margin", "`margin` must be a positive distance"));
        }
        if !(p.non_match_weight.is_finite() && p.non_match_weight >= 0.0) {
            issues.push(ParamIssue::at("non_match_weight", "the weight must be ≥ 0"));
        }
        if p.background_weight.is_some_and(|w| !(w.is_finite() && w >= 0.0)) {
            issues.push(ParamIssue::at("background_weight", "the weight must be ≥ 0 (or unset: one mean over all)"));
        }
        if p.background_margin.is_some_and(|m| !(m.is_finite() && m > 0.0)) {
            issues.push(ParamIssue::at(
                "background_margin",
                "`background_margin` must be a positive distance (or unset: the background non-matches have `margin`)",
            ));
        }
        if !(p.softmax_weight.is_finite() && p.softmax_weight >= 0.0) {
            issues.push(ParamIssue::at("softmax_weight", "the weight must be ≥ 0 (0: no softmax term)"));
        }
        if p.softmax_queries == 0 {
            issues.push(ParamIssue::at("softmax_queries", "at least one query per pair (e.g. 128)"));
        }
        if !(p.softmax_temperature.is_finite() && p.softmax_temperature > 0.0) {
            issues.push(ParamIssue::at("softmax_temperature", "the temperature must be positive (e.g. 0.1)"));
        }
        issues
    }

    fn run(p: &ContrastiveParams, _inputs: &Inputs, _ctx: &NodeContext) -> Result<Outputs, OpError> {
        let loss = loss_of(p);
        Ok(Outputs::new().with("loss", Value::new(LossValue(loss))))
    }
}

/// The loss a node with params `p` declares.
fn loss_of(p: &ContrastiveParams) -> ContrastiveLoss {
    ContrastiveLoss {
        margin: p.margin,
        hard_negatives: p.hard_negatives,
        non_match_weight: p.non_match_weight,
        background_weight: p.background_weight,
        background_margin: p.background_margin,
        softmax: (p.softmax_weight > 0.0).then_some(SoftmaxTerm {
            weight: p.softmax_weight,
            queries: p.softmax_queries,
            temperature: p.softmax_temperature,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_loss_settings_round_trip_through_the_cache() {
        let loss = ContrastiveLoss {
            margin: 0.25,
            hard_negatives: true,
            non_match_weight: 2.0,
            background_weight: Some(3.0),
            background_margin: Some(1.0),
            softmax: Some(SoftmaxTerm { weight: 0.1, queries: 64, temperature: 0.2 }),
        };
        let mut w = ByteWriter::new();
        loss_codec().encode(&Value::new(LossValue(loss)), &mut w).unwrap();
        let bytes = w.into_bytes();
        let back = loss_codec().decode(&mut ByteReader::new(&bytes)).unwrap();
        assert_eq!(back.get::<LossValue>().unwrap().0, loss);
        assert!(loss_codec().decode(&mut ByteReader::new(&bytes[..bytes.len() - 1])).is_err());
    }

    #[test]
    fn check_names_the_bad_margin() {
        let bad = |p: ContrastiveParams| LossContrastive::check(&p).into_iter().map(|i| i.message).collect::<Vec<_>>();
        assert!(bad(ContrastiveParams::default()).is_empty());
        let ok =
            ContrastiveParams { background_weight: Some(10.0), background_margin: Some(1.0), ..Default::default() };
        assert!(bad(ok).is_empty());
        for m in [0.0, -1.0, f32::NAN] {
            let issues = bad(ContrastiveParams { background_margin: Some(m), ..Default::default() });
            assert_eq!(issues.len(), 1, "{m}: {issues:?}");
            assert!(issues[0].contains("`background_margin` must be a positive distance"), "{}", issues[0]);
        }
        let issues = bad(ContrastiveParams {
            softmax_weight: -1.0,
            softmax_queries: 0,
            softmax_temperature: 0.0,
            ..Default::default()
        });
        assert_eq!(issues.len(), 3, "{issues:?}");
        assert!(issues[0].contains("≥ 0") && issues[1].contains("query") && issues[2].contains("temperature"));
    }

    #[test]
    fn the_softmax_term_is_added_only_with_a_weight() {
        let loss = |p: ContrastiveParams| loss_of(&p);
        assert_eq!(loss(ContrastiveParams::default()).softmax, None);
        let on = loss(ContrastiveParams { softmax_weight: 0.05, softmax_queries: 64, ..Default::default() });
        assert_eq!(on.softmax, Some(SoftmaxTerm { weight: 0.05, queries: 64, temperature: 0.1 }));
        assert!(LossValue(on).summary().contains("softmax over B × 0.05 (64 queries a pair, τ 0.1)"));
    }
}
