//! XCDR1 (plain CDR) little-endian writer and reader, as ROS 2 puts messages on the wire.
//!
//! Written against the OMG CDR rules (CORBA 3.x §9.3 "CDR Transfer Syntax", and DDS-XTypes
//! 1.3 §7.4.3 for the `PLAIN_CDR` representation with its encapsulation header); ROS 2's
//! rmw implementations (Fast-CDR, Cyclone) and rosbags produce exactly this:
//!
//! - A payload starts with the 4-byte encapsulation header: representation identifier
//!   `00 01` (`CDR_LE`: plain CDR, little-endian) and two options bytes, written `00 00`.
//!   A reader accepts any options value (XTypes lets the last two bits count padding at the
//!   end of the payload).
//! - Alignment is relative to the first byte **after** the header: a primitive of size n
//!   (1, 2, 4 or 8 bytes) starts at a body offset that is a multiple of n; the writer pads
//!   with zero bytes, the reader skips the padding (any value).
//! - `string`: `u32` length counting the terminating NUL, the UTF-8 bytes, then the NUL.
//!   The empty string is length 1 and one NUL byte.
//! - Unbounded sequence `T[]`: `u32` element count, then the elements (each aligned).
//!   Fixed-size array `T[N]`: the N elements only, no count.
//! - Nested structures: their members in order, no padding of their own (XCDR1 aligns each
//!   primitive, never the structure).
//!
//! The reader never panics on hostile bytes: every read is bounds-checked and returns a
//! [`CdrError`] saying what was wrong and at which byte offset of the payload; a string or
//! sequence length is checked against [`MAX_STRING_LEN`] / [`MAX_SEQUENCE_LEN`] **and** the
//! bytes actually left before anything is allocated, so a forged length of 2^32 − 1 costs
//! nothing.

use thiserror::Error;

/// Encapsulation header of a plain-CDR little-endian payload (`CDR_LE`, options 0).
pub const ENCAPSULATION_CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Longest string the reader accepts, in bytes without the NUL (frame ids, joint names,
/// dimension labels are short; this only bounds hostile input).
pub const MAX_STRING_LEN: usize = 4096;

/// Most elements the reader accepts in one sequence (joint names and values, array data).
pub const MAX_SEQUENCE_LEN: usize = 65_536;

/// Why a payload could not be decoded. `offset` is the byte offset in the whole payload
/// (the encapsulation header included) where the problem was found.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CdrError {
    /// Fewer bytes than the 4-byte encapsulation header.
    #[error("payload of {len} bytes is shorter than the 4-byte CDR encapsulation header")]
    NoHeader {
        /// Payload length.
        len: usize,
    },
    /// The representation identifier is not plain CDR little-endian (`00 01`).
    #[error(
        "unsupported CDR encapsulation {id:02x?}: only 00 01 (plain CDR, little-endian) is read"
    )]
    UnsupportedEncapsulation {
        /// The two representation-identifier bytes found.
        id: [u8; 2],
    },
    /// The payload ended inside a field.
    #[error("truncated payload: {needed} more byte(s) needed at offset {offset}, {len} in all")]
    Truncated {
        /// Where the read started.
        offset: usize,
        /// Bytes the read needed.
        needed: usize,
        /// Payload length.
        len: usize,
    },
    /// A string length prefix of 0 (a CDR string always counts its NUL).
    #[error("string at offset {offset} has length 0 (the terminating NUL is always counted)")]
    ZeroLengthString {
        /// Offset of the length prefix.
        offset: usize,
    },
    /// A string longer than [`MAX_STRING_LEN`].
    #[error("string at offset {offset} is {len} bytes long, more than the {max} accepted")]
    StringTooLong {
        /// Offset of the length prefix.
        offset: usize,
        /// Length read (NUL included).
        len: u32,
        /// The limit.
        max: usize,
    },
    /// A string whose last byte is not NUL, or with a NUL inside.
    #[error("string at offset {offset} is not one NUL-terminated string")]
    BadStringTerminator {
        /// Offset of the length prefix.
        offset: usize,
    },
    /// A string that is not UTF-8.
    #[error("string at offset {offset} is not valid UTF-8")]
    InvalidUtf8 {
        /// Offset of the length prefix.
        offset: usize,
    },
    /// A sequence longer than [`MAX_SEQUENCE_LEN`] or than the bytes left could hold.
    #[error(
        "sequence at offset {offset} claims {len} elements; at most {max} fit or are accepted"
    )]
    SequenceTooLong {
        /// Offset of the count prefix.
        offset: usize,
        /// Count read.
        len: u32,
        /// The most that the limit and the remaining bytes allow.
        max: usize,
    },
    /// Bytes left after the message (more than the 3 of padding XTypes allows).
    #[error("{extra} byte(s) left after the message at offset {offset}")]
    TrailingBytes {
        /// Where the message ended.
        offset: usize,
        /// How many bytes were left.
        extra: usize,
    },
}

