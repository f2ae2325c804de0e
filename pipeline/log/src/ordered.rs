//! Per-sensor streams in header-stamp order: [`StampOrdered`].
//!
//! MCAP files are in recorder (`log_time`) order, and a sensor's messages
//! can reach the recorder out of stamp order (transport jitter). Each sensor
//! has its own clock, so stamps of different topics are not comparable and
//! are never merged against each other. This adapter decodes messages and
//! keeps a small min-heap per topic: once a topic holds more than `depth`
//! messages, the one with the smallest stamp is emitted. Each topic's
//! messages therefore come out in non-decreasing stamp order, interleaved
//! across topics roughly as in the file, with at most `depth` messages per
//! topic held in memory.
//!
//! Items are per-message `Err`s (a payload that does not decode, a stamp
//! older than one already emitted on its topic — disorder deeper than the
//! buffer) and the stream goes on after them; a fatal reader error
//! ([`LogError::is_fatal`]) is yielded after everything buffered, and ends
//! the stream.

use std::cmp::{Ordering, Reverse};
use std::collections::{BinaryHeap, HashMap, VecDeque};
use std::iter::FusedIterator;
use std::sync::Arc;

use crate::error::LogError;
use crate::msg::RosMessage;
use crate::read::LogMessage;

/// A decoded message with where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct StampedMessage {
    /// The channel's topic.
    pub topic: Arc<str>,
    /// The recorder's time for it.
    pub log_time_ns: u64,
    /// The message; its stamp is `message.stamp_ns()`.
    pub message: RosMessage,
}

struct Entry {
    stamp_ns: i64,
    arrival: u64,
    message: StampedMessage,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Entry {}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        (self.stamp_ns, self.arrival).cmp(&(other.stamp_ns, other.arrival))
    }
}

/// A reasonable reorder depth: a buffer of `depth` messages per topic is
/// enough when no message arrives more than `depth` places after one
/// stamped later on the same topic.
pub const DEFAULT_REORDER_DEPTH: usize = 16;

#[derive(Default)]
struct TopicBuffer {
    heap: BinaryHeap<Reverse<Entry>>,
    emitted_ns: Option<i64>,
}

/// Decodes a stream of [`LogMessage`]s and orders each topic by header
/// stamp. See the module docs.
pub struct StampOrdered<I> {
    source: I,
    depth: usize,
    topics: HashMap<Arc<str>, TopicBuffer>,
    ready: VecDeque<Result<StampedMessage, LogError>>,
    arrivals: u64,
    finished: bool,
}

impl<I> StampOrdered<I>
where
    I: Iterator<Item = Result<LogMessage, LogError>>,
{
    /// Wraps a message stream (usually a [`crate::LogReader`]).
    pub fn new(source: I, depth: usize) -> Self {
        StampOrdered {
            source,
            depth,
            topics: HashMap::new(),
            ready: VecDeque::new(),
            arrivals: 0,
            finished: false,
        }
    }

    fn push(&mut self, message: StampedMessage) {
        let stamp_ns = message.message.stamp_ns();
        let buffer = self.topics.entry(message.topic.clone()).or_default();
        if let Some(emitted_ns) = buffer.emitted_ns.filter(|&emitted| stamp_ns < emitted) {
            self.ready.push_back(Err(LogError::StampOutOfOrder {
                topic: message.topic,
                stamp_ns,
                emitted_ns,
                depth: self.depth,
            }));
            return;
        }
        self.arrivals += 1;
        buffer.heap.push(Reverse(Entry {
            stamp_ns,
            arrival: self.arrivals,
            message,
        }));
        if buffer.heap.len() > self.depth
            && let Some(Reverse(entry)) = buffer.heap.pop()
        {
            buffer.emitted_ns = Some(entry.stamp_ns);
            self.ready.push_back(Ok(entry.message));
        }
    }

    /// Empties every buffer, each topic in stamp order, choosing among the
    /// topics' next messages the one that arrived first.
    fn flush(&mut self) {
        loop {
            let next = self
                .topics
                .iter()
                .filter_map(|(topic, buffer)| {
                    buffer
                        .heap
                        .peek()
                        .map(|Reverse(e)| (e.arrival, topic.clone()))
                })
                .min();
            let Some((_, topic)) = next else { break };
            let Some(buffer) = self.topics.get_mut(&topic) else {
                break;
            };
            let Some(Reverse(entry)) = buffer.heap.pop() else {
                break;
            };
            buffer.emitted_ns = Some(entry.stamp_ns);
            self.ready.push_back(Ok(entry.message));
        }
    }
}

impl<I> Iterator for StampOrdered<I>
where
    I: Iterator<Item = Result<LogMessage, LogError>>,
{
    type Item = Result<StampedMessage, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(item) = self.ready.pop_front() {
                return Some(item);
            }
            if self.finished {
                return None;
            }
            match self.source.next() {
                None => {
                    self.flush();
                    self.finished = true;
                }
                Some(Err(err)) if err.is_fatal() => {
                    self.flush();
                    self.ready.push_back(Err(err));
                    self.finished = true;
                }
                Some(Err(err)) => self.ready.push_back(Err(err)),
                Some(Ok(raw)) => match raw.decode() {
                    Ok(message) => self.push(StampedMessage {
                        topic: raw.topic,
                        log_time_ns: raw.log_time_ns,
                        message,
                    }),
                    Err(err) => self.ready.push_back(Err(err)),
                },
            }
        }
    }
}

/// Once the source has ended (or failed) and the buffers are empty, `None` forever.
impl<I> FusedIterator for StampOrdered<I> where I: Iterator<Item = Result<LogMessage, LogError>> {}
