//! Listing a log's channels: [`list_channels`].
//!
//! A finished MCAP file ends with a summary section (schemas, channels,
//! per-channel message counts) found through the footer; reading it needs
//! only a seek to the end. When there is no usable summary — a recorder that
//! crashed, a truncated copy, a summary whose CRC fails — the file is scanned
//! from the start instead (messages are skipped, not copied), and the counts
//! are those of the messages scanned; a scan that stops at damage still
//! lists what came before it, with the error in [`ChannelList::damage`].

use std::collections::HashMap;
use std::io::{Read, Seek, SeekFrom};

use crate::error::LogError;
use crate::read::{DEFAULT_MAX_RECORD_BYTES, LogReader};
use crate::records::{self, op};
use crate::wire::WireReader;

/// One channel of a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// The MCAP channel id.
    pub channel_id: u16,
    /// Topic, e.g. `/livox/avia`.
    pub topic: String,
    /// e.g. `cdr` or `ros1`.
    pub message_encoding: String,
    /// e.g. `sensor_msgs/msg/PointCloud2`; empty when the channel has no schema.
    pub schema_name: String,
    /// e.g. `ros2msg`; empty when the channel has no schema.
    pub schema_encoding: String,
    /// Messages on the channel: from the summary's statistics when present,
    /// else counted by the scan. `None` when a summary has no statistics.
    pub message_count: Option<u64>,
}

/// The channels of a log, and how they were found.
#[derive(Debug)]
pub struct ChannelList {
    /// Channels by id.
    pub channels: Vec<ChannelInfo>,
    /// True when read from the summary section, false when found by a scan.
    pub from_summary: bool,
    /// When a scan stopped at damage, the error; the list covers the file
    /// up to it.
    pub damage: Option<LogError>,
}

impl ChannelList {
    /// The channel on `topic`, if any.
    pub fn find(&self, topic: &str) -> Option<&ChannelInfo> {
        self.channels.iter().find(|channel| channel.topic == topic)
    }

    /// The topics of `wanted` that no channel has (to validate a rig).
    pub fn missing<'a>(&self, wanted: impl IntoIterator<Item = &'a str>) -> Vec<&'a str> {
        wanted
            .into_iter()
            .filter(|topic| self.find(topic).is_none())
            .collect()
    }
}

/// Footer record (opcode, length, two offsets, CRC) plus the end magic.
const TAIL_BYTES: u64 = 1 + 8 + 8 + 8 + 4 + 8;

/// Lists the channels of an MCAP log, from its summary when it has a valid
/// one, else by scanning it. Only I/O errors are returned as `Err`.
pub fn list_channels<R: Read + Seek>(mut reader: R) -> Result<ChannelList, LogError> {
    if let Some(list) = read_summary(&mut reader)? {
        return Ok(list);
    }
    reader
        .seek(SeekFrom::Start(0))
        .map_err(|source| LogError::Io { offset: 0, source })?;
    let mut scan = LogReader::new(reader).with_topics(Vec::<String>::new());
    let damage = scan.by_ref().find_map(Result::err);
    let registry = scan.registry();
    let mut channels: Vec<ChannelInfo> = registry
        .channels
        .iter()
        .map(|(&channel_id, entry)| ChannelInfo {
            channel_id,
            topic: entry.topic.to_string(),
            message_encoding: entry.message_encoding.to_string(),
            schema_name: entry.schema_name.to_string(),
            schema_encoding: entry.schema_encoding.to_string(),
            message_count: Some(registry.counts.get(&channel_id).copied().unwrap_or(0)),
        })
        .collect();
    channels.sort_by_key(|channel| channel.channel_id);
    Ok(ChannelList {
        channels,
        from_summary: false,
        damage,
    })
}

fn read_exact_at<R: Read + Seek>(
    reader: &mut R,
    offset: u64,
    len: usize,
) -> Result<Vec<u8>, LogError> {
    let io = |source| LogError::Io { offset, source };
    reader.seek(SeekFrom::Start(offset)).map_err(io)?;
    let mut buf = Vec::with_capacity(len);
    reader.take(len as u64).read_to_end(&mut buf).map_err(io)?;
    Ok(buf)
}

/// The channel list from the summary section; `None` when the file has no
/// summary or it is not usable.
fn read_summary<R: Read + Seek>(reader: &mut R) -> Result<Option<ChannelList>, LogError> {
    let file_len = reader
        .seek(SeekFrom::End(0))
        .map_err(|source| LogError::Io { offset: 0, source })?;
    let Some(footer_at) = file_len
        .checked_sub(TAIL_BYTES)
        .filter(|&at| at >= mcap::MAGIC.len() as u64)
    else {
        return Ok(None);
    };
    let tail = read_exact_at(reader, footer_at, TAIL_BYTES as usize)?;
    let mut r = WireReader::packed("Footer", &tail);
    let (Ok(op::FOOTER), Ok(20), Ok(summary_start), Ok(_), Ok(summary_crc), Ok(magic)) = (
        r.u8("opcode"),
        r.u64("length"),
        r.u64("summary_start"),
        r.u64("summary_offset_start"),
        r.u32("summary_crc"),
        r.take(8, "magic"),
    ) else {
        return Ok(None);
    };
    if magic != mcap::MAGIC
        || summary_start < mcap::MAGIC.len() as u64
        || summary_start >= footer_at
    {
        return Ok(None);
    }
    let Some(len) = usize::try_from(footer_at - summary_start)
        .ok()
        .filter(|&len| len <= DEFAULT_MAX_RECORD_BYTES)
    else {
        return Ok(None);
    };
    let summary = read_exact_at(reader, summary_start, len)?;
    if summary.len() != len {
        return Ok(None);
    }
    if summary_crc != 0 {
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&summary);
        hasher.update(tail.get(..1 + 8 + 8 + 8).unwrap_or_default());
        if hasher.finalize() != summary_crc {
            return Ok(None);
        }
    }
    Ok(parse_summary(&summary))
}

fn parse_summary(summary: &[u8]) -> Option<ChannelList> {
    let mut schemas: HashMap<u16, (String, String)> = HashMap::new();
    let mut channels = Vec::new();
    let mut counts: Option<HashMap<u16, u64>> = None;
    let mut pos = 0;
    while pos < summary.len() {
        let (opcode, body, next) = records::frame(summary, pos).ok()?;
        pos = next;
        match opcode {
            op::SCHEMA => {
                let schema = records::parse_schema(body).ok()?;
                schemas.insert(schema.id, (schema.name, schema.encoding));
            }
            op::CHANNEL => channels.push(records::parse_channel(body).ok()?),
            op::STATISTICS => counts = Some(records::parse_statistics(body).ok()?),
            _ => {}
        }
    }
    if channels.is_empty() {
        return None;
    }
    let mut list = Vec::with_capacity(channels.len());
    for channel in channels {
        let (schema_name, schema_encoding) = if channel.schema_id == 0 {
            (String::new(), String::new())
        } else {
            schemas.get(&channel.schema_id)?.clone()
        };
        list.push(ChannelInfo {
            channel_id: channel.id,
            topic: channel.topic,
            message_encoding: channel.message_encoding,
            schema_name,
            schema_encoding,
            message_count: counts
                .as_ref()
                .map(|c| c.get(&channel.id).copied().unwrap_or(0)),
        });
    }
    list.sort_by_key(|channel| channel.channel_id);
    list.dedup_by_key(|channel| channel.channel_id);
    Some(ChannelList {
        channels: list,
        from_summary: true,
        damage: None,
    })
}
