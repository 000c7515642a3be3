//! The C ABI between descry and a plugin library, version [`ABI_VERSION`].
//!
//! A plugin exports one symbol, [`ENTRY_SYMBOL`]: `extern "C" fn() -> *const RawPlugin`,
//! returning a pointer that stays valid while the library is loaded. Everything else
//! crosses as plain C data: a JSON manifest describing the operators, params as a JSON
//! document, and values as lists of [`RawBuffer`]s (contiguous row-major pixels).
//! Buffers the host passes in are borrowed for the call; the [`RawResult`] a plugin
//! returns is owned by the plugin until the host hands it back to `free`.

use std::ffi::{c_char, c_void};

/// The ABI version this crate speaks; the host refuses any other.
pub const ABI_VERSION: u32 = 1;

/// Name of the exported entry function (NUL-terminated).
pub const ENTRY_SYMBOL: &[u8] = b"descry_plugin_entry_v1\0";

/// Element type code of 8-bit unsigned samples.
pub const ELEM_U8: u32 = 1;
/// Element type code of 32-bit float samples.
pub const ELEM_F32: u32 = 2;

/// One image-like buffer: `height` rows of `width` pixels of `channels` samples.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct RawBuffer {
    /// [`ELEM_U8`] or [`ELEM_F32`].
    pub elem: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Samples per pixel.
    pub channels: u32,
    /// Frame index in the source (for flow: the frame the field starts at).
    pub index: u64,
    /// For flow: the frame the field points to; otherwise equal to `index`.
    pub index_to: u64,
    /// The samples, `width * height * channels` of them, contiguous.
    pub data: *const u8,
    /// Length of `data` in bytes.
    pub len: usize,
}

/// The buffers of one port.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct RawList {
    /// First buffer (may be null when `count` is 0).
    pub items: *const RawBuffer,
    /// Number of buffers.
    pub count: usize,
}

/// What a call to `run` gives back.
#[repr(C)]
#[derive(Debug)]
pub struct RawResult {
    /// One list per output port, in the manifest's order (null on error).
    pub ports: *const RawList,
    /// Number of lists.
    pub count: usize,
    /// A NUL-terminated error message, or null on success.
    pub error: *const c_char,
    /// The plugin's bookkeeping for `free`.
    pub owner: *mut c_void,
}

/// The descriptor the entry function returns.
#[repr(C)]
pub struct RawPlugin {
    /// Must equal the host's [`ABI_VERSION`].
    pub abi_version: u32,
    /// Version of the descry-plugin crate the plugin was built with (NUL-terminated).
    pub crate_version: *const c_char,
    /// JSON manifest (NUL-terminated): `{"operators": [{name, version, doc, inputs, outputs,
    /// params}]}`; ports are `{name, type, doc, required}`, params `{name, type, default, doc}`.
    pub manifest: *const c_char,
    /// Runs operator number `op` (its position in the manifest) with params (JSON,
    /// NUL-terminated) on `n` input lists (one per input port, in manifest order).
    pub run: unsafe extern "C" fn(op: u32, params: *const c_char, inputs: *const RawList, n: usize) -> RawResult,
    /// Releases a result returned by `run`.
    pub free: unsafe extern "C" fn(result: RawResult),
}
