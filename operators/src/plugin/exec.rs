//! Out-of-process plugins (any language): descry starts a command, asks it for its
//! manifest, and for each node run starts it again and exchanges one request and one
//! answer over stdin/stdout.
//!
//! Framing (protocol 1): a message is one line of JSON (UTF-8, ending in `\n`) followed by
//! the raw samples of every buffer it lists, in order, each `height × width × channels`
//! samples of its `dtype` (`uint8` or `float32`, little-endian, C order — the layout of a
//! NumPy array of that shape). Requests: `{"protocol": 1, "request": "describe"}` → the
//! manifest (the native plugins' JSON format) as one line; `{"protocol": 1, "request":
//! "run", "op", "params", "inputs": [[{dtype, shape, index, index_to}, …] per input port]}`
//! + samples → `{"outputs": [[…] per output port]}` + samples, or `{"error": "…"}`.
//!
//! Every exchange has a timeout; a process that exits early, answers out of protocol or
//! times out fails with the tail of what it printed on stderr, and its process group is
//! always killed and reaped ([`process`]). An answer's buffers are checked against the
//! node's inputs before they become a value.

mod process;

use std::path::{Path, PathBuf};
use std::time::Duration;

use descry_graph::operator::{BoundOperator, OpSpec};
use descry_graph::params::ParamIssue;
use descry_graph::{Inputs, NodeContext, OpError, Operator, Outputs};
use descry_plugin::abi::{elem_bytes, RawBuffer, RawList, ELEM_F32};

use super::convert::{from_buffers, to_buffers};
use super::op::{complete_params, specs_from_manifest};
use super::PluginError;
use process::{exchange, item_bytes, ExchangeError};

/// The exec protocol version descry speaks.
pub const PROTOCOL: u64 = 1;

/// How to start an exec plugin.
#[derive(Clone, Debug)]
pub struct ExecCommand {
    /// Program and arguments.
    pub argv: Vec<String>,
    /// Working folder (the graph's folder: relative script paths work).
    pub dir: PathBuf,
    /// Longest wait for an answer.
    pub timeout: Duration,
}

impl ExecCommand {
    fn shown(&self) -> String {
        self.argv.join(" ")
    }
}

/// Starts `cmd`, asks for its manifest, and returns its operators.
pub fn load(cmd: &ExecCommand) -> Result<Vec<ExecOperator>, PluginError> {
    let path = PathBuf::from(cmd.shown());
    let request = serde_json::json!({"protocol": PROTOCOL, "request": "describe"});
    let answer = exchange(cmd, &request, Vec::new(), &|| false).map_err(|e| PluginError::Load {
        path: path.clone(),
        reason: match e {
            ExchangeError::Failed(reason) => reason,
            ExchangeError::Cancelled => "interrupted".into(),
        },
    })?;
    if answer.header["protocol"].as_u64() != Some(PROTOCOL) {
        return Err(PluginError::Descriptor {
            path,
            reason: format!(
                "its manifest speaks exec protocol {} (this descry speaks {PROTOCOL})",
                answer.header["protocol"]
            ),
        });
    }
    let manifest = answer.header.to_string();
    let specs = specs_from_manifest(&manifest, &format!("exec {}", cmd.shown()))
        .map_err(|reason| PluginError::Descriptor { path, reason })?;
    let fingerprint = fingerprint(cmd);
    super::manifests::remember(
        &super::manifests::store_dir(),
        &super::manifests::exec_identity(&fingerprint),
        &manifest,
    );
    Ok(specs
        .into_iter()
        .map(|spec| ExecOperator { spec, cmd: cmd.clone(), fingerprint: fingerprint.clone() })
        .collect())
}

/// The command line, with the content of every argument that names a file (the script):
/// an edited script gets new cache keys.
pub(crate) fn fingerprint(cmd: &ExecCommand) -> String {
    let mut parts = Vec::new();
    for arg in &cmd.argv {
        let path = cmd.dir.join(arg);
        match path.is_file().then(|| descry_graph::cache::key::file_sha256(&path)) {
            Some(Ok(digest)) => parts.push(format!("{arg}={digest}")),
            _ => parts.push(arg.clone()),
        }
    }
    parts.join(" ")
}

/// An operator served by an exec plugin.
pub struct ExecOperator {
    spec: OpSpec,
    cmd: ExecCommand,
    fingerprint: String,
}

impl Operator for ExecOperator {
    fn spec(&self) -> &OpSpec {
        &self.spec
    }

    fn fingerprint(&self) -> Option<String> {
        Some(self.fingerprint.clone())
    }

    fn bind(&self, params: &serde_json::Value) -> Result<Box<dyn BoundOperator>, Vec<ParamIssue>> {
        let params = complete_params(&self.spec, params)?;
        Ok(Box::new(BoundExec { params, spec: self.spec.clone(), cmd: self.cmd.clone() }))
    }
}

struct BoundExec {
    params: serde_json::Value,
    spec: OpSpec,
    cmd: ExecCommand,
}

impl BoundOperator for BoundExec {
    fn params(&self) -> serde_json::Value {
        self.params.clone()
    }

    /// The plugin interface passes no seed: a plugin that draws random numbers takes its
    /// seed as a param, which is part of the cache key.
    fn uses_seed(&self) -> bool {
        false
    }

