//! Byte encodings of port values for the node cache.
//!
//! The framework knows value types only by name, so the crates that define a type also
//! define how it is written ([`ValueCodec`]) and register the codec with the
//! [`crate::Registry`]. A node is cacheable only when every output type has a codec.
//! [`ByteWriter`] and [`ByteReader`] give codecs a small little-endian format with
//! bounds-checked reads, so a truncated or garbled entry is an error, never a panic.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::Write;
use std::sync::Arc;

use sha2::{Digest, Sha256};

use crate::value::{Value, ValueType};

/// Codecs by port type name.
pub type Codecs = BTreeMap<&'static str, Arc<dyn ValueCodec>>;

/// Writes and reads values of one port type.
pub trait ValueCodec: Send + Sync {
    /// The type this codec handles.
    fn value_type(&self) -> ValueType;
    /// Bumped whenever the encoding changes (entries written by another version are misses).
    fn version(&self) -> u32;
    /// Appends the value's bytes (an error when the value is not of this codec's type, or
    /// cannot be written).
    fn encode(&self, value: &Value, out: &mut ByteWriter) -> Result<(), CodecError>;
    /// Reads a value written by [`ValueCodec::encode`].
    fn decode(&self, input: &mut ByteReader<'_>) -> Result<Value, CodecError>;
}

/// Why a value could not be encoded or bytes decoded.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("{0}")]
pub struct CodecError(pub String);

/// A little-endian byte encoder, into memory ([`ByteWriter::new`]) or straight into a
/// file ([`ByteWriter::to_file`]: the node cache's way, so a value of gigabytes is never
/// held twice).
#[derive(Default)]
pub struct ByteWriter {
    buf: Vec<u8>,
    file: Option<FileSink>,
}

/// Where a file writer's bytes go once its buffer fills: the file, its SHA-256 and its length.
struct FileSink {
    out: std::fs::File,
    hash: Sha256,
    len: u64,
    error: Option<std::io::Error>,
}

/// A file writer hands its buffer on at this size.
const FILE_CHUNK: usize = 1 << 20;

impl ByteWriter {
    /// An empty buffer.
    pub fn new() -> Self {
        ByteWriter::default()
    }

    /// A writer into `out` (from its current position), buffered; [`ByteWriter::finish_file`]
    /// flushes it and says how many bytes were written and their SHA-256.
    pub fn to_file(out: std::fs::File) -> Self {
        ByteWriter {
            buf: Vec::with_capacity(FILE_CHUNK),
            file: Some(FileSink { out, hash: Sha256::new(), len: 0, error: None }),
        }
    }

    /// The bytes written so far (none for a writer made by [`ByteWriter::to_file`], whose
    /// bytes are in its file).
    pub fn into_bytes(self) -> Vec<u8> {
        if self.file.is_some() {
            Vec::new()
        } else {
            self.buf
        }
    }

    /// Flushes a writer made by [`ByteWriter::to_file`]: the bytes written and their SHA-256,
    /// or the first write error. A memory writer gives its buffer's length and hash.
    pub fn finish_file(mut self) -> std::io::Result<(u64, [u8; 32])> {
        self.flush_chunk();
        match self.file {
            None => Ok((self.buf.len() as u64, Sha256::digest(&self.buf).into())),
            Some(mut f) => {
                if let Some(e) = f.error.take() {
                    return Err(e);
                }
                f.out.flush()?;
                Ok((f.len, f.hash.finalize().into()))
            }
        }
    }

    /// Appends bytes.
    fn put(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
        if self.file.is_some() && self.buf.len() >= FILE_CHUNK {
            self.flush_chunk();
        }
    }

    /// Hands a file writer's buffer to its file (the first error is kept for `finish_file`).
    fn flush_chunk(&mut self) {
        if let Some(f) = &mut self.file {
            f.hash.update(&self.buf);
            f.len += self.buf.len() as u64;
            if f.error.is_none() {
                if let Err(e) = f.out.write_all(&self.buf) {
                    f.error = Some(e);
                }
            }
            self.buf.clear();
        }
    }

    /// A `u8`.
    pub fn u8(&mut self, v: u8) {
        self.put(&[v]);
    }

    /// A `u32`.
    pub fn u32(&mut self, v: u32) {
        self.put(&v.to_le_bytes());
    }

    /// A `u64`.
    pub fn u64(&mut self, v: u64) {
        self.put(&v.to_le_bytes());
    }

    /// A `usize` (as `u64`).
    pub fn usize(&mut self, v: usize) {
        self.u64(v as u64);
    }

    /// An `f32`.
    pub fn f32(&mut self, v: f32) {
        self.put(&v.to_le_bytes());
    }

