//! Static-structure removal, per range sensor.
//!
//! A voxel that is occupied in many scans of a sliding time window is static
//! structure (ground, buildings, trees); a drone passes through a voxel in a
//! scan or a few. [`StaticFilter`] streams one sensor's scans in stamp order,
//! keeps the occupancy count of every voxel over the scans stamped within
//! `±window` of the scan being judged, and hands the scan on with only its
//! points in voxels occupied in fewer than `max(min_scans, min_fraction · n)`
//! of those `n` scans. Memory is the window's scans, not the log's.
//!
//! A non-repetitive scan pattern (Livox) hits a background voxel only in a
//! fraction of scans, hence a fraction rather than "every scan"; a target
//! that hovers longer than `min_fraction · window` in one voxel becomes
//! static, which is what "not static" means for the labeller.

use std::collections::{HashMap, VecDeque};
use std::hash::{BuildHasherDefault, Hasher};

/// A fast multiplicative hasher for packed voxel keys (FxHash's mix).
#[derive(Default, Clone, Copy)]
pub struct VoxelHasher(u64);

impl Hasher for VoxelHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(u64::from(*b));
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

/// A `HashMap` keyed by packed voxels.
pub type VoxelMap<V> = HashMap<u64, V, BuildHasherDefault<VoxelHasher>>;

/// Packs the voxel of a point (21 bits per axis, ±10⁶ voxels).
pub fn voxel_key(point: &[f32; 3], inv_voxel_m: f32) -> u64 {
    let mut key = 0u64;
    for (axis, c) in point.iter().enumerate() {
        let i = (c * inv_voxel_m).floor() as i64 + (1 << 20);
        key |= ((i.clamp(0, (1 << 21) - 1)) as u64) << (21 * axis);
    }
    key
}

/// One scan of one range sensor, points in the rig frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RangeScan {
    /// Index of the sensor in [`uavcast_geometry::Rig::range_sensors`] order.
    pub sensor_index: usize,
    /// Header stamp, the sensor's own clock, ns.
    pub stamp_ns: i64,
    pub points_in_rig: Vec<[f32; 3]>,
    /// Per-point time relative to `stamp_ns`, s (0 where the message has none).
    pub point_offset_s: Vec<f32>,
}

/// A scan after static removal: only the moving points remain.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MovingScan {
    pub sensor_index: usize,
    pub stamp_ns: i64,
    pub points_in_rig: Vec<[f32; 3]>,
    pub point_offset_s: Vec<f32>,
    /// How many points the scan had before removal.
    pub total_points: usize,
}

/// Parameters of [`StaticFilter`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaticParams {
    pub voxel_m: f64,
    /// Half-width of the occupancy window, ns.
    pub half_window_ns: i64,
    pub min_fraction: f64,
    pub min_scans: u32,
}

struct Buffered {
    scan: RangeScan,
    keys: Vec<u64>,
    unique: Vec<u64>,
}

/// Streaming static-structure filter for one sensor (see the module docs).
pub struct StaticFilter {
    params: StaticParams,
    inv_voxel: f32,
    counts: VoxelMap<u32>,
    buffer: VecDeque<Buffered>,
    /// Scans `[0, next_out)` of the buffer have been emitted; `[0, counted)`
    /// are in `counts`.
    next_out: usize,
    counted: usize,
}

impl StaticFilter {
    pub fn new(params: StaticParams) -> Self {
        Self {
            params,
            inv_voxel: (1.0 / params.voxel_m) as f32,
            counts: VoxelMap::default(),
            buffer: VecDeque::new(),
            next_out: 0,
            counted: 0,
        }
    }

    /// Adds the next scan (stamps must not decrease; an earlier one is
    /// judged with what the window holds) and returns the scans whose window
    /// is now complete.
    pub fn push(&mut self, scan: RangeScan) -> Vec<MovingScan> {
        let keys: Vec<u64> = scan.points_in_rig.iter().map(|p| voxel_key(p, self.inv_voxel)).collect();
        let mut unique = keys.clone();
        unique.sort_unstable();
        unique.dedup();
        let newest = scan.stamp_ns;
        self.buffer.push_back(Buffered { scan, keys, unique });
        let mut out = Vec::new();
        while self.next_out < self.buffer.len()
            && self.buffer[self.next_out].scan.stamp_ns + self.params.half_window_ns < newest
        {
            out.push(self.emit_next());
        }
        out
    }

    /// Emits every scan still held.
    pub fn finish(&mut self) -> Vec<MovingScan> {
        let mut out = Vec::new();
        while self.next_out < self.buffer.len() {
            out.push(self.emit_next());
        }
        out
    }

    fn add(&mut self, i: usize) {
        for k in &self.buffer[i].unique {
            *self.counts.entry(*k).or_insert(0) += 1;
        }
    }

