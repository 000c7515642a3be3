//! Training: the `train.fit` operator (see [`fit`]) and its resumable state, and
//! `train.deeplab` and `train.flownet`, which train the networks of `segment.deeplab` and
//! `flow.flownet` (see [`deeplab`], [`flownet`]).

pub mod deeplab;
pub mod fit;
pub mod flownet;
pub mod heldout;
pub mod indices;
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

/// The end of `train.deeplab` and `train.flownet`: writes `loss.csv`, the held-out report
/// (`(file name, JSON)`, when there is one) and the checkpoint `file` into the node's
/// folder, each atomically, and returns the network as the node's `weights` output (the
/// checkpoint's bytes, serialised once).
pub fn finish<M: burn::module::Module>(
    ctx: &descry_graph::NodeContext,
    net: &M,
    csv: &str,
    report: Option<(&str, serde_json::Value)>,
    file: &str,
    network: &str,
) -> Result<descry_graph::Outputs, descry_graph::OpError> {
    use descry_graph::OpError;
    let dir = ctx.artifact_dir()?.to_path_buf();
    let write = |name: &str, bytes: &[u8]| {
        let path = dir.join(name);
        descry_graph::rundir::write_atomic(&path, bytes).map_err(|e| OpError::io("write", &path, e))
    };
    write("loss.csv", csv.as_bytes())?;
    if let Some((name, json)) = report {
        write(name, json.to_string().as_bytes())?;
    }
    let bytes = crate::learn::checkpoint::module_bytes(net).map_err(OpError::failed)?;
    write(file, &bytes)?;
    let weights = crate::weights::NetWeights { network: network.to_string(), bytes: std::sync::Arc::new(bytes) };
    Ok(descry_graph::Outputs::new().with("weights", descry_graph::Value::new(weights)))
}
