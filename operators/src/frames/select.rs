//! `frames.select`: a time range and stride of a frame sequence (no pixels copied).

use descry_graph::{
    op_params, Inputs, NodeContext, OpError, Outputs, ParamIssue, PortSpec, TypedOperator, TypedValue, Value,
};

use crate::types::FrameSeq;

op_params! {
    /// Params of `frames.select`.
    pub struct SelectParams {
        /// Position (within the input sequence) of the first frame kept.
        start: usize = 0,
        /// Position one past the last frame kept; up to the end when absent.
        end: Option<usize> = None,
        /// Keep every `step`-th frame (e.g. 6 turns 30 fps into the paper's 5 fps).
        step: usize = 1,
    }
}

/// Keeps a range of frames with a stride.
pub struct FramesSelect;

impl TypedOperator for FramesSelect {
    type Params = SelectParams;
    const NAME: &'static str = "frames.select";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Keeps frames start..end with a stride, sharing the pixels of the input. \
        The frame rate, when known, is divided by the stride.";

    fn inputs() -> Vec<PortSpec> {
        vec![PortSpec::new("frames", FrameSeq::TYPE, "the sequence to select from")]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::new("frames", FrameSeq::TYPE, "the selected frames, original indices kept")]
    }

    fn check(p: &SelectParams) -> Vec<ParamIssue> {
        crate::frames::range_issues(p.start, p.end, p.step)
    }

    fn run(p: &SelectParams, inputs: &Inputs, _ctx: &NodeContext) -> Result<Outputs, OpError> {
        let seq = inputs.get::<FrameSeq>("frames")?;
        let end = p.end.unwrap_or(seq.len()).min(seq.len());
        let frames: Vec<_> = seq.frames.iter().take(end).skip(p.start).step_by(p.step).cloned().collect();
        if frames.is_empty() {
            return Err(OpError::with_help(
                format!("selection start {} end {end} step {} keeps none of {} frames", p.start, p.step, seq.len()),
                "lower `start` or raise `end`",
            ));
        }
        let fps = seq.fps.map(|f| f / p.step as f64);
        Ok(Outputs::new().with("frames", Value::new(FrameSeq { frames, fps, info: seq.info.clone() })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{run_op, synthetic_frames};

    #[test]
    fn selects_range_with_stride_and_shares_pixels() {
        let input = Value::new(synthetic_frames(10, 8, 6, Some(30.0)));
        let p = SelectParams { start: 2, end: Some(9), step: 3 };
        let out = run_op::<FramesSelect>(&p, vec![Some(input.clone())]).unwrap();
        let seq = out.get::<FrameSeq>().unwrap();
        assert_eq!(seq.frames.iter().map(|f| f.index).collect::<Vec<_>>(), vec![2, 5, 8]);
        assert_eq!(seq.fps, Some(10.0));
        let original = input.get::<FrameSeq>().unwrap();
        assert!(std::sync::Arc::ptr_eq(&seq.frames[0].image, &original.frames[2].image));
    }

    #[test]
    fn empty_selection_is_an_error() {
        let input = Value::new(synthetic_frames(3, 8, 6, None));
        let p = SelectParams { start: 5, ..Default::default() };
        assert!(run_op::<FramesSelect>(&p, vec![Some(input)]).is_err());
    }
}
