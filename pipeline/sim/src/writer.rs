//! From simulated sensor frames to ROS messages in the MCAP log, through
//! `uavcast-log`'s [`LogWriter`]. Messages are written in `log_time` order
//! (the recording host's arrival time): each is held in a queue until no
//! later event can arrive before it, so jitter between sensors reorders them
//! as a real recorder would see them.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use std::io::{Seek, Write};

use uavcast_log::{
    CompressedImage, Encoding, Header, LivoxCustomMsg, LivoxPoint, LogWriter, Point, PointCloud,
    PointStamped, RosMessage,
};

use crate::lidar::LidarScan;
use crate::radar::RadarFrame;
use crate::{LidarMessageFormat, LogEncoding, SimError};

struct Pending {
    log_time_ns: u64,
    order: u64,
    topic: &'static str,
    message: RosMessage,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        (self.log_time_ns, self.order) == (other.log_time_ns, other.order)
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (self.log_time_ns, self.order).cmp(&(other.log_time_ns, other.order))
    }
}

/// The log being written.
pub(crate) struct SimLog<W: Write + Seek> {
    writer: LogWriter<W>,
    queue: BinaryHeap<Reverse<Pending>>,
    order: u64,
    seq: BTreeMap<&'static str, u32>,
    counts: BTreeMap<String, u64>,
}

fn map_log(e: uavcast_log::LogError) -> SimError {
    SimError::Log(e.to_string())
}

impl<W: Write + Seek> SimLog<W> {
    pub fn new(sink: W, encoding: LogEncoding) -> Result<Self, SimError> {
        let encoding = match encoding {
            LogEncoding::Ros2 => Encoding::Ros2Cdr,
            LogEncoding::Ros1 => Encoding::Ros1,
        };
        Ok(Self {
            writer: LogWriter::new(sink, encoding).map_err(map_log)?,
            queue: BinaryHeap::new(),
            order: 0,
            seq: BTreeMap::new(),
            counts: BTreeMap::new(),
        })
    }

    /// A header with the topic's next sequence number.
    pub fn header(&mut self, topic: &'static str, stamp_ns: i64, frame_id: &str) -> Header {
        let seq = self.seq.entry(topic).or_insert(0);
        let header = Header {
            seq: *seq,
            stamp_ns,
            frame_id: frame_id.to_owned(),
        };
        *seq += 1;
        header
    }

    /// Queues a message for `log_time_ns`.
    pub fn push(&mut self, topic: &'static str, log_time_ns: u64, message: RosMessage) {
        self.order += 1;
        self.queue.push(Reverse(Pending {
            log_time_ns,
            order: self.order,
            topic,
            message,
        }));
    }

    /// Writes every queued message that arrived no later than `until_ns`.
    pub fn flush_until(&mut self, until_ns: u64) -> Result<(), SimError> {
        while self
            .queue
            .peek()
            .is_some_and(|Reverse(p)| p.log_time_ns <= until_ns)
        {
            let Some(Reverse(p)) = self.queue.pop() else {
                break;
            };
            self.writer
                .write(p.topic, p.log_time_ns, &p.message)
                .map_err(map_log)?;
            *self.counts.entry(p.topic.to_owned()).or_insert(0) += 1;
        }
        Ok(())
    }

    /// Writes the rest and the MCAP summary; returns the sink and the
    /// number of messages written per topic.
    pub fn finish(mut self) -> Result<(W, BTreeMap<String, u64>), SimError> {
        self.flush_until(u64::MAX)?;
        Ok((self.writer.finish().map_err(map_log)?, self.counts))
    }

    pub fn image(&mut self, topic: &'static str, stamp_ns: i64, jpeg: Vec<u8>) -> RosMessage {
        RosMessage::CompressedImage(CompressedImage {
            header: self.header(topic, stamp_ns, "cam0"),
            format: "jpeg".into(),
            data: jpeg,
        })
    }

    pub fn lidar(
        &mut self,
        topic: &'static str,
        frame_id: &str,
        scan: &LidarScan,
        format: LidarMessageFormat,
        lidar_id: u8,
    ) -> RosMessage {
        let header = self.header(topic, scan.stamp_ns, frame_id);
        match format {
            LidarMessageFormat::PointCloud2 => RosMessage::PointCloud2(PointCloud {
                header,
                points: scan
                    .points
                    .iter()
                    .map(|p| Point {
                        x: p.point_in_sensor[0],
                        y: p.point_in_sensor[1],
                        z: p.point_in_sensor[2],
                        intensity: f32::from(p.reflectivity),
                        time_offset_ns: i64::from(p.offset_ns),
                    })
                    .collect(),
                has_intensity: true,
                has_time: true,
            }),
            LidarMessageFormat::LivoxCustom => RosMessage::LivoxCustomMsg(LivoxCustomMsg {
                header,
                timebase_ns: scan.stamp_ns as u64,
                lidar_id,
                rsvd: [0; 3],
                points: scan
                    .points
                    .iter()
                    .map(|p| LivoxPoint {
                        offset_time_ns: p.offset_ns,
                        x: p.point_in_sensor[0],
                        y: p.point_in_sensor[1],
                        z: p.point_in_sensor[2],
                        reflectivity: p.reflectivity,
                        tag: 0,
                        line: p.line,
                    })
                    .collect(),
            }),
        }
    }

    pub fn radar(&mut self, topic: &'static str, frame: &RadarFrame) -> RosMessage {
        RosMessage::PointCloud2(PointCloud {
            header: self.header(topic, frame.stamp_ns, "radar"),
            points: frame
                .points
                .iter()
                .map(|p| Point {
                    x: p.point_in_sensor[0],
                    y: p.point_in_sensor[1],
                    z: p.point_in_sensor[2],
                    intensity: p.snr_db,
                    time_offset_ns: 0,
                })
                .collect(),
            has_intensity: true,
            has_time: false,
        })
    }

    pub fn ground_truth(
        &mut self,
        topic: &'static str,
        stamp_ns: i64,
        position_m: [f64; 3],
    ) -> RosMessage {
        RosMessage::PointStamped(PointStamped {
            header: self.header(topic, stamp_ns, "rig"),
            point: nalgebra::Point3::from(position_m),
        })
    }
}
