//! `loss.contrastive`: the paper's pixelwise contrastive loss, as a value for `train.fit`.

use descry_graph::value::{PortValue, TypedValue, ValueType};
use descry_graph::{op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, Value};

use crate::learn::loss::ContrastiveLoss;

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
        text
    }
}

impl TypedValue for LossValue {
    const TYPE: ValueType = ValueType { name: "loss", doc: "a training loss and its settings" };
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
        sample pixels on the backend. Wire it into `train.fit`.";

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
        issues
    }

    fn run(p: &ContrastiveParams, _inputs: &Inputs, _ctx: &NodeContext) -> Result<Outputs, OpError> {
        let loss = ContrastiveLoss {
            margin: p.margin,
            hard_negatives: p.hard_negatives,
            non_match_weight: p.non_match_weight,
            background_weight: p.background_weight,
            background_margin: p.background_margin,
        };
        Ok(Outputs::new().with("loss", Value::new(LossValue(loss))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    }
}
