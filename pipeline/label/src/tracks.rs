//! Tracks: kept motion vectors chained into tracklets, tracklets merged when
//! their kinematics agree, tracks grown by gating every moving cluster
//! against the smoothed trajectory, and the drone's tracks selected.
//!
//! 1. *Tracklets*: the connected components of the kept motion vectors
//!    (clusters are nodes, vectors edges).
//! 2. Each tracklet's clusters become timed position measurements (a
//!    cluster's points split where their per-point times jump, so a scan
//!    pattern that revisits the target gives one measurement per visit) and
//!    are smoothed by [`crate::kinematics`]; gated outliers leave it.
//! 3. *Merging*: tracklets in time order join a track when the other's
//!    measurements fall inside its trajectory's χ² gate (overlapping in time
//!    or within `link_gap_s` of its ends).
//! 4. *Growing*: every moving cluster (kept by Temporal-KNN or not, e.g. a
//!    hover that is too slow to be kept, or a lone radar return) within
//!    `grow_s` of a track's span that falls inside its gate joins it (beyond
//!    the span only while the extrapolation is within `grow_max_sigma_m`), the
//!    best one per scan; repeated while the track grows.
//! 5. *Selection*: tracks too short, too static on average or beyond the
//!    kinematic limits are dropped; the rest, by support, are taken when
//!    they do not overlap in time a track already taken.

use nalgebra::{Matrix3, Vector3};

use crate::cluster::Cluster;
use crate::kinematics::{KinematicModel, PositionMeasurement, Trajectory, ray_covariance};
use crate::tknn::MotionVector;

/// Measurement noise of one range sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorNoise {
    /// Where the sensor sits in the rig frame (rays start here).
    pub origin_in_rig: Vector3<f64>,
    pub range_sigma_m: f64,
    /// Angular σ across the ray in the sensor's horizontal direction
    /// (azimuth), rad.
    pub angle_sigma_rad: f64,
    /// Angular σ across the ray in the sensor's vertical direction
    /// (elevation), rad: a single-chip radar resolves elevation far worse
    /// than azimuth; a LiDAR the same as its azimuth.
    pub elevation_sigma_rad: f64,
    /// The sensor's up axis (its z), rig frame.
    pub up_in_rig: Vector3<f64>,
}

impl SensorNoise {
    /// Isotropic across the ray (azimuth σ = elevation σ), up = rig z.
    pub fn isotropic(origin_in_rig: Vector3<f64>, range_sigma_m: f64, angle_sigma_rad: f64) -> Self {
        Self { origin_in_rig, range_sigma_m, angle_sigma_rad, elevation_sigma_rad: angle_sigma_rad, up_in_rig: Vector3::z() }
    }

    /// Covariance of a position measured at `position_in_rig`, with the
    /// range and angular σ divided by `averaged.sqrt()` (a mean of that many
    /// returns) and an isotropic floor (the target's extent), m².
    pub fn covariance(&self, position_in_rig: &Vector3<f64>, averaged: f64, floor_sigma_m: f64) -> Matrix3<f64> {
        let k = 1.0 / averaged.max(1.0).sqrt();
        let ray = position_in_rig - self.origin_in_rig;
        let range = ray.norm().max(1e-3);
        let r = ray / range;
        let up = self.up_in_rig - r * r.dot(&self.up_in_rig);
        if up.norm() < 1e-6 || (self.elevation_sigma_rad - self.angle_sigma_rad).abs() < 1e-12 {
            return ray_covariance(position_in_rig, &self.origin_in_rig, self.range_sigma_m * k, self.angle_sigma_rad * k, floor_sigma_m);
        }
        let el = up.normalize();
        let az = r.cross(&el);
        r * r.transpose() * (self.range_sigma_m * k).powi(2)
            + az * az.transpose() * (self.angle_sigma_rad * k * range).powi(2)
            + el * el.transpose() * (self.elevation_sigma_rad * k * range).powi(2)
            + Matrix3::identity() * floor_sigma_m.powi(2)
    }
}

