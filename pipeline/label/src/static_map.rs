//! Static-structure removal, per range sensor.
//!
//! Static structure (ground, buildings, trees, parked vehicles) occupies its
//! voxels for as long as the sensor looks; a drone occupies a voxel while it
//! passes or hovers there. [`StaticFilter`] streams one sensor's scans in
//! stamp order, cuts time into slots (`slot_s`), and remembers for every
//! voxel in which slots it was occupied. A point is static when its voxel,
//! within `±half_window_s` of the point's slot, was occupied in at least
//! `min_slots` slots spanning at least `min_span_s` seconds — or, where the
//! log offers less than the full window (short logs, the ends of a log),
//! at least `min_span_fraction` of what it offers. Counting
//! slots rather than scans copes with a non-repetitive (Livox) pattern that
//! hits a background voxel only in some scans, and requiring a *span*
//! rather than a fraction keeps a drone that hovers for a few seconds: it
//! fills its voxels densely but briefly. A target that stays in one voxel
//! for longer than `min_span_s` becomes structure — unless its occupancy
//! *appeared or vanished* within the window: occupied densely (at least
//! `hover_min_density` of the slots between its first and last) for at most
//! `hover_max_s`, with at least `hover_empty_s` of the window empty before
//! or after. Structure has been there as long as the sensor looked; a
//! hovering drone arrives and leaves (measured: a 5 s hover at 30 m was
//! removed as structure, and with it 5 s of labels). Occupancy is pooled over
//! a voxel and its 26 neighbours, so sparsely sampled surfaces (far ground,
//! a rosette that revisits an area now and then) still count as structure;
//! a target within about a voxel of structure is lost with it.
//!
//! Each voxel keeps a 64-slot bit history, so memory is one word per voxel
//! seen plus the scans of one half window; the log is never held.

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

/// The number of structure voxels a segment from `a` to `b` (rig frame)
/// passes through (3-D DDA over voxels of `voxel_m`).
pub fn structure_on_segment(structure: &VoxelMap<()>, a: &[f64; 3], b: &[f64; 3], voxel_m: f64) -> usize {
    let inv = 1.0 / voxel_m;
    let cell = |p: &[f64; 3]| [0, 1, 2].map(|i| (p[i] * inv).floor() as i64);
    let (mut c, end) = (cell(a), cell(b));
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let step = d.map(|x| if x > 0.0 { 1 } else if x < 0.0 { -1 } else { 0 });
    let mut t_max = [0.0f64; 3];
    let mut t_delta = [f64::INFINITY; 3];
    for i in 0..3 {
        if d[i] != 0.0 {
            let boundary = (c[i] + i64::from(step[i] > 0)) as f64 * voxel_m;
            t_max[i] = (boundary - a[i]) / d[i];
            t_delta[i] = voxel_m / d[i].abs();
        } else {
            t_max[i] = f64::INFINITY;
        }
    }
    let key = |c: &[i64; 3]| {
        let mut k = 0u64;
        for (axis, v) in c.iter().enumerate() {
            k |= ((v + (1 << 20)).clamp(0, (1 << 21) - 1) as u64) << (21 * axis);
        }
        k
    };
    let mut hits = 0;
    for _ in 0..100_000 {
        hits += usize::from(structure.contains_key(&key(&c)));
        if c == end {
            break;
        }
        let i = (0..3).min_by(|&x, &y| t_max[x].total_cmp(&t_max[y])).unwrap_or(0);
        if t_max[i] > 1.0 {
            break;
        }
        c[i] += step[i];
        t_max[i] += t_delta[i];
    }
    hits
}

/// The packed keys of a voxel and its 26 neighbours.
fn neighbours(key: u64) -> impl Iterator<Item = u64> {
    const MASK: u64 = (1 << 21) - 1;
    let axis = move |a: usize| ((key >> (21 * a)) & MASK) as i64;
    let (x, y, z) = (axis(0), axis(1), axis(2));
    (-1..=1i64).flat_map(move |dx| {
        (-1..=1i64).flat_map(move |dy| {
            (-1..=1i64).map(move |dz| {
                let c = |v: i64| (v.clamp(0, MASK as i64)) as u64;
                c(x + dx) | (c(y + dy) << 21) | (c(z + dz) << 42)
            })
        })
    })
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
    /// The static points (structure), for the edge alignment.
    pub static_points_in_rig: Vec<[f32; 3]>,
}

