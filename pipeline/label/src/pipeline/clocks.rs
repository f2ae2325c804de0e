//! Steps 2–3 of the labelling run: per-sensor tracks, then every range
//! sensor's clock on one reference clock.
//!
//! 1. Each sensor is tracked alone, on its own clock.
//! 2. The sensor with the best-supported tracks (a LiDAR first) is the
//!    reference; every other sensor's offset is estimated against its
//!    tracks ([`crate::clock`]), then against the merged tracks of the
//!    others; one that saw the drone only just before or after them is
//!    timed where those tracks are extrapolated.
//! 3. Handovers ([`crate::handover`]): a sensor still without a clock is
//!    timed where its tracks and those of the known sensors (or of another
//!    such sensor, the two then timed together) meet, the most certain
//!    meeting first. So a sensor that never sees the drone while the
//!    reference does is timed through a third that overlaps both
//!    (measured, seed 13: the radar sees the drone at 0–6.5 s, the Mid-360
//!    at 4.5–9 s, the Avia at 8.5–13.8 s).
//!
//! A sensor whose offset cannot be estimated is left out rather than merged
//! on a wrong clock.

use uavcast_geometry::Rig;

use super::{frames_of, link_and_track, retimed};
use crate::LabelConfig;
use crate::clock::{ClockModel, OffsetEstimate, estimate_offset};
use crate::cluster::Cluster;
use crate::handover::{Handover, handover_offset};
use crate::ingest::RangeData;
use crate::kinematics::PositionMeasurement;
use crate::output::SensorClockEstimate;
use crate::drone::drone_extent_m;
use crate::tracks::{SensorNoise, Track, TrackParams, cluster_measurements};

pub(super) struct Clocks {
    /// Each sensor's clock onto the reference's; `None`: not estimated.
    pub models: Vec<Option<ClockModel>>,
    /// Per sensor: tracked only with its frames paired through the scans
    /// that miss the drone (`LabelConfig::tknn_skip_s`), as it is from then on.
    pub sparse: Vec<bool>,
    /// Per sensor, its clock's σ, s: that of the handovers that timed it (0
    /// for a sensor timed by [`estimate_offset`], whose clusters the tracks
    /// held directly; see [`Clocks::set_clock_sigma`]).
    pub clock_sigma_s: Vec<f64>,
    /// The tracks of the sensors on the reference clock once handovers
    /// joined them: the drone's speed when a cluster was seen.
    speed_tracks: Vec<Track>,
    pub estimates: Vec<SensorClockEstimate>,
    pub tracking_s: f64,
    pub offsets_s: f64,
    /// Temporal-KNN alone within the per-sensor tracking: s, cluster points.
    pub tknn_seconds: f64,
    pub tknn_points: u64,
}

/// Tracks and the (retimed) clusters they index.
struct Tracked {
    tracks: Vec<Track>,
    clusters: Vec<Cluster>,
    /// Whether the tracks needed the sparse pairing (see `link_and_track`).
    sparse: bool,
}

/// Tracking work done along the way: Temporal-KNN seconds and cluster points.
#[derive(Default)]
struct Work {
    seconds: f64,
    points: u64,
}

/// The tracks of the sensors on `clocks` (see `link_and_track` for `sparse`).
fn track_on(
    data: &RangeData,
    clocks: &[Option<ClockModel>],
    noise: &[SensorNoise],
    config: &LabelConfig,
    sparse: &[bool],
    work: &mut Work,
) -> Tracked {
    let clusters = retimed(data, clocks);
    let frames = frames_of(data, &clusters, clocks);
    let linked = link_and_track(&clusters, &frames, noise, config, sparse);
    work.seconds += linked.tknn_seconds;
    work.points += linked.tknn_points;
    Tracked { tracks: linked.tracks, clusters, sparse: linked.sparse }
}

