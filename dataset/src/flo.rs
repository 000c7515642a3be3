//! Middlebury `.flo` optical-flow files: magic 202021.25, width, height, then
//! `width * height` little-endian float32 `(u, v)` pairs, row-major.

use descry_vision::FlowField;

const MAGIC: f32 = 202_021.25;

/// Encodes a flow field as `.flo` bytes.
pub fn encode(flow: &FlowField) -> Vec<u8> {
    let mut out = Vec::with_capacity(12 + flow.data.len() * 4);
    out.extend_from_slice(&MAGIC.to_le_bytes());
    out.extend_from_slice(&(flow.width as i32).to_le_bytes());
    out.extend_from_slice(&(flow.height as i32).to_le_bytes());
    for v in &flow.data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Decodes `.flo` bytes, checking the magic number and the size.
pub fn decode(bytes: &[u8]) -> Result<FlowField, String> {
    if bytes.len() < 12 {
        return Err("too short for a .flo file".into());
    }
    let word = |i: usize| [bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]];
    let magic = f32::from_le_bytes(word(0));
    if magic != MAGIC {
        return Err(format!("bad magic number {magic} (a .flo file starts with {MAGIC})"));
    }
    let (w, h) = (i32::from_le_bytes(word(4)), i32::from_le_bytes(word(8)));
    if w <= 0 || h <= 0 || w > 100_000 || h > 100_000 {
        return Err(format!("implausible size {w}×{h}"));
    }
    let count = w as usize * h as usize * 2;
    let body = &bytes[12..];
    if body.len() != count * 4 {
        return Err(format!("{w}×{h} needs {} data bytes, the file has {}", count * 4, body.len()));
    }
    let data = body.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    Ok(FlowField { width: w as u32, height: h as u32, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_magic_check() {
        let mut f = FlowField::zeros(3, 2);
        f.data[5] = -1.25;
        let bytes = encode(&f);
        assert_eq!(&bytes[..4], b"PIEH");
        assert_eq!(decode(&bytes).unwrap(), f);
        let mut bad = bytes.clone();
        bad[0] = 0;
        assert!(decode(&bad).unwrap_err().contains("bad magic"));
        assert!(decode(&bytes[..bytes.len() - 4]).unwrap_err().contains("data bytes"));
    }
}
