//! MCAP record bodies this crate reads itself, and chunk decompression.
//!
//! The `mcap` crate frames the top-level records (see [`crate::read`]); the
//! bodies of Schema, Channel, Message, Chunk and Statistics records, the
//! records inside a chunk and the chunk's decompression are handled here, so
//! that every length is checked against the bytes actually present (and a
//! size limit) before anything is allocated, and errors name the field.
//! Problems are returned as text and placed by the caller (file offset,
//! chunk offset).

use std::collections::HashMap;
use std::io::Read;

use crate::wire::WireReader;

pub(crate) use mcap::records::op;

/// The record type's name for error messages.
pub(crate) fn record_name(opcode: u8) -> &'static str {
    match opcode {
        op::HEADER => "Header",
        op::FOOTER => "Footer",
        op::SCHEMA => "Schema",
        op::CHANNEL => "Channel",
        op::MESSAGE => "Message",
        op::CHUNK => "Chunk",
        op::MESSAGE_INDEX => "MessageIndex",
        op::CHUNK_INDEX => "ChunkIndex",
        op::ATTACHMENT => "Attachment",
        op::ATTACHMENT_INDEX => "AttachmentIndex",
        op::STATISTICS => "Statistics",
        op::METADATA => "Metadata",
        op::METADATA_INDEX => "MetadataIndex",
        op::SUMMARY_OFFSET => "SummaryOffset",
        op::DATA_END => "DataEnd",
        _ => "unknown",
    }
}

pub(crate) struct SchemaRecord {
    pub id: u16,
    pub name: String,
    pub encoding: String,
}

pub(crate) fn parse_schema(body: &[u8]) -> Result<SchemaRecord, String> {
    let mut r = WireReader::packed("Schema", body);
    let record = SchemaRecord {
        id: r.u16("id").map_err(|e| e.to_string())?,
        name: r.string("name").map_err(|e| e.to_string())?,
        encoding: r.string("encoding").map_err(|e| e.to_string())?,
    };
    r.byte_seq("data").map_err(|e| e.to_string())?;
    Ok(record)
}

pub(crate) struct ChannelRecord {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
}

pub(crate) fn parse_channel(body: &[u8]) -> Result<ChannelRecord, String> {
    let mut r = WireReader::packed("Channel", body);
    let record = ChannelRecord {
        id: r.u16("id").map_err(|e| e.to_string())?,
        schema_id: r.u16("schema_id").map_err(|e| e.to_string())?,
        topic: r.string("topic").map_err(|e| e.to_string())?,
        message_encoding: r.string("message_encoding").map_err(|e| e.to_string())?,
    };
    // The metadata map is a byte length and the entries; it is not needed.
    r.byte_seq("metadata").map_err(|e| e.to_string())?;
    Ok(record)
}

pub(crate) struct MessageRecord<'a> {
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
}

/// Just the channel id, for skipping unwanted messages cheaply.
pub(crate) fn message_channel(body: &[u8]) -> Result<u16, String> {
    WireReader::packed("Message", body)
        .u16("channel_id")
        .map_err(|e| e.to_string())
}

pub(crate) fn parse_message(body: &[u8]) -> Result<MessageRecord<'_>, String> {
    let mut r = WireReader::packed("Message", body);
    r.u16("channel_id").map_err(|e| e.to_string())?;
    let sequence = r.u32("sequence").map_err(|e| e.to_string())?;
    let log_time = r.u64("log_time").map_err(|e| e.to_string())?;
    let publish_time = r.u64("publish_time").map_err(|e| e.to_string())?;
    let data = r.take(r.remaining(), "data").map_err(|e| e.to_string())?;
    Ok(MessageRecord {
        sequence,
        log_time,
        publish_time,
        data,
    })
}

pub(crate) struct ChunkRecord<'a> {
    pub uncompressed_size: u64,
    pub uncompressed_crc: u32,
    pub compression: String,
    pub records: &'a [u8],
}

pub(crate) fn parse_chunk(body: &[u8]) -> Result<ChunkRecord<'_>, String> {
    let mut r = WireReader::packed("Chunk", body);
    let e = |e: crate::LogError| e.to_string();
    r.u64("message_start_time").map_err(e)?;
    r.u64("message_end_time").map_err(e)?;
    let uncompressed_size = r.u64("uncompressed_size").map_err(e)?;
    let uncompressed_crc = r.u32("uncompressed_crc").map_err(e)?;
    let compression = r.string("compression").map_err(e)?;
    let compressed_size = r.u64("compressed_size").map_err(e)?;
    let remaining = r.remaining();
    let records = usize::try_from(compressed_size)
        .ok()
        .filter(|&n| n <= remaining)
        .map(|n| r.take(n, "records"))
        .ok_or_else(|| {
            format!(
                "compressed_size {compressed_size} exceeds the {remaining} bytes left in the record"
            )
        })?
        .map_err(e)?;
    Ok(ChunkRecord {
        uncompressed_size,
        uncompressed_crc,
        compression,
        records,
    })
}