/// Builds one CDR payload: the encapsulation header, then the fields in order.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A writer holding only the `CDR_LE` encapsulation header.
    pub fn new() -> Self {
        let mut buf = Vec::with_capacity(128);
        buf.extend_from_slice(&ENCAPSULATION_CDR_LE);
        Self { buf }
    }

    /// A writer over `buf`'s storage (its contents dropped): a payload written again and
    /// again into the same buffer allocates nothing once the buffer is large enough.
    pub fn reusing(mut buf: Vec<u8>) -> Self {
        buf.clear();
        buf.extend_from_slice(&ENCAPSULATION_CDR_LE);
        Self { buf }
    }

    /// Pads with zeros so the next byte's body offset is a multiple of `n`.
    fn align(&mut self, n: usize) {
        let body = self.buf.len() - ENCAPSULATION_CDR_LE.len();
        let pad = (n - body % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// `uint8` / `byte` / `char`.
    pub fn write_u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// `bool` (one byte, 0 or 1).
    pub fn write_bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// `uint32`.
    pub fn write_u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// `int32`.
    pub fn write_i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// `int64`.
    pub fn write_i64(&mut self, v: i64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// `float64` (IEEE-754 binary64; NaN and infinities are written as they are).
    pub fn write_f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A sequence's element count.
    ///
    /// # Panics
    /// If `len` exceeds `u32::MAX` (no ROS 2 sequence can be that long).
    pub fn write_len(&mut self, len: usize) {
        let n = u32::try_from(len).expect("CDR sequence longer than u32::MAX elements");
        self.write_u32(n);
    }

    /// `string` (UTF-8; must not contain NUL, which CDR cannot carry).
    ///
    /// # Panics
    /// If the string is longer than `u32::MAX - 1` bytes.
    pub fn write_string(&mut self, s: &str) {
        self.write_len(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// `float64[N]`: the elements only.
    pub fn write_f64_array(&mut self, v: &[f64]) {
        for &x in v {
            self.write_f64(x);
        }
    }

    /// `float64[]`: count, then the elements.
    pub fn write_f64_seq(&mut self, v: &[f64]) {
        self.write_len(v.len());
        self.write_f64_array(v);
    }

    /// `string[]`: count, then the strings.
    pub fn write_string_seq(&mut self, v: &[String]) {
        self.write_len(v.len());
        for s in v {
            self.write_string(s);
        }
    }

    /// The payload, header included.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one CDR payload field by field; see the module doc for the checks.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header (`00 01`, any options) and positions after it.
    pub fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        if data.len() < ENCAPSULATION_CDR_LE.len() {
            return Err(CdrError::NoHeader { len: data.len() });
        }
        if data[0..2] != ENCAPSULATION_CDR_LE[0..2] {
            return Err(CdrError::UnsupportedEncapsulation {
                id: [data[0], data[1]],
            });
        }
        Ok(Self {
            data,
            pos: ENCAPSULATION_CDR_LE.len(),
        })
    }

    /// Offset of the next byte in the whole payload.
    pub fn position(&self) -> usize {
        self.pos
    }

    fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    fn truncated(&self, offset: usize, needed: usize) -> CdrError {
        CdrError::Truncated {
            offset,
            needed,
            len: self.data.len(),
        }
    }

    fn align(&mut self, n: usize) -> Result<(), CdrError> {
        let body = self.pos - ENCAPSULATION_CDR_LE.len();
        let pad = (n - body % n) % n;
        if pad > self.remaining() {
            return Err(self.truncated(self.pos, pad));
        }
        self.pos += pad;
        Ok(())
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], CdrError> {
        self.align(N)?;
        let Some(bytes) = self.data.get(self.pos..self.pos + N) else {
            return Err(self.truncated(self.pos, N));
        };
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        self.pos += N;
        Ok(out)
    }

    /// `uint8` / `byte` / `char`.
    pub fn read_u8(&mut self) -> Result<u8, CdrError> {
        Ok(self.take::<1>()?[0])
    }

    /// `uint32`.
    pub fn read_u32(&mut self) -> Result<u32, CdrError> {
        Ok(u32::from_le_bytes(self.take()?))
    }

    /// `int32`.
    pub fn read_i32(&mut self) -> Result<i32, CdrError> {
        Ok(i32::from_le_bytes(self.take()?))
    }

    /// `int64`.
    pub fn read_i64(&mut self) -> Result<i64, CdrError> {
        Ok(i64::from_le_bytes(self.take()?))
    }

    /// `float64` (any bit pattern; checking finiteness is the caller's business).
    pub fn read_f64(&mut self) -> Result<f64, CdrError> {
        Ok(f64::from_le_bytes(self.take()?))
    }

    /// A sequence count whose elements take at least `min_elem_size` bytes each: refused
    /// if over [`MAX_SEQUENCE_LEN`] or if the bytes left cannot hold that many elements.
    pub fn read_len(&mut self, min_elem_size: usize) -> Result<usize, CdrError> {
        let offset = self.pos;
        let n = self.read_u32()?;
        let fit = self.remaining() / min_elem_size.max(1);
        let max = fit.min(MAX_SEQUENCE_LEN);
        if n as usize > max {
            return Err(CdrError::SequenceTooLong {
                offset,
                len: n,
                max,
            });
        }
        Ok(n as usize)
    }

    /// `string`.
    pub fn read_string(&mut self) -> Result<String, CdrError> {
        Ok(self.read_str()?.to_owned())
    }

    /// `string`, into `out`'s storage (no allocation when it is large enough).
    pub fn read_string_into(&mut self, out: &mut String) -> Result<(), CdrError> {
        let s = self.read_str()?;
        out.clear();
        out.push_str(s);
        Ok(())
    }

    /// `string`, borrowed from the payload.
    fn read_str(&mut self) -> Result<&'a str, CdrError> {
        let offset = self.pos;
        let n = self.read_u32()?;
        if n == 0 {
            return Err(CdrError::ZeroLengthString { offset });
        }
        if n as usize - 1 > MAX_STRING_LEN {
            return Err(CdrError::StringTooLong {
                offset,
                len: n,
                max: MAX_STRING_LEN,
            });
        }
        let n = n as usize;
        let Some(bytes) = self.data.get(self.pos..self.pos + n) else {
            return Err(self.truncated(self.pos, n));
        };
        let (text, nul) = bytes.split_at(n - 1);
        if nul != [0] || text.contains(&0) {
            return Err(CdrError::BadStringTerminator { offset });
        }
        let s = std::str::from_utf8(text).map_err(|_| CdrError::InvalidUtf8 { offset })?;
        self.pos += n;
        Ok(s)
    }

    /// `float64[N]`.
    pub fn read_f64_array<const N: usize>(&mut self) -> Result<[f64; N], CdrError> {
        let mut out = [0.0; N];
        for x in &mut out {
            *x = self.read_f64()?;
        }
        Ok(out)
    }

    /// `float64[]`.
    pub fn read_f64_seq(&mut self) -> Result<Vec<f64>, CdrError> {
        let n = self.read_len(8)?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(self.read_f64()?);
        }
        Ok(out)
    }

    /// `float64[]`, into `out`'s storage.
    pub fn read_f64_seq_into(&mut self, out: &mut Vec<f64>) -> Result<(), CdrError> {
        let n = self.read_len(8)?;
        out.clear();
        for _ in 0..n {
            out.push(self.read_f64()?);
        }
        Ok(())
    }

    /// `string[]`, into `out`'s storage (its strings' too).
    pub fn read_string_seq_into(&mut self, out: &mut Vec<String>) -> Result<(), CdrError> {
        let n = self.read_len(5)?;
        out.truncate(n);
        for i in 0..n {
            match out.get_mut(i) {
                Some(s) => self.read_string_into(s)?,
                None => out.push(self.read_string()?),
            }
        }
        Ok(())
    }

    /// `string[]` (each string takes at least 5 bytes: its count and NUL).
    pub fn read_string_seq(&mut self) -> Result<Vec<String>, CdrError> {
        let n = self.read_len(5)?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(self.read_string()?);
        }
        Ok(out)
    }

    /// Ends the read: at most 3 bytes (XTypes end padding) may be left.
    pub fn finish(self) -> Result<(), CdrError> {
        let extra = self.remaining();
        if extra > 3 {
            return Err(CdrError::TrailingBytes {
                offset: self.pos,
                extra,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_is_relative_to_the_body() {
        let mut w = CdrWriter::new();
        w.write_u8(7);
        w.write_f64(1.0);
        w.write_string("abc");
        w.write_u32(5);
        let b = w.finish();
        // header(4) u8 @4, pad to body 8 -> f64 @12..20, string len @20, "abc\0" @24..28,
        // u32 @28 (body 24: aligned).
        assert_eq!(&b[..4], &ENCAPSULATION_CDR_LE);
        assert_eq!(b[4], 7);
        assert_eq!(&b[5..12], &[0; 7]);
        assert_eq!(&b[12..20], &1.0f64.to_le_bytes());
        assert_eq!(&b[20..24], &4u32.to_le_bytes());
        assert_eq!(&b[24..28], b"abc\0");
        assert_eq!(&b[28..32], &5u32.to_le_bytes());
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.read_u8().unwrap(), 7);
        assert_eq!(r.read_f64().unwrap(), 1.0);
        assert_eq!(r.read_string().unwrap(), "abc");
        assert_eq!(r.read_u32().unwrap(), 5);
        r.finish().unwrap();
    }

    #[test]
    fn empty_string_is_one_nul() {
        let mut w = CdrWriter::new();
        w.write_string("");
        assert_eq!(w.finish(), [0, 1, 0, 0, 1, 0, 0, 0, 0]);
    }

    #[test]
    fn header_is_checked() {
        assert_eq!(
            CdrReader::new(&[0, 1, 0]).unwrap_err(),
            CdrError::NoHeader { len: 3 }
        );
        assert_eq!(
            CdrReader::new(&[0, 0, 0, 0]).unwrap_err(),
            CdrError::UnsupportedEncapsulation { id: [0, 0] }
        );
        // Options bytes are not checked.
        assert!(CdrReader::new(&[0, 1, 0, 3]).is_ok());
    }

    #[test]
    fn forged_lengths_are_refused_before_allocating() {
        let mut b = ENCAPSULATION_CDR_LE.to_vec();
        b.extend_from_slice(&u32::MAX.to_le_bytes());
        let mut r = CdrReader::new(&b).unwrap();
        assert!(matches!(
            r.read_f64_seq(),
            Err(CdrError::SequenceTooLong { offset: 4, .. })
        ));
        let mut r = CdrReader::new(&b).unwrap();
        assert!(matches!(
            r.read_string(),
            Err(CdrError::StringTooLong { offset: 4, .. })
        ));
    }

    #[test]
    fn bad_strings_are_refused() {
        let mk = |body: &[u8]| {
            let mut b = ENCAPSULATION_CDR_LE.to_vec();
            b.extend_from_slice(body);
            b
        };
        let zero = mk(&[0, 0, 0, 0]);
        assert_eq!(
            CdrReader::new(&zero).unwrap().read_string(),
            Err(CdrError::ZeroLengthString { offset: 4 })
        );
        let no_nul = mk(&[2, 0, 0, 0, b'a', b'b']);
        assert_eq!(
            CdrReader::new(&no_nul).unwrap().read_string(),
            Err(CdrError::BadStringTerminator { offset: 4 })
        );
        let inner_nul = mk(&[3, 0, 0, 0, b'a', 0, 0]);
        assert_eq!(
            CdrReader::new(&inner_nul).unwrap().read_string(),
            Err(CdrError::BadStringTerminator { offset: 4 })
        );
        let not_utf8 = mk(&[2, 0, 0, 0, 0xff, 0]);
        assert_eq!(
            CdrReader::new(&not_utf8).unwrap().read_string(),
            Err(CdrError::InvalidUtf8 { offset: 4 })
        );
        let short = mk(&[9, 0, 0, 0, b'a']);
        assert!(matches!(
            CdrReader::new(&short).unwrap().read_string(),
            Err(CdrError::Truncated { offset: 8, .. })
        ));
    }

    #[test]
    fn trailing_bytes() {
        let mut b = ENCAPSULATION_CDR_LE.to_vec();
        b.extend_from_slice(&[1, 0, 0, 0]);
        let mut r = CdrReader::new(&b).unwrap();
        r.read_u8().unwrap();
        assert!(r.clone().finish().is_ok());
        b.push(0);
        let mut r = CdrReader::new(&b).unwrap();
        r.read_u8().unwrap();
        assert_eq!(
            r.finish(),
            Err(CdrError::TrailingBytes {
                offset: 5,
                extra: 4
            })
        );
    }
}