    /// An `f64`.
    pub fn f64(&mut self, v: f64) {
        self.put(&v.to_le_bytes());
    }

    /// A length-prefixed byte string.
    pub fn bytes(&mut self, v: &[u8]) {
        self.usize(v.len());
        self.put(v);
    }

    /// A length-prefixed UTF-8 string.
    pub fn str(&mut self, v: &str) {
        self.bytes(v.as_bytes());
    }

    /// A length-prefixed `f32` slice.
    pub fn f32s(&mut self, v: &[f32]) {
        self.usize(v.len());
        if self.file.is_none() {
            self.buf.reserve(v.len() * 4);
        }
        for x in v {
            self.put(&x.to_le_bytes());
        }
    }

    /// A length-prefixed byte string of `u16`s, each as its two little-endian bytes: what
    /// [`ByteWriter::bytes`] writes for those bytes, without a copy of them.
    pub fn u16s_as_bytes(&mut self, v: impl ExactSizeIterator<Item = u16>) {
        self.usize(v.len() * 2);
        for x in v {
            self.put(&x.to_le_bytes());
        }
    }

    /// A length-prefixed `usize` slice.
    pub fn usizes(&mut self, v: &[usize]) {
        self.usize(v.len());
        for &x in v {
            self.usize(x);
        }
    }
}

/// Bounds-checked reads from bytes written by a [`ByteWriter`]: from memory
/// ([`ByteReader::new`]) or straight from a file ([`ByteReader::from_file`]: the node
/// cache's way, so loading a value of gigabytes never holds its bytes beside it).
pub struct ByteReader<'a> {
    src: Source<'a>,
    /// Bytes read so far, and how many there are.
    pos: u64,
    len: u64,
}

/// Where a reader's bytes come from.
enum Source<'a> {
    Memory(&'a [u8]),
    File { input: std::io::BufReader<std::fs::File>, hash: Sha256 },
}

/// A file reader reads at most this much at once into a temporary buffer.
const READ_CHUNK: usize = 1 << 16;

