//! The drone's trajectory as the labeller uses it: the selected tracks (on
//! the reference clock) behind one query that returns the smoothed state
//! only where the motion model is certain enough, and a sampled copy of the
//! positions for the many lookups of the alignment; and the drone's size
//! from the tracks' clusters.

use nalgebra::Vector3;

use crate::align::PositionSource;
use crate::cluster::Cluster;
use crate::kinematics::SmoothedState;
use crate::tracks::Track;

/// Time-disjoint drone tracks with an uncertainty limit.
pub struct DroneTrajectory {
    pub tracks: Vec<Track>,
    /// Largest smoothed position σ for which a state is returned, m.
    pub max_position_sigma_m: f64,
    /// How far beyond a track's ends a state may be bridged at most, s.
    pub max_extrapolation_s: f64,
}

impl DroneTrajectory {
    /// The most certain track's smoothed state at `t` (reference clock), if
    /// its position σ is within the limit.
    pub fn state_at(&self, t: f64) -> Option<SmoothedState> {
        self.tracks
            .iter()
            .filter(|tr| {
                let (a, b) = tr.span_s();
                t >= a - self.max_extrapolation_s && t <= b + self.max_extrapolation_s
            })
            .map(|tr| tr.trajectory.state_at(t))
            .filter(|s| s.position_sigma_m() <= self.max_position_sigma_m)
            .min_by(|a, b| a.position_sigma_m().total_cmp(&b.position_sigma_m()))
    }

    /// The track that gives [`Self::state_at`].
    pub fn track_at(&self, t: f64) -> Option<&Track> {
        self.tracks
            .iter()
            .filter(|tr| {
                let (a, b) = tr.span_s();
                t >= a - self.max_extrapolation_s && t <= b + self.max_extrapolation_s
            })
            .map(|tr| (tr, tr.trajectory.state_at(t).position_sigma_m()))
            .filter(|(_, s)| *s <= self.max_position_sigma_m)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(tr, _)| tr)
    }

    /// Positions sampled every `dt_s` over the tracks' spans (±extrapolation),
    /// where the position σ is at most `max_sigma_m`.
    pub fn sampled(&self, dt_s: f64, max_sigma_m: f64) -> SampledTrajectory {
        let (t0, t1) = self.tracks.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), tr| {
            let (s, e) = tr.span_s();
            (a.min(s - self.max_extrapolation_s), b.max(e + self.max_extrapolation_s))
        });
        if !(t1 > t0) {
            return SampledTrajectory { t0_s: 0.0, dt_s, positions: Vec::new() };
        }
        let n = ((t1 - t0) / dt_s).ceil() as usize + 1;
        let positions = (0..n)
            .map(|i| {
                self.state_at(t0 + i as f64 * dt_s).filter(|s| s.position_sigma_m() <= max_sigma_m).map(|s| s.position())
            })
            .collect();
        SampledTrajectory { t0_s: t0, dt_s, positions }
    }
}

/// Positions on a regular time grid (`None` where the track is uncertain),
/// linearly interpolated.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SampledTrajectory {
    pub t0_s: f64,
    pub dt_s: f64,
    pub positions: Vec<Option<Vector3<f64>>>,
}

impl PositionSource for SampledTrajectory {
    fn position_at(&self, t: f64) -> Option<Vector3<f64>> {
        let x = (t - self.t0_s) / self.dt_s;
        if !(x >= 0.0) || x > (self.positions.len() as f64 - 1.0) {
            return None;
        }
        let i = (x.floor() as usize).min(self.positions.len().saturating_sub(2));
        let f = x - i as f64;
        let a = (*self.positions.get(i)?)?;
        let b = self.positions.get(i + 1).copied().flatten().unwrap_or(a);
        Some(a + (b - a) * f)
    }
}

/// The drone's size from its clusters: each cluster's points moved back
/// along the track's velocity to the cluster's mean time (a scan takes
/// ~0.1 s, a drone smears by v·dt), then the 90th percentile of the extents
/// of clusters with several points (one return has no extent), m.
pub(crate) fn drone_extent_m(tracks: &[Track], clusters: &[Cluster]) -> f64 {
    let mut e: Vec<f64> = Vec::new();
    for t in tracks {
        for &c in &t.clusters {
            let c = &clusters[c];
            if c.points.len() < 3 {
                continue;
            }
            let v = t.trajectory.state_at(c.time_s).velocity();
            let shift = c.time_s - c.sensor_time_s;
            let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
            for p in &c.points {
                let q = Vector3::new(f64::from(p.point_in_rig[0]), f64::from(p.point_in_rig[1]), f64::from(p.point_in_rig[2]))
                    - v * (p.sensor_time_s + shift - c.time_s);
                lo = lo.inf(&q);
                hi = hi.sup(&q);
            }
            e.push((hi - lo).max());
        }
    }
    if e.is_empty() {
        return f64::NAN;
    }
    e.sort_by(f64::total_cmp);
    e[((e.len() - 1) as f64 * 0.9).round() as usize]
}