pub(super) fn estimate_clocks(data: &RangeData, rig: &Rig, noise: &[SensorNoise], config: &LabelConfig) -> Clocks {
    let sensors: Vec<_> = rig.range_sensors().collect();
    let n = sensors.len();
    let t0 = std::time::Instant::now();
    let mut work = Work::default();
    let alone = |s: usize| -> Vec<Option<ClockModel>> { (0..n).map(|m| (m == s).then_some(ClockModel::IDENTITY)).collect() };
    // A sensor with no track of its own may return from the drone in a few
    // of its scans only (a far drone): it may pair its frames through the
    // scans that miss it (`link_and_track`), here and wherever the tracks of
    // the sensors on known clocks find nothing otherwise.
    let alone_sparse = |s: usize| -> Vec<bool> { (0..n).map(|m| m == s).collect() };
    let per_sensor: Vec<Tracked> =
        (0..n).map(|s| track_on(data, &alone(s), noise, config, &alone_sparse(s), &mut work)).collect();
    let sparse: Vec<bool> = per_sensor.iter().map(|p| p.sparse).collect();
    let dense_support: Vec<usize> =
        per_sensor.iter().map(|p| if p.sparse { 0 } else { p.tracks.iter().map(|t| t.clusters.len()).sum() }).collect();
    // The reference: a LiDAR with tracks is preferred; radar only if no
    // LiDAR has any; a sensor tracked only with sparse pairing only if no
    // sensor is tracked without it.
    let lidars = rig.lidars.len();
    let pick = |support: &[usize]| {
        (0..lidars).filter(|&s| support[s] > 0).max_by_key(|&s| support[s]).or_else(|| (0..n).max_by_key(|&s| support[s])).unwrap_or(0)
    };
    let support: Vec<usize> = per_sensor.iter().map(|p| p.tracks.iter().map(|t| t.clusters.len()).sum()).collect();
    let reference = if dense_support.iter().any(|&x| x > 0) { pick(&dense_support) } else { pick(&support) };
    let tracking_s = t0.elapsed().as_secs_f64();
    let own: Vec<Vec<&Cluster>> = (0..n).map(|s| data.clusters.iter().filter(|c| c.sensor_index == s).collect()).collect();
    let mut models = vec![None; n];
    models[reference] = Some(ClockModel::IDENTITY);
    let mut fits = vec![None; n];
    for s in (0..n).filter(|&s| s != reference) {
        if let Some(e) =
            estimate_offset(&per_sensor[reference].tracks, &own[s], &noise[s], config.target_sigma_m, &config.offset_params())
        {
            models[s] = Some(e.clock);
            fits[s] = Some(e);
        }
    }
    // A sensor that sees the drone only where the reference does not (the
    // drone left one field of view for another) may still overlap the
    // tracks of the other sensors on known clocks together, and a sensor
    // whose offset rests on a short overlap with the reference (a few
    // clusters) is better estimated against them too: retry each such sensor
    // against the merged tracks of all the others (its own clusters left
    // out, so a weak clock does not confirm itself), keeping an estimate
    // with more inliers, while that finds any.
    let solid = 2 * config.clock_min_inliers;
    for _ in 0..n {
        let retry: Vec<usize> =
            (0..n).filter(|&s| s != reference && fits[s].is_none_or(|f: OffsetEstimate| f.inliers < solid)).collect();
        let mut found = false;
        for s in retry {
            let mut others = models.clone();
            others[s] = None;
            if others.iter().filter(|m| m.is_some()).count() < 2 && fits[s].is_some() {
                continue; // only the reference: the estimate already made
            }
            let merged = track_on(data, &others, noise, config, &sparse, &mut work);
            // A sensor with no clock yet may be timed where the tracks are
            // extrapolated (it saw the drone just before or after them).
            let params = if fits[s].is_none() { config.offset_params_extrapolated() } else { config.offset_params() };
            if let Some(e) = estimate_offset(&merged.tracks, &own[s], &noise[s], config.target_sigma_m, &params)
                && fits[s].is_none_or(|f| e.inliers > f.inliers)
            {
                models[s] = Some(e.clock);
                fits[s] = Some(e);
                found = true;
            }
        }
        if !found {
            break;
        }
    }
    let mut clock_sigma_s = vec![0.0; n];
    let mut speed_tracks = Vec::new();
    if config.clock_handover {
        let chain = chain_by_handover(data, noise, config, per_sensor, &mut models, &sparse, &mut work);
        for t in chain.timed {
            let clock = models[t.sensor].unwrap_or(ClockModel::IDENTITY);
            fits[t.sensor] = Some(OffsetEstimate { clock, inliers: t.handover.measurements_b, rms_m: t.handover.rms_b_m });
            clock_sigma_s[t.sensor] = t.sigma_s;
        }
        speed_tracks = chain.tracks;
    }
    let estimates = sensors
        .iter()
        .enumerate()
        .map(|(s, m)| SensorClockEstimate {
            name: m.name.clone(),
            topic: m.topic.clone(),
            offset_to_camera_ns: 0,
            drift_ppm: models[s].map_or(0.0, |c| c.drift * 1e6),
            estimated: models[s].is_some(),
            reference: s == reference,
            inliers: fits[s].map_or(if s == reference { support[s] } else { 0 }, |f| f.inliers),
            rms_m: fits[s].map_or(0.0, |f| f.rms_m),
            handover_sigma_ms: (clock_sigma_s[s] > 0.0).then(|| clock_sigma_s[s] * 1e3),
            sparse_pairing: sparse[s],
        })
        .collect();
    Clocks {
        models,
        sparse,
        clock_sigma_s,
        speed_tracks,
        estimates,
        tracking_s,
        offsets_s: t0.elapsed().as_secs_f64() - tracking_s,
        tknn_seconds: work.seconds,
        tknn_points: work.points,
    }
}

