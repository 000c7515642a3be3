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
    let fields = header_fields(header)?;
    let get = |key: &str| fields.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str());
    let descr = get("descr").ok_or("the .npy header has no 'descr'")?;
    if descr.trim_matches('\'') != "<f4" {
        return Err(format!("dtype {descr} is not float32 ('<f4'); save the array with dtype=np.float32"));
    }
    let fortran = get("fortran_order").ok_or("the .npy header has no 'fortran_order'")?;
    if fortran != "False" {
        return Err("the array is in Fortran order; save it C-ordered (np.ascontiguousarray)".into());
    }
    let shape_text = get("shape").ok_or("the .npy header has no 'shape'")?;
    if !shape_text.starts_with('(') {
        return Err(format!("the .npy header's shape {shape_text} is not a tuple"));
    }
    let shape = shape_text
        .trim_matches(|c| c == '(' || c == ')')
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| format!("bad shape {shape_text}")))
        .collect::<Result<Vec<_>, _>>()?;
    let bytes_needed = shape
        .iter()
        .try_fold(4usize, |n, &d| n.checked_mul(d))
        .ok_or_else(|| format!("shape {shape_text} is too large to hold"))?;
    let body = &bytes[start + header_len..];
    if body.len() != bytes_needed {
        return Err(format!("shape {shape_text} needs {bytes_needed} data bytes, the file has {}", body.len()));
    }
    let data = body.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    Ok(NpyF32 { shape, data })
}

/// The `(key, value text)` pairs of a .npy header, a Python dict literal such as
/// `{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }` ending in a newline; a
/// header that is not one, or that has other keys or a key twice, is refused.
fn header_fields(header: &str) -> Result<Vec<(String, String)>, String> {
    let malformed = |why: &str| format!("malformed .npy header ({why}): `{}`", header.trim_end());
    if !header.ends_with('\n') {
        return Err(malformed("it does not end in a newline"));
    }
    let body = header.trim_end();
    let inner = body.strip_prefix('{').and_then(|b| b.strip_suffix('}')).ok_or_else(|| malformed("not a dict"))?;
    let mut fields: Vec<(String, String)> = Vec::new();
    let mut rest = inner.trim_start();
    while !rest.is_empty() {
        let key_end =
            rest.strip_prefix('\'').and_then(|r| r.find('\'')).ok_or_else(|| malformed("a key is not quoted"))?;
        let key = rest[1..=key_end].to_string();
        rest = rest[key_end + 2..]
            .trim_start()
            .strip_prefix(':')
            .ok_or_else(|| malformed("a key has no value"))?
            .trim_start();
        let end = match rest.as_bytes().first() {
            Some(b'(') => rest.find(')').map(|i| i + 1),
            Some(b'\'') => rest[1..].find('\'').map(|i| i + 2),
            _ => Some(rest.find([',', '}']).unwrap_or(rest.len())),
        }
        .ok_or_else(|| malformed("a value is not closed"))?;
        let value = rest[..end].trim().to_string();
        rest = rest[end..].trim_start();
        rest = match rest.strip_prefix(',') {
            Some(r) => r.trim_start(),
            None if rest.is_empty() => rest,
            None => return Err(malformed("values are not separated by commas")),
        };
        if !["descr", "fortran_order", "shape"].contains(&key.as_str()) {
            return Err(malformed(&format!("unknown key '{key}'")));
        }
        if fields.iter().any(|(k, _)| *k == key) {
            return Err(malformed(&format!("key '{key}' given twice")));
        }
        fields.push((key, value));
    }
    Ok(fields)
}

/// Reads a float32 `.npy` file.
pub fn read(path: &Path) -> Result<NpyF32, String> {
    let bytes = descry_graph::files::read(path, u64::MAX).map_err(|e| e.to_string())?;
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

    #[test]
    fn refuses_malformed_headers_and_shapes_too_large_to_hold() {
        let good = encode(&[2, 2], &[1.0; 4]);
        let header_end = good.iter().position(|&b| b == b'\n').unwrap();
        let with_header = |h: &str| {
            let mut h = h.to_string();
            while !(10 + h.len() + 1).is_multiple_of(64) {
                h.push(' ');
            }
            h.push('\n');
            let mut out = good[..8].to_vec();
            out.extend_from_slice(&(h.len() as u16).to_le_bytes());
            out.extend_from_slice(h.as_bytes());
            out.extend_from_slice(&good[header_end + 1..]);
            out
        };
        assert!(decode(&with_header("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), }")).is_ok());
        for (header, want) in [
            ("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), 'x': 1}", "unknown key 'x'"),
            ("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2)", "not a dict"),
            ("{'descr': '<f4' 'fortran_order': False, 'shape': (2, 2)}", "not separated by commas"),
            ("{'descr': '<f4', 'descr': '<f4', 'fortran_order': False, 'shape': (2, 2)}", "given twice"),
            ("{'descr': '<f4', 'fortran_order': False, 'shape': 4}", "is not a tuple"),
            (
                "{'descr': '<f4', 'fortran_order': False, 'shape': (4294967296, 4294967296, 4294967296), }",
                "too large to hold",
            ),
        ] {
            let e = decode(&with_header(header)).unwrap_err();
            assert!(e.contains(want), "{header}: {e}");
        }
    }
}
