//! The few Protocol Buffers encodings an ONNX file needs: varint and length-delimited
//! fields, written into a message buffer field by field. Repeated scalars
//! are written one field each (unpacked), as proto2 files such as `onnx.proto` declare them.

/// One message being encoded.
#[derive(Clone, Debug, Default)]
pub struct Msg(Vec<u8>);

/// Protobuf wire types.
const VARINT: u32 = 0;
const LEN: u32 = 2;

impl Msg {
    /// An empty message.
    pub fn new() -> Self {
        Msg(Vec::new())
    }

    /// The encoded bytes.
    pub fn into_bytes(self) -> Vec<u8> {
        self.0
    }

    fn varint(&mut self, mut v: u64) {
        while v >= 0x80 {
            self.0.push((v as u8) | 0x80);
            v >>= 7;
        }
        self.0.push(v as u8);
    }

    fn key(&mut self, field: u32, wire: u32) {
        self.varint(u64::from((field << 3) | wire));
    }

    /// An integer field (`int32`, `int64` or an enum; negative values as ten-byte varints).
    pub fn int(mut self, field: u32, v: i64) -> Self {
        self.key(field, VARINT);
        self.varint(v as u64);
        self
    }

    /// A repeated integer field, one entry per value.
    pub fn ints(mut self, field: u32, values: &[i64]) -> Self {
        for &v in values {
            self = self.int(field, v);
        }
        self
    }

    /// A `bytes` field.
    pub fn bytes(mut self, field: u32, b: &[u8]) -> Self {
        self.key(field, LEN);
        self.varint(b.len() as u64);
        self.0.extend_from_slice(b);
        self
    }

    /// A `string` field.
    pub fn str(self, field: u32, s: &str) -> Self {
        self.bytes(field, s.as_bytes())
    }

    /// An embedded message field.
    pub fn msg(self, field: u32, m: &Msg) -> Self {
        self.bytes(field, &m.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The encodings of the Protocol Buffers documentation's examples: field 1 = 150 is
    /// `08 96 01`, field 2 = "testing" is `12 07 74 65 73 74 69 6e 67`, and a message with
    /// field 1 = 150 embedded as field 3 is `1a 03 08 96 01`.
    #[test]
    fn encodes_the_documented_examples() {
        assert_eq!(Msg::new().int(1, 150).into_bytes(), [0x08, 0x96, 0x01]);
        assert_eq!(Msg::new().str(2, "testing").into_bytes(), [0x12, 7, b't', b'e', b's', b't', b'i', b'n', b'g']);
        assert_eq!(Msg::new().msg(3, &Msg::new().int(1, 150)).into_bytes(), [0x1a, 0x03, 0x08, 0x96, 0x01]);
        assert_eq!(Msg::new().int(1, -1).into_bytes().len(), 11, "negative ints take ten bytes");
        assert_eq!(Msg::new().ints(8, &[1, 2]).into_bytes(), [0x40, 1, 0x40, 2]);
    }
}
