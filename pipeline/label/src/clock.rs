//! Clocks: each range sensor stamps with its own clock. A sensor's offset
//! (and, over long logs, drift) to the reference sensor's clock is estimated
//! by aligning its moving clusters with the reference sensor's drone tracks:
//! a clock offset δ displaces a moving target by `v·δ`, so the δ that brings
//! the sensor's clusters onto the reference trajectory is the offset.
//!
//! The cost of δ is the truncated squared Mahalanobis distance (under the
//! sensor's own noise: a radar is coarse across its rays) of every candidate
//! cluster to the reference trajectory at `t + δ` (clusters with no track at
//! that time cost the truncation, so no δ gains by pushing clusters out of
//! the tracks' spans). A grid over `±max_offset_s` finds the basin; a
//! golden-section search on a smooth (Geman–McClure) version refines it.
//!
//! The reference trajectory may be extrapolated beyond its span by its
//! kinematic model ([`OffsetParams::extrapolate_s`]), its covariance then
//! added to the cluster's: a sensor that sees the drone just before or
//! after the reference does is still timed against it.

use nalgebra::{Matrix3, Vector3};

use crate::cluster::Cluster;
use crate::kinematics::SmoothedState;
use crate::tracks::{SensorNoise, Track};

/// Maps a sensor clock onto the reference clock:
/// `t_ref = t + offset_s + drift · (t − epoch_s)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockModel {
    pub offset_s: f64,
    /// Dimensionless rate error (s/s).
    pub drift: f64,
    pub epoch_s: f64,
}

impl ClockModel {
    pub const IDENTITY: Self = Self { offset_s: 0.0, drift: 0.0, epoch_s: 0.0 };

    pub fn to_reference(&self, sensor_time_s: f64) -> f64 {
        sensor_time_s + self.offset_s + self.drift * (sensor_time_s - self.epoch_s)
    }

    /// The inverse map.
    pub fn from_reference(&self, reference_time_s: f64) -> f64 {
        (reference_time_s - self.offset_s + self.drift * self.epoch_s) / (1.0 + self.drift)
    }

    /// The clock that maps the reference clock back onto this sensor's:
    /// `inverse().to_reference(t) == from_reference(t)`.
    pub fn inverse(&self) -> Self {
        // The epoch's image is the inverse's epoch: there t_ref − t_s = offset.
        Self { offset_s: -self.offset_s, drift: -self.drift / (1.0 + self.drift), epoch_s: self.epoch_s + self.offset_s }
    }

    /// This clock followed by `outer` (which maps this clock's reference
    /// onto another): `then(outer).to_reference(t) ==
    /// outer.to_reference(self.to_reference(t))`.
    pub fn then(&self, outer: &Self) -> Self {
        let at_epoch = self.epoch_s + self.offset_s;
        Self {
            offset_s: self.offset_s + outer.offset_s + outer.drift * (at_epoch - outer.epoch_s),
            drift: self.drift + outer.drift + self.drift * outer.drift,
            epoch_s: self.epoch_s,
        }
    }
}

/// Parameters of [`estimate_offset`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OffsetParams {
    pub max_offset_s: f64,
    pub grid_step_s: f64,
    /// Mahalanobis distance (σ units) beyond which a cluster is an outlier.
    pub inlier_sigma: f64,
    /// The largest speed of a target, to pre-select candidate clusters.
    pub max_speed_mps: f64,
    /// Fewest inlier clusters for an estimate.
    pub min_inliers: usize,
    /// Span of inliers above which a drift is estimated too, s.
    pub drift_min_span_s: f64,
    /// How far beyond its span a reference track is extrapolated (by its
    /// kinematic model, its covariance growing), s: two sensors that see the
    /// drone one after the other, with little or no overlap, are still
    /// timed against each other where the motion model carries the track.
    pub extrapolate_s: f64,
    /// The extrapolation stops where the track's position σ passes this, m.
    pub extrapolate_max_sigma_m: f64,
}

/// An estimated clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OffsetEstimate {
    pub clock: ClockModel,
    pub inliers: usize,
    /// RMS distance of the inliers to the reference trajectory, m.
    pub rms_m: f64,
}

/// A trajectory's positions and their covariances sampled on a fine grid,
/// for fast lookups.
pub struct SampledPath {
    t0_s: f64,
    dt_s: f64,
    positions: Vec<Vector3<f64>>,
    covariances_m2: Vec<Matrix3<f64>>,
}

