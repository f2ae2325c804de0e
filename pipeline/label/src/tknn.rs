//! Temporal-KNN motion vectors with gradient filtering (paper Algorithm 1),
//! on clusters of moving points.
//!
//! Frames are scans (of one sensor, or of several merged by their
//! clock-corrected stamps), each holding the clusters of its moving points.
//! For every cluster `c_i` of frame `t` at time `t_i`, and for every sensor:
//!
//! 1. frame `t + Δt` is that sensor's first frame stamped at least `Δt`
//!    seconds after frame `t`, and frame `t + Δt + 1` that sensor's next one
//!    (frames arrive at irregular times from several sensors, so Δt is a
//!    duration, not a frame count; the pair `t+Δt, t+Δt+1` comes from one
//!    sensor so that a sensor that rarely sees the target does not break the
//!    pair, while frame `t` may be any sensor's — the cross-sensor link);
//! 2. `KNN₁` and `KNN₂` are the `K` nearest clusters of those two frames
//!    (a kiddo k-d tree per frame), limited to the distance a target can
//!    cover at `max_speed` plus a noise allowance — farther ones cannot be
//!    the same object;
//! 3. pairing the `j`-th neighbours, `v₁ = p_j¹ − p_i`, `v₂ = p_j² − p_i`,
//!    and the temporal gradient of the motion vector
//!    `∇v_j = v₂/(t_j² − t_i) − v₁/(t_j¹ − t_i)`: each vector divided by its
//!    own elapsed time, so `∇v` is a velocity change (m/s) whatever the frame
//!    spacing; it vanishes for constant velocity, grows with acceleration and
//!    centroid noise, and is unbounded for neighbours that are not one object;
//! 4. `g_i = (1/K) Σ_j ‖∇v_j‖`; the vectors `v₁` to `KNN₁` are kept when
//!    `g_i ≤ τ` (smooth) and `‖v₁‖/(t_j¹ − t_i) ≥ min_speed` (not static).
//!
//! A sensor that returns from a far drone in a few of its scans only seldom
//! holds it in both frames of step 1. For a sensor marked sparse
//! ([`TknnParams::skip_s`]), frames `t + Δt` and `t + Δt + 1` are instead its
//! first two frames within `[Δt, Δt + skip_s]` that hold a neighbour in the
//! gate; steps 2–4 are unchanged. The pipeline marks a sensor so only as a
//! fallback, where the paper's pairing gives no track (`pipeline::clocks`).
//!
//! Taken per raw point this does not isolate a drone among ~10⁴ background
//! returns (its neighbours are background and its `g` is larger than the
//! background's); after static removal and clustering — the paper's figure 2
//! — the neighbours of a drone cluster are the drone itself in later frames.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Vector3;

use crate::cluster::Cluster;

/// One frame: its sensor, a time on the reference clock and the indices of
/// its clusters.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    pub sensor_index: usize,
    pub time_s: f64,
    pub clusters: Vec<usize>,
}

/// Parameters of [`temporal_knn`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TknnParams {
    pub k: usize,
    pub dt_s: f64,
    pub tau_mps: f64,
    pub max_speed_mps: f64,
    pub min_speed_mps: f64,
    /// Distance allowance for centroid noise in the neighbour gate, m.
    pub gate_slack_m: f64,
    /// Sparse returns: for a sensor marked sparse, frames `t+Δt` and
    /// `t+Δt+1` are its first two frames within `[Δt, Δt + skip_s]` after
    /// frame `t` holding a neighbour in the gate (0, or a sensor not marked:
    /// its first frame at Δt and the next one, as in the paper), s.
    pub skip_s: f64,
}

/// A kept temporal vector `from → to` (cluster indices).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionVector {
    pub from: usize,
    pub to: usize,
    /// The `g` of `from`, m/s.
    pub g_mps: f64,
    /// `v₁ / (t_to − t_from)`, m/s.
    pub velocity_mps: Vector3<f64>,
}

/// What [`temporal_knn`] saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TknnStats {
    /// Clusters with at least one neighbour pair.
    pub linked: usize,
    /// Clusters rejected by `g > τ`.
    pub rejected_gradient: usize,
    /// Vectors rejected as static.
    pub rejected_static: usize,
    /// Vectors kept.
    pub kept: usize,
}

/// A neighbour: position and time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timed {
    pub position: Vector3<f64>,
    pub time_s: f64,
}

