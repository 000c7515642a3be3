//! NumPy `.npy` files of little-endian float32 (`<f4`), C order — the format of
//! object-coordinate maps. Only what descry writes and reads; everything else is refused
//! with a message.

use std::path::Path;

/// A float32 array with its shape.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyF32 {
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// `shape.iter().product()` values in C order.
    pub data: Vec<f32>,
}

/// Encodes an array as `.npy` version 1.0 bytes.
pub fn encode(shape: &[usize], data: &[f32]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape_text}, }}");
    // magic(6) + version(2) + header length(2) + header, padded to a multiple of 64, ending in '\n'.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 4);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Decodes `.npy` bytes holding a little-endian float32 C-order array.
pub fn decode(bytes: &[u8]) -> Result<NpyF32, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy file (bad magic)".into());
    }
    let (header_len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12),
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let header = bytes.get(start..start + header_len).ok_or("truncated .npy header")?;
    let header = std::str::from_utf8(header).map_err(|_| "the .npy header is not text")?;
    let descr = field(header, "descr").ok_or("the .npy header has no 'descr'")?;
    if descr.trim_matches('\'') != "<f4" {
        return Err(format!("dtype {descr} is not float32 ('<f4'); save the array with dtype=np.float32"));
    }
    let fortran = field(header, "fortran_order").ok_or("the .npy header has no 'fortran_order'")?;
    if fortran != "False" {
        return Err("the array is in Fortran order; save it C-ordered (np.ascontiguousarray)".into());
    }
    let shape_text = field(header, "shape").ok_or("the .npy header has no 'shape'")?;
    let shape = shape_text
        .trim_matches(|c| c == '(' || c == ')')
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| format!("bad shape {shape_text}")))
        .collect::<Result<Vec<_>, _>>()?;
    let count: usize = shape.iter().product();
    let body = &bytes[start + header_len..];
    if body.len() != count * 4 {
        return Err(format!("shape {shape_text} needs {} data bytes, the file has {}", count * 4, body.len()));
    }
    let data = body.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    Ok(NpyF32 { shape, data })
}

/// The value text of `'key': value` in a .npy header dict.
fn field<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let pat = format!("'{key}':");
    let rest = header[header.find(&pat)? + pat.len()..].trim_start();
    let end = if rest.starts_with('(') { rest.find(')')? + 1 } else { rest.find([',', '}'])? };
    Some(rest[..end].trim())
}

/// Reads a float32 `.npy` file.
pub fn read(path: &Path) -> Result<NpyF32, String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    decode(&bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_header_alignment() {
        let data: Vec<f32> = (0..24).map(|i| i as f32 * 0.5).collect();
        let bytes = encode(&[2, 4, 3], &data);
        assert_eq!((bytes.len() - data.len() * 4) % 64, 0);
        let back = decode(&bytes).unwrap();
        assert_eq!(back.shape, vec![2, 4, 3]);
        assert_eq!(back.data, data);
    }

    #[test]
    fn refuses_other_dtypes_and_truncation() {
        let mut bytes = encode(&[2, 2], &[1.0; 4]);
        let at = bytes.windows(3).position(|w| w == b"<f4").unwrap();
        let mut f8 = bytes.clone();
        f8[at + 2] = b'8';
        assert!(decode(&f8).unwrap_err().contains("not float32"));
        bytes.truncate(bytes.len() - 1);
        assert!(decode(&bytes).unwrap_err().contains("data bytes"));
        assert!(decode(b"PK\x03\x04 zip").unwrap_err().contains("bad magic"));
    }
}
