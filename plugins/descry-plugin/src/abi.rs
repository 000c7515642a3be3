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

/// Bytes of one sample of element type `elem` (f32: 4, u8 and anything else: 1).
pub fn elem_bytes(elem: u32) -> usize {
    if elem == ELEM_F32 {
        4
    } else {
        1
    }
}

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
    /// The first sample of the first row.
    pub data: *const u8,
    /// Bytes from the start of one row to the start of the next (at least
    /// `width * channels * element size`; equal to it when the rows are contiguous).
    pub stride: usize,
    /// Bytes readable from `data` (at least `stride * (height - 1)` + one row).
    pub len: usize,
}

impl RawBuffer {
    /// Bytes of one sample.
    pub fn elem_size(&self) -> usize {
        elem_bytes(self.elem)
    }

    /// Bytes of one row's samples.
    pub fn row_bytes(&self) -> usize {
        self.width as usize * self.channels as usize * self.elem_size()
    }

    /// The samples gathered row by row into a contiguous copy, after checking that the
    /// element type is known and that `stride` and `len` cover every row.
    ///
    /// # Safety
    /// `data` must point to `len` readable bytes.
    pub unsafe fn contiguous(&self) -> Result<Vec<u8>, String> {
        if self.elem != ELEM_U8 && self.elem != ELEM_F32 {
            return Err(format!("element type {} is neither u8 ({ELEM_U8}) nor f32 ({ELEM_F32})", self.elem));
        }
        let (row, h) = (self.row_bytes(), self.height as usize);
        if row == 0 || h == 0 {
            return Ok(Vec::new());
        }
        let needed = self.stride.saturating_mul(h - 1).saturating_add(row);
        if self.stride < row || self.len < needed || self.data.is_null() {
            return Err(format!(
                "holds {} bytes with a row stride of {} for {}×{}×{} (needs {needed}, stride ≥ {row})",
                self.len, self.stride, self.width, self.height, self.channels
            ));
        }
        let bytes = std::slice::from_raw_parts(self.data, self.len);
        if self.stride == row {
            return Ok(bytes[..row * h].to_vec());
        }
        let mut out = Vec::with_capacity(row * h);
        for y in 0..h {
            out.extend_from_slice(&bytes[y * self.stride..y * self.stride + row]);
        }
        Ok(out)
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn buffer(data: &[u8], width: u32, height: u32, stride: usize) -> RawBuffer {
        RawBuffer {
            elem: ELEM_U8,
            width,
            height,
            channels: 1,
            index: 0,
            index_to: 0,
            data: data.as_ptr(),
            stride,
            len: data.len(),
        }
    }

    #[test]
    fn strided_rows_are_gathered_and_short_buffers_refused() {
        // Two rows of 3 samples, each padded to 4 bytes.
        let data = [1, 2, 3, 99, 4, 5, 6];
        assert_eq!(unsafe { buffer(&data, 3, 2, 4).contiguous() }.unwrap(), vec![1, 2, 3, 4, 5, 6]);
        assert_eq!(unsafe { buffer(&data[..6], 3, 2, 3).contiguous() }.unwrap(), vec![1, 2, 3, 99, 4, 5]);
        let e = unsafe { buffer(&data[..6], 3, 2, 4).contiguous() }.unwrap_err();
        assert!(e.contains("needs 7"), "{e}");
        assert!(unsafe { buffer(&data, 3, 2, 2).contiguous() }.is_err(), "a stride shorter than a row");
    }
}