/// `g = (1/K) Σ_j ‖v₂/(t_j² − t_i) − v₁/(t_j¹ − t_i)‖` over the pairs of
/// `knn1[j]`, `knn2[j]` (as many pairs as the shorter list has), m/s. `None`
/// without a pair or when a neighbour is not later than the origin.
pub fn gradient_score(origin: &Timed, knn1: &[Timed], knn2: &[Timed]) -> Option<f64> {
    let pairs = knn1.len().min(knn2.len());
    if pairs == 0 {
        return None;
    }
    let mut sum = 0.0;
    for (a, b) in knn1.iter().zip(knn2) {
        let (d1, d2) = (a.time_s - origin.time_s, b.time_s - origin.time_s);
        if d1 <= 0.0 || d2 <= 0.0 {
            return None;
        }
        let w1 = (a.position - origin.position) / d1;
        let w2 = (b.position - origin.position) / d2;
        sum += (w2 - w1).norm();
    }
    Some(sum / pairs as f64)
}

struct FrameTree {
    tree: Option<ImmutableKdTree<f64, 3>>,
}

impl FrameTree {
    fn new(frame: &Frame, clusters: &[Cluster]) -> Self {
        let pts: Vec<[f64; 3]> = frame
            .clusters
            .iter()
            .map(|&c| {
                let p = clusters[c].centroid_in_rig;
                [p.x, p.y, p.z]
            })
            .collect();
        let tree = if pts.is_empty() { None } else { ImmutableKdTree::new_from_slice(&pts).ok() };
        Self { tree }
    }

    /// Up to `k` nearest clusters within `radius_m`, nearest first.
    fn knn(&self, frame: &Frame, p: &Vector3<f64>, k: NonZeroUsize, radius_m: f64) -> Vec<usize> {
        let Some(tree) = &self.tree else { return Vec::new() };
        let q = [p.x, p.y, p.z];
        let found = tree.query(&q).nearest_n::<SquaredEuclidean<f64>>(k).execute();
        found
            .into_iter()
            .filter(|n| n.distance <= radius_m * radius_m)
            .map(|n| frame.clusters[n.item as usize])
            .collect()
    }
}

/// Runs Algorithm 1 over `frames` (sorted by time; see the module docs).
/// Cluster times are `Cluster::time_s` (reference clock). The frames of a
/// sensor `s` with `sparse_sensors[s]` pair by `params.skip_s` (see
/// [`TknnParams::skip_s`]); the others as in the paper.
pub fn temporal_knn(
    clusters: &[Cluster],
    frames: &[Frame],
    params: &TknnParams,
    sparse_sensors: &[bool],
) -> (Vec<MotionVector>, TknnStats) {
    let mut stats = TknnStats::default();
    let mut kept = Vec::new();
    let k = NonZeroUsize::new(params.k.max(1)).expect("k ≥ 1");
    let trees: Vec<FrameTree> = frames.iter().map(|f| FrameTree::new(f, clusters)).collect();
    let timed = |c: usize| Timed { position: clusters[c].centroid_in_rig, time_s: clusters[c].time_s };
    // Each sensor's frames, in time order.
    let n_sensors = frames.iter().map(|f| f.sensor_index + 1).max().unwrap_or(0);
    let mut by_sensor: Vec<Vec<usize>> = vec![Vec::new(); n_sensors];
    for (i, f) in frames.iter().enumerate() {
        by_sensor[f.sensor_index].push(i);
    }
    for frame in frames {
        if frame.clusters.is_empty() {
            continue;
        }
        for (sensor, list) in by_sensor.iter().enumerate() {
            // That sensor's first frame at least Δt later, and its next one;
            // for a sparse sensor, its frames within Δt + `skip_s`, of which
            // the first two that hold a neighbour pair (see `link`).
            let j = list.partition_point(|&x| frames[x].time_s < frame.time_s + params.dt_s);
            let end = if params.skip_s > 0.0 && sparse_sensors.get(sensor).copied().unwrap_or(false) {
                list.partition_point(|&x| frames[x].time_s <= frame.time_s + params.dt_s + params.skip_s)
            } else {
                (j + 2).min(list.len())
            };
            if j < end {
                link(frame, &list[j..end], frames, &trees, &timed, k, params, &mut kept, &mut stats);
            }
        }
    }
    (kept, stats)
}