/// Parameters of [`StaticFilter`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaticParams {
    pub voxel_m: f64,
    pub slot_s: f64,
    /// Half-width of the occupancy window, s (at most 31 slots).
    pub half_window_s: f64,
    pub min_slots: u32,
    pub min_span_s: f64,
    /// Fraction of the available window that suffices as span.
    pub min_span_fraction: f64,
    /// Occupancy that appeared or vanished (see the module docs): the empty
    /// stretch before or after it, s…
    pub hover_empty_s: f64,
    /// …its longest duration, s…
    pub hover_max_s: f64,
    /// …and its least density (occupied slots over its span).
    pub hover_min_density: f64,
}

/// Occupancy history of a voxel: bit `i` is slot `last_slot − i`.
#[derive(Clone, Copy, Debug, Default)]
struct History {
    last_slot: i64,
    mask: u64,
}

impl History {
    fn mark(&mut self, slot: i64) {
        if self.mask == 0 || slot > self.last_slot {
            let shift = slot - self.last_slot;
            self.mask = if self.mask == 0 || shift >= 64 { 1 } else { (self.mask << shift) | 1 };
            self.last_slot = slot;
        } else if self.last_slot - slot < 64 {
            self.mask |= 1 << (self.last_slot - slot);
        }
    }

    /// The slots of `[lo, hi]` (at most 64) as bits, bit `j` ↔ slot `lo + j`.
    fn window_bits(&self, lo: i64, hi: i64) -> u64 {
        let width = hi - lo + 1;
        if self.mask == 0 || width <= 0 || width > 64 || lo > self.last_slot || self.last_slot - hi >= 64 {
            return 0;
        }
        // Bit i ↔ slot hi − i.
        let by_hi = if self.last_slot >= hi { self.mask >> (self.last_slot - hi) } else { self.mask << (hi - self.last_slot) };
        let keep = if width == 64 { u64::MAX } else { (1u64 << width) - 1 };
        (by_hi & keep).reverse_bits() >> (64 - width)
    }

    /// (occupied slots, first, last) within `[lo, hi]`.
    #[cfg(test)]
    fn in_window(&self, lo: i64, hi: i64) -> (u32, i64, i64) {
        let i_lo = (self.last_slot - hi).max(0);
        let i_hi = (self.last_slot - lo).min(63);
        if i_lo > i_hi {
            return (0, 0, 0);
        }
        let width = i_hi - i_lo + 1;
        let window = if width >= 64 { u64::MAX } else { ((1u64 << width) - 1) << i_lo };
        let m = self.mask & window;
        if m == 0 {
            return (0, 0, 0);
        }
        let newest = self.last_slot - i64::from(m.trailing_zeros());
        let oldest = self.last_slot - (63 - i64::from(m.leading_zeros()));
        (m.count_ones(), oldest, newest)
    }
}

struct Buffered {
    scan: RangeScan,
    slot: i64,
    keys: Vec<u64>,
}

/// Streaming static-structure filter for one sensor (see the module docs).
pub struct StaticFilter {
    params: StaticParams,
    inv_voxel: f32,
    half_window_slots: i64,
    min_span_slots: i64,
    hover_empty_slots: i64,
    hover_max_slots: i64,
    history: VoxelMap<History>,
    buffer: VecDeque<Buffered>,
    first_stamp_ns: Option<i64>,
    newest_slot: i64,
    /// Every voxel judged static at least once.
    structure: VoxelMap<()>,
}

impl StaticFilter {
    pub fn new(params: StaticParams) -> Self {
        let half_window_slots = ((params.half_window_s / params.slot_s).round() as i64).clamp(1, 31);
        Self {
            params,
            inv_voxel: (1.0 / params.voxel_m) as f32,
            half_window_slots,
            min_span_slots: (params.min_span_s / params.slot_s).ceil() as i64,
            hover_empty_slots: (params.hover_empty_s / params.slot_s).ceil() as i64,
            hover_max_slots: (params.hover_max_s / params.slot_s).floor() as i64,
            history: VoxelMap::default(),
            buffer: VecDeque::new(),
            first_stamp_ns: None,
            newest_slot: 0,
            structure: VoxelMap::default(),
        }
    }

    fn slot_of(&self, stamp_ns: i64) -> i64 {
        let first = self.first_stamp_ns.unwrap_or(stamp_ns);
        ((stamp_ns - first) as f64 * 1e-9 / self.params.slot_s).floor() as i64
    }