impl Clocks {
    /// Sets each cluster's `clock_sigma_m`: its sensor's clock σ times the
    /// drone's speed when it was seen (by the tracks the handovers made; the
    /// fastest of them outside their spans).
    pub fn set_clock_sigma(&self, clusters: &mut [Cluster]) {
        let fastest = self
            .speed_tracks
            .iter()
            .flat_map(|t| t.trajectory.smoothed())
            .map(|s| s.velocity().norm())
            .fold(0.0, f64::max);
        for c in clusters.iter_mut() {
            let sigma_s = self.clock_sigma_s.get(c.sensor_index).copied().unwrap_or(0.0);
            if sigma_s > 0.0 {
                let speed = self
                    .speed_tracks
                    .iter()
                    .filter(|t| t.span_s().0 <= c.time_s && c.time_s <= t.span_s().1)
                    .map(|t| t.trajectory.state_at(c.time_s).velocity().norm())
                    .reduce(f64::max)
                    .unwrap_or(fastest);
                c.clock_sigma_m = sigma_s * speed;
            }
        }
    }
}

/// Sensors on one common clock and their tracks on it.
struct Group {
    /// Each member's clock onto the group's; `None` for a non-member.
    clocks: Vec<Option<ClockModel>>,
    /// Each member's clock σ relative to the group's, s.
    sigma_s: Vec<f64>,
    tracked: Tracked,
}

impl Group {
    fn members(&self) -> impl Iterator<Item = usize> + '_ {
        self.clocks.iter().enumerate().filter_map(|(s, c)| c.map(|_| s))
    }

    /// Each track's position measurements, on the group's clock.
    fn measurements(&self, noise: &[SensorNoise], params: &TrackParams) -> Vec<Vec<PositionMeasurement>> {
        let clusters = &self.tracked.clusters;
        self.tracked
            .tracks
            .iter()
            .map(|t| {
                t.clusters.iter().flat_map(|&c| cluster_measurements(&clusters[c], &noise[clusters[c].sensor_index], params)).collect()
            })
            .collect()
    }
}

/// A sensor timed by handovers.
struct Timed {
    sensor: usize,
    /// The handover that joined it (or its group) to another.
    handover: Handover,
    /// Its clock's σ relative to the reference, s (the handovers on its
    /// way, in quadrature).
    sigma_s: f64,
}

/// What the handovers did.
struct Chain {
    /// The sensors newly timed.
    timed: Vec<Timed>,
    /// The tracks of all sensors on the reference clock at the end.
    tracks: Vec<Track>,
}

