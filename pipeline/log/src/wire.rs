//! Reading the two ROS wire formats: [`WireReader`].
//!
//! * `ros1`: little endian, packed (no alignment); strings and sequences are
//!   a `u32` length then the bytes/elements; `time` is `u32 sec, u32 nsec`.
//! * `cdr`: ROS2's XCDR1 plain CDR. A 4-byte encapsulation header
//!   (`00 01` little endian, `00 00` big endian, then two option bytes), then
//!   every primitive aligned to its own size (8 for 64-bit values) counted
//!   from the end of that header; strings are a `u32` length that includes a
//!   trailing NUL; `builtin_interfaces/Time` is `i32 sec, u32 nanosec`.
//!
//! [`WireReader`] never panics: every read is bounds-checked and a sequence
//! length is checked against the bytes left before anything is allocated.
//! Errors name the message type, field path and byte offset. The writing
//! side is [`crate::wire_writer`].

use crate::encoding::Encoding;
use crate::error::LogError;
use crate::msg::Header;

pub(crate) const NANOS_PER_SEC: i64 = 1_000_000_000;

/// Reads fields from one message payload (or one MCAP record body).
pub(crate) struct WireReader<'a> {
    buf: &'a [u8],
    pos: usize,
    origin: usize,
    cdr: bool,
    big_endian: bool,
    message: &'static str,
}

impl<'a> WireReader<'a> {
    /// A reader for a payload in `encoding`; for CDR this checks and skips
    /// the encapsulation header.
    pub fn new(encoding: Encoding, message: &'static str, buf: &'a [u8]) -> Result<Self, LogError> {
        let mut reader = WireReader {
            buf,
            pos: 0,
            origin: 0,
            cdr: false,
            big_endian: false,
            message,
        };
        if encoding == Encoding::Ros2Cdr {
            // Read before `cdr`/`big_endian` are set: no alignment, no byte swap.
            let header = reader.prim::<4>("(CDR encapsulation header)")?;
            reader.big_endian = match header {
                [0, 0, _, _] => true,
                [0, 1, _, _] => false,
                [a, b, _, _] => {
                    return Err(reader.invalid(
                        "(CDR encapsulation header)",
                        0,
                        format!(
                            "expected 00 00 (CDR big endian) or 00 01 (CDR little endian), found {a:02x} {b:02x} \
                             (parameter-list or XCDR2 encapsulations are not supported)"
                        ),
                    ));
                }
            };
            reader.cdr = true;
            reader.origin = 4;
        }
        Ok(reader)
    }

    /// A reader for packed little-endian data (ROS1 payloads, MCAP records).
    pub fn packed(message: &'static str, buf: &'a [u8]) -> Self {
        WireReader {
            buf,
            pos: 0,
            origin: 0,
            cdr: false,
            big_endian: false,
            message,
        }
    }

    /// Current byte offset in the payload.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes left after the current offset.
    pub fn remaining(&self) -> usize {
        self.buf.len().saturating_sub(self.pos)
    }

    /// An [`LogError::InvalidField`] for this message.
    pub fn invalid(&self, field: &'static str, offset: usize, problem: String) -> LogError {
        LogError::InvalidField {
            message: self.message,
            field,
            offset,
            problem,
        }
    }

    fn truncated(&self, field: &'static str, expected: u64) -> LogError {
        LogError::Truncated {
            message: self.message,
            field,
            expected,
            offset: self.pos,
            remaining: self.remaining(),
        }
    }

    fn align(&mut self, size: usize) {
        if self.cdr && size > 1 {
            let rel = self.pos.saturating_sub(self.origin);
            let pad = (size - rel % size) % size;
            self.pos = self.pos.saturating_add(pad);
        }
    }

