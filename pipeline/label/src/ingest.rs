//! The first pass over the log: range-sensor scans into the rig frame,
//! static removal per sensor, clustering, and the camera's frame stamps.
//!
//! Only the rig's range-sensor and camera topics are requested from the
//! reader; the ground-truth topic is never read (not even decoded) — it is
//! not in the topic filter, and a rig whose sensor topic *is* the
//! ground-truth topic is refused.

use std::collections::HashMap;
use std::io::Read;

use nalgebra::{Isometry3, Point3};
use uavcast_geometry::Rig;
use uavcast_log::{LogReader, RosMessage, DEFAULT_REORDER_DEPTH};

use crate::cluster::{Cluster, cluster_scan};
use crate::edges::RangeImage;
use crate::static_map::{MovingScan, RangeScan, StaticFilter};
use crate::{LabelConfig, LabelError, Progress, Stage};

/// One scan after static removal (its clusters live in [`RangeData::clusters`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ScanInfo {
    pub stamp_ns: i64,
    pub total_points: usize,
    pub moving_points: usize,
}

/// What the first pass keeps.
#[derive(Clone, Debug, Default)]
pub struct RangeData {
    /// The log epoch: every `*_s` time is seconds after it, ns.
    pub epoch_ns: i64,
    /// Every cluster of every sensor (times on the sensor's clock).
    pub clusters: Vec<Cluster>,
    /// Scans per sensor, in stamp order (`Cluster::scan_index` indexes these).
    pub scans: Vec<Vec<ScanInfo>>,
    /// Camera frame stamps, camera clock, in stamp order.
    pub camera_stamps_ns: Vec<i64>,
    /// Messages that could not be decoded or were out of stamp order.
    pub skipped_messages: usize,
    /// Voxels the LiDARs found to be static structure (occlusion tests).
    pub structure: crate::static_map::VoxelMap<()>,
    /// Each LiDAR's static returns as a range image (edge alignment).
    pub range_images: Vec<RangeImage>,
}

/// Counts the bytes a reader hands out.
pub(crate) struct Counting<R> {
    pub inner: R,
    pub count: std::rc::Rc<std::cell::Cell<u64>>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.count.set(self.count.get() + n as u64);
        Ok(n)
    }
}

/// The topics a labelling pass may read; refuses the ground-truth topic.
pub(crate) fn checked_topics(rig: &Rig) -> Result<Vec<String>, LabelError> {
    let mut topics: Vec<String> = rig.range_sensors().map(|s| s.topic.clone()).collect();
    topics.push(rig.camera.topic.clone());
    if let Some(gt) = &rig.ground_truth_topic {
        if let Some(t) = topics.iter().find(|t| *t == gt) {
            return Err(LabelError::Topic {
                topic: t.clone(),
                problem: "is the ground-truth topic; labelling never reads ground truth".into(),
            });
        }
    }
    Ok(topics)
}

fn moving_into_clusters(scan: MovingScan, data: &mut RangeData, config: &LabelConfig) {
    let s = scan.sensor_index;
    if let Some(image) = data.range_images.get_mut(s) {
        image.add(&scan.static_points_in_rig);
        image.extend_support(&scan.points_in_rig);
    }
    let index = data.scans[s].len();
    let clusters = cluster_scan(&scan, index, data.epoch_ns, &config.cluster_params());
    data.scans[s].push(ScanInfo {
        stamp_ns: scan.stamp_ns,
        total_points: scan.total_points,
        moving_points: scan.points_in_rig.len(),
    });
    data.clusters.extend(clusters);
}

