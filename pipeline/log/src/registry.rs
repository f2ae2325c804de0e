//! The channel table of a log being read: Schema and Channel records as
//! they arrive, the topic filter, per-channel message counts, and turning
//! Message records into [`LogMessage`]s. Used by [`crate::read`].

use std::collections::{HashMap, HashSet};
use std::sync::Arc;

use crate::codec;
use crate::error::{Location, LogError};
use crate::msg::RosMessage;
use crate::records::{self, op};

/// One message read from a log, not yet decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogMessage {
    /// The channel's topic.
    pub topic: Arc<str>,
    /// The MCAP channel id.
    pub channel_id: u16,
    /// The MCAP message sequence number.
    pub sequence: u32,
    /// Recorder clock, nanoseconds.
    pub log_time_ns: u64,
    /// Publisher clock, nanoseconds.
    pub publish_time_ns: u64,
    /// The channel's message encoding (`cdr`, `ros1`, ...).
    pub message_encoding: Arc<str>,
    /// The channel's schema name (empty when it has none).
    pub schema_name: Arc<str>,
    /// The payload.
    pub data: Vec<u8>,
}

impl LogMessage {
    /// Decodes the payload by its channel's encoding and schema name; errors
    /// carry the topic and log time.
    pub fn decode(&self) -> Result<RosMessage, LogError> {
        codec::decode(&self.message_encoding, &self.schema_name, &self.data).map_err(|source| {
            LogError::Message {
                topic: self.topic.clone(),
                log_time_ns: self.log_time_ns,
                source: Box::new(source),
            }
        })
    }
}

/// A channel as declared in the log.
#[derive(Debug, Clone)]
pub(crate) struct ChannelEntry {
    pub topic: Arc<str>,
    pub message_encoding: Arc<str>,
    pub schema_name: Arc<str>,
    pub schema_encoding: Arc<str>,
    pub wanted: bool,
}

/// Schemas and channels seen so far, the topic filter, and message counts.
#[derive(Default)]
pub(crate) struct Registry {
    pub topics: Option<HashSet<String>>,
    schemas: HashMap<u16, (Arc<str>, Arc<str>)>,
    pub channels: HashMap<u16, ChannelEntry>,
    pub counts: HashMap<u16, u64>,
}

pub(crate) enum Handled {
    Message(LogMessage),
    Chunk,
    End,
    Nothing,
}

impl Registry {
    pub fn handle(
        &mut self,
        opcode: u8,
        body: &[u8],
        location: Location,
    ) -> Result<Handled, LogError> {
        let fail = |problem: String| LogError::McapRecord {
            record: records::record_name(opcode),
            location,
            problem,
        };
        match opcode {
            op::SCHEMA => {
                let schema = records::parse_schema(body).map_err(fail)?;
                if schema.id == 0 {
                    return Err(fail("schema id 0 is reserved for \"no schema\"".to_owned()));
                }
                let entry = (
                    Arc::<str>::from(schema.name),
                    Arc::<str>::from(schema.encoding),
                );
                match self.schemas.get(&schema.id) {
                    Some(existing) if *existing != entry => {
                        return Err(fail(format!(
                            "schema {} redefined as `{}`, first defined as `{}`",
                            schema.id, entry.0, existing.0
                        )));
                    }
                    Some(_) => {}
                    None => {
                        self.schemas.insert(schema.id, entry);
                    }
                }
                Ok(Handled::Nothing)
            }
            op::CHANNEL => {
                let channel = records::parse_channel(body).map_err(fail)?;
                let (schema_name, schema_encoding) = if channel.schema_id == 0 {
                    (Arc::from(""), Arc::from(""))
                } else {
                    self.schemas.get(&channel.schema_id).cloned().ok_or_else(|| {
                        fail(format!(
                            "channel {} (`{}`) refers to schema {}, which no earlier Schema record defines",
                            channel.id, channel.topic, channel.schema_id
                        ))
                    })?
                };
                let wanted = self
                    .topics
                    .as_ref()
                    .is_none_or(|t| t.contains(&channel.topic));
                let entry = ChannelEntry {
                    topic: Arc::from(channel.topic),
                    message_encoding: Arc::from(channel.message_encoding),
                    schema_name,
                    schema_encoding,
                    wanted,
                };
                match self.channels.get(&channel.id) {
                    Some(existing)
                        if existing.topic != entry.topic
                            || existing.message_encoding != entry.message_encoding
                            || existing.schema_name != entry.schema_name =>
                    {
                        Err(fail(format!(
                            "channel {} redefined as `{}`, first defined as `{}`",
                            channel.id, entry.topic, existing.topic
                        )))
                    }
                    Some(_) => Ok(Handled::Nothing),
                    None => {
                        self.channels.insert(channel.id, entry);
                        Ok(Handled::Nothing)
                    }
                }
            }
            op::MESSAGE => {
                let channel_id = records::message_channel(body).map_err(fail)?;
                let Some(channel) = self.channels.get(&channel_id) else {
                    return Err(fail(format!(
                        "message refers to channel {channel_id}, which no earlier Channel record defines"
                    )));
                };
                *self.counts.entry(channel_id).or_insert(0) += 1;
                if !channel.wanted {
                    return Ok(Handled::Nothing);
                }
                let message = records::parse_message(body).map_err(fail)?;
                Ok(Handled::Message(LogMessage {
                    topic: channel.topic.clone(),
                    channel_id,
                    sequence: message.sequence,
                    log_time_ns: message.log_time,
                    publish_time_ns: message.publish_time,
                    message_encoding: channel.message_encoding.clone(),
                    schema_name: channel.schema_name.clone(),
                    data: message.data.to_vec(),
                }))
            }
            op::CHUNK => Ok(Handled::Chunk),
            op::DATA_END | op::FOOTER => Ok(Handled::End),
            _ => Ok(Handled::Nothing),
        }
    }
}
