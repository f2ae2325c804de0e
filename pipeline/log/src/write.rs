//! Writing MCAP logs: [`LogWriter`] over any `Write + Seek`.
//!
//! One encoding per file (ROS2 `cdr` by default, or `ros1`), with the
//! matching profile, schema encoding and schema names, so the files read
//! like those of `ros2 bag record` / `mcap convert` in other tools. Each
//! topic gets its schema and channel on first use. Chunks are compressed
//! with zstd (default, single-threaded so that a seed gives the same bytes
//! on any machine), lz4 or not at all; the summary (with per-channel message
//! counts) is written by [`LogWriter::finish`].

use std::collections::{BTreeMap, HashMap};
use std::io::{Seek, Write};

use crate::codec;
use crate::encoding::Encoding;
use crate::error::LogError;
use crate::msg::{MessageKind, RosMessage};

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// zstd (the default).
    #[default]
    Zstd,
    /// lz4 frames.
    Lz4,
    /// Uncompressed chunks.
    None,
}

struct Topic {
    channel_id: u16,
    kind: MessageKind,
    sequence: u32,
}

/// Writes ROS messages to an MCAP file. See the module docs.
pub struct LogWriter<W: Write + Seek> {
    writer: mcap::Writer<W>,
    encoding: Encoding,
    schemas: HashMap<MessageKind, u16>,
    topics: HashMap<String, Topic>,
    buf: Vec<u8>,
}

fn mcap_error(context: String) -> impl FnOnce(mcap::McapError) -> LogError {
    move |source| LogError::McapWrite { context, source }
}

impl<W: Write + Seek> LogWriter<W> {
    /// A writer with zstd chunks.
    pub fn new(sink: W, encoding: Encoding) -> Result<Self, LogError> {
        Self::with_compression(sink, encoding, Compression::default())
    }

    /// A writer with the given chunk compression.
    pub fn with_compression(
        sink: W,
        encoding: Encoding,
        compression: Compression,
    ) -> Result<Self, LogError> {
        let compression = match compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        };
        let writer = mcap::WriteOptions::new()
            .profile(encoding.profile())
            .library(concat!("uavcast-log/", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            // Single-threaded zstd: the same bytes on every machine, and no
            // worker threads spawned by a library call.
            .compression_threads(0)
            .create(sink)
            .map_err(mcap_error("the file header".to_owned()))?;
        Ok(LogWriter {
            writer,
            encoding,
            schemas: HashMap::new(),
            topics: HashMap::new(),
            buf: Vec::new(),
        })
    }

    /// The wire encoding of this file.
    pub fn encoding(&self) -> Encoding {
        self.encoding
    }

    /// Writes one message on `topic` at recorder time `log_time_ns` (also
    /// used as the publish time). The first message on a topic registers its
    /// schema and channel; later ones must be of the same type.
    pub fn write(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        message: &RosMessage,
    ) -> Result<(), LogError> {
        let kind = message.kind();
        let topic_entry = match self.topics.get_mut(topic) {
            Some(entry) if entry.kind != kind => {
                return Err(LogError::TopicTypeMismatch {
                    topic: topic.to_owned(),
                    registered: entry.kind.schema_name(self.encoding),
                    attempted: kind.schema_name(self.encoding),
                });
            }
            Some(entry) => entry,
            None => {
                let channel_id = self.register(topic, kind)?;
                self.topics.entry(topic.to_owned()).or_insert(Topic {
                    channel_id,
                    kind,
                    sequence: 0,
                })
            }
        };
        topic_entry.sequence = topic_entry.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: topic_entry.channel_id,
            sequence: topic_entry.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        codec::encode_into(self.encoding, message, &mut self.buf)?;
        self.writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(mcap_error(format!("a message on `{topic}`")))
    }

    fn register(&mut self, topic: &str, kind: MessageKind) -> Result<u16, LogError> {
        let schema_id = match self.schemas.get(&kind) {
            Some(&id) => id,
            None => {
                let name = kind.schema_name(self.encoding);
                let id = self
                    .writer
                    .add_schema(
                        name,
                        self.encoding.schema_encoding(),
                        kind.schema_text(self.encoding).as_bytes(),
                    )
                    .map_err(mcap_error(format!("the schema {name}")))?;
                self.schemas.insert(kind, id);
                id
            }
        };
        self.writer
            .add_channel(
                schema_id,
                topic,
                self.encoding.message_encoding(),
                &BTreeMap::new(),
            )
            .map_err(mcap_error(format!("the channel `{topic}`")))
    }

    /// Writes the last chunk, the summary and the footer, and returns the sink.
    pub fn finish(mut self) -> Result<W, LogError> {
        self.writer
            .finish()
            .map_err(mcap_error("the summary and footer".to_owned()))?;
        Ok(self.writer.into_inner())
    }
}
