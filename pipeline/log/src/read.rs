//! Streaming MCAP reading: [`LogReader`] yields [`LogMessage`]s in file order
//! from any [`std::io::Read`], in constant memory.
//!
//! Design: `mcap`'s sans-io [`LinearReader`] frames the top-level records
//! (start magic, record lengths against a size limit, the data-section CRC
//! at DataEnd) with `emit_chunks`, so each chunk arrives whole; this module
//! decompresses it into one reused buffer and walks the records inside
//! itself (`records.rs`). Memory is therefore bounded by the largest
//! record or chunk (and by [`LogReader::with_max_record_bytes`]), not by the
//! file: a multi-GB log streams through a few MB. memmap2 + `MessageStream`
//! was not chosen: the mapping's resident pages grow with the file as it is
//! read, and the library must not open files. Input is pulled in pieces of
//! at most 1 MiB, so a corrupt length never causes a large allocation before
//! the bytes exist.
//!
//! Reading stops at the DataEnd record (the summary that follows repeats
//! what was read). Messages on channels outside the topic filter are skipped
//! after reading two bytes of their record. On damage — truncation, a bad
//! CRC, an impossible length — the iterator yields every message before it,
//! then one error naming the file offset (and chunk offset), then ends.

use std::io::{ErrorKind, Read};
use std::iter::FusedIterator;

use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::error::{Location, LogError};
use crate::ordered::StampOrdered;
use crate::records::{self, Decompressor};
use crate::registry::{Handled, Registry};

pub use crate::registry::LogMessage;

/// Default limit on one record or decompressed chunk: 256 MiB.
pub const DEFAULT_MAX_RECORD_BYTES: usize = 256 << 20;
const MIN_READ: usize = 64 << 10;
const MAX_READ: usize = 1 << 20;

/// The decompressed records of the chunk being walked.
#[derive(Default)]
struct ChunkCursor {
    records: Vec<u8>,
    pos: usize,
    /// File offset of the chunk record, while one is being walked.
    offset: Option<u64>,
    decompressor: Decompressor,
}

/// Streams the messages of an MCAP log from a reader. See the module docs.
pub struct LogReader<R> {
    source: R,
    linear: LinearReader,
    registry: Registry,
    chunk: ChunkCursor,
    max_record_bytes: usize,
    /// File offset of the next top-level record.
    next_offset: u64,
    bytes_read: u64,
    done: bool,
}

fn linear_reader(max_record_bytes: usize) -> LinearReader {
    LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_skip_end_magic(true)
            .with_validate_data_section_crc(true)
            .with_record_length_limit(max_record_bytes),
    )
}

impl<R: Read> LogReader<R> {
    /// A reader of every channel. Wrap files in a `BufReader` or not: input
    /// is read in 64 KiB – 1 MiB pieces either way.
    pub fn new(source: R) -> Self {
        LogReader {
            source,
            linear: linear_reader(DEFAULT_MAX_RECORD_BYTES),
            registry: Registry::default(),
            chunk: ChunkCursor::default(),
            max_record_bytes: DEFAULT_MAX_RECORD_BYTES,
            next_offset: mcap::MAGIC.len() as u64,
            bytes_read: 0,
            done: false,
        }
    }

    /// Yields only messages on these topics; others are skipped cheaply.
    pub fn with_topics<I, S>(mut self, topics: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        self.registry.topics = Some(topics.into_iter().map(Into::into).collect());
        self
    }

    /// Sets the largest record or decompressed chunk accepted (default
    /// [`DEFAULT_MAX_RECORD_BYTES`]); a larger one is reported as damage.
    /// Call before reading.
    pub fn with_max_record_bytes(mut self, max_record_bytes: usize) -> Self {
        self.max_record_bytes = max_record_bytes;
        self.linear = linear_reader(max_record_bytes);
        self
    }

    /// Decodes the messages and orders each topic's by header stamp, with a
    /// reorder buffer of `depth` messages per topic (see [`StampOrdered`]).
    pub fn stamp_ordered(self, depth: usize) -> StampOrdered<Self> {
        StampOrdered::new(self, depth)
    }

    /// Bytes consumed from the source so far.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    /// The channels seen so far and their message counts (all messages,
    /// filtered or not).
    pub(crate) fn registry(&self) -> &Registry {
        &self.registry
    }

