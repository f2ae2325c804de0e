//! The crate's one error type, [`LogError`].
//!
//! Every message says what was expected and what was found, and where: the
//! ROS field path and byte offset for a message payload, the file offset (and
//! offset inside a chunk) for an MCAP record, the topic and log time for a
//! message read from a log.

use std::fmt;
use std::sync::Arc;

/// Where in an MCAP file a record sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// A top-level record starting at this file offset.
    File(u64),
    /// A record inside a chunk: the chunk record's file offset, and the
    /// record's offset within the chunk's decompressed records.
    Chunk {
        /// File offset of the chunk record.
        chunk_offset: u64,
        /// Offset of the record within the decompressed chunk.
        offset: u64,
    },
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::File(offset) => write!(f, "file offset {offset}"),
            Location::Chunk {
                chunk_offset,
                offset,
            } => write!(
                f,
                "offset {offset} inside the chunk at file offset {chunk_offset}"
            ),
        }
    }
}

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// A message payload (or MCAP record body) ended before a field did.
    #[error(
        "{message}.{field}: expected {expected} bytes at offset {offset}, only {remaining} remain"
    )]
    Truncated {
        /// The message (or record) type, e.g. `PointCloud2`.
        message: &'static str,
        /// The field path within it, e.g. `data` or `header.frame_id`.
        field: &'static str,
        /// Bytes the field needed.
        expected: u64,
        /// Byte offset of the field in the payload.
        offset: usize,
        /// Bytes that were left.
        remaining: usize,
    },

    /// A field was present but its value is not acceptable.
    #[error("{message}.{field} at offset {offset}: {problem}")]
    InvalidField {
        /// The message (or record) type.
        message: &'static str,
        /// The field path within it.
        field: &'static str,
        /// Byte offset of the field in the payload.
        offset: usize,
        /// What was expected and what was found.
        problem: String,
    },

    /// A value cannot be represented in the requested wire encoding.
    #[error("cannot encode {message}.{field}: {problem}")]
    Encode {
        /// The message type.
        message: &'static str,
        /// The field path within it.
        field: &'static str,
        /// What was expected and what was found.
        problem: String,
    },

    /// No decoder for this (message encoding, schema name) pair.
    #[error(
        "no decoder for schema `{schema_name}` with message encoding `{message_encoding}` (supported: {supported})"
    )]
    UnknownSchema {
        /// The channel's message encoding, e.g. `cdr`.
        message_encoding: String,
        /// The schema name, e.g. `sensor_msgs/msg/PointCloud2`.
        schema_name: String,
        /// The schema names this crate decodes for that encoding.
        supported: String,
    },

    /// A decoded message has the wrong content for the requested operation,
    /// e.g. an image encoding that is not supported.
    #[error("{message}: {problem}")]
    Unsupported {
        /// The message type.
        message: &'static str,
        /// What was expected and what was found.
        problem: String,
    },

    /// Decoding a compressed image failed.
    #[error("CompressedImage ({format}): {source}")]
    ImageDecode {
        /// The message's `format` field.
        format: String,
        /// The decoder's error.
        #[source]
        source: image::ImageError,
    },

    /// A message from a log failed to decode; wraps the codec error with the
    /// topic and log time it came from.
    #[error("message on `{topic}` at log time {log_time_ns} ns: {source}")]
    Message {
        /// The channel's topic.
        topic: Arc<str>,
        /// The message's MCAP log time.
        log_time_ns: u64,
        /// The codec error.
        #[source]
        source: Box<LogError>,
    },

    /// A message's header stamp is older than one already emitted for its
    /// topic, beyond what the reorder buffer can fix.
    #[error(
        "`{topic}`: stamp {stamp_ns} ns arrived after stamp {emitted_ns} ns was already emitted; raise the reorder depth (now {depth})"
    )]
    StampOutOfOrder {
        /// The topic.
        topic: Arc<str>,
        /// The late message's stamp.
        stamp_ns: i64,
        /// The newest stamp already emitted on that topic.
        emitted_ns: i64,
        /// The reorder depth in use.
        depth: usize,
    },

    /// An MCAP record is malformed or inconsistent.
    #[error("MCAP {record} record at {location}: {problem}")]
    McapRecord {
        /// The record type, e.g. `Chunk`.
        record: &'static str,
        /// Where the record starts.
        location: Location,
        /// What was expected and what was found.
        problem: String,
    },

    /// The input ended before the data section did (inside a record, or
    /// between records before DataEnd).
    #[error(
        "MCAP file is truncated: the input ended after {file_len} bytes, in or before the record at file offset {offset}, before the DataEnd record"
    )]
    McapTruncated {
        /// File offset of the incomplete (or missing) record.
        offset: u64,
        /// Bytes the input held.
        file_len: u64,
    },

    /// The `mcap` crate rejected the file or a write.
    #[error("MCAP error at file offset {offset}: {source}")]
    Mcap {
        /// File offset of the record being read (0 for writes).
        offset: u64,
        /// The `mcap` crate's error.
        #[source]
        source: mcap::McapError,
    },

    /// Writing an MCAP file failed (I/O errors included).
    #[error("writing MCAP {context}: {source}")]
    McapWrite {
        /// What was being written.
        context: String,
        /// The `mcap` crate's error.
        #[source]
        source: mcap::McapError,
    },

    /// Reading the underlying stream failed.
    #[error("I/O error at byte {offset} of the log: {source}")]
    Io {
        /// Bytes of the log read (or written) before the failure.
        offset: u64,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },

    /// A topic was first written with one message type and then with another.
    #[error("topic `{topic}` was registered for {registered}, cannot write {attempted} to it")]
    TopicTypeMismatch {
        /// The topic.
        topic: String,
        /// The schema it was registered with.
        registered: &'static str,
        /// The schema of the rejected message.
        attempted: &'static str,
    },
}

impl LogError {
    /// Whether this error ends a log stream (file damage, I/O) rather than
    /// concerning one message (decode failure, late stamp).
    pub fn is_fatal(&self) -> bool {
        match self {
            LogError::McapRecord { .. }
            | LogError::McapTruncated { .. }
            | LogError::Mcap { .. }
            | LogError::McapWrite { .. }
            | LogError::Io { .. } => true,
            LogError::Truncated { .. }
            | LogError::InvalidField { .. }
            | LogError::Encode { .. }
            | LogError::UnknownSchema { .. }
            | LogError::Unsupported { .. }
            | LogError::ImageDecode { .. }
            | LogError::Message { .. }
            | LogError::StampOutOfOrder { .. }
            | LogError::TopicTypeMismatch { .. } => false,
        }
    }
}