    fn run(&self, inputs: &Inputs, ctx: &NodeContext) -> Result<Outputs, OpError> {
        ctx.check_cancelled()?;
        let mut headers = Vec::new();
        let mut payload = Vec::new();
        let mut frames: Vec<InputFrame> = Vec::new();
        for port in &self.spec.inputs {
            let mut items = Vec::new();
            if let Some(v) = inputs.value(&port.name)? {
                let owned = to_buffers(v)?;
                let list = owned.list();
                let raws = if list.count == 0 {
                    &[][..]
                } else {
                    unsafe { std::slice::from_raw_parts(list.items, list.count) }
                };
                for b in raws {
                    frames.push(InputFrame { index: b.index, height: b.height, width: b.width });
                    let dtype = if b.elem == ELEM_F32 { "float32" } else { "uint8" };
                    items.push(serde_json::json!({
                        "dtype": dtype, "shape": [b.height, b.width, b.channels], "index": b.index, "index_to": b.index_to
                    }));
                    // The value owning these bytes is alive in `owned` while we copy them.
                    payload.push(unsafe { b.contiguous() }.map_err(OpError::failed)?);
                }
            }
            headers.push(serde_json::Value::Array(items));
        }
        let request = serde_json::json!({
            "protocol": PROTOCOL, "request": "run", "op": self.spec.name, "params": self.params, "inputs": headers
        });
        let answer = match exchange(&self.cmd, &request, payload, &|| ctx.check_cancelled().is_err()) {
            Ok(answer) => answer,
            Err(ExchangeError::Cancelled) => return Err(OpError::Cancelled),
            Err(ExchangeError::Failed(why)) => return Err(OpError::failed(why)),
        };
        if let Some(e) = answer.header["error"].as_str() {
            return Err(OpError::failed(format!("exec plugin operator failed: {e}")));
        }
        let ports = answer.header["outputs"].as_array().ok_or_else(|| {
            OpError::failed(format!(
                "exec plugin `{}` spoke out of protocol: its answer has no `outputs`",
                self.cmd.shown()
            ))
        })?;
        if ports.len() != self.spec.outputs.len() {
            return Err(OpError::failed(format!(
                "exec plugin operator bug: it returned {} output lists for {} output ports",
                ports.len(),
                self.spec.outputs.len()
            )));
        }
        let mut data = answer.data.iter();
        let mut out = Outputs::new();
        for (port, items) in self.spec.outputs.iter().zip(ports) {
            let items = items.as_array().cloned().unwrap_or_default();
            let mut raws = Vec::with_capacity(items.len());
            for item in &items {
                let (elem, [w, h, c], len) = item_bytes(item).map_err(OpError::failed)?;
                check_item(&frames, &port.name, item, h, w).map_err(|e| {
                    OpError::failed(format!("exec plugin `{}` answered wrongly: {e}", self.cmd.shown()))
                })?;
                let bytes = data.next().ok_or_else(|| OpError::failed("exec plugin answer is missing samples"))?;
                let index = item["index"].as_u64().unwrap_or(0);
                raws.push(RawBuffer {
                    elem,
                    width: w,
                    height: h,
                    channels: c,
                    index,
                    index_to: item["index_to"].as_u64().unwrap_or(index),
                    data: bytes.as_ptr(),
                    stride: (w * c) as usize * elem_bytes(elem),
                    len,
                });
            }
            if raws.is_empty() && !port.required {
                continue;
            }
            let list = RawList { items: raws.as_ptr(), count: raws.len() };
            // The buffers point into `answer.data`, alive until the end of this function.
            out.set(&port.name, unsafe { from_buffers(port, &list) }?);
        }
        Ok(out)
    }
}

/// The frame index and size of one input buffer.
struct InputFrame {
    index: u64,
    height: u32,
    width: u32,
}

/// An answer's buffer must be for frames the inputs hold (`index`, `index_to`), at the size
/// of its input frame; otherwise the value would fail later, in another node.
fn check_item(frames: &[InputFrame], port: &str, item: &serde_json::Value, h: u32, w: u32) -> Result<(), String> {
    if frames.is_empty() {
        return Ok(());
    }
    let index = item["index"].as_u64().unwrap_or(0);
    let find = |i: u64| frames.iter().find(|f| f.index == i);
    for (key, i) in [("index", Some(index)), ("index_to", item["index_to"].as_u64())] {
        if let Some(i) = i.filter(|&i| find(i).is_none()) {
            // Several input ports may hold the same frames: each index once.
            let mut held: Vec<u64> = frames.iter().map(|f| f.index).collect();
            held.sort_unstable();
            held.dedup();
            let known: Vec<String> = held.iter().map(u64::to_string).collect();
            return Err(format!(
                "output `{port}` has a buffer with {key} {i}, a frame no input holds (the inputs hold frames {})",
                known.join(", ")
            ));
        }
    }
    match find(index) {
        Some(f) if (f.height, f.width) != (h, w) => Err(format!(
            "output `{port}` has a {w}×{h} buffer for frame {index}, whose input is {}×{}",
            f.width, f.height
        )),
        _ => Ok(()),
    }
}

/// Parses an exec entry of a graph's `plugins:` list (`{exec: [program, args…], timeout: s}`).
pub fn command(argv: Vec<String>, timeout_s: f64, graph_dir: &Path) -> ExecCommand {
    let max = descry_graph::spec::EXEC_TIMEOUT_MAX_S;
    // Validation refuses other timeouts; a NaN here falls back to the default.
    let timeout = Duration::try_from_secs_f64(timeout_s.clamp(0.001, max))
        .unwrap_or(Duration::from_secs_f64(descry_graph::spec::EXEC_TIMEOUT_S));
    ExecCommand { argv, dir: graph_dir.to_path_buf(), timeout }
}