    fn next_in_chunk(&mut self) -> Result<Option<LogMessage>, LogError> {
        let Some(chunk_offset) = self.chunk.offset else {
            return Ok(None);
        };
        while self.chunk.pos < self.chunk.records.len() {
            let location = Location::Chunk {
                chunk_offset,
                offset: self.chunk.pos as u64,
            };
            let (opcode, body, next) = records::frame(&self.chunk.records, self.chunk.pos)
                .map_err(|problem| LogError::McapRecord {
                    record: "Chunk",
                    location,
                    problem,
                })?;
            self.chunk.pos = next;
            match self.registry.handle(opcode, body, location)? {
                Handled::Message(message) => return Ok(Some(message)),
                Handled::Nothing => {}
                Handled::Chunk | Handled::End => {
                    return Err(LogError::McapRecord {
                        record: records::record_name(opcode),
                        location,
                        problem: "this record type cannot appear inside a chunk".to_owned(),
                    });
                }
            }
        }
        self.chunk.offset = None;
        Ok(None)
    }

    fn feed(&mut self, need: usize) -> Result<(), LogError> {
        let want = need.clamp(MIN_READ, MAX_READ);
        let buf = self.linear.insert(want);
        let got = loop {
            match self.source.read(buf) {
                Ok(n) => break n.min(want),
                Err(err) if err.kind() == ErrorKind::Interrupted => continue,
                Err(source) => {
                    return Err(LogError::Io {
                        offset: self.bytes_read,
                        source,
                    });
                }
            }
        };
        self.linear.notify_read(got);
        self.bytes_read += got as u64;
        Ok(())
    }

    /// Where an error lies: the next record, or offset 0 when the problem is
    /// the start magic (bad, or the input is shorter than it).
    fn error_offset(&self, bad_magic: bool) -> u64 {
        let magic = mcap::MAGIC.len() as u64;
        let at_start = self.next_offset == magic && (bad_magic || self.bytes_read < magic);
        if at_start { 0 } else { self.next_offset }
    }

    /// An error of `mcap`'s record framing, placed at the record it concerns.
    #[allow(clippy::wildcard_enum_match_arm)] // every other kind is passed on as is
    fn framing_error(&self, source: mcap::McapError) -> LogError {
        let offset = self.error_offset(matches!(source, mcap::McapError::BadMagic));
        match source {
            mcap::McapError::UnexpectedEof => LogError::McapTruncated {
                offset,
                file_len: self.bytes_read,
            },
            mcap::McapError::RecordTooLarge { opcode, len } => LogError::McapRecord {
                record: records::record_name(opcode),
                location: Location::File(offset),
                problem: format!(
                    "length {len} exceeds the record size limit of {} bytes",
                    self.max_record_bytes
                ),
            },
            source => LogError::Mcap { offset, source },
        }
    }

    fn advance(&mut self) -> Result<Option<LogMessage>, LogError> {
        loop {
            if let Some(message) = self.next_in_chunk()? {
                return Ok(Some(message));
            }
            // Reading ends at DataEnd; running out of input first means the
            // file was cut, even when the cut falls between two records.
            let Some(event) = self.linear.next_event() else {
                return Err(LogError::McapTruncated {
                    offset: self.error_offset(false),
                    file_len: self.bytes_read,
                });
            };
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => self.feed(need)?,
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    let offset = self.next_offset;
                    self.next_offset += 9 + data.len() as u64;
                    let location = Location::File(offset);
                    match self.registry.handle(opcode, data, location)? {
                        Handled::Message(message) => return Ok(Some(message)),
                        Handled::Nothing => {}
                        Handled::End => return Ok(None),
                        Handled::Chunk => {
                            let fail = |problem| LogError::McapRecord {
                                record: "Chunk",
                                location,
                                problem,
                            };
                            let chunk = records::parse_chunk(data).map_err(fail)?;
                            self.chunk
                                .decompressor
                                .decompress(&chunk, self.max_record_bytes, &mut self.chunk.records)
                                .map_err(fail)?;
                            self.chunk.pos = 0;
                            self.chunk.offset = Some(offset);
                        }
                    }
                }
                Err(source) => return Err(self.framing_error(source)),
            }
        }
    }
}

impl<R: Read> Iterator for LogReader<R> {
    type Item = Result<LogMessage, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.advance() {
            Ok(Some(message)) => Some(Ok(message)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(err) => {
                self.done = true;
                Some(Err(err))
            }
        }
    }
}

/// After its last message (or its one error) a reader yields `None` forever.
impl<R: Read> FusedIterator for LogReader<R> {}
