//! The plugin side of the ABI: builds the manifest, converts buffers, catches panics.

use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::OnceLock;

use crate::abi::{elem_bytes, RawBuffer, RawList, RawPlugin, RawResult, ABI_VERSION, ELEM_F32, ELEM_U8};
use crate::{Buffer, Op, Samples};

struct State {
    ops: Vec<Box<dyn Op>>,
    plugin: RawPlugin,
    _strings: [CString; 2],
}

// The raw pointers in `plugin` point into `_strings`, which live as long as the state.
unsafe impl Send for State {}
unsafe impl Sync for State {}

static STATE: OnceLock<State> = OnceLock::new();

fn manifest(ops: &[Box<dyn Op>]) -> String {
    let port =
        |p: &crate::Port| serde_json::json!({"name": p.name, "type": p.ty, "doc": p.doc, "required": p.required});
    let ops: Vec<serde_json::Value> = ops
        .iter()
        .map(|op| {
            serde_json::json!({
                "name": op.name(),
                "version": op.version(),
                "doc": op.doc(),
                "inputs": op.inputs().iter().map(port).collect::<Vec<_>>(),
                "outputs": op.outputs().iter().map(port).collect::<Vec<_>>(),
                "params": op.params().iter().map(|p| serde_json::json!({
                    "name": p.name, "type": p.ty, "default": p.default, "doc": p.doc
                })).collect::<Vec<_>>(),
            })
        })
        .collect();
    serde_json::json!({ "operators": ops }).to_string()
}

/// Implementation of [`crate::export_plugin!`]: the descriptor, built once.
#[doc(hidden)]
pub fn __entry(make: fn() -> Vec<Box<dyn Op>>) -> *const RawPlugin {
    let state = STATE.get_or_init(|| {
        let ops = make();
        let manifest = CString::new(manifest(&ops)).unwrap_or_default();
        let version = CString::new(env!("CARGO_PKG_VERSION")).unwrap_or_default();
        let plugin = RawPlugin {
            abi_version: ABI_VERSION,
            crate_version: version.as_ptr(),
            manifest: manifest.as_ptr(),
            run: run_op,
            free: free_result,
        };
        State { ops, plugin, _strings: [manifest, version] }
    });
    &state.plugin
}

/// Owned output buffers, kept alive until `free_result`.
struct Owned {
    _data: Vec<Samples>,
    _buffers: Vec<Vec<RawBuffer>>,
    lists: Vec<RawList>,
    error: Option<CString>,
}

fn error_result(message: String) -> RawResult {
    let owned = Box::new(Owned {
        _data: Vec::new(),
        _buffers: Vec::new(),
        lists: Vec::new(),
        error: Some(CString::new(message.replace('\0', " ")).unwrap_or_default()),
    });
    let error = owned.error.as_ref().map_or(std::ptr::null(), |e| e.as_ptr());
    RawResult { ports: std::ptr::null(), count: 0, error, owner: Box::into_raw(owned) as *mut c_void }
}

/// Copies a host buffer into an owned [`Buffer`].
///
/// # Safety
/// `b.data` must point to `b.len` readable bytes.
unsafe fn read_buffer(b: &RawBuffer) -> Result<Buffer, String> {
    let bytes = b.contiguous().map_err(|e| format!("host buffer {e}"))?;
    let samples = if b.elem == ELEM_F32 {
        Samples::F32(bytes.chunks_exact(4).map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]])).collect())
    } else {
        Samples::U8(bytes)
    };
    Ok(Buffer { width: b.width, height: b.height, channels: b.channels, index: b.index, index_to: b.index_to, samples })
}

unsafe extern "C" fn run_op(op: u32, params: *const c_char, inputs: *const RawList, n: usize) -> RawResult {
    let outcome = catch_unwind(AssertUnwindSafe(|| -> Result<Owned, String> {
        let state = STATE.get().ok_or("the plugin was not initialised")?;
        let op = state.ops.get(op as usize).ok_or_else(|| format!("no operator number {op}"))?;
        let text = if params.is_null() { "{}" } else { CStr::from_ptr(params).to_str().map_err(|e| e.to_string())? };
        let params: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("params: {e}"))?;
        let lists = if n == 0 { &[][..] } else { std::slice::from_raw_parts(inputs, n) };
        let mut ins = Vec::with_capacity(n);
        for l in lists {
            let items = if l.count == 0 { &[][..] } else { std::slice::from_raw_parts(l.items, l.count) };
            ins.push(items.iter().map(|b| read_buffer(b)).collect::<Result<Vec<_>, _>>()?);
        }
        let outs = op.run(&params, &ins)?;
        let mut data = Vec::new();
        let mut buffers = Vec::new();
        for port in outs {
            let mut raws = Vec::with_capacity(port.len());
            for b in port {
                let (elem, ptr, len) = match &b.samples {
                    Samples::U8(v) => (ELEM_U8, v.as_ptr(), v.len()),
                    Samples::F32(v) => (ELEM_F32, v.as_ptr() as *const u8, v.len() * 4),
                };
                raws.push(RawBuffer {
                    elem,
                    width: b.width,
                    height: b.height,
                    channels: b.channels,
                    index: b.index,
                    index_to: b.index_to,
                    data: ptr,
                    stride: b.width as usize * b.channels as usize * elem_bytes(elem),
                    len,
                });
                // Moving the Vec into `data` keeps its heap buffer (and `ptr`) in place.
                data.push(b.samples);
            }
            buffers.push(raws);
        }
        let lists = buffers.iter().map(|r| RawList { items: r.as_ptr(), count: r.len() }).collect();
        Ok(Owned { _data: data, _buffers: buffers, lists, error: None })
    }));
    let owned = match outcome {
        Ok(Ok(owned)) => owned,
        Ok(Err(message)) => return error_result(message),
        Err(panic) => {
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            return error_result(format!("operator panicked: {message}"));
        }
    };
    let owned = Box::new(owned);
    let (ports, count) = (owned.lists.as_ptr(), owned.lists.len());
    RawResult { ports, count, error: std::ptr::null(), owner: Box::into_raw(owned) as *mut c_void }
}

unsafe extern "C" fn free_result(result: RawResult) {
    if !result.owner.is_null() {
        drop(Box::from_raw(result.owner as *mut Owned));
    }
}