impl<'a> ByteReader<'a> {
    /// Reads from `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        ByteReader { src: Source::Memory(buf), pos: 0, len: buf.len() as u64 }
    }

    /// Reads `input` from its current position to its end, buffered, hashing what it reads
    /// ([`ByteReader::drain_hash`] reads what is left and gives the hash of every byte).
    pub fn from_file(input: std::fs::File) -> std::io::Result<ByteReader<'static>> {
        use std::io::Seek;
        let mut input = input;
        let at = input.stream_position()?;
        let len = input.metadata()?.len().saturating_sub(at);
        Ok(ByteReader {
            src: Source::File { input: std::io::BufReader::with_capacity(1 << 20, input), hash: Sha256::new() },
            pos: 0,
            len,
        })
    }

    /// Bytes not yet read.
    fn left(&self) -> u64 {
        self.len - self.pos
    }

    /// Refuses `n` more bytes when fewer are left.
    fn claim(&mut self, n: usize) -> Result<(), CodecError> {
        if (n as u64) > self.left() {
            return Err(CodecError(format!("truncated: wanted {n} bytes at offset {} of {}", self.pos, self.len)));
        }
        self.pos += n as u64;
        Ok(())
    }

    /// Fills `out` from a file source (hashing it); the bytes were claimed already.
    fn read_file(
        input: &mut std::io::BufReader<std::fs::File>,
        hash: &mut Sha256,
        out: &mut [u8],
    ) -> Result<(), CodecError> {
        use std::io::Read;
        input.read_exact(out).map_err(|e| CodecError(format!("cannot read: {e}")))?;
        hash.update(&*out);
        Ok(())
    }

    /// The next `n` bytes: borrowed from memory, or read from the file.
    fn take(&mut self, n: usize) -> Result<Cow<'a, [u8]>, CodecError> {
        let at = self.pos as usize;
        self.claim(n)?;
        match &mut self.src {
            Source::Memory(buf) => Ok(Cow::Borrowed(&buf[at..at + n])),
            Source::File { input, hash } => {
                let mut out = vec![0u8; n];
                Self::read_file(input, hash, &mut out)?;
                Ok(Cow::Owned(out))
            }
        }
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], CodecError> {
        let at = self.pos as usize;
        self.claim(N)?;
        let mut a = [0u8; N];
        match &mut self.src {
            Source::Memory(buf) => a.copy_from_slice(&buf[at..at + N]),
            Source::File { input, hash } => Self::read_file(input, hash, &mut a)?,
        }
        Ok(a)
    }

    /// Hands the next `n` bytes to `each` in pieces (at most [`READ_CHUNK`] at a time from a
    /// file, so a long slice is never read whole into a buffer of its own).
    fn pieces(&mut self, n: usize, mut each: impl FnMut(&[u8])) -> Result<(), CodecError> {
        let at = self.pos as usize;
        self.claim(n)?;
        match &mut self.src {
            Source::Memory(buf) => each(&buf[at..at + n]),
            Source::File { input, hash } => {
                // Every piece but the last is READ_CHUNK long, a multiple of any element's size.
                let mut chunk = vec![0u8; READ_CHUNK.min(n)];
                let mut left = n;
                while left > 0 {
                    let k = left.min(READ_CHUNK);
                    Self::read_file(input, hash, &mut chunk[..k])?;
                    each(&chunk[..k]);
                    left -= k;
                }
            }
        }
        Ok(())
    }

    /// A `u8`.
    pub fn u8(&mut self) -> Result<u8, CodecError> {
        Ok(self.array::<1>()?[0])
    }

    /// A `u32`.
    pub fn u32(&mut self) -> Result<u32, CodecError> {
        Ok(u32::from_le_bytes(self.array()?))
    }

    /// A `u64`.
    pub fn u64(&mut self) -> Result<u64, CodecError> {
        Ok(u64::from_le_bytes(self.array()?))
    }

    /// A `usize` written by [`ByteWriter::usize`].
    pub fn usize(&mut self) -> Result<usize, CodecError> {
        let v = self.u64()?;
        usize::try_from(v).map_err(|_| CodecError(format!("length {v} does not fit this machine")))
    }

    /// A length that must fit in the bytes left, counting `unit` bytes per element.
    fn len(&mut self, unit: usize) -> Result<usize, CodecError> {
        let n = self.usize()?;
        let left = self.left();
        if n.checked_mul(unit).is_none_or(|b| b as u64 > left) {
            return Err(CodecError(format!("length {n} exceeds the {left} bytes left")));
        }
        Ok(n)
    }

    /// An `f32`.
    pub fn f32(&mut self) -> Result<f32, CodecError> {
        Ok(f32::from_le_bytes(self.array()?))
    }

    /// An `f64`.
    pub fn f64(&mut self) -> Result<f64, CodecError> {
        Ok(f64::from_le_bytes(self.array()?))
    }

    /// A length-prefixed byte string (borrowed when reading from memory).
    pub fn bytes(&mut self) -> Result<Cow<'a, [u8]>, CodecError> {
        let n = self.len(1)?;
        self.take(n)
    }

    /// A length-prefixed byte string of little-endian `u16`s (as
    /// [`ByteWriter::u16s_as_bytes`] writes them), each mapped by `f`; from a file without
    /// first holding the bytes. An odd length is an error.
    pub fn u16s_from_bytes<T>(&mut self, f: impl Fn(u16) -> T) -> Result<Vec<T>, CodecError> {
        let n = self.len(1)?;
        if n % 2 != 0 {
            return Err(CodecError(format!("a string of u16s has an odd number of bytes ({n})")));
        }
        let mut out = Vec::with_capacity(n / 2);
        self.pieces(n, |b| out.extend(b.chunks_exact(2).map(|c| f(u16::from_le_bytes([c[0], c[1]])))))?;
        Ok(out)
    }

    /// A length-prefixed UTF-8 string.
    pub fn str(&mut self) -> Result<String, CodecError> {
        let b = self.bytes()?.into_owned();
        String::from_utf8(b).map_err(|_| CodecError("a string is not UTF-8".into()))
    }

    /// A length-prefixed `f32` slice.
    pub fn f32s(&mut self) -> Result<Vec<f32>, CodecError> {
        let n = self.len(4)?;
        let mut out = Vec::with_capacity(n);
        self.pieces(n * 4, |b| out.extend(b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))))?;
        Ok(out)
    }

    /// A length-prefixed `usize` slice.
    pub fn usizes(&mut self) -> Result<Vec<usize>, CodecError> {
        let n = self.len(8)?;
        (0..n).map(|_| self.usize()).collect()
    }

    /// A count of items that each take at least `min_bytes` (guards allocations).
    pub fn count(&mut self, min_bytes: usize) -> Result<usize, CodecError> {
        self.len(min_bytes.max(1))
    }

    /// Fails unless every byte was read.
    pub fn finish(&self) -> Result<(), CodecError> {
        if self.left() == 0 {
            Ok(())
        } else {
            Err(CodecError(format!("{} bytes left over after the value", self.left())))
        }
    }

    /// Reads whatever is left unparsed (so a file reader's hash covers the whole file) and
    /// gives the SHA-256 of all the bytes; a memory reader hashes its buffer. How many bytes
    /// were left is the second value (0 when the value used them all).
    pub fn drain_hash(mut self) -> Result<([u8; 32], u64), CodecError> {
        let left = self.left();
        let n = usize::try_from(left).map_err(|_| CodecError(format!("{left} bytes do not fit this machine")))?;
        self.pieces(n, |_| {})?;
        Ok(match self.src {
            Source::Memory(buf) => (Sha256::digest(buf).into(), left),
            Source::File { hash, .. } => (hash.finalize().into(), left),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_refuses_truncation() {
        let mut w = ByteWriter::new();
        w.u32(7);
        w.str("flow");
        w.f32s(&[1.5, f32::NAN]);
        w.usizes(&[3, 4]);
        let bytes = w.into_bytes();
        let mut r = ByteReader::new(&bytes);
        assert_eq!(r.u32().unwrap(), 7);
        assert_eq!(r.str().unwrap(), "flow");
        let f = r.f32s().unwrap();
        assert_eq!(f[0], 1.5);
        assert!(f[1].is_nan());
        assert_eq!(r.usizes().unwrap(), vec![3, 4]);
        r.finish().unwrap();

        let mut short = ByteReader::new(&bytes[..bytes.len() - 3]);
        short.u32().unwrap();
        short.str().unwrap();
        short.f32s().unwrap();
        assert!(short.usizes().is_err());
        // A huge length prefix is refused before anything is allocated.
        let mut w = ByteWriter::new();
        w.u64(u64::MAX / 2);
        let bytes = w.into_bytes();
        assert!(ByteReader::new(&bytes).f32s().is_err());
    }

    #[test]
    fn a_file_writer_writes_what_a_memory_writer_holds() {
        // More than one buffer's worth, so the file gets several chunks.
        let values: Vec<f32> = (0..700_000).map(|i| i as f32 * 0.5).collect();
        let write = |w: &mut ByteWriter| {
            w.str("descriptors");
            w.f32s(&values);
            w.u16s_as_bytes([1u16, 0x0203].into_iter());
            w.u8(9);
        };
        let mut mem = ByteWriter::new();
        write(&mut mem);
        let bytes = mem.into_bytes();
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("value.bin");
        let mut file = ByteWriter::to_file(std::fs::File::create(&path).unwrap());
        write(&mut file);
        let (len, hash) = file.finish_file().unwrap();
        assert!(std::fs::read(&path).unwrap() == bytes);
        assert_eq!((len, hash), (bytes.len() as u64, Sha256::digest(&bytes).into()));
        // The u16s read back as the byte string `bytes` writes.
        let mut r = ByteReader::new(&bytes);
        r.str().unwrap();
        assert_eq!(r.f32s().unwrap(), values);
        assert_eq!(&*r.bytes().unwrap(), &[1, 0, 3, 2]);
        assert_eq!(r.u8().unwrap(), 9);
        r.finish().unwrap();
        // Read back from the file: the same values (the f32s span many read pieces), and the
        // hash of every byte.
        let mut r = ByteReader::from_file(std::fs::File::open(&path).unwrap()).unwrap();
        assert_eq!(r.str().unwrap(), "descriptors");
        assert_eq!(r.f32s().unwrap(), values);
        assert_eq!(r.u16s_from_bytes(|v| v).unwrap(), vec![1, 0x0203]);
        r.finish().unwrap_err();
        assert_eq!(r.u8().unwrap(), 9);
        r.finish().unwrap();
        assert_eq!(r.drain_hash().unwrap(), (hash, 0));
    }

    #[test]
    fn a_file_reader_refuses_truncation_and_hashes_what_it_did_not_parse() {
        let mut w = ByteWriter::new();
        w.f32s(&vec![0.25; 100_000]);
        w.u32(5);
        let bytes = w.into_bytes();
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("value.bin");
        std::fs::write(&path, &bytes[..bytes.len() - 1]).unwrap();
        let mut r = ByteReader::from_file(std::fs::File::open(&path).unwrap()).unwrap();
        assert_eq!(r.f32s().unwrap().len(), 100_000);
        assert!(r.u32().unwrap_err().0.contains("truncated"));
        // A reader stopped early still hashes the whole file.
        let mut r = ByteReader::from_file(std::fs::File::open(&path).unwrap()).unwrap();
        r.u64().unwrap();
        let (hash, left) = r.drain_hash().unwrap();
        assert_eq!(hash, <[u8; 32]>::from(Sha256::digest(&bytes[..bytes.len() - 1])));
        assert_eq!(left, bytes.len() as u64 - 1 - 8);
        // A huge length prefix is refused before anything is allocated, as from memory.
        let mut w = ByteWriter::new();
        w.u64(u64::MAX / 2);
        std::fs::write(&path, w.into_bytes()).unwrap();
        let mut r = ByteReader::from_file(std::fs::File::open(&path).unwrap()).unwrap();
        assert!(r.u16s_from_bytes(|v| v).is_err());
    }
}