impl SampledPath {
    /// The track over its span and up to `extrapolate_s` beyond each end,
    /// as far as its position σ stays within `max_sigma_m`.
    pub fn extrapolated(track: &Track, dt_s: f64, extrapolate_s: f64, max_sigma_m: f64) -> Self {
        let (t0, t1) = track.span_s();
        let steps = (extrapolate_s.max(0.0) / dt_s).floor() as usize;
        let beyond = |from: f64, step: f64| -> Vec<SmoothedState> {
            (1..=steps)
                .map(|i| track.trajectory.state_at(from + step * i as f64))
                .take_while(|s| s.position_sigma_m() <= max_sigma_m)
                .collect()
        };
        // One regular grid: the span's samples from t0, then on past its last.
        let n = ((t1 - t0) / dt_s).ceil() as usize + 1;
        let before = beyond(t0, -dt_s);
        let after = beyond(t0 + (n - 1) as f64 * dt_s, dt_s);
        let states: Vec<SmoothedState> = before
            .into_iter()
            .rev()
            .chain((0..n).map(|i| track.trajectory.state_at(t0 + i as f64 * dt_s)))
            .chain(after)
            .collect();
        Self {
            t0_s: states.first().map_or(t0, |s| s.time_s),
            dt_s,
            positions: states.iter().map(|s| s.position()).collect(),
            // Within the span the track's own σ (centimetres) is neglected
            // beside the sensor's; beyond it the extrapolation's counts.
            covariances_m2: states
                .iter()
                .map(|s| {
                    if s.time_s < t0 || s.time_s > t1 {
                        s.covariance.fixed_view::<3, 3>(0, 0).into_owned()
                    } else {
                        Matrix3::zeros()
                    }
                })
                .collect(),
        }
    }

    /// Linearly interpolated position; `None` outside the sampled span.
    pub fn at(&self, t: f64) -> Option<Vector3<f64>> {
        self.with_covariance_at(t).map(|(p, _)| p)
    }

    /// Linearly interpolated position and covariance, m²; `None` outside
    /// the sampled span.
    pub fn with_covariance_at(&self, t: f64) -> Option<(Vector3<f64>, Matrix3<f64>)> {
        let x = (t - self.t0_s) / self.dt_s;
        if x < 0.0 || x > (self.positions.len() - 1) as f64 {
            return None;
        }
        let i = (x.floor() as usize).min(self.positions.len().saturating_sub(2));
        let f = x - i as f64;
        let j = (i + 1).min(self.positions.len() - 1);
        let (a, b) = (self.positions[i], self.positions[j]);
        let (ca, cb) = (self.covariances_m2[i], self.covariances_m2[j]);
        Some((a + (b - a) * f, ca + (cb - ca) * f))
    }

    pub fn span_s(&self) -> (f64, f64) {
        (self.t0_s, self.t0_s + (self.positions.len() - 1) as f64 * self.dt_s)
    }
}

/// (Mahalanobis, metric) distance to the nearest path at `t` of a position
/// with covariance `cov` (the path's own covariance added).
fn distance_at(paths: &[SampledPath], p: &Vector3<f64>, cov: &Matrix3<f64>, t: f64) -> Option<(f64, f64)> {
    paths
        .iter()
        .filter_map(|path| {
            let (q, path_cov) = path.with_covariance_at(t)?;
            let info = (cov + path_cov).try_inverse()?;
            let d = q - p;
            Some(((d.transpose() * info * d)[(0, 0)].max(0.0).sqrt(), d.norm()))
        })
        .reduce(|a, b| if a.0 <= b.0 { a } else { b })
}