/// Parameters of [`build_tracks`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackParams {
    pub model: KinematicModel,
    /// σ of a cluster centroid from the target's size and visible side, m.
    pub target_sigma_m: f64,
    /// The drone's size E once known, m (NaN before): a cluster spanning
    /// e < E of it is floored at (E − e)/√12 (see
    /// `LabelConfig::partial_view_floor`).
    pub partial_view_extent_m: f64,
    /// Gap in per-point times that splits a cluster into two measurements, s.
    pub split_gap_s: f64,
    pub min_tracklet_clusters: usize,
    pub link_gap_s: f64,
    pub grow_s: f64,
    /// Beyond its span a track grows only where its extrapolated position
    /// σ is at most this, m.
    pub grow_max_sigma_m: f64,
    pub min_track_clusters: usize,
    pub min_track_duration_s: f64,
    pub min_mean_speed_mps: f64,
    pub max_speed_mps: f64,
    pub max_accel_mps2: f64,
}

/// A track: its clusters and smoothed trajectory.
#[derive(Clone, Debug)]
pub struct Track {
    pub clusters: Vec<usize>,
    pub trajectory: Trajectory,
    /// Set when image bearings were fused into `trajectory` (see
    /// `bearings`): what the range sensors alone said, and when bearings
    /// observed the drone.
    pub bearings: Option<BearingSupport>,
}

/// The range-only trajectory of a track refitted with bearings, and the
/// bearings' reference times (sorted), s.
#[derive(Clone, Debug)]
pub struct BearingSupport {
    pub range_only: Trajectory,
    pub times_s: Vec<f64>,
}

impl BearingSupport {
    /// Whether a bearing lies within `max_gap_s` of `time_s`.
    pub fn near(&self, time_s: f64, max_gap_s: f64) -> bool {
        let i = self.times_s.partition_point(|&t| t < time_s - max_gap_s);
        self.times_s.get(i).is_some_and(|&t| t <= time_s + max_gap_s)
    }
}

impl Track {
    pub fn span_s(&self) -> (f64, f64) {
        self.trajectory.span_s()
    }
    pub fn duration_s(&self) -> f64 {
        let (a, b) = self.span_s();
        b - a
    }
}

/// The timed position measurements of a cluster (see the module docs).
pub fn cluster_measurements(cluster: &Cluster, noise: &SensorNoise, params: &TrackParams) -> Vec<PositionMeasurement> {
    let mut pts: Vec<_> = cluster.points.iter().collect();
    pts.sort_by(|a, b| a.sensor_time_s.total_cmp(&b.sensor_time_s));
    let shift = cluster.time_s - cluster.sensor_time_s;
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=pts.len() {
        if i < pts.len() && pts[i].sensor_time_s - pts[i - 1].sensor_time_s <= params.split_gap_s {
            continue;
        }
        let group = &pts[start..i];
        start = i;
        let n = group.len() as f64;
        let mean = group.iter().fold(Vector3::zeros(), |acc, p| {
            acc + Vector3::new(f64::from(p.point_in_rig[0]), f64::from(p.point_in_rig[1]), f64::from(p.point_in_rig[2]))
        }) / n;
        let time = group.iter().map(|p| p.sensor_time_s).sum::<f64>() / n + shift;
        let floor_m = params.target_sigma_m.max(partial_view_sigma_m(cluster.extent_m, params)).hypot(cluster.clock_sigma_m);
        let cov = noise.covariance(&mean, n, floor_m);
        out.push(PositionMeasurement { time_s: time, position_in_rig: mean, covariance_m2: cov });
    }
    out
}