/// `channel_message_counts` of a Statistics record.
pub(crate) fn parse_statistics(body: &[u8]) -> Result<HashMap<u16, u64>, String> {
    let mut r = WireReader::packed("Statistics", body);
    let e = |e: crate::LogError| e.to_string();
    r.u64("message_count").map_err(e)?;
    r.u16("schema_count").map_err(e)?;
    r.u32("channel_count").map_err(e)?;
    r.u32("attachment_count").map_err(e)?;
    r.u32("metadata_count").map_err(e)?;
    r.u32("chunk_count").map_err(e)?;
    r.u64("message_start_time").map_err(e)?;
    r.u64("message_end_time").map_err(e)?;
    let map = r.byte_seq("channel_message_counts").map_err(e)?;
    let mut m = WireReader::packed("Statistics", map);
    let mut counts = HashMap::new();
    while m.remaining() > 0 {
        let channel = m.u16("channel_message_counts.channel_id").map_err(e)?;
        let count = m.u64("channel_message_counts.count").map_err(e)?;
        counts.insert(channel, count);
    }
    Ok(counts)
}

/// One record framed inside a buffer of records (a chunk or the summary):
/// its opcode, body, and the offset of the record after it.
pub(crate) fn frame(buf: &[u8], pos: usize) -> Result<(u8, &[u8], usize), String> {
    let rest = buf
        .get(pos..)
        .ok_or_else(|| format!("record offset {pos} is past the end ({} bytes)", buf.len()))?;
    let mut r = WireReader::packed("record", rest);
    let opcode = r.u8("opcode").map_err(|e| e.to_string())?;
    let len = r.u64("length").map_err(|e| e.to_string())?;
    let remaining = r.remaining();
    let body = usize::try_from(len)
        .ok()
        .filter(|&n| n <= remaining)
        .map(|n| r.take(n, "body"))
        .ok_or_else(|| {
            format!(
                "{} record claims {len} bytes, only {remaining} remain",
                record_name(opcode)
            )
        })?
        .map_err(|e| e.to_string())?;
    Ok((opcode, body, pos + r.position()))
}

/// Decompresses chunks, reusing one zstd context.
#[derive(Default)]
pub(crate) struct Decompressor {
    zstd: Option<zstd::bulk::Decompressor<'static>>,
}

impl Decompressor {
    /// Decompresses `chunk.records` into `out` (cleared first), checking the
    /// size against the chunk header and `limit`, and the CRC when non-zero.
    pub fn decompress(
        &mut self,
        chunk: &ChunkRecord<'_>,
        limit: usize,
        out: &mut Vec<u8>,
    ) -> Result<(), String> {
        let size = usize::try_from(chunk.uncompressed_size)
            .ok()
            .filter(|&n| n <= limit)
            .ok_or_else(|| {
                format!(
                    "uncompressed_size {} exceeds the record size limit of {limit} bytes",
                    chunk.uncompressed_size
                )
            })?;
        out.clear();
        match chunk.compression.as_str() {
            "" => {
                if chunk.records.len() != size {
                    return Err(format!(
                        "uncompressed chunk holds {} bytes of records, its header says {size}",
                        chunk.records.len()
                    ));
                }
                out.extend_from_slice(chunk.records);
            }
            "zstd" => {
                let zstd = match &mut self.zstd {
                    Some(zstd) => zstd,
                    None => self.zstd.insert(
                        zstd::bulk::Decompressor::new()
                            .map_err(|err| format!("zstd initialisation failed: {err}"))?,
                    ),
                };
                out.reserve_exact(size);
                let written = zstd
                    .decompress_to_buffer(chunk.records, out)
                    .map_err(|err| {
                        format!("zstd decompression failed (expected {size} bytes): {err}")
                    })?;
                if written != size {
                    return Err(format!(
                        "zstd data decompressed to {written} bytes, the header says {size}"
                    ));
                }
            }
            "lz4" => {
                out.reserve_exact(size);
                let decoder = lz4::Decoder::new(chunk.records)
                    .map_err(|err| format!("lz4 initialisation failed: {err}"))?;
                decoder
                    .take(size as u64 + 1)
                    .read_to_end(out)
                    .map_err(|err| {
                        format!("lz4 decompression failed (expected {size} bytes): {err}")
                    })?;
                if out.len() != size {
                    return Err(format!(
                        "lz4 data decompressed to {}{} bytes, the header says {size}",
                        if out.len() > size { "more than " } else { "" },
                        out.len().min(size)
                    ));
                }
            }
            other => {
                return Err(format!(
                    "unsupported chunk compression `{other}` (supported: none, zstd, lz4)"
                ));
            }
        }
        if chunk.uncompressed_crc != 0 {
            let computed = crc32fast::hash(out);
            if computed != chunk.uncompressed_crc {
                return Err(format!(
                    "chunk CRC mismatch: expected {:08X}, computed {computed:08X}",
                    chunk.uncompressed_crc
                ));
            }
        }
        Ok(())
    }
}