/// Estimates the clock of a sensor whose clusters (times `sensor_time_s`
/// on its own clock) see the targets the reference `tracks` follow. `None`
/// when too few clusters agree at any offset.
pub fn estimate_offset(
    tracks: &[Track],
    clusters: &[&Cluster],
    noise: &SensorNoise,
    target_sigma_m: f64,
    params: &OffsetParams,
) -> Option<OffsetEstimate> {
    let paths: Vec<SampledPath> = tracks
        .iter()
        .map(|t| SampledPath::extrapolated(t, 0.005, params.extrapolate_s, params.extrapolate_max_sigma_m))
        .collect();
    if paths.is_empty() {
        return None;
    }
    // Candidates: clusters that are near a trajectory at some offset, with
    // the covariance of their position.
    let candidates: Vec<(Vector3<f64>, f64, Matrix3<f64>)> = clusters
        .iter()
        .filter_map(|c| {
            let cov = noise.covariance(&c.centroid_in_rig, 1.0, target_sigma_m.max(c.extent_m / 2.0));
            cov.try_inverse()?; // a degenerate covariance cannot be scored
            let sigma_max = cov.symmetric_eigenvalues().max().sqrt();
            let reach = params.inlier_sigma * sigma_max + params.max_speed_mps * params.max_offset_s;
            let t = c.sensor_time_s;
            let near = [-params.max_offset_s, 0.0, params.max_offset_s]
                .iter()
                .filter_map(|d| distance_at(&paths, &c.centroid_in_rig, &Matrix3::identity(), t + d))
                .any(|(_, metric)| metric <= reach);
            near.then_some((c.centroid_in_rig, t, cov))
        })
        .collect();
    if candidates.len() < params.min_inliers {
        return None;
    }
    let c2 = params.inlier_sigma * params.inlier_sigma;
    let truncated = |clock: &ClockModel| -> f64 {
        candidates
            .iter()
            .map(|(p, t, cov)| distance_at(&paths, p, cov, clock.to_reference(*t)).map_or(c2, |(d, _)| (d * d).min(c2)))
            .sum()
    };
    let smooth = |clock: &ClockModel| -> f64 {
        candidates
            .iter()
            .map(|(p, t, cov)| {
                distance_at(&paths, p, cov, clock.to_reference(*t)).map_or(1.0, |(d, _)| d * d / (d * d + c2))
            })
            .sum()
    };
    let offset_clock = |d: f64| ClockModel { offset_s: d, ..ClockModel::IDENTITY };
    let steps = (params.max_offset_s / params.grid_step_s).round() as i64;
    let best = (-steps..=steps)
        .map(|i| i as f64 * params.grid_step_s)
        .min_by(|a, b| truncated(&offset_clock(*a)).total_cmp(&truncated(&offset_clock(*b))))?;
    let offset = golden_section(|d| smooth(&offset_clock(d)), best - params.grid_step_s, best + params.grid_step_s, 1e-5);
    let mut clock = offset_clock(offset);

    let inliers = |clock: &ClockModel| -> Vec<(f64, f64)> {
        candidates
            .iter()
            .filter_map(|(p, t, cov)| {
                let (d, metric) = distance_at(&paths, p, cov, clock.to_reference(*t))?;
                (d <= params.inlier_sigma).then_some((*t, metric))
            })
            .collect()
    };
    let mut found = inliers(&clock);
    if found.len() < params.min_inliers {
        return None;
    }
    // Drift: refine offset and rate jointly when the inliers span long enough.
    let (t_lo, t_hi) = found.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (t, _)| (a.min(*t), b.max(*t)));
    if t_hi - t_lo >= params.drift_min_span_s {
        let epoch = 0.5 * (t_lo + t_hi);
        let mut drift = 0.0;
        for _ in 0..3 {
            let d = golden_section(
                |r| smooth(&ClockModel { offset_s: offset_at(&clock, epoch), drift: r, epoch_s: epoch }),
                drift - 2e-4,
                drift + 2e-4,
                1e-8,
            );
            drift = d;
            let o = golden_section(
                |o| smooth(&ClockModel { offset_s: o, drift, epoch_s: epoch }),
                offset_at(&clock, epoch) - params.grid_step_s,
                offset_at(&clock, epoch) + params.grid_step_s,
                1e-5,
            );
            clock = ClockModel { offset_s: o, drift, epoch_s: epoch };
        }
        found = inliers(&clock);
    }
    let rms_m = (found.iter().map(|(_, d)| d * d).sum::<f64>() / found.len().max(1) as f64).sqrt();
    Some(OffsetEstimate { clock, inliers: found.len(), rms_m })
}

/// The offset of `clock` at sensor time `t`.
fn offset_at(clock: &ClockModel, t: f64) -> f64 {
    clock.to_reference(t) - t
}

