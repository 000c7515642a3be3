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
        match l.background_weight {
            None => format!("contrastive loss, margin {}, {negatives} negatives", l.margin),
            Some(w) => {
                format!("contrastive loss, margin {}, {negatives} negatives, background ones × {w} apart", l.margin)
            }
        }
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
        averaged apart with their own weight), D the Euclidean distance of descriptors gathered at the \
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
        issues
    }

    fn run(p: &ContrastiveParams, _inputs: &Inputs, _ctx: &NodeContext) -> Result<Outputs, OpError> {
        let loss = ContrastiveLoss {
            margin: p.margin,
            hard_negatives: p.hard_negatives,
            non_match_weight: p.non_match_weight,
            background_weight: p.background_weight,
        };
        Ok(Outputs::new().with("loss", Value::new(LossValue(loss))))
    }
}
