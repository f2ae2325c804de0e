//! Euclidean clustering of the moving points of one scan.
//!
//! Points closer than `radius` (single linkage) form one cluster. The search
//! uses a hash grid of `radius`-sized cells (27 neighbouring cells per point),
//! which is linear in the number of moving points. Clusters larger than a
//! drone can be (`max_extent`) are dropped: they are walkers, vehicles or
//! leftover structure.

use nalgebra::Vector3;

use crate::static_map::{MovingScan, VoxelMap, voxel_key};

/// One point of a cluster with its own time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedPoint {
    pub point_in_rig: [f32; 3],
    /// Seconds since the log epoch on the sensor's clock.
    pub sensor_time_s: f64,
}

/// A cluster of moving points from one scan.
#[derive(Clone, Debug, PartialEq)]
pub struct Cluster {
    pub sensor_index: usize,
    /// Index of the scan in its sensor's scan sequence.
    pub scan_index: usize,
    pub centroid_in_rig: Vector3<f64>,
    /// Mean point time, seconds since the epoch, sensor clock.
    pub sensor_time_s: f64,
    /// The same on the reference clock (set once clocks are estimated).
    pub time_s: f64,
    /// Largest side of the axis-aligned bounding box, m.
    pub extent_m: f64,
    /// The position σ the uncertainty of `time_s` adds (a clock known only
    /// roughly, times the drone's speed then), m; 0 on a well-timed sensor.
    pub clock_sigma_m: f64,
    pub points: Vec<TimedPoint>,
}

#[cfg(test)]
impl Cluster {
    /// A one-point cluster of sensor 0 at `p`, time `t` on every clock.
    pub(crate) fn single_point(p: Vector3<f64>, t: f64, scan_index: usize) -> Self {
        Self {
            sensor_index: 0,
            scan_index,
            centroid_in_rig: p,
            sensor_time_s: t,
            time_s: t,
            extent_m: 0.0,
            clock_sigma_m: 0.0,
            points: vec![TimedPoint { point_in_rig: [p.x as f32, p.y as f32, p.z as f32], sensor_time_s: t }],
        }
    }
}

/// Parameters of [`cluster_scan`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClusterParams {
    pub radius_m: f64,
    pub max_extent_m: f64,
    pub min_points: usize,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

/// Clusters the moving points of a scan. `epoch_ns` is the log epoch;
/// `scan_index` is stored in every cluster.
pub fn cluster_scan(scan: &MovingScan, scan_index: usize, epoch_ns: i64, params: &ClusterParams) -> Vec<Cluster> {
    let n = scan.points_in_rig.len();
    if n == 0 {
        return Vec::new();
    }
    let inv = (1.0 / params.radius_m) as f32;
    let r2 = (params.radius_m * params.radius_m) as f32;
    let mut grid: VoxelMap<Vec<u32>> = VoxelMap::default();
    for (i, p) in scan.points_in_rig.iter().enumerate() {
        grid.entry(voxel_key(p, inv)).or_default().push(i as u32);
    }
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for (i, p) in scan.points_in_rig.iter().enumerate() {
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let q = [
                        p[0] + dx as f32 * params.radius_m as f32,
                        p[1] + dy as f32 * params.radius_m as f32,
                        p[2] + dz as f32 * params.radius_m as f32,
                    ];
                    let Some(cell) = grid.get(&voxel_key(&q, inv)) else { continue };
                    for &j in cell {
                        if (j as usize) <= i {
                            continue;
                        }
                        let o = &scan.points_in_rig[j as usize];
                        let d2 = (p[0] - o[0]).powi(2) + (p[1] - o[1]).powi(2) + (p[2] - o[2]).powi(2);
                        if d2 <= r2 {
                            let (a, b) = (find(&mut parent, i as u32), find(&mut parent, j));
                            if a != b {
                                parent[a.max(b) as usize] = a.min(b);
                            }
                        }
                    }
                }
            }
        }
    }
    let mut members: VoxelMap<Vec<u32>> = VoxelMap::default();
    for i in 0..n as u32 {
        let root = find(&mut parent, i);
        members.entry(u64::from(root)).or_default().push(i);
    }
    let stamp_s = (scan.stamp_ns - epoch_ns) as f64 * 1e-9;
    let mut clusters: Vec<Cluster> = members
        .into_values()
        .filter(|m| m.len() >= params.min_points)
        .filter_map(|m| {
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            let mut sum = Vector3::zeros();
            let mut time = 0.0;
            let points: Vec<TimedPoint> = m
                .iter()
                .map(|&i| {
                    let p = scan.points_in_rig[i as usize];
                    for a in 0..3 {
                        lo[a] = lo[a].min(p[a]);
                        hi[a] = hi[a].max(p[a]);
                    }
                    sum += Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                    let t = stamp_s + f64::from(scan.point_offset_s.get(i as usize).copied().unwrap_or(0.0));
                    time += t;
                    TimedPoint { point_in_rig: p, sensor_time_s: t }
                })
                .collect();
            let extent = (0..3).map(|a| f64::from(hi[a] - lo[a])).fold(0.0, f64::max);
            (extent <= params.max_extent_m).then(|| {
                let k = points.len() as f64;
                Cluster {
                    sensor_index: scan.sensor_index,
                    scan_index,
                    centroid_in_rig: sum / k,
                    sensor_time_s: time / k,
                    time_s: time / k,
                    extent_m: extent,
                    clock_sigma_m: 0.0,
                    points,
                }
            })
        })
        .collect();
    clusters.sort_by(|a, b| a.sensor_time_s.total_cmp(&b.sensor_time_s));
    clusters
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separates_objects_and_drops_large_ones() {
        let mut scan = MovingScan { sensor_index: 2, stamp_ns: 1_500_000_000, ..MovingScan::default() };
        // A drone of 5 points around (10, 0, 5), 0.1 m apart.
        for k in 0..5 {
            scan.points_in_rig.push([10.0 + 0.1 * k as f32, 0.0, 5.0]);
            scan.point_offset_s.push(0.002 * k as f32);
        }
        // A second object 3 m away.
        scan.points_in_rig.push([13.0, 0.0, 5.0]);
        scan.point_offset_s.push(0.0);
        // A 6 m long walker-like chain.
        for k in 0..30 {
            scan.points_in_rig.push([0.0, 0.2 * k as f32, 0.0]);
            scan.point_offset_s.push(0.0);
        }
        let params = ClusterParams { radius_m: 0.5, max_extent_m: 2.0, min_points: 1 };
        let c = cluster_scan(&scan, 7, 1_000_000_000, &params);
        assert_eq!(c.len(), 2);
        let drone = c.iter().find(|c| c.points.len() == 5).unwrap();
        assert!((drone.centroid_in_rig - Vector3::new(10.2, 0.0, 5.0)).norm() < 1e-5);
        assert!((drone.sensor_time_s - (0.5 + 0.004)).abs() < 1e-6);
        assert!((drone.extent_m - 0.4).abs() < 1e-5);
        assert_eq!(drone.scan_index, 7);
        assert_eq!(drone.sensor_index, 2);
    }
}
