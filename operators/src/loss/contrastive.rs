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
        format!("contrastive loss, margin {}, {} negatives", l.margin, if l.hard_negatives { "hard" } else { "all" })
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
        over non-matches (or over the hard negatives only), D the Euclidean distance of descriptors gathered at the \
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
        issues
    }

    fn run(p: &ContrastiveParams, _inputs: &Inputs, _ctx: &NodeContext) -> Result<Outputs, OpError> {
        let loss = ContrastiveLoss {
            margin: p.margin,
            hard_negatives: p.hard_negatives,
            non_match_weight: p.non_match_weight,
        };
        Ok(Outputs::new().with("loss", Value::new(LossValue(loss))))
    }
}