/// σ of the centroid of a cluster that spans `cluster_extent_m` of an
/// airframe of `params.partial_view_extent_m`: uniform over the part it
/// does not see, (E − e)/√12; 0 with the size unknown.
fn partial_view_sigma_m(cluster_extent_m: f64, params: &TrackParams) -> f64 {
    let unseen = params.partial_view_extent_m - cluster_extent_m.max(0.0);
    if unseen > 0.0 { unseen / 12f64.sqrt() } else { 0.0 }
}

/// Refits a track's trajectory from its clusters with `params` (e.g. once
/// the drone's size is known); the track is kept as it was where the fit
/// fails.
pub fn refit(track: &mut Track, clusters: &[Cluster], noise: &[SensorNoise], params: &TrackParams) {
    let meas: Vec<_> = track
        .clusters
        .iter()
        .flat_map(|&c| cluster_measurements(&clusters[c], &noise[clusters[c].sensor_index], params))
        .collect();
    if let Some(trajectory) = Trajectory::fit(&meas, params.model) {
        track.trajectory = trajectory;
    }
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Context shared by the track-building steps.
struct Builder<'a> {
    clusters: &'a [Cluster],
    noise: &'a [SensorNoise],
    params: &'a TrackParams,
    /// Cluster indices sorted by time.
    by_time: Vec<usize>,
}