    /// Adds the next scan (stamps should not decrease; a late scan is
    /// judged with what the window holds) and returns the scans whose
    /// window is now complete.
    pub fn push(&mut self, scan: RangeScan) -> Vec<MovingScan> {
        self.first_stamp_ns.get_or_insert(scan.stamp_ns);
        let slot = self.slot_of(scan.stamp_ns);
        let mut out = Vec::new();
        while self.buffer.front().is_some_and(|b| b.slot + self.half_window_slots < slot) {
            if let Some(b) = self.buffer.pop_front() {
                out.push(self.judge(b));
            }
        }
        self.newest_slot = self.newest_slot.max(slot);
        let keys: Vec<u64> = scan.points_in_rig.iter().map(|p| voxel_key(p, self.inv_voxel)).collect();
        for k in &keys {
            self.history.entry(*k).or_default().mark(slot);
        }
        self.buffer.push_back(Buffered { scan, slot, keys });
        out
    }

    /// Emits every scan still held.
    pub fn finish(&mut self) -> Vec<MovingScan> {
        let mut out = Vec::new();
        while let Some(b) = self.buffer.pop_front() {
            out.push(self.judge(b));
        }
        out
    }

    /// The voxels judged static so far (structure, for occlusion tests).
    pub fn structure(&self) -> &VoxelMap<()> {
        &self.structure
    }

