//! descry values ↔ plugin buffers. Inputs are lent without copying (pointers into the
//! values' own pixel buffers, kept alive for the call); outputs are copied out of the
//! plugin's memory and checked (element type, channels, length).

use std::sync::Arc;

use descry_graph::{OpError, PortSpec, TypedValue, Value, ValueType};
use descry_plugin::abi::{elem_bytes, RawBuffer, RawList, ELEM_F32, ELEM_U8};
use image::{GrayImage, RgbImage};

use crate::types::{
    DescriptorMap, DescriptorSeq, DescriptorValues, FlowField, FlowSeq, Frame, FrameSeq, MaskSeq, SeqInfo,
};

/// The descry value type a plugin names, if plugins may exchange it.
pub fn value_type(name: &str) -> Option<ValueType> {
    [FrameSeq::TYPE, MaskSeq::TYPE, FlowSeq::TYPE, DescriptorSeq::TYPE].into_iter().find(|t| t.name == name)
}

/// Buffers lent to a plugin, with the value that owns their memory (and float copies of
/// descriptor images stored in other precisions: plugins always see float32).
#[derive(Default)]
pub struct Owned {
    _value: Option<Value>,
    _converted: Vec<Vec<f32>>,
    buffers: Vec<RawBuffer>,
}

impl Owned {
    /// The C view of the buffers.
    pub fn list(&self) -> RawList {
        RawList { items: self.buffers.as_ptr(), count: self.buffers.len() }
    }
}

/// A buffer header for `bytes` of `elem` samples, `[width, height, channels]`, frames `from → to`.
fn raw(elem: u32, [w, h, c]: [u32; 3], [from, to]: [usize; 2], bytes: &[u8]) -> RawBuffer {
    RawBuffer {
        elem,
        width: w,
        height: h,
        channels: c,
        index: from as u64,
        index_to: to as u64,
        data: bytes.as_ptr(),
        stride: (w * c) as usize * elem_bytes(elem),
        len: bytes.len(),
    }
}

fn f32_bytes(v: &[f32]) -> &[u8] {
    // A float slice viewed as its bytes (same memory, 4 bytes per value).
    unsafe { std::slice::from_raw_parts(v.as_ptr() as *const u8, std::mem::size_of_val(v)) }
}

/// Lends the buffers of `value` (frames, masks, flow or descriptors).
pub fn to_buffers(value: &Value) -> Result<Owned, OpError> {
    let buffers = if let Some(s) = value.get::<FrameSeq>() {
        s.frames
            .iter()
            .map(|f| {
                let (w, h) = f.image.dimensions();
                raw(ELEM_U8, [w, h, 3], [f.index, f.index], f.image.as_raw())
            })
            .collect()
    } else if let Some(s) = value.get::<MaskSeq>() {
        s.indices
            .iter()
            .zip(&s.masks)
            .map(|(&i, m)| raw(ELEM_U8, [m.width(), m.height(), 1], [i, i], m.as_raw()))
            .collect()
    } else if let Some(s) = value.get::<FlowSeq>() {
        s.from
            .iter()
            .zip(&s.to)
            .zip(&s.fields)
            .map(|((&a, &b), f)| raw(ELEM_F32, [f.width, f.height, 2], [a, b], f32_bytes(&f.data)))
            .collect()
    } else if let Some(s) = value.get::<DescriptorSeq>() {
        let mut converted = Vec::new();
        let mut buffers = Vec::with_capacity(s.maps.len());
        for (&i, m) in s.indices.iter().zip(&s.maps) {
            let dims = [m.width, m.height, m.dim as u32];
            match &m.values {
                DescriptorValues::F32(v) => buffers.push(raw(ELEM_F32, dims, [i, i], f32_bytes(v))),
                other => {
                    // The copy's heap buffer does not move when the Vec is moved into `converted`.
                    let v = other.to_f32().into_owned();
                    buffers.push(raw(ELEM_F32, dims, [i, i], f32_bytes(&v)));
                    converted.push(v);
                }
            }
        }
        return Ok(Owned { _value: Some(value.clone()), _converted: converted, buffers });
    } else {
        return Err(OpError::failed(format!("{} values cannot be passed to plugins", value.value_type())));
    };
    Ok(Owned { _value: Some(value.clone()), _converted: Vec::new(), buffers })
}

/// Copies a checked buffer's samples (gathering strided rows).
///
/// # Safety
/// `b.data` must point to `b.len` readable bytes (the plugin's result, not yet freed).
unsafe fn samples(b: &RawBuffer, port: &PortSpec, elem: u32, channels: Option<u32>) -> Result<Vec<u8>, OpError> {
    let bad = |what: String| OpError::failed(format!("plugin operator bug: output `{}` {what}", port.name));
    if b.elem != elem {
        return Err(bad(format!("has element type {} (expected {elem})", b.elem)));
    }
    if let Some(c) = channels {
        if b.channels != c {
            return Err(bad(format!("has {} channels (expected {c})", b.channels)));
        }
    }
    b.contiguous().map_err(bad)
}

fn floats(bytes: Vec<u8>) -> Vec<f32> {
    bytes.chunks_exact(4).map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]])).collect()
}

/// Copies a plugin's output list into a descry value of `port`'s type.
///
/// # Safety
/// `list` must be part of a plugin result that was not freed yet.
pub unsafe fn from_buffers(port: &PortSpec, list: &RawList) -> Result<Value, OpError> {
    let items = if list.count == 0 { &[][..] } else { std::slice::from_raw_parts(list.items, list.count) };
    let ty = port.ty.name;
    let value = if ty == FrameSeq::TYPE.name {
        let frames = items
            .iter()
            .map(|b| {
                let img = RgbImage::from_raw(b.width, b.height, samples(b, port, ELEM_U8, Some(3))?)
                    .ok_or_else(|| OpError::failed("plugin frame of the wrong size"))?;
                Ok(Frame { index: b.index as usize, image: Arc::new(img), split: None })
            })
            .collect::<Result<Vec<_>, OpError>>()?;
        Value::new(FrameSeq { frames, fps: None, info: SeqInfo::default() })
    } else if ty == MaskSeq::TYPE.name {
        let mut indices = Vec::new();
        let mut masks = Vec::new();
        for b in items {
            let img = GrayImage::from_raw(b.width, b.height, samples(b, port, ELEM_U8, Some(1))?)
                .ok_or_else(|| OpError::failed("plugin mask of the wrong size"))?;
            indices.push(b.index as usize);
            masks.push(Arc::new(img));
        }
        Value::new(MaskSeq { indices, masks })
    } else if ty == FlowSeq::TYPE.name {
        let mut seq = FlowSeq { from: Vec::new(), to: Vec::new(), fields: Vec::new() };
        for b in items {
            let data = floats(samples(b, port, ELEM_F32, Some(2))?);
            seq.from.push(b.index as usize);
            seq.to.push(b.index_to as usize);
            seq.fields.push(Arc::new(FlowField { width: b.width, height: b.height, data }));
        }
        Value::new(seq)
    } else if ty == DescriptorSeq::TYPE.name {
        let mut seq = DescriptorSeq { indices: Vec::new(), maps: Vec::new() };
        for b in items {
            let data = floats(samples(b, port, ELEM_F32, None)?);
            seq.indices.push(b.index as usize);
            seq.maps.push(Arc::new(DescriptorMap::f32(b.width, b.height, b.channels as usize, data)));
        }
        Value::new(seq)
    } else {
        return Err(OpError::failed(format!("plugins cannot produce {ty} values")));
    };
    Ok(value)
}