impl Builder<'_> {
    fn fit(&self, members: &[usize]) -> Option<Track> {
        let mut owner = Vec::new();
        let mut meas = Vec::new();
        for &c in members {
            let cl = &self.clusters[c];
            for m in cluster_measurements(cl, &self.noise[cl.sensor_index], self.params) {
                owner.push(c);
                meas.push(m);
            }
        }
        let trajectory = Trajectory::fit(&meas, self.params.model)?;
        let mut rejected_per_cluster = std::collections::HashMap::<usize, usize>::new();
        for &r in &trajectory.rejected {
            *rejected_per_cluster.entry(owner[r]).or_default() += 1;
        }
        let total_per_cluster = |c: usize| owner.iter().filter(|&&o| o == c).count();
        let mut kept: Vec<usize> = members
            .iter()
            .copied()
            .filter(|&c| rejected_per_cluster.get(&c).copied().unwrap_or(0) < total_per_cluster(c))
            .collect();
        kept.sort_unstable();
        kept.dedup();
        if kept.len() < members.len() {
            // Refit without the clusters the gate threw out entirely.
            let meas: Vec<_> = kept
                .iter()
                .flat_map(|&c| {
                    let cl = &self.clusters[c];
                    cluster_measurements(cl, &self.noise[cl.sensor_index], self.params)
                })
                .collect();
            let trajectory = Trajectory::fit(&meas, self.params.model)?;
            return Some(Track { clusters: kept, trajectory, bearings: None });
        }
        Some(Track { clusters: kept, trajectory, bearings: None })
    }

    /// Normalised innovation squared of a cluster against a trajectory.
    fn nis(&self, track: &Track, c: usize) -> f64 {
        let cl = &self.clusters[c];
        let s = track.trajectory.state_at(cl.time_s);
        let noise = &self.noise[cl.sensor_index];
        let r = noise.covariance(&cl.centroid_in_rig, 1.0, self.params.target_sigma_m.max(cl.extent_m / 2.0));
        let p: Matrix3<f64> = s.covariance.fixed_view::<3, 3>(0, 0) + r;
        let d = cl.centroid_in_rig - s.position();
        p.try_inverse().map_or(f64::INFINITY, |inv| (d.transpose() * inv * d)[(0, 0)])
    }

    fn compatible(&self, a: &Track, b: &Track) -> bool {
        let (a0, a1) = a.span_s();
        let near = |c: &usize| {
            let t = self.clusters[*c].time_s;
            t >= a0 - self.params.link_gap_s && t <= a1 + self.params.link_gap_s
        };
        let nis: Vec<f64> = b.clusters.iter().filter(|c| near(c)).map(|&c| self.nis(a, c)).collect();
        if nis.is_empty() {
            return false;
        }
        let inliers = nis.iter().filter(|&&x| x <= self.params.model.gate_chi2).count();
        inliers * 4 >= nis.len() * 3
    }

    fn clusters_between(&self, t0: f64, t1: f64) -> &[usize] {
        let lo = self.by_time.partition_point(|&c| self.clusters[c].time_s < t0);
        let hi = self.by_time.partition_point(|&c| self.clusters[c].time_s <= t1);
        &self.by_time[lo..hi]
    }

    fn grow(&self, mut track: Track, taken: &[bool]) -> Track {
        // Each round reaches `grow_s` further; stop when nothing joins.
        for _ in 0..10_000 {
            let (t0, t1) = track.span_s();
            let mut best: std::collections::HashMap<(usize, usize), (f64, usize)> = Default::default();
            for &c in self.clusters_between(t0 - self.params.grow_s, t1 + self.params.grow_s) {
                if taken[c] {
                    continue;
                }
                let t = self.clusters[c].time_s;
                if (t < t0 || t > t1) && track.trajectory.state_at(t).position_sigma_m() > self.params.grow_max_sigma_m {
                    continue;
                }
                let nis = self.nis(&track, c);
                if nis <= self.params.model.gate_chi2 {
                    let key = (self.clusters[c].sensor_index, self.clusters[c].scan_index);
                    let e = best.entry(key).or_insert((nis, c));
                    if nis < e.0 {
                        *e = (nis, c);
                    }
                }
            }
            // A scan already represented in the track keeps its member.
            let mut members = track.clusters.clone();
            let represented: std::collections::HashSet<(usize, usize)> = members
                .iter()
                .map(|&c| (self.clusters[c].sensor_index, self.clusters[c].scan_index))
                .collect();
            let before = members.len();
            members.extend(best.iter().filter(|(k, _)| !represented.contains(k)).map(|(_, &(_, c))| c));
            if members.len() == before {
                break;
            }
            match self.fit(&members) {
                Some(t) if t.clusters.len() > before => track = t,
                _ => break,
            }
        }
        track
    }

    fn plausible(&self, track: &Track) -> bool {
        let p = self.params;
        if track.clusters.len() < p.min_track_clusters || track.duration_s() < p.min_track_duration_s {
            return false;
        }
        let states: Vec<_> = track.trajectory.smoothed().collect();
        let mean_speed = states.iter().map(|s| s.velocity().norm()).sum::<f64>() / states.len() as f64;
        let over = states
            .iter()
            .filter(|s| s.velocity().norm() > p.max_speed_mps || s.acceleration().norm() > p.max_accel_mps2)
            .count();
        mean_speed >= p.min_mean_speed_mps && over * 10 <= states.len()
    }
}