/// Runs the first pass over `log` (see the module docs).
pub fn read_range_data<R: Read>(
    log: R,
    total_bytes: u64,
    rig: &Rig,
    config: &LabelConfig,
    progress: &mut dyn FnMut(Progress),
) -> Result<RangeData, LabelError> {
    let topics = checked_topics(rig)?;
    let sensors: Vec<(String, Isometry3<f64>)> =
        rig.range_sensors().map(|s| (s.topic.clone(), s.rig_from_sensor)).collect();
    let by_topic: HashMap<&str, usize> = sensors.iter().enumerate().map(|(i, (t, _))| (t.as_str(), i)).collect();
    let mut filters: Vec<StaticFilter> = sensors.iter().map(|_| StaticFilter::new(config.static_params())).collect();
    let mut data = RangeData { scans: vec![Vec::new(); sensors.len()], ..RangeData::default() };
    let bin_rad = config.edge_bin_deg.to_radians();
    data.range_images = rig.lidars.iter().map(|l| RangeImage::new(&l.rig_from_sensor, bin_rad)).collect();
    let mut epoch: Option<i64> = None;
    let count = std::rc::Rc::new(std::cell::Cell::new(0u64));
    let reader = LogReader::new(Counting { inner: log, count: count.clone() }).with_topics(topics);
    let (min_r2, max_r2) = ((config.min_range_m.powi(2)) as f32, (config.max_range_m.powi(2)) as f32);
    let mut last_report = 0u64;
    for item in reader.stamp_ordered(DEFAULT_REORDER_DEPTH) {
        let message = match item {
            Ok(m) => m,
            Err(e) if e.is_fatal() => return Err(LabelError::Log(e.to_string())),
            Err(_) => {
                data.skipped_messages += 1;
                continue;
            }
        };
        let stamp_ns = message.message.stamp_ns();
        data.epoch_ns = *epoch.get_or_insert(stamp_ns);
        if *message.topic == *rig.camera.topic {
            match &message.message {
                RosMessage::CompressedImage(_) | RosMessage::Image(_) => data.camera_stamps_ns.push(stamp_ns),
                other => {
                    return Err(LabelError::Topic {
                        topic: rig.camera.topic.clone(),
                        problem: format!("expected CompressedImage or Image, found {:?}", other.kind()),
                    });
                }
            }
        } else if let Some(&s) = by_topic.get(&*message.topic) {
            let kind = message.message.kind();
            let Some(cloud) = message.message.into_point_cloud() else {
                return Err(LabelError::Topic {
                    topic: sensors[s].0.clone(),
                    problem: format!("expected PointCloud2 or Livox CustomMsg, found {kind:?}"),
                });
            };
            let rig_from_sensor = sensors[s].1.cast::<f32>();
            let mut scan = RangeScan { sensor_index: s, stamp_ns, ..RangeScan::default() };
            scan.points_in_rig.reserve(cloud.points.len());
            for p in &cloud.points {
                let r2 = p.x * p.x + p.y * p.y + p.z * p.z;
                if !(min_r2..=max_r2).contains(&r2) {
                    continue;
                }
                let q = rig_from_sensor * Point3::new(p.x, p.y, p.z);
                scan.points_in_rig.push([q.x, q.y, q.z]);
                scan.point_offset_s.push(if cloud.has_time { p.time_offset_ns as f32 * 1e-9 } else { 0.0 });
            }
            for moving in filters[s].push(scan) {
                moving_into_clusters(moving, &mut data, config);
            }
        }
        let done = count.get();
        if done - last_report > (1 << 20) {
            last_report = done;
            progress(Progress { stage: Stage::ReadingRangeSensors, done, total: total_bytes });
        }
    }
    for (s, f) in filters.iter_mut().enumerate() {
        for moving in f.finish() {
            moving_into_clusters(moving, &mut data, config);
        }
        // Radar structure is too sparse and noisy to judge occlusion by.
        if s < rig.lidars.len() {
            data.structure.extend(f.structure().keys().map(|k| (*k, ())));
        }
    }
    progress(Progress { stage: Stage::ReadingRangeSensors, done: total_bytes, total: total_bytes });
    if data.camera_stamps_ns.is_empty() {
        return Err(LabelError::Topic { topic: rig.camera.topic.clone(), problem: "has no messages in the log".into() });
    }
    Ok(data)
}