    fn judge(&mut self, b: Buffered) -> MovingScan {
        let (lo, hi) = (b.slot - self.half_window_slots, b.slot + self.half_window_slots);
        let available = (hi.min(self.newest_slot) - lo.max(0) + 1) as f64;
        let min_span = (self.min_span_slots as f64).min((self.params.min_span_fraction * available).ceil()) as i64;
        let mut moving = MovingScan {
            sensor_index: b.scan.sensor_index,
            stamp_ns: b.scan.stamp_ns,
            total_points: b.scan.points_in_rig.len(),
            ..MovingScan::default()
        };
        let mut verdict: VoxelMap<bool> = VoxelMap::default();
        for (i, k) in b.keys.iter().enumerate() {
            let is_static = *verdict.entry(*k).or_insert_with(|| {
                // Occupancy of the voxel and its 26 neighbours, slot by slot.
                let mut bits = 0u64;
                for n in neighbours(*k) {
                    if let Some(h) = self.history.get(&n) {
                        bits |= h.window_bits(lo, hi);
                    }
                }
                if bits == 0 {
                    return false;
                }
                let (first, last) = (i64::from(bits.trailing_zeros()), 63 - i64::from(bits.leading_zeros()));
                let span = last - first + 1;
                let count = bits.count_ones();
                if count < self.params.min_slots || span < min_span {
                    return false;
                }
                // Appeared or vanished inside the window: not structure.
                let (seen_lo, seen_hi) = (lo.max(0) - lo, hi.min(self.newest_slot) - lo);
                let empty = (first - seen_lo).max(seen_hi - last);
                let dense = f64::from(count) >= self.params.hover_min_density * span as f64;
                !(dense && span <= self.hover_max_slots && empty >= self.hover_empty_slots)
            });
            if is_static {
                self.structure.insert(*k, ());
                moving.static_points_in_rig.push(b.scan.points_in_rig[i]);
            } else {
                moving.points_in_rig.push(b.scan.points_in_rig[i]);
                moving.point_offset_s.push(b.scan.point_offset_s.get(i).copied().unwrap_or(0.0));
            }
        }
        moving
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn params() -> StaticParams {
        StaticParams {
            voxel_m: 0.5,
            slot_s: 0.5,
            half_window_s: 8.0,
            min_slots: 4,
            min_span_s: 6.0,
            min_span_fraction: 0.6,
            hover_empty_s: 2.0,
            hover_max_s: 8.0,
            hover_min_density: 0.7,
        }
    }

    /// A wall sampled sparsely (30 % of its voxels per scan, as a
    /// non-repetitive pattern does) and a target crossing it at 5 m/s.
    #[test]
    fn keeps_a_moving_target_and_removes_sparse_static_structure() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut filter = StaticFilter::new(params());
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

    /// A target that hovers for 4 s is kept; one that stays 12 s is structure.
    #[test]
    fn a_short_hover_is_kept_and_a_long_stay_becomes_static() {
        for (hover_scans, expect_kept) in [(40i64, true), (120, false)] {
            let mut filter = StaticFilter::new(params());
            let mut out = Vec::new();
            for s in 0..200i64 {
                let mut scan = RangeScan { sensor_index: 1, stamp_ns: 5_000_000_000 + s * 100_000_000, ..Default::default() };
                if (50..50 + hover_scans).contains(&s) {
                    scan.points_in_rig.push([5.1, 5.1, 5.1]);
                    scan.point_offset_s.push(0.0);
                }
                out.extend(filter.push(scan));
            }
            out.extend(filter.finish());
            let kept: usize = out.iter().map(|m| m.points_in_rig.len()).sum();
            if expect_kept {
                assert_eq!(kept as i64, hover_scans);
            } else {
                assert!(kept < 70, "{kept} of {hover_scans} kept");
            }
        }
    }

    /// A target that hovers 7 s — longer than `min_span_s`, so its voxel
    /// alone would count as structure — arrived and left inside the window,
    /// and is kept; a post seen over the whole log beside it is removed.
    #[test]
    fn a_hover_that_arrives_and_leaves_is_not_structure() {
        for (appeared, expect_kept) in [(true, 70usize), (false, 0)] {
            let params = StaticParams { hover_max_s: if appeared { 8.0 } else { 0.1 }, ..params() };
            let mut filter = StaticFilter::new(params);
            let mut out = Vec::new();
            for s in 0..200i64 {
                let mut scan = RangeScan { sensor_index: 1, stamp_ns: s * 100_000_000, ..Default::default() };
                if (60..130).contains(&s) {
                    scan.points_in_rig.push([30.1, 5.1, 8.1]);
                    scan.point_offset_s.push(0.0);
                }
                scan.points_in_rig.push([30.1, 9.1, 1.1]);
                scan.point_offset_s.push(0.0);
                out.extend(filter.push(scan));
            }
            out.extend(filter.finish());
            let kept = |y: f32| out.iter().flat_map(|m| &m.points_in_rig).filter(|p| (p[1] - y).abs() < 1e-3).count();
            assert_eq!(kept(5.1), expect_kept, "hover kept (the rule on: {appeared})");
            assert_eq!(kept(9.1), 0, "the post is structure");
        }
    }

    /// In a 5 s log the window is the log: structure seen throughout it is
    /// still structure.
    #[test]
    fn structure_of_a_short_log_is_removed() {
        let mut filter = StaticFilter::new(params());
        let mut out = Vec::new();
        for s in 0..50i64 {
            let mut scan = RangeScan { sensor_index: 0, stamp_ns: s * 100_000_000, ..Default::default() };
            for y in 0..20 {
                scan.points_in_rig.push([15.0, y as f32 * 0.5, 0.2]);
                scan.point_offset_s.push(0.0);
            }
            out.extend(filter.push(scan));
        }
        out.extend(filter.finish());
        let kept: usize = out.iter().map(|m| m.points_in_rig.len()).sum();
        assert_eq!(kept, 0);
    }

    #[test]
    fn segments_count_the_structure_they_cross() {
        let mut structure = VoxelMap::default();
        // A wall of voxels at x ∈ [10, 10.5).
        for y in -10..10 {
            for z in -10..10 {
                structure.insert(voxel_key(&[10.2, y as f32 * 0.5 + 0.1, z as f32 * 0.5 + 0.1], 2.0), ());
            }
        }
        assert_eq!(structure_on_segment(&structure, &[0.0, 0.3, 0.2], &[20.0, -1.1, 0.9], 0.5), 1);
        assert_eq!(structure_on_segment(&structure, &[0.0, 0.3, 0.2], &[9.0, -1.1, 0.9], 0.5), 0);
        assert_eq!(structure_on_segment(&structure, &[0.0, 0.3, 0.2], &[20.0, 0.3, 30.0], 0.5), 0, "over the wall");
    }

    #[test]
    fn history_counts_slots_in_a_window() {
        let mut h = History::default();
        h.mark(10);
        h.mark(12);
        assert_eq!(h.window_bits(8, 15), 0b0001_0100, "bit j is slot 8 + j");
        assert_eq!(h.window_bits(12, 20), 0b1);
        assert_eq!(h.window_bits(13, 20), 0);
        let mut h = History::default();
        for s in [3, 5, 9, 70, 71] {
            h.mark(s);
        }
        assert_eq!(h.in_window(60, 80), (2, 70, 71));
        assert_eq!(h.in_window(0, 69), (1, 9, 9), "slots 64 or more before the last are forgotten");
        h.mark(69);
        assert_eq!(h.in_window(60, 80), (3, 69, 71));
    }
}