/// Steps 2–4 for each cluster of `frame`: frames `t+Δt` and `t+Δt+1` are
/// the first two of `candidates` (one sensor's frames, in time order) that
/// hold a neighbour in the gate. With the paper's two candidates, a cluster
/// is linked only when both do; a sparse sensor's window lets a sensor that
/// returns from a far target in a few scans only still pair its returns.
#[allow(clippy::too_many_arguments)]
fn link(
    frame: &Frame,
    candidates: &[usize],
    frames: &[Frame],
    trees: &[FrameTree],
    timed: &dyn Fn(usize) -> Timed,
    k: NonZeroUsize,
    params: &TknnParams,
    kept: &mut Vec<MotionVector>,
    stats: &mut TknnStats,
) {
    for &ci in &frame.clusters {
        let origin = timed(ci);
        let mut found = candidates.iter().filter_map(|&f| {
            let dt = (frames[f].time_s - origin.time_s).max(0.0);
            let knn = trees[f].knn(&frames[f], &origin.position, k, params.max_speed_mps * dt + params.gate_slack_m);
            (!knn.is_empty()).then_some(knn)
        });
        let (Some(knn1), Some(knn2)) = (found.next(), found.next()) else { continue };
        let pairs = knn1.len().min(knn2.len());
        let t1: Vec<Timed> = knn1[..pairs].iter().map(|&c| timed(c)).collect();
        let t2: Vec<Timed> = knn2[..pairs].iter().map(|&c| timed(c)).collect();
        let Some(g) = gradient_score(&origin, &t1, &t2) else { continue };
        stats.linked += 1;
        if g > params.tau_mps {
            stats.rejected_gradient += 1;
            continue;
        }
        for (&cj, tj) in knn1[..pairs].iter().zip(&t1) {
            let velocity = (tj.position - origin.position) / (tj.time_s - origin.time_s);
            if velocity.norm() < params.min_speed_mps {
                stats.rejected_static += 1;
                continue;
            }
            stats.kept += 1;
            kept.push(MotionVector { from: ci, to: cj, g_mps: g, velocity_mps: velocity });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn at(x: f64, y: f64, z: f64, t: f64) -> Timed {
        Timed { position: Vector3::new(x, y, z), time_s: t }
    }

    #[test]
    fn g_is_zero_for_constant_velocity_and_measures_velocity_change() {
        let o = at(0.0, 0.0, 0.0, 0.0);
        // 5 m/s along x, neighbours at 0.2 s and 0.25 s.
        let g = gradient_score(&o, &[at(1.0, 0.0, 0.0, 0.2)], &[at(1.25, 0.0, 0.0, 0.25)]).unwrap();
        assert!(g.abs() < 1e-12, "{g}");
        // Second neighbour shows 6 m/s instead of 5: ‖∇v‖ = 1 m/s.
        let g = gradient_score(&o, &[at(1.0, 0.0, 0.0, 0.2)], &[at(1.5, 0.0, 0.0, 0.25)]).unwrap();
        assert!((g - 1.0).abs() < 1e-12, "{g}");
        // Two pairs: mean of 0 and ‖(0, 4, 0)‖ = 4 → 2.
        let g = gradient_score(
            &o,
            &[at(1.0, 0.0, 0.0, 0.2), at(0.0, 0.0, 0.0, 0.2)],
            &[at(1.25, 0.0, 0.0, 0.25), at(0.0, 1.0, 0.0, 0.25)],
        )
        .unwrap();
        assert!((g - 2.0).abs() < 1e-12, "{g}");
        // The shorter list sets K; no pair or a non-later neighbour gives None.
        assert!(gradient_score(&o, &[], &[at(1.0, 0.0, 0.0, 0.2)]).is_none());
        assert!(gradient_score(&o, &[at(1.0, 0.0, 0.0, 0.0)], &[at(1.0, 0.0, 0.0, 0.1)]).is_none());
    }

    fn cluster(p: Vector3<f64>, t: f64, scan: usize) -> Cluster {
        Cluster { extent_m: 0.2, ..Cluster::single_point(p, t, scan) }
    }

    /// A drone at 6 m/s with 5 cm centroid noise among 30 flickering clutter
    /// clusters per frame and one static leftover: the kept vectors are the
    /// drone's.
    #[test]
    fn keeps_the_smooth_mover_and_rejects_clutter_and_static() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut clusters = Vec::new();
        let mut frames = Vec::new();
        let mut drone_ids = std::collections::HashSet::new();
        for s in 0..60 {
            let t = s as f64 * 0.05;
            let mut frame = Frame { sensor_index: 0, time_s: t, clusters: Vec::new() };
            let noise = Vector3::new(rng.r#gen::<f64>() - 0.5, rng.r#gen::<f64>() - 0.5, rng.r#gen::<f64>() - 0.5) * 0.1;
            if s % 7 != 3 {
                drone_ids.insert(clusters.len());
                frame.clusters.push(clusters.len());
                clusters.push(cluster(Vector3::new(20.0, -9.0 + 6.0 * t, 8.0) + noise, t, s));
            }
            for _ in 0..30 {
                let p = Vector3::new(rng.r#gen::<f64>() * 40.0, rng.r#gen::<f64>() * 40.0 - 20.0, rng.r#gen::<f64>() * 6.0);
                frame.clusters.push(clusters.len());
                clusters.push(cluster(p, t, s));
            }
            frame.clusters.push(clusters.len());
            clusters.push(cluster(Vector3::new(5.0, 5.0, 1.0), t, s));
            frames.push(frame);
        }
        let params =
            TknnParams { k: 2, dt_s: 0.2, tau_mps: 3.0, max_speed_mps: 25.0, min_speed_mps: 0.5, gate_slack_m: 0.5, skip_s: 0.0 };
        let (kept, stats) = temporal_knn(&clusters, &frames, &params, &[]);
        let on_drone = kept.iter().filter(|v| drone_ids.contains(&v.from) && drone_ids.contains(&v.to)).count();
        assert!(on_drone >= 25, "{on_drone} drone vectors kept, {stats:?}");
        assert!(on_drone * 4 >= kept.len() * 3, "{on_drone} of {} kept vectors are the drone's", kept.len());
        // Clutter that passes by chance (≈2 clutter clusters per gate here)
        // does not chain: no false vector starts where another one ends.
        let false_vectors: Vec<_> = kept.iter().filter(|v| !drone_ids.contains(&v.from)).collect();
        for a in &false_vectors {
            assert!(!false_vectors.iter().any(|b| b.from == a.to), "a chain of clutter vectors");
        }
        assert!(stats.rejected_gradient > 100, "{stats:?}");
        assert!(stats.rejected_static > 0, "{stats:?}");
        for v in kept.iter().filter(|v| drone_ids.contains(&v.from)) {
            assert!((v.velocity_mps - Vector3::new(0.0, 6.0, 0.0)).norm() < 1.5, "{:?}", v.velocity_mps);
        }
    }

    /// A far drone at 8 m/s that one scan in three returns from (10 Hz,
    /// 5 cm centroid noise), among 3 flickering clutter clusters per scan:
    /// the paper's pair of consecutive frames seldom holds it twice, the
    /// first two frames that return near it do. (Where clutter fills the
    /// gate, the first frames with a neighbour are the next ones, and the
    /// rule falls back to the paper's.)
    #[test]
    fn sparse_returns_pair_through_the_scans_that_miss_the_target() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut clusters = Vec::new();
        let mut frames = Vec::new();
        let mut drone_ids = std::collections::HashSet::new();
        for s in 0..100 {
            let t = s as f64 * 0.1;
            let mut frame = Frame { sensor_index: 0, time_s: t, clusters: Vec::new() };
            if rng.r#gen::<f64>() < 0.35 {
                let noise = Vector3::new(rng.r#gen::<f64>() - 0.5, rng.r#gen::<f64>() - 0.5, rng.r#gen::<f64>() - 0.5) * 0.1;
                drone_ids.insert(clusters.len());
                frame.clusters.push(clusters.len());
                clusters.push(cluster(Vector3::new(40.0, -40.0 + 8.0 * t, 12.0) + noise, t, s));
            }
            for _ in 0..3 {
                let p = Vector3::new(rng.r#gen::<f64>() * 40.0 + 20.0, rng.r#gen::<f64>() * 80.0 - 40.0, rng.r#gen::<f64>() * 20.0);
                frame.clusters.push(clusters.len());
                clusters.push(cluster(p, t, s));
            }
            frames.push(frame);
        }
        let run = |skip_s: f64| {
            let params = TknnParams { k: 2, dt_s: 0.2, tau_mps: 3.0, max_speed_mps: 25.0, min_speed_mps: 0.5, gate_slack_m: 0.5, skip_s };
            temporal_knn(&clusters, &frames, &params, &[true]).0
        };
        let on_drone = |kept: &[MotionVector]| kept.iter().filter(|v| drone_ids.contains(&v.from) && drone_ids.contains(&v.to)).count();
        let paper = run(0.0);
        let sparse = run(0.8);
        let drone = drone_ids.len();
        assert!(on_drone(&paper) * 4 < drone, "consecutive frames: {} drone vectors of {drone} returns", on_drone(&paper));
        // Measured: 3 against 17 of 38 (later frames of the window hold
        // clutter in the gate, and a K = 2 list with clutter fails τ).
        assert!(
            on_drone(&sparse) >= 3 * on_drone(&paper).max(1) && on_drone(&sparse) * 5 >= drone * 2,
            "with skipping: {} drone vectors of {drone} returns (consecutive frames: {})",
            on_drone(&sparse),
            on_drone(&paper)
        );
        assert!(on_drone(&sparse) * 4 >= sparse.len() * 3, "{} of {} kept vectors are the drone's", on_drone(&sparse), sparse.len());
        for v in sparse.iter().filter(|v| drone_ids.contains(&v.from) && drone_ids.contains(&v.to)) {
            assert!((v.velocity_mps - Vector3::new(0.0, 8.0, 0.0)).norm() < 1.0, "{:?}", v.velocity_mps);
        }
        let false_vectors: Vec<_> = sparse.iter().filter(|v| !drone_ids.contains(&v.from)).collect();
        for a in &false_vectors {
            assert!(!false_vectors.iter().any(|b| b.from == a.to), "a chain of clutter vectors");
        }
    }
}