/// Minimises a unimodal function on `[a, b]` to `tol`.
pub fn golden_section(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    while (b - a).abs() > tol {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::TimedPoint;
    use crate::kinematics::{KinematicModel, PositionMeasurement, Trajectory};
    use nalgebra::Matrix3;

    fn path(t: f64) -> Vector3<f64> {
        Vector3::new(20.0 + 4.0 * (0.7 * t).sin(), -10.0 + 3.0 * t, 6.0 + (0.4 * t).cos())
    }

    fn cluster_at(t_sensor: f64, t_true: f64) -> Cluster {
        let p = path(t_true);
        Cluster {
            sensor_index: 1,
            scan_index: 0,
            centroid_in_rig: p,
            sensor_time_s: t_sensor,
            time_s: t_sensor,
            extent_m: 0.2,
            clock_sigma_m: 0.0,
            points: vec![TimedPoint { point_in_rig: [p.x as f32, p.y as f32, p.z as f32], sensor_time_s: t_sensor }],
        }
    }

    /// A track fitted to `path` at 20 Hz from 0 s for `count` measurements.
    fn fitted_track(count: i32) -> Track {
        let meas: Vec<_> = (0..count)
            .map(|k| {
                let t = f64::from(k) * 0.05;
                PositionMeasurement { time_s: t, position_in_rig: path(t), covariance_m2: Matrix3::identity() * 1e-4 }
            })
            .collect();
        let model = KinematicModel::single_mode_for_tests();
        Track { clusters: vec![], trajectory: Trajectory::fit(&meas, model).unwrap(), bearings: None }
    }

    /// Search parameters over ±0.3 s, within the spans only.
    fn params(min_inliers: usize) -> OffsetParams {
        OffsetParams {
            max_offset_s: 0.3,
            grid_step_s: 0.004,
            inlier_sigma: 3.5,
            max_speed_mps: 20.0,
            min_inliers,
            drift_min_span_s: 1e9,
            extrapolate_s: 0.0,
            extrapolate_max_sigma_m: 0.0,
        }
    }

    #[test]
    fn recovers_an_offset_among_clutter() {
        let track = fitted_track(200);
        let true_offset = 0.137; // t_ref = t_sensor + 0.137
        let mut clusters: Vec<Cluster> =
            (0..80).map(|k| 0.5 + f64::from(k) * 0.1).map(|t| cluster_at(t - true_offset, t)).collect();
        for k in 0..50 {
            let mut c = cluster_at(f64::from(k) * 0.15, 0.0);
            c.centroid_in_rig = Vector3::new(f64::from(k % 7) * 3.0, f64::from(k % 5) * 4.0 - 8.0, 2.0);
            clusters.push(c);
        }
        let refs: Vec<&Cluster> = clusters.iter().collect();
        let noise = SensorNoise::isotropic(Vector3::zeros(), 0.03, 0.002);
        let est = estimate_offset(&[track], &refs, &noise, 0.1, &params(10)).unwrap();
        assert!((est.clock.offset_s - true_offset).abs() < 0.002, "{est:?}");
        assert!(est.inliers >= 75, "{est:?}");
        assert!(est.rms_m < 0.05);
    }

    /// A sensor that sees the drone only after the reference's track ends
    /// (no overlap at all): its clock comes from the track extrapolated by
    /// its kinematic model, and not at all without the extrapolation.
    #[test]
    fn a_sensor_seen_after_the_reference_track_is_timed_by_its_extrapolation() {
        let track = fitted_track(101); // measurements at 0–5 s
        let true_offset = 0.137;
        // Reference time 5.1–5.6 s: after the track's last measurement at 5 s.
        let clusters: Vec<Cluster> =
            (0..11).map(|k| 5.1 + f64::from(k) * 0.05).map(|t| cluster_at(t - true_offset, t)).collect();
        let refs: Vec<&Cluster> = clusters.iter().collect();
        let within = params(6);
        let noise = SensorNoise::isotropic(Vector3::zeros(), 0.03, 0.002);
        assert!(estimate_offset(std::slice::from_ref(&track), &refs, &noise, 0.05, &within).is_none());
        let extrapolated = OffsetParams { extrapolate_s: 1.0, extrapolate_max_sigma_m: 1.0, ..within };
        let est = estimate_offset(&[track], &refs, &noise, 0.05, &extrapolated).unwrap();
        assert!((est.clock.offset_s - true_offset).abs() < 0.015, "{est:?}");
        assert!(est.inliers >= 10, "{est:?}");
    }

    #[test]
    fn clock_model_round_trips() {
        let c = ClockModel { offset_s: -0.12, drift: 3e-5, epoch_s: 10.0 };
        for t in [0.0, 7.5, 30.0] {
            assert!((c.from_reference(c.to_reference(t)) - t).abs() < 1e-12);
        }
        assert!((golden_section(|x| (x - 0.3).powi(2), -1.0, 1.0, 1e-9) - 0.3).abs() < 1e-6);
    }

    #[test]
    fn clocks_compose_and_invert() {
        let a = ClockModel { offset_s: -0.12, drift: 3e-5, epoch_s: 10.0 };
        let b = ClockModel { offset_s: 0.31, drift: -7e-5, epoch_s: 4.0 };
        let ab = a.then(&b);
        for t in [-3.0, 0.0, 7.5, 30.0, 600.0] {
            assert!((ab.to_reference(t) - b.to_reference(a.to_reference(t))).abs() < 1e-12, "{t}");
            assert!((a.inverse().to_reference(t) - a.from_reference(t)).abs() < 1e-12, "{t}");
            assert!((a.then(&a.inverse()).to_reference(t) - t).abs() < 1e-12, "{t}");
        }
    }
}