    /// The next `n` raw bytes (no alignment).
    pub fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], LogError> {
        let end = self
            .pos
            .checked_add(n)
            .ok_or_else(|| self.truncated(field, n as u64))?;
        match self.buf.get(self.pos..end) {
            Some(bytes) => {
                self.pos = end;
                Ok(bytes)
            }
            None => Err(self.truncated(field, n as u64)),
        }
    }

    fn prim<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], LogError> {
        self.align(N);
        let bytes = self.take(N, field)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        if self.big_endian {
            out.reverse();
        }
        Ok(out)
    }

    pub fn u8(&mut self, field: &'static str) -> Result<u8, LogError> {
        Ok(self.prim::<1>(field)?[0])
    }

    /// A ROS `bool`: any non-zero byte is true.
    pub fn bool(&mut self, field: &'static str) -> Result<bool, LogError> {
        Ok(self.u8(field)? != 0)
    }

    pub fn u16(&mut self, field: &'static str) -> Result<u16, LogError> {
        Ok(u16::from_le_bytes(self.prim(field)?))
    }

    pub fn u32(&mut self, field: &'static str) -> Result<u32, LogError> {
        Ok(u32::from_le_bytes(self.prim(field)?))
    }

    pub fn i32(&mut self, field: &'static str) -> Result<i32, LogError> {
        Ok(i32::from_le_bytes(self.prim(field)?))
    }

    pub fn u64(&mut self, field: &'static str) -> Result<u64, LogError> {
        Ok(u64::from_le_bytes(self.prim(field)?))
    }

    pub fn f32(&mut self, field: &'static str) -> Result<f32, LogError> {
        Ok(f32::from_le_bytes(self.prim(field)?))
    }

    pub fn f64(&mut self, field: &'static str) -> Result<f64, LogError> {
        Ok(f64::from_le_bytes(self.prim(field)?))
    }

    /// A sequence length, checked so that `len * min_element_bytes` fits in
    /// what is left of the payload.
    pub fn seq_len(
        &mut self,
        field: &'static str,
        min_element_bytes: usize,
    ) -> Result<usize, LogError> {
        let len = self.u32(field)?;
        let need = u64::from(len) * min_element_bytes as u64;
        if need > self.remaining() as u64 {
            return Err(self.truncated(field, need));
        }
        usize::try_from(len).map_err(|_| self.truncated(field, need))
    }

    /// A `uint8[]` sequence, borrowed.
    pub fn byte_seq(&mut self, field: &'static str) -> Result<&'a [u8], LogError> {
        let len = self.seq_len(field, 1)?;
        self.take(len, field)
    }

    /// A `string`, which must be UTF-8. For CDR the trailing NUL is removed.
    pub fn string(&mut self, field: &'static str) -> Result<String, LogError> {
        let start = self.pos;
        let mut bytes = self.byte_seq(field)?;
        if self.cdr
            && let [head @ .., 0] = bytes
        {
            bytes = head;
        }
        match std::str::from_utf8(bytes) {
            Ok(text) => Ok(text.to_owned()),
            Err(err) => Err(self.invalid(
                field,
                start,
                format!("expected UTF-8 text, found invalid bytes ({err})"),
            )),
        }
    }

    /// A `float64[]` sequence.
    pub fn f64_seq(&mut self, field: &'static str) -> Result<Vec<f64>, LogError> {
        let len = self.seq_len(field, 8)?;
        let mut out = Vec::with_capacity(len);
        for _ in 0..len {
            out.push(self.f64(field)?);
        }
        Ok(out)
    }

    /// A `float64[N]` fixed array.
    pub fn f64_array<const N: usize>(&mut self, field: &'static str) -> Result<[f64; N], LogError> {
        let mut out = [0.0; N];
        for value in &mut out {
            *value = self.f64(field)?;
        }
        Ok(out)
    }

    /// A `std_msgs/Header`.
    pub fn header(&mut self) -> Result<Header, LogError> {
        let (seq, stamp_ns) = if self.cdr {
            let sec = self.i32("header.stamp.sec")?;
            let nsec = self.u32("header.stamp.nanosec")?;
            (0, i64::from(sec) * NANOS_PER_SEC + i64::from(nsec))
        } else {
            let seq = self.u32("header.seq")?;
            let sec = self.u32("header.stamp.sec")?;
            let nsec = self.u32("header.stamp.nsec")?;
            (seq, i64::from(sec) * NANOS_PER_SEC + i64::from(nsec))
        };
        let frame_id = self.string("header.frame_id")?;
        Ok(Header {
            seq,
            stamp_ns,
            frame_id,
        })
    }
}