/// Builds tracks from kept motion vectors and selects the drone's (see the
/// module docs). `noise[s]` is the noise of sensor `s`.
pub fn build_tracks(
    clusters: &[Cluster],
    vectors: &[MotionVector],
    noise: &[SensorNoise],
    params: &TrackParams,
) -> Vec<Track> {
    let mut by_time: Vec<usize> = (0..clusters.len()).collect();
    by_time.sort_by(|&a, &b| clusters[a].time_s.total_cmp(&clusters[b].time_s));
    let b = Builder { clusters, noise, params, by_time };

    let mut parent: Vec<usize> = (0..clusters.len()).collect();
    for v in vectors {
        let (x, y) = (find(&mut parent, v.from), find(&mut parent, v.to));
        if x != y {
            parent[x.max(y)] = x.min(y);
        }
    }
    let mut components: std::collections::HashMap<usize, Vec<usize>> = Default::default();
    let mut linked: Vec<usize> = vectors.iter().flat_map(|v| [v.from, v.to]).collect();
    linked.sort_unstable();
    linked.dedup();
    for c in linked {
        components.entry(find(&mut parent, c)).or_default().push(c);
    }
    let mut tracklets: Vec<Track> = components
        .into_values()
        .filter(|m| m.len() >= params.min_tracklet_clusters)
        .filter_map(|m| b.fit(&m))
        .collect();
    tracklets.sort_by(|x, y| x.span_s().0.total_cmp(&y.span_s().0));

    // Merge in time order.
    let mut tracks: Vec<Track> = Vec::new();
    for t in tracklets {
        let target = tracks.iter().position(|a| b.compatible(a, &t) && b.compatible(&t, a));
        match target {
            Some(i) => {
                let mut members = tracks[i].clusters.clone();
                members.extend(&t.clusters);
                members.sort_unstable();
                members.dedup();
                if let Some(m) = b.fit(&members) {
                    tracks[i] = m;
                }
            }
            None => tracks.push(t),
        }
    }

    // Grow the best-supported first; each cluster belongs to one track.
    tracks.sort_by(|x, y| y.clusters.len().cmp(&x.clusters.len()));
    let mut taken = vec![false; clusters.len()];
    let mut grown = Vec::new();
    for t in tracks {
        if t.clusters.iter().any(|&c| taken[c]) {
            let free: Vec<usize> = t.clusters.iter().copied().filter(|&c| !taken[c]).collect();
            if free.len() < params.min_tracklet_clusters {
                continue;
            }
            let Some(t2) = b.fit(&free) else { continue };
            let g = b.grow(t2, &taken);
            g.clusters.iter().for_each(|&c| taken[c] = true);
            grown.push(g);
        } else {
            let g = b.grow(t, &taken);
            g.clusters.iter().for_each(|&c| taken[c] = true);
            grown.push(g);
        }
    }

    // Select plausible, time-disjoint tracks by support.
    let mut candidates: Vec<Track> = grown.into_iter().filter(|t| b.plausible(t)).collect();
    candidates.sort_by(|x, y| y.clusters.len().cmp(&x.clusters.len()));
    let mut selected: Vec<Track> = Vec::new();
    for t in candidates {
        let (s0, s1) = t.span_s();
        let overlap: f64 = selected
            .iter()
            .map(|o| {
                let (o0, o1) = o.span_s();
                (s1.min(o1) - s0.max(o0)).max(0.0)
            })
            .sum();
        if overlap <= 0.1 * (s1 - s0) {
            selected.push(t);
        }
    }
    // Grow the selected tracks again, now that the clusters the discarded
    // candidates held are free, and join selected tracks that meet.
    let mut taken = vec![false; clusters.len()];
    selected.iter().flat_map(|t| &t.clusters).for_each(|&c| taken[c] = true);
    for i in 0..selected.len() {
        selected[i].clusters.iter().for_each(|&c| taken[c] = false);
        let g = b.grow(selected[i].clone(), &taken);
        g.clusters.iter().for_each(|&c| taken[c] = true);
        selected[i] = g;
    }
    selected.sort_by(|x, y| x.span_s().0.total_cmp(&y.span_s().0));
    let mut joined: Vec<Track> = Vec::new();
    for t in selected {
        if let Some(last) = joined.last_mut() {
            if b.compatible(last, &t) && b.compatible(&t, last) {
                let mut members = last.clusters.clone();
                members.extend(&t.clusters);
                members.sort_unstable();
                members.dedup();
                if let Some(m) = b.fit(&members) {
                    *last = m;
                    continue;
                }
            }
        }
        joined.push(t);
    }
    joined
}

