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
//! times out fails with what it printed on stderr, and is always killed and reaped.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use descry_graph::operator::{BoundOperator, OpSpec};
use descry_graph::params::ParamIssue;
use descry_graph::{Inputs, NodeContext, OpError, Operator, Outputs};
use descry_plugin::abi::{elem_bytes, RawBuffer, RawList, ELEM_F32, ELEM_U8};

use super::convert::{from_buffers, to_buffers};
use super::op::{complete_params, specs_from_manifest};
use super::PluginError;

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

/// A running plugin process, killed and reaped when dropped.
struct Process {
    child: Child,
}

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// An answer: its header and the samples that followed it.
struct Answer {
    header: serde_json::Value,
    data: Vec<Vec<u8>>,
}

fn item_bytes(item: &serde_json::Value) -> Result<(u32, [u32; 3], usize), String> {
    let elem = match item["dtype"].as_str() {
        Some("uint8") => ELEM_U8,
        Some("float32") => ELEM_F32,
        other => return Err(format!("dtype {other:?} (expected \"uint8\" or \"float32\")")),
    };
    let shape: Vec<u64> =
        item["shape"].as_array().map(|a| a.iter().filter_map(|v| v.as_u64()).collect()).unwrap_or_default();
    let [h, w, c] = shape[..] else {
        return Err(format!("shape {} (expected [height, width, channels])", item["shape"]));
    };
    Ok((elem, [w as u32, h as u32, c as u32], (h * w * c) as usize * elem_bytes(elem)))
}

fn wait_briefly(child: &mut Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let start = std::time::Instant::now();
    while start.elapsed() < limit {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

/// Runs one exchange: writes `request` (+ `payload`) and reads the answer, within the timeout.
fn exchange(cmd: &ExecCommand, request: &serde_json::Value, payload: Vec<Vec<u8>>) -> Result<Answer, String> {
    let (program, args) = cmd.argv.split_first().ok_or("an exec plugin needs a command")?;
    let child = Command::new(program)
        .args(args)
        .current_dir(&cmd.dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start `{}`: {e}", cmd.shown()))?;
    let mut process = Process { child };
    let mut stdin = process.child.stdin.take().ok_or("no stdin")?;
    let stdout = process.child.stdout.take().ok_or("no stdout")?;
    let mut stderr = process.child.stderr.take().ok_or("no stderr")?;
    let line = format!("{request}\n");
    let writer = std::thread::spawn(move || -> std::io::Result<()> {
        stdin.write_all(line.as_bytes())?;
        for p in payload {
            stdin.write_all(&p)?;
        }
        stdin.flush()
        // Dropping stdin closes it: the plugin sees the end of its input.
    });
    let err_reader = std::thread::spawn(move || {
        let mut text = String::new();
        let _ = stderr.read_to_string(&mut text);
        text
    });
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut reader = BufReader::new(stdout);
        let mut read = || -> Result<Answer, String> {
            let mut line = String::new();
            let n = reader.read_line(&mut line).map_err(|e| format!("cannot read its answer: {e}"))?;
            if n == 0 {
                return Err("EOF".into());
            }
            let header: serde_json::Value = serde_json::from_str(line.trim_end()).map_err(|_| {
                let shown: String = line.trim_end().chars().take(120).collect();
                format!("it spoke out of protocol: expected one line of JSON, got `{shown}`")
            })?;
            let mut data = Vec::new();
            if let Some(ports) = header["outputs"].as_array() {
                for item in ports.iter().flat_map(|p| p.as_array().into_iter().flatten()) {
                    let (_, _, len) = item_bytes(item).map_err(|e| format!("it spoke out of protocol: {e}"))?;
                    let mut buf = vec![0u8; len];
                    reader.read_exact(&mut buf).map_err(|_| {
                        format!("it spoke out of protocol: its answer announced {len} bytes of samples it did not send")
                    })?;
                    data.push(buf);
                }
            }
            Ok(Answer { header, data })
        };
        let _ = tx.send(read());
    });
    let outcome = rx.recv_timeout(cmd.timeout);
    let result = match outcome {
        Ok(Ok(answer)) => Ok(answer),
        Ok(Err(e)) => {
            // Give it a moment to exit so its status and stderr are known; a process that
            // lingers after breaking the protocol is killed (by `drop`).
            let status = wait_briefly(&mut process.child, Duration::from_secs(2));
            drop(process);
            let stderr = err_reader.join().unwrap_or_default();
            let tail: Vec<&str> = stderr.lines().rev().take(6).collect::<Vec<_>>().into_iter().rev().collect();
            let status = status.map(|s| s.to_string()).unwrap_or_else(|| "still running; killed".into());
            let why = if e == "EOF" { format!("it exited ({status}) before answering") } else { e };
            return Err(format!(
                "exec plugin `{}`: {why}{}",
                cmd.shown(),
                if tail.is_empty() { String::new() } else { format!("; its stderr ends:\n  {}", tail.join("\n  ")) }
            ));
        }
        Err(_) => Err(format!("exec plugin `{}` did not answer within {:?}; it was killed", cmd.shown(), cmd.timeout)),
    };
    drop(process);
    let _ = writer.join();
    result
}

/// Starts `cmd`, asks for its manifest, and returns its operators.
pub fn load(cmd: &ExecCommand) -> Result<Vec<ExecOperator>, PluginError> {
    let path = PathBuf::from(cmd.shown());
    let answer = exchange(cmd, &serde_json::json!({"protocol": PROTOCOL, "request": "describe"}), Vec::new())
        .map_err(|reason| PluginError::Load { path: path.clone(), reason })?;
    if answer.header["protocol"].as_u64() != Some(PROTOCOL) {
        return Err(PluginError::Descriptor {
            path,
            reason: format!(
                "its manifest speaks exec protocol {} (this descry speaks {PROTOCOL})",
                answer.header["protocol"]
            ),
        });
    }
    let specs = specs_from_manifest(&answer.header.to_string(), &format!("exec {}", cmd.shown()))
        .map_err(|reason| PluginError::Descriptor { path, reason })?;
    let fingerprint = fingerprint(cmd);
    Ok(specs
        .into_iter()
        .map(|spec| ExecOperator { spec, cmd: cmd.clone(), fingerprint: fingerprint.clone() })
        .collect())
}

/// The command line, with the content of every argument that names a file (the script):
/// an edited script gets new cache keys.
fn fingerprint(cmd: &ExecCommand) -> String {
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
        let answer = exchange(&self.cmd, &request, payload).map_err(OpError::failed)?;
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

/// Parses an exec entry of a graph's `plugins:` list (`{exec: [program, args…], timeout: s}`).
pub fn command(argv: Vec<String>, timeout_s: f64, graph_dir: &Path) -> ExecCommand {
    ExecCommand { argv, dir: graph_dir.to_path_buf(), timeout: Duration::from_secs_f64(timeout_s.max(0.001)) }
}
