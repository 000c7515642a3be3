//! descry-plugin: what a plugin author depends on to add operators to descry without
//! rebuilding it. [`abi`] is the stable C interface (versioned, plain buffers and JSON);
//! the rest makes writing an operator about as short as a built-in: implement [`Op`] and
//! list the operators in [`export_plugin!`].
//!
//! ```no_run
//! struct Invert;
//! impl descry_plugin::Op for Invert {
//!     fn name(&self) -> &str { "frames.invert" }
//!     fn doc(&self) -> &str { "Inverts every frame." }
//!     fn inputs(&self) -> Vec<descry_plugin::Port> { vec![descry_plugin::Port::new("frames", "frames", "frames")] }
//!     fn outputs(&self) -> Vec<descry_plugin::Port> { vec![descry_plugin::Port::new("frames", "frames", "inverted")] }
//!     fn run(&self, _p: &serde_json::Value, inputs: &[Vec<descry_plugin::Buffer>]) -> Result<Vec<Vec<descry_plugin::Buffer>>, String> {
//!         Ok(vec![inputs[0].iter().map(|b| b.map_u8(|v| 255 - v)).collect()])
//!     }
//! }
//! descry_plugin::export_plugin!(Invert);
//! ```

pub mod abi;
mod runtime;

pub use runtime::__entry;

/// Samples of a buffer.
#[derive(Clone, Debug, PartialEq)]
pub enum Samples {
    /// 8-bit samples (frames, masks).
    U8(Vec<u8>),
    /// Float samples (flow, descriptors).
    F32(Vec<f32>),
}

/// One image-like value: frame, mask, flow field or descriptor image.
#[derive(Clone, Debug, PartialEq)]
pub struct Buffer {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Samples per pixel (frames 3 = RGB, masks 1, flow 2, descriptors D).
    pub channels: u32,
    /// Source frame index (flow: the frame the field starts at).
    pub index: u64,
    /// Flow: the frame the field points to; otherwise `index`.
    pub index_to: u64,
    /// Row-major, pixel-interleaved samples.
    pub samples: Samples,
}

impl Buffer {
    /// An 8-bit buffer.
    pub fn u8(width: u32, height: u32, channels: u32, index: u64, data: Vec<u8>) -> Buffer {
        Buffer { width, height, channels, index, index_to: index, samples: Samples::U8(data) }
    }

    /// A float buffer.
    pub fn f32(width: u32, height: u32, channels: u32, index: u64, data: Vec<f32>) -> Buffer {
        Buffer { width, height, channels, index, index_to: index, samples: Samples::F32(data) }
    }

    /// The 8-bit samples, if this is an 8-bit buffer.
    pub fn as_u8(&self) -> Option<&[u8]> {
        match &self.samples {
            Samples::U8(v) => Some(v),
            Samples::F32(_) => None,
        }
    }

    /// The float samples, if this is a float buffer.
    pub fn as_f32(&self) -> Option<&[f32]> {
        match &self.samples {
            Samples::F32(v) => Some(v),
            Samples::U8(_) => None,
        }
    }

    /// A copy with every 8-bit sample mapped by `f` (float buffers unchanged).
    pub fn map_u8(&self, f: impl Fn(u8) -> u8) -> Buffer {
        let samples = match &self.samples {
            Samples::U8(v) => Samples::U8(v.iter().map(|&x| f(x)).collect()),
            s => s.clone(),
        };
        Buffer { samples, ..self.clone() }
    }
}

/// An input or output port: name, descry value type (`frames`, `masks`, `flow`,
/// `descriptors`), doc, and whether an input must be wired.
#[derive(Clone, Debug, PartialEq)]
pub struct Port {
    /// Port name.
    pub name: String,
    /// descry value type name.
    pub ty: String,
    /// What it carries.
    pub doc: String,
    /// Inputs: must the graph wire it?
    pub required: bool,
}

impl Port {
    /// A required input, or an output.
    pub fn new(name: &str, ty: &str, doc: &str) -> Port {
        Port { name: name.into(), ty: ty.into(), doc: doc.into(), required: true }
    }

    /// An optional input.
    pub fn optional(name: &str, ty: &str, doc: &str) -> Port {
        Port { required: false, ..Port::new(name, ty, doc) }
    }
}

/// A param: name, type (shown in `descry ops describe`), default (`None` = required), doc.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// Param name.
    pub name: String,
    /// Type, as text (e.g. `u32`, `f32`).
    pub ty: String,
    /// Default value; `None` makes the param required.
    pub default: Option<serde_json::Value>,
    /// What it does.
    pub doc: String,
}

impl Param {
    /// A param with a default.
    pub fn new(name: &str, ty: &str, default: serde_json::Value, doc: &str) -> Param {
        Param { name: name.into(), ty: ty.into(), default: Some(default), doc: doc.into() }
    }
}

/// An operator of a plugin.
pub trait Op: Send + Sync {
    /// `family.name`, e.g. `flow.blockmatch`.
    fn name(&self) -> &str;
    /// Bumped when results change for the same inputs and params.
    fn version(&self) -> u32 {
        1
    }
    /// What it does (first sentence: a summary).
    fn doc(&self) -> &str;
    /// Input ports.
    fn inputs(&self) -> Vec<Port>;
    /// Output ports.
    fn outputs(&self) -> Vec<Port>;
    /// Params (descry fills in defaults and refuses unknown names before `run`).
    fn params(&self) -> Vec<Param> {
        Vec::new()
    }
    /// Runs on one list of buffers per input port (empty for an unwired optional input);
    /// returns one list per output port. Panics are caught and reported as errors.
    fn run(&self, params: &serde_json::Value, inputs: &[Vec<Buffer>]) -> Result<Vec<Vec<Buffer>>, String>;
}

/// Exports the listed operators (values of types implementing [`Op`]) as this library's
/// plugin entry point.
#[macro_export]
macro_rules! export_plugin {
    ($($op:expr),+ $(,)?) => {
        /// The descry plugin entry point (ABI v1).
        #[no_mangle]
        pub extern "C" fn descry_plugin_entry_v1() -> *const $crate::abi::RawPlugin {
            $crate::__entry(|| vec![$(Box::new($op) as Box<dyn $crate::Op>),+])
        }
    };
}