/// Step 3: joins the sensors without a clock to the known ones through
/// handovers, the most certain first; sets their `models`.
fn chain_by_handover(
    data: &RangeData,
    noise: &[SensorNoise],
    config: &LabelConfig,
    per_sensor: Vec<Tracked>,
    models: &mut [Option<ClockModel>],
    sparse: &[bool],
    work: &mut Work,
) -> Chain {
    let unknown: Vec<usize> = (0..models.len()).filter(|&s| models[s].is_none() && !per_sensor[s].tracks.is_empty()).collect();
    if unknown.is_empty() {
        return Chain { timed: Vec::new(), tracks: Vec::new() };
    }
    let n = models.len();
    // Group 0: the sensors on the reference clock; then one per unknown sensor.
    let known = track_on(data, models, noise, config, sparse, work);
    // Centroids of a partial view are as uncertain here as in the tracks
    // the labels come from (see `TrackParams::partial_view_extent_m`).
    let extent_m = drone_extent_m(&known.tracks, &known.clusters);
    let track_params = TrackParams {
        partial_view_extent_m: if config.partial_view_floor { extent_m } else { f64::NAN },
        ..config.track_params()
    };
    let mut groups = vec![Group { clocks: models.to_vec(), sigma_s: vec![0.0; n], tracked: known }];
    for (s, tracked) in per_sensor.into_iter().enumerate().filter(|(s, _)| unknown.contains(s)) {
        let clocks = (0..n).map(|m| (m == s).then_some(ClockModel::IDENTITY)).collect();
        groups.push(Group { clocks, sigma_s: vec![0.0; n], tracked });
    }
    let params = config.handover_params();
    let mut joined_by: Vec<Option<Handover>> = vec![None; n];
    loop {
        // The most certain handover between two groups: t_a = t_b + δ.
        let measurements: Vec<_> = groups.iter().map(|g| g.measurements(noise, &track_params)).collect();
        let mut best: Option<(usize, usize, Handover)> = None;
        for a in 0..groups.len() {
            for b in a + 1..groups.len() {
                for ta in &measurements[a] {
                    for tb in &measurements[b] {
                        if let Some(h) = handover_offset(ta, tb, track_params.model, &params)
                            && best.as_ref().is_none_or(|(_, _, x)| h.sigma_s < x.sigma_s)
                        {
                            best = Some((a, b, h));
                        }
                    }
                }
            }
        }
        let Some((a, b, h)) = best else { break };
        let from = groups.remove(b);
        let onto_a = ClockModel { offset_s: h.offset_s, ..ClockModel::IDENTITY };
        let (mut clocks, mut sigma_s) = (groups[a].clocks.clone(), groups[a].sigma_s.clone());
        for m in from.members() {
            clocks[m] = from.clocks[m].map(|c| c.then(&onto_a));
            sigma_s[m] = from.sigma_s[m].hypot(h.sigma_s);
            joined_by[m].get_or_insert(h);
        }
        groups[a] = Group { tracked: track_on(data, &clocks, noise, config, sparse, work), clocks, sigma_s };
    }
    let timed: Vec<Timed> = unknown
        .iter()
        .filter_map(|&s| {
            let clock = groups[0].clocks[s]?;
            models[s] = Some(clock);
            Some(Timed { sensor: s, handover: joined_by[s]?, sigma_s: groups[0].sigma_s[s] })
        })
        .collect();
    let tracks = if timed.is_empty() { Vec::new() } else { groups.swap_remove(0).tracked.tracks };
    Chain { timed, tracks }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix3, Vector3};

    use super::*;
    use crate::kinematics::Trajectory;

    /// A track along x at 3 m/s over 0–5 s.
    fn track_at_3_mps() -> Track {
        let config = LabelConfig::default();
        let meas: Vec<PositionMeasurement> = (0..=50)
            .map(|k| {
                let t = f64::from(k) * 0.1;
                PositionMeasurement { time_s: t, position_in_rig: Vector3::new(3.0 * t, 10.0, 5.0), covariance_m2: Matrix3::identity() * 1e-4 }
            })
            .collect();
        let trajectory = Trajectory::fit(&meas, config.track_params().model).expect("a fit");
        Track { clusters: vec![], trajectory, bearings: None }
    }

    #[test]
    fn a_handed_over_cluster_is_as_uncertain_as_its_clock_at_the_drones_speed() {
        let clocks = Clocks {
            models: vec![Some(ClockModel::IDENTITY); 2],
            sparse: vec![false; 2],
            clock_sigma_s: vec![0.0, 0.02],
            speed_tracks: vec![track_at_3_mps()],
            estimates: Vec::new(),
            tracking_s: 0.0,
            offsets_s: 0.0,
            tknn_seconds: 0.0,
            tknn_points: 0,
        };
        let at = |sensor: usize, t: f64| Cluster { sensor_index: sensor, ..Cluster::single_point(Vector3::new(3.0 * t, 10.0, 5.0), t, 0) };
        // Sensor 0 on a well-known clock; sensor 1 handed over with σ 20 ms,
        // within the track's span and beyond it (the fastest speed).
        let mut clusters = vec![at(0, 2.0), at(1, 2.0), at(1, 20.0)];
        clocks.set_clock_sigma(&mut clusters);
        assert_eq!(clusters[0].clock_sigma_m, 0.0);
        assert!((clusters[1].clock_sigma_m - 0.06).abs() < 0.005, "{}", clusters[1].clock_sigma_m);
        assert!((clusters[2].clock_sigma_m - 0.06).abs() < 0.005, "{}", clusters[2].clock_sigma_m);

        // The measurement a track fits carries it: σ² added on every axis.
        let noise = SensorNoise::isotropic(Vector3::zeros(), 0.03, 0.002);
        let params = LabelConfig::default().track_params();
        let well = cluster_measurements(&clusters[0], &noise, &params);
        let handed = cluster_measurements(&clusters[1], &noise, &params);
        let extra = handed[0].covariance_m2 - well[0].covariance_m2;
        let expected = clusters[1].clock_sigma_m.powi(2);
        for axis in 0..3 {
            assert!(extra[(axis, axis)] > 0.5 * expected, "axis {axis}: {} against {expected}", extra[(axis, axis)]);
        }
    }
}
