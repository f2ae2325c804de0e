//! Writing the two ROS wire formats: [`WireWriter`] (CDR is always written
//! little endian). The format rules are in [`crate::wire`].

use crate::encoding::Encoding;
use crate::error::LogError;
use crate::msg::Header;
use crate::wire::NANOS_PER_SEC;

/// Appends fields of one message to a byte buffer.
pub(crate) struct WireWriter<'b> {
    buf: &'b mut Vec<u8>,
    origin: usize,
    cdr: bool,
    message: &'static str,
}

impl<'b> WireWriter<'b> {
    /// A writer appending to `buf` (cleared first); CDR writes the
    /// little-endian encapsulation header.
    pub fn new(encoding: Encoding, message: &'static str, buf: &'b mut Vec<u8>) -> Self {
        buf.clear();
        let cdr = encoding == Encoding::Ros2Cdr;
        if cdr {
            buf.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        }
        WireWriter {
            origin: buf.len(),
            buf,
            cdr,
            message,
        }
    }

    fn error(&self, field: &'static str, problem: String) -> LogError {
        LogError::Encode {
            message: self.message,
            field,
            problem,
        }
    }

    fn align(&mut self, size: usize) {
        if self.cdr && size > 1 {
            let rel = self.buf.len() - self.origin;
            let pad = (size - rel % size) % size;
            self.buf.resize(self.buf.len() + pad, 0);
        }
    }

    pub fn raw(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    pub fn u8(&mut self, value: u8) {
        self.buf.push(value);
    }

    pub fn bool(&mut self, value: bool) {
        self.buf.push(u8::from(value));
    }

    pub fn u32(&mut self, value: u32) {
        self.align(4);
        self.raw(&value.to_le_bytes());
    }

    pub fn i32(&mut self, value: i32) {
        self.align(4);
        self.raw(&value.to_le_bytes());
    }

    pub fn u64(&mut self, value: u64) {
        self.align(8);
        self.raw(&value.to_le_bytes());
    }

    pub fn f32(&mut self, value: f32) {
        self.align(4);
        self.raw(&value.to_le_bytes());
    }

    pub fn f64(&mut self, value: f64) {
        self.align(8);
        self.raw(&value.to_le_bytes());
    }

    /// A sequence or string length prefix.
    pub fn seq_len(&mut self, field: &'static str, len: usize) -> Result<(), LogError> {
        let len = u32::try_from(len)
            .map_err(|_| self.error(field, format!("{len} elements do not fit a uint32 length")))?;
        self.u32(len);
        Ok(())
    }

    pub fn byte_seq(&mut self, field: &'static str, bytes: &[u8]) -> Result<(), LogError> {
        self.seq_len(field, bytes.len())?;
        self.raw(bytes);
        Ok(())
    }

    pub fn string(&mut self, field: &'static str, text: &str) -> Result<(), LogError> {
        if self.cdr {
            self.seq_len(field, text.len().saturating_add(1))?;
            self.raw(text.as_bytes());
            self.u8(0);
            Ok(())
        } else {
            self.byte_seq(field, text.as_bytes())
        }
    }

    pub fn f64_seq(&mut self, field: &'static str, values: &[f64]) -> Result<(), LogError> {
        self.seq_len(field, values.len())?;
        for &value in values {
            self.f64(value);
        }
        Ok(())
    }

    pub fn f64_array(&mut self, values: &[f64]) {
        for &value in values {
            self.f64(value);
        }
    }

    /// A `std_msgs/Header`; the stamp must fit the encoding's time type.
    pub fn header(&mut self, header: &Header) -> Result<(), LogError> {
        let sec = header.stamp_ns.div_euclid(NANOS_PER_SEC);
        let nsec = header.stamp_ns.rem_euclid(NANOS_PER_SEC) as u32;
        if self.cdr {
            let sec = i32::try_from(sec).map_err(|_| {
                self.error(
                    "header.stamp",
                    format!(
                        "stamp {} ns is outside the int32 seconds of builtin_interfaces/Time",
                        header.stamp_ns
                    ),
                )
            })?;
            self.i32(sec);
            self.u32(nsec);
        } else {
            let sec = u32::try_from(sec).map_err(|_| {
                self.error(
                    "header.stamp",
                    format!(
                        "stamp {} ns is outside the uint32 seconds of ROS1 time",
                        header.stamp_ns
                    ),
                )
            })?;
            self.u32(header.seq);
            self.u32(sec);
            self.u32(nsec);
        }
        self.string("header.frame_id", &header.frame_id)
    }
}
