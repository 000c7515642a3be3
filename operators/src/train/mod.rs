//! Training: the `train.fit` operator (see [`fit`]) and its resumable state, and
//! `train.deeplab` and `train.flownet`, which train the networks of `segment.deeplab` and
//! `flow.flownet` (see [`deeplab`], [`flownet`]).

pub mod deeplab;
pub mod fit;
pub mod flownet;
pub mod state;

/// Checks of the params `train.deeplab` and `train.flownet` share: at least one epoch and
/// one `item` (frame, pair) per batch, a positive learning rate, a flip probability.
pub fn check_basics(epochs: usize, batch: usize, lr: f64, flip: f32, item: &str) -> Vec<descry_graph::ParamIssue> {
    use descry_graph::ParamIssue;
    let mut issues = Vec::new();
    if epochs == 0 {
        issues.push(ParamIssue::at("epochs", "train for at least one epoch"));
    }
    if batch == 0 {
        issues.push(ParamIssue::at("batch", format!("give at least one {item} per batch")));
    }
    if !(lr.is_finite() && lr > 0.0) {
        issues.push(ParamIssue::at("lr", "the learning rate must be positive"));
    }
    if !(0.0..=1.0).contains(&flip) {
        issues.push(ParamIssue::at("flip", "a probability, 0 to 1"));
    }
    issues
}
