//! `--until-ns`: a copy of a log holding only the messages stamped before a
//! time, for the labeller (which reads whole logs). Messages are decoded for
//! their header stamp and written again with the log's own encoding; topics
//! in `drop_topics` (the ground truth, which training never reads) are left
//! out entirely. Undecodable messages are dropped, as the labeller would skip them.

use std::io::{Cursor, Read};

use uavcast_log::{Encoding, LogReader, LogWriter};

use crate::error::Result;

/// What [`cut_log`] kept.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CutStats {
    pub kept: usize,
    pub dropped_late: usize,
    pub dropped_topic: usize,
    pub undecodable: usize,
}

/// The messages of `log` stamped before `until_ns`, as new MCAP bytes.
pub fn cut_log<R: Read>(log: R, until_ns: i64, drop_topics: &[String]) -> Result<(Vec<u8>, CutStats)> {
    let mut writer: Option<LogWriter<Cursor<Vec<u8>>>> = None;
    let mut stats = CutStats::default();
    for m in LogReader::new(log) {
        let m = m?;
        if drop_topics.iter().any(|t| **t == *m.topic) {
            stats.dropped_topic += 1;
            continue;
        }
        let Ok(message) = m.decode() else {
            stats.undecodable += 1;
            continue;
        };
        if message.stamp_ns() >= until_ns {
            stats.dropped_late += 1;
            continue;
        }
        let w = match &mut writer {
            Some(w) => w,
            None => {
                let encoding = Encoding::from_message_encoding(&m.message_encoding).unwrap_or_default();
                writer.insert(LogWriter::new(Cursor::new(Vec::new()), encoding)?)
            }
        };
        w.write(&m.topic, m.log_time_ns, &message)?;
        stats.kept += 1;
    }
    let bytes = match writer {
        Some(w) => w.finish()?.into_inner(),
        None => LogWriter::new(Cursor::new(Vec::new()), Encoding::default())?.finish()?.into_inner(),
    };
    Ok((bytes, stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use uavcast_log::{Header, PointStamped, RosMessage};

    #[test]
    fn keeps_only_earlier_messages_of_kept_topics() {
        let mut w = LogWriter::new(Cursor::new(Vec::new()), Encoding::Ros2Cdr).unwrap();
        for (i, topic) in ["/a", "/gt", "/a", "/a"].iter().enumerate() {
            let msg = RosMessage::PointStamped(PointStamped {
                header: Header { seq: 0, stamp_ns: 1_000 * i as i64, frame_id: "rig".into() },
                point: nalgebra::Point3::new(i as f64, 0.0, 0.0),
            });
            w.write(topic, 1_000 * i as u64, &msg).unwrap();
        }
        let bytes = w.finish().unwrap().into_inner();
        let (cut, stats) = cut_log(bytes.as_slice(), 2_500, &["/gt".to_string()]).unwrap();
        assert_eq!(stats, CutStats { kept: 2, dropped_late: 1, dropped_topic: 1, undecodable: 0 });
        let stamps: Vec<i64> = LogReader::new(cut.as_slice()).map(|m| m.unwrap().decode().unwrap().stamp_ns()).collect();
        assert_eq!(stamps, vec![0, 2_000]);
    }
}
