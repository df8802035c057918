//! Plain CDR (XCDR1) as ROS 2 serializes messages: a 4-byte encapsulation header
//! (`00 01 00 00` for little-endian), then the fields in declaration order, each primitive
//! aligned to its own size counted from the first byte **after** the header.
//!
//! * `string`: `u32` length including the terminating NUL, the bytes, the NUL.
//! * sequences (`T[]`): `u32` element count, then the elements.
//! * `bool`: one byte, 0 or 1.
//!
//! [`CdrWriter`] always writes little-endian; [`CdrReader`] reads both byte orders.

use super::IoError;

/// The encapsulation header of little-endian plain CDR (`CDR_LE`).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Builds a little-endian CDR message.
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
    /// A message holding only the encapsulation header.
    pub fn new() -> Self {
        Self::with_capacity(0)
    }

    /// Like [`new`](Self::new), with room for `payload` more bytes.
    pub fn with_capacity(payload: usize) -> Self {
        let mut buf = Vec::with_capacity(payload + 4);
        buf.extend_from_slice(&CDR_LE_HEADER);
        CdrWriter { buf }
    }

    /// Pads with zeros until the payload length is a multiple of `n`.
    fn align(&mut self, n: usize) {
        while (self.buf.len() - 4) % n != 0 {
            self.buf.push(0);
        }
    }

    /// An `uint8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// A `bool` (one byte, 0 or 1).
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// An `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A sequence length. Fails past `u32::MAX` elements.
    pub fn seq_len(&mut self, len: usize) -> Result<(), IoError> {
        let n = u32::try_from(len)
            .map_err(|_| IoError::InvalidData(format!("CDR sequence of {len} elements")))?;
        self.u32(n);
        Ok(())
    }

    /// A `string`. Fails for a string holding a NUL (ROS 2 strings end at the first NUL).
    pub fn string(&mut self, s: &str) -> Result<(), IoError> {
        if s.contains('\0') {
            return Err(IoError::InvalidData(format!(
                "CDR string {s:?} holds a NUL"
            )));
        }
        self.seq_len(s.len() + 1)?;
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        Ok(())
    }

    /// An `uint8[]`.
    pub fn bytes(&mut self, b: &[u8]) -> Result<(), IoError> {
        self.seq_len(b.len())?;
        self.buf.extend_from_slice(b);
        Ok(())
    }

    /// The message: header and payload.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads a CDR message field by field; every error names the message type and byte offset.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
    little_endian: bool,
    msg_type: &'static str,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header of `buf`, a serialized `msg_type`.
    /// Plain CDR in either byte order is accepted (`00 00` or `00 01`, options ignored).
    pub fn new(buf: &'a [u8], msg_type: &'static str) -> Result<Self, IoError> {
        let mut r = CdrReader {
            buf,
            pos: 0,
            little_endian: true,
            msg_type,
        };
        let header = r.take(4)?;
        r.little_endian = match [header[0], header[1]] {
            [0x00, 0x01] => true,
            [0x00, 0x00] => false,
            id => {
                return Err(r.error_at(
                    0,
                    format!("encapsulation {id:02x?} is not plain CDR (00 00 or 00 01)"),
                ))
            }
        };
        Ok(r)
    }

    fn error_at(&self, offset: usize, msg: impl Into<String>) -> IoError {
        IoError::Cdr {
            msg_type: self.msg_type,
            offset,
            msg: msg.into(),
        }
    }

    /// An error at the current position.
    pub fn error(&self, msg: impl Into<String>) -> IoError {
        self.error_at(self.pos, msg)
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], IoError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| {
                self.error(format!(
                    "message ends: {n} bytes needed, {} left",
                    self.buf.len() - self.pos
                ))
            })?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn align(&mut self, n: usize) -> Result<(), IoError> {
        let pad = (n - (self.pos - 4) % n) % n;
        self.take(pad).map(|_| ())
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], IoError> {
        self.align(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        if !self.little_endian {
            a.reverse();
        }
        Ok(a)
    }

    /// An `uint8`.
    pub fn u8(&mut self) -> Result<u8, IoError> {
        Ok(self.take(1)?[0])
    }

    /// A `bool`; a byte other than 0 or 1 is an error.
    pub fn bool(&mut self) -> Result<bool, IoError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(self.error_at(self.pos - 1, format!("bool byte {v} is not 0 or 1"))),
        }
    }

    /// An `uint32`.
    pub fn u32(&mut self) -> Result<u32, IoError> {
        self.array().map(u32::from_le_bytes)
    }

    /// An `int32`.
    pub fn i32(&mut self) -> Result<i32, IoError> {
        self.array().map(i32::from_le_bytes)
    }

    /// A `float64`.
    pub fn f64(&mut self) -> Result<f64, IoError> {
        self.array().map(f64::from_le_bytes)
    }

    /// A sequence length, checked against the bytes left (`min_elem_bytes` each at least), so
    /// that a corrupt length cannot cause a huge allocation.
    pub fn seq_len(&mut self, min_elem_bytes: usize) -> Result<usize, IoError> {
        let start = self.pos;
        let n = self.u32()? as usize;
        let left = self.buf.len() - self.pos;
        if n.saturating_mul(min_elem_bytes) > left {
            return Err(self.error_at(
                start,
                format!("sequence of {n} elements does not fit in the {left} bytes left"),
            ));
        }
        Ok(n)
    }

    /// A `string` (UTF-8, NUL-terminated; a length of 0 reads as the empty string).
    pub fn string(&mut self) -> Result<String, IoError> {
        let start = self.pos;
        let n = self.seq_len(1)?;
        if n == 0 {
            return Ok(String::new());
        }
        let bytes = self.take(n)?;
        let (&nul, text) = bytes.split_last().unwrap_or((&0, &[]));
        if nul != 0 {
            return Err(self.error_at(start, "string does not end with NUL"));
        }
        String::from_utf8(text.to_vec())
            .map_err(|_| self.error_at(start, "string is not valid UTF-8"))
    }

    /// An `uint8[]`.
    pub fn bytes(&mut self) -> Result<&'a [u8], IoError> {
        let n = self.seq_len(1)?;
        self.take(n)
    }

    /// Ends the message: only up to 3 zero bytes of final alignment padding (written by some
    /// DDS implementations) may be left; anything else is an error, never silently dropped.
    pub fn finish(self) -> Result<(), IoError> {
        let rest = &self.buf[self.pos..];
        if rest.len() > 3 || rest.iter().any(|&b| b != 0) {
            return Err(self.error(format!("{} unread bytes after the message", rest.len())));
        }
        Ok(())
    }
}