/// `--no-tknn`: plain nearest-centroid linking, each cluster to the nearest
/// cluster of the next frame of the same sensor within `max_speed · dt +
/// slack` (mutual nearest), with no temporal-gradient filter.
pub fn nearest_centroid_links(
    clusters: &[Cluster],
    frames: &[crate::tknn::Frame],
    max_speed_mps: f64,
    slack_m: f64,
) -> Vec<MotionVector> {
    let mut out = Vec::new();
    for w in frames.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let dist = |i: usize, j: usize| (clusters[i].centroid_in_rig - clusters[j].centroid_in_rig).norm();
        let nearest = |i: usize, among: &[usize]| {
            among.iter().copied().min_by(|&x, &y| dist(i, x).total_cmp(&dist(i, y)))
        };
        for &i in &a.clusters {
            let Some(j) = nearest(i, &b.clusters) else { continue };
            let dt = clusters[j].time_s - clusters[i].time_s;
            if dt <= 0.0 || dist(i, j) > max_speed_mps * dt + slack_m || nearest(j, &a.clusters) != Some(i) {
                continue;
            }
            let velocity = (clusters[j].centroid_in_rig - clusters[i].centroid_in_rig) / dt;
            out.push(MotionVector { from: i, to: j, g_mps: 0.0, velocity_mps: velocity });
        }
    }
    out
}

#[cfg(test)]
mod noise_tests {
    use super::*;

    #[test]
    fn radar_covariance_is_wider_in_elevation_than_in_azimuth() {
        let noise = SensorNoise {
            origin_in_rig: Vector3::zeros(),
            range_sigma_m: 0.1,
            angle_sigma_rad: 0.02,
            elevation_sigma_rad: 0.05,
            up_in_rig: Vector3::z(),
        };
        // 30 m ahead along x: azimuth is y, elevation z.
        let c = noise.covariance(&Vector3::new(30.0, 0.0, 0.0), 1.0, 0.0);
        assert!((c[(0, 0)].sqrt() - 0.1).abs() < 1e-9, "{c}");
        assert!((c[(1, 1)].sqrt() - 0.6).abs() < 1e-9, "{c}");
        assert!((c[(2, 2)].sqrt() - 1.5).abs() < 1e-9, "{c}");
        // Four returns averaged halve every σ; the floor adds isotropically.
        let c4 = noise.covariance(&Vector3::new(30.0, 0.0, 0.0), 4.0, 0.2);
        assert!((c4[(2, 2)] - (0.75f64.powi(2) + 0.04)).abs() < 1e-9, "{c4}");
        // Isotropic noise matches the ray covariance.
        let iso = SensorNoise::isotropic(Vector3::zeros(), 0.1, 0.02);
        let p = Vector3::new(10.0, 5.0, 3.0);
        assert!((iso.covariance(&p, 1.0, 0.1) - ray_covariance(&p, &Vector3::zeros(), 0.1, 0.02, 0.1)).norm() < 1e-12);
    }
}

#[cfg(test)]
mod grow_tests {
    use super::*;
    use crate::LabelConfig;