    fn remove_front(&mut self) {
        if let Some(front) = self.buffer.pop_front() {
            for k in &front.unique {
                if let Some(c) = self.counts.get_mut(k) {
                    *c -= 1;
                    if *c == 0 {
                        self.counts.remove(k);
                    }
                }
            }
            self.next_out -= 1;
            self.counted -= 1;
        }
    }

    fn emit_next(&mut self) -> MovingScan {
        let centre = self.buffer[self.next_out].scan.stamp_ns;
        let hw = self.params.half_window_ns;
        while self.counted < self.buffer.len() && self.buffer[self.counted].scan.stamp_ns <= centre + hw {
            self.add(self.counted);
            self.counted += 1;
        }
        // Every scan up to the centre is counted even if stamps went backwards.
        while self.counted <= self.next_out {
            self.add(self.counted);
            self.counted += 1;
        }
        while self.next_out > 0 && self.buffer[0].scan.stamp_ns < centre - hw {
            self.remove_front();
        }
        let in_window = (self.counted) as f64;
        let threshold = (self.params.min_fraction * in_window).ceil().max(f64::from(self.params.min_scans)) as u32;
        let b = &self.buffer[self.next_out];
        let mut moving = MovingScan {
            sensor_index: b.scan.sensor_index,
            stamp_ns: b.scan.stamp_ns,
            total_points: b.scan.points_in_rig.len(),
            ..MovingScan::default()
        };
        for (i, k) in b.keys.iter().enumerate() {
            if self.counts.get(k).copied().unwrap_or(0) < threshold {
                moving.points_in_rig.push(b.scan.points_in_rig[i]);
                moving.point_offset_s.push(b.scan.point_offset_s.get(i).copied().unwrap_or(0.0));
            }
        }
        self.next_out += 1;
        moving
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A wall sampled sparsely (30 % of its voxels per scan, as a
    /// non-repetitive pattern does) and a target crossing it at 5 m/s.
    #[test]
    fn keeps_a_moving_target_and_removes_sparse_static_structure() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let params = StaticParams { voxel_m: 0.5, half_window_ns: 2_000_000_000, min_fraction: 0.15, min_scans: 3 };
        let mut filter = StaticFilter::new(params);
        let mut out = Vec::new();
        let mut target_total = 0;
        for s in 0..100i64 {
            let t = s as f64 * 0.1;
            let mut scan = RangeScan { sensor_index: 0, stamp_ns: s * 100_000_000, ..RangeScan::default() };
            for y in 0..40 {
                for z in 0..10 {
                    if rng.r#gen::<f64>() < 0.3 {
                        scan.points_in_rig.push([20.0, y as f32 * 0.5 - 10.0 + 0.25, z as f32 * 0.5 + 0.25]);
                        scan.point_offset_s.push(0.0);
                    }
                }
            }
            for k in 0..4 {
                scan.points_in_rig.push([10.0, (-25.0 + 5.0 * t) as f32 + 0.05 * k as f32, 3.0]);
                scan.point_offset_s.push(0.01);
                target_total += 1;
            }
            out.extend(filter.push(scan));
        }
        out.extend(filter.finish());
        assert_eq!(out.len(), 100);
        let kept: usize = out.iter().map(|m| m.points_in_rig.len()).sum();
        let kept_target: usize =
            out.iter().map(|m| m.points_in_rig.iter().filter(|p| (p[0] - 10.0).abs() < 1e-3).count()).sum();
        assert_eq!(kept_target, target_total, "every target point survives");
        let wall_total: usize = out.iter().map(|m| m.total_points).sum::<usize>() - target_total;
        let wall_kept = kept - kept_target;
        // Survivors are the voxels a sparse pattern happened to hit rarely:
        // isolated flicker that the temporal linking rejects.
        assert!(wall_kept * 50 < wall_total, "{wall_kept} of {wall_total} wall points survive");
        assert!(out.windows(2).all(|w| w[0].stamp_ns < w[1].stamp_ns));
        assert!(out.iter().all(|m| m.point_offset_s.len() == m.points_in_rig.len()));
    }

    #[test]
    fn a_hovering_target_becomes_static() {
        let params = StaticParams { voxel_m: 0.5, half_window_ns: 2_000_000_000, min_fraction: 0.15, min_scans: 3 };
        let mut filter = StaticFilter::new(params);
        let mut out = Vec::new();
        for s in 0..60i64 {
            let scan = RangeScan {
                sensor_index: 1,
                stamp_ns: s * 100_000_000,
                points_in_rig: vec![[5.1, 5.1, 5.1]],
                point_offset_s: vec![0.0],
            };
            out.extend(filter.push(scan));
        }
        out.extend(filter.finish());
        let kept: usize = out[10..50].iter().map(|m| m.points_in_rig.len()).sum();
        assert_eq!(kept, 0);
    }
}