    fn builder<'a>(clusters: &'a [Cluster], noise: &'a [SensorNoise], params: &'a TrackParams) -> Builder<'a> {
        let mut by_time: Vec<usize> = (0..clusters.len()).collect();
        by_time.sort_by(|&a, &b| clusters[a].time_s.total_cmp(&clusters[b].time_s));
        Builder { clusters, noise, params, by_time }
    }

    /// A lone cluster inside the χ² gate of a track's extrapolation joins it
    /// only while the extrapolated position σ is within `grow_max_sigma_m`:
    /// beyond, the gate is metres wide and what falls in it is clutter.
    #[test]
    fn a_track_grows_beyond_its_span_only_while_its_extrapolation_is_known() {
        let noise = [SensorNoise::isotropic(Vector3::zeros(), 0.05, 0.004)];
        let path = |t: f64| Vector3::new(20.0 + 4.0 * t - 0.6 * t * t, 5.0 + 0.5 * t, 3.0);
        let mut clusters: Vec<Cluster> = (0..20).map(|k| Cluster::single_point(path(f64::from(k) * 0.1), f64::from(k) * 0.1, k as usize)).collect();
        let params = TrackParams { grow_max_sigma_m: 0.4, ..LabelConfig::default().track_params() };
        let track = builder(&clusters, &noise, &params).fit(&(0..20).collect::<Vec<_>>()).unwrap();
        // Clutter 0.9 s after the end, 3σ off the extrapolation along x.
        let t = 1.9 + 0.9;
        let s = track.trajectory.state_at(t);
        assert!(s.position_sigma_m() > params.grow_max_sigma_m, "σ {:.2} m", s.position_sigma_m());
        let off = 3.0 * s.covariance[(0, 0)].sqrt();
        clusters.push(Cluster::single_point(s.position() + Vector3::x() * off, t, 20));
        let free = vec![false; clusters.len()];
        let kept = builder(&clusters, &noise, &params).grow(track.clone(), &free);
        assert_eq!(kept.clusters.len(), 20, "the clutter {off:.2} m off stays out");
        let loose = TrackParams { grow_max_sigma_m: f64::INFINITY, ..params };
        let joined = builder(&clusters, &noise, &loose).grow(track, &free);
        assert_eq!(joined.clusters.len(), 21, "without the limit the gate takes it");
    }

    /// A 1.2-m airframe entering a LiDAR's view (as seed 30's M300 does,
    /// its first clusters 0.58, 0.19 and 0.12 m off the centre): the first
    /// three clusters see 0.1, 0.4 and 0.8 m of it, their centroids 0.5,
    /// 0.3 and 0.1 m to one side; the rest see all of it. Fitted as equals,
    /// the track's start claims a σ the error overruns; refitted with the
    /// partial-view floor it claims what it knows (error within 2σ) and
    /// lies nearer the truth.
    #[test]
    fn a_partial_view_at_a_track_start_claims_its_uncertainty() {
        let noise = [SensorNoise::isotropic(Vector3::zeros(), 0.03, 0.002)];
        let path = |t: f64| Vector3::new(38.0 + 6.0 * t + 1.5 * t * t, 1.0 + 2.0 * t, 5.0);
        let clusters: Vec<Cluster> = (0..30)
            .map(|k| {
                let t = f64::from(k) * 0.1;
                let (bias, extent) = [(0.5, 0.1), (0.3, 0.4), (0.1, 0.8)].get(k as usize).copied().unwrap_or((0.0, 1.2));
                let mut c = Cluster::single_point(path(t) + Vector3::y() * bias, t, k as usize);
                c.extent_m = extent;
                c
            })
            .collect();
        let params = LabelConfig::default().track_params();
        let mut track = builder(&clusters, &noise, &params).fit(&(0..30).collect::<Vec<_>>()).unwrap();
        let start = |track: &Track| {
            let s = track.trajectory.state_at(0.0);
            ((s.position() - path(0.0)).norm(), s.position_sigma_m())
        };
        let (error_equal, sigma_equal) = start(&track);
        assert!(error_equal > 2.0 * sigma_equal, "equal weights: {error_equal:.3} m off claiming {sigma_equal:.3} m");
        let partial = TrackParams { partial_view_extent_m: 1.2, ..params };
        refit(&mut track, &clusters, &noise, &partial);
        let (error, sigma) = start(&track);
        eprintln!("track start: equal weights {error_equal:.3} m off (σ {sigma_equal:.3}); partial-view floor {error:.3} m off (σ {sigma:.3})");
        assert!(error <= 2.0 * sigma, "partial-view floor: {error:.3} m off claiming {sigma:.3} m");
        assert!(error < error_equal, "{error:.3} m against {error_equal:.3} m");
        // A full view is not floored above the target σ.
        assert_eq!(partial_view_sigma_m(1.2, &partial), 0.0);
        assert!((partial_view_sigma_m(0.2, &partial) - 1.0 / 12f64.sqrt()).abs() < 1e-12);
        assert_eq!(partial_view_sigma_m(0.2, &params), 0.0, "size unknown");
    }
}
