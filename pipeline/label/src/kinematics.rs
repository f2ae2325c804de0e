//! Kinematics: the drone's X3 = [p, v, a] over time from timed position
//! measurements, by a constant-acceleration Kalman filter (white-noise jerk)
//! and a Rauch–Tung–Striebel forward-backward smoother.
//!
//! The state is 9-D, `[p; v; a]` in the rig frame (m, m/s, m/s²). Each
//! measurement is a position with its own 3×3 covariance (range sensors are
//! precise along the ray and coarse across it, radar more so), stamped with
//! the time of the points it came from on the reference clock. Innovations
//! beyond a χ² gate are rejected, so a stray cluster cannot drag the track.
//!
//! With two modes ([`KinematicModel::steady_jerk_psd_m2_per_s5`] below the
//! manoeuvring PSD), each interval's process noise is the mixture that an
//! IMM pass and Kim's smoother give it ([`modes`]): a hover is averaged over
//! as long as it lasts, a manoeuvre keeps the wide noise.
//!
//! [`Trajectory::state_at`] evaluates the smoothed state at any time, also
//! between and beyond measurements, with the exact RTS formula for an
//! inserted measurement-free step; its covariance grows with the gap, which is
//! what decides how far a gap may honestly be bridged.

use nalgebra::{Matrix2x3, Matrix3, Rotation3, SMatrix, SVector, Vector2, Vector3};

mod modes;

/// 9×9 matrix of the CA model.
pub type Mat9 = SMatrix<f64, 9, 9>;
/// 9-vector `[p; v; a]`.
pub type Vec9 = SVector<f64, 9>;

/// One position measurement on the reference clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionMeasurement {
    /// Seconds since the log epoch, reference clock.
    pub time_s: f64,
    pub position_in_rig: Vector3<f64>,
    /// Covariance of the position, m².
    pub covariance_m2: Matrix3<f64>,
}

/// Tuning of the constant-acceleration model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinematicModel {
    /// Power spectral density of the white jerk, m²/s⁵ (per axis): the
    /// manoeuvring mode's, and the one used beyond a track's ends.
    pub jerk_psd_m2_per_s5: f64,
    /// The steady mode's PSD (hover, cruise), m²/s⁵; at or above
    /// `jerk_psd_m2_per_s5` (or 0) there is one mode only.
    pub steady_jerk_psd_m2_per_s5: f64,
    /// Mean time between mode switches, s.
    pub mode_switch_s: f64,
    /// Prior σ of the first velocity, m/s.
    pub initial_velocity_sigma_mps: f64,
    /// Prior σ of the first acceleration, m/s².
    pub initial_acceleration_sigma_mps2: f64,
    /// χ² gate (3 degrees of freedom) for accepting a measurement.
    pub gate_chi2: f64,
}

impl KinematicModel {
    /// Whether the steady and manoeuvring modes are both in play.
    pub fn has_modes(&self) -> bool {
        self.steady_jerk_psd_m2_per_s5 > 0.0
            && self.steady_jerk_psd_m2_per_s5 < self.jerk_psd_m2_per_s5
            && self.mode_switch_s > 0.0
            && self.mode_switch_s.is_finite()
    }
}

/// The state and covariance a fit starts from: the first position, zero
/// velocity and acceleration with the model's prior σ.
fn initial_state(first: &PositionMeasurement, model: &KinematicModel) -> (Vec9, Mat9) {
    let mut x = Vec9::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(&first.position_in_rig);
    let mut p = Mat9::zeros();
    p.fixed_view_mut::<3, 3>(0, 0).copy_from(&first.covariance_m2);
    let sv = model.initial_velocity_sigma_mps.powi(2);
    let sa = model.initial_acceleration_sigma_mps2.powi(2);
    for i in 0..3 {
        p[(3 + i, 3 + i)] = sv;
        p[(6 + i, 6 + i)] = sa;
    }
    (x, p)
}

/// State transition over `dt` seconds.
pub fn transition(dt: f64) -> Mat9 {
    let mut f = Mat9::identity();
    for i in 0..3 {
        f[(i, 3 + i)] = dt;
        f[(i, 6 + i)] = 0.5 * dt * dt;
        f[(3 + i, 6 + i)] = dt;
    }
    f
}

/// Process noise of the white-noise-jerk model over `dt` seconds.
pub fn process_noise(dt: f64, q: f64) -> Mat9 {
    let dt = dt.abs();
    let (d2, d3, d4, d5) = (dt * dt, dt.powi(3), dt.powi(4), dt.powi(5));
    let block = [[d5 / 20.0, d4 / 8.0, d3 / 6.0], [d4 / 8.0, d3 / 3.0, d2 / 2.0], [d3 / 6.0, d2 / 2.0, dt]];
    let mut m = Mat9::zeros();
    for axis in 0..3 {
        for (r, row) in block.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                m[(3 * r + axis, 3 * c + axis)] = q * v;
            }
        }
    }
    m
}

/// A smoothed state with its covariance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoothedState {
    pub time_s: f64,
    pub state: Vec9,
    pub covariance: Mat9,
}

impl SmoothedState {
    pub fn position(&self) -> Vector3<f64> {
        self.state.fixed_rows::<3>(0).into_owned()
    }
    pub fn velocity(&self) -> Vector3<f64> {
        self.state.fixed_rows::<3>(3).into_owned()
    }
    pub fn acceleration(&self) -> Vector3<f64> {
        self.state.fixed_rows::<3>(6).into_owned()
    }
    /// Largest position standard deviation (m): √ of the top eigenvalue of
    /// the position covariance.
    pub fn position_sigma_m(&self) -> f64 {
        let p: Matrix3<f64> = self.covariance.fixed_view::<3, 3>(0, 0).into_owned();
        p.symmetric_eigenvalues().max().max(0.0).sqrt()
    }
    /// Largest velocity standard deviation (m/s).
    pub fn velocity_sigma_mps(&self) -> f64 {
        let p: Matrix3<f64> = self.covariance.fixed_view::<3, 3>(3, 3).into_owned();
        p.symmetric_eigenvalues().max().max(0.0).sqrt()
    }
    /// The image velocity, px/s, and its largest σ, px/s, through a
    /// projection Jacobian `j` (px per m, camera frame) and the rotation
    /// `camera_from_rig`.
    pub fn image_velocity(&self, j: &Matrix2x3<f64>, camera_from_rig: &Rotation3<f64>) -> (Vector2<f64>, f64) {
        let r = camera_from_rig.matrix();
        let v = j * (r * self.velocity());
        let cov = j * r * self.covariance.fixed_view::<3, 3>(3, 3) * r.transpose() * j.transpose();
        (v, cov.symmetric_eigenvalues().max().max(0.0).sqrt())
    }
}

#[derive(Clone, Debug)]
struct Step {
    time_s: f64,
    /// White-jerk PSD of the interval that ends here, m²/s⁵.
    psd: f64,
    filtered: Vec9,
    filtered_cov: Mat9,
    smoothed: Vec9,
    smoothed_cov: Mat9,
}

/// A filtered and smoothed trajectory.
#[derive(Clone, Debug)]
pub struct Trajectory {
    model: KinematicModel,
    steps: Vec<Step>,
    /// Indices (into the input) of measurements the gate rejected.
    pub rejected: Vec<usize>,
    /// Sum of accepted normalised innovation squared (NIS) and its count: a
    /// consistency figure of the fit (≈ 3 per measurement when well tuned).
    pub nis_sum: f64,
    pub accepted: usize,
}

fn inverse_spd(m: &Mat9) -> Mat9 {
    let sym = (m + m.transpose()) * 0.5;
    sym.cholesky().map(|c| c.inverse()).or_else(|| sym.try_inverse()).unwrap_or_else(Mat9::zeros)
}

impl Trajectory {
    /// Filters and smooths measurements (sorted by time here). `None` when
    /// there are none.
    pub fn fit(measurements: &[PositionMeasurement], model: KinematicModel) -> Option<Self> {
        let mut order: Vec<usize> = (0..measurements.len()).collect();
        order.sort_by(|&a, &b| measurements[a].time_s.total_cmp(&measurements[b].time_s));
        let sorted: Vec<&PositionMeasurement> = order.iter().map(|&i| &measurements[i]).collect();
        // The first few measurements are not gated: the velocity is not yet known.
        let warmup = 3;
        // Positions in `sorted` that the gate rejected, and the pass.
        let (rejected, pass) = if model.has_modes() {
            let fit = modes::fit_modes(&sorted, &model, warmup)?;
            let kept: Vec<&PositionMeasurement> = fit.accepted.iter().map(|&n| sorted[n]).collect();
            (fit.rejected, filter_smooth(&kept, &model, &|n| fit.psd[n], None)?)
        } else {
            let mut pass = filter_smooth(&sorted, &model, &|_| model.jerk_psd_m2_per_s5, Some(warmup))?;
            (std::mem::take(&mut pass.rejected), pass)
        };
        let rejected = rejected.iter().map(|&n| order[n]).collect();
        Some(Self { model, steps: pass.steps, rejected, nis_sum: pass.nis_sum, accepted: pass.accepted })
    }

    /// First and last measurement time, s.
    pub fn span_s(&self) -> (f64, f64) {
        (self.steps.first().map_or(0.0, |s| s.time_s), self.steps.last().map_or(0.0, |s| s.time_s))
    }

    /// Number of accepted measurements.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// The smoothed states at the accepted measurements.
    pub fn smoothed(&self) -> impl Iterator<Item = SmoothedState> + '_ {
        self.steps.iter().map(|s| SmoothedState { time_s: s.time_s, state: s.smoothed, covariance: s.smoothed_cov })
    }

    /// Time from `time_s` to the nearest accepted measurement, s.
    pub fn gap_to_nearest_s(&self, time_s: f64) -> f64 {
        let i = self.steps.partition_point(|s| s.time_s < time_s);
        let after = self.steps.get(i).map_or(f64::INFINITY, |s| s.time_s - time_s);
        let before = i.checked_sub(1).and_then(|j| self.steps.get(j)).map_or(f64::INFINITY, |s| time_s - s.time_s);
        after.min(before)
    }

    /// The smoothed state at any time: between measurements by the RTS
    /// equations for an inserted step, beyond the ends by prediction from the
    /// end's smoothed state (backwards before the start).
    pub fn state_at(&self, time_s: f64) -> SmoothedState {
        // Beyond the ends the manoeuvring mode's noise: nothing says how
        // long a steady stretch goes on.
        let q = self.model.jerk_psd_m2_per_s5;
        let i = self.steps.partition_point(|s| s.time_s <= time_s);
        if i == 0 {
            let s = &self.steps[0];
            let f = transition(time_s - s.time_s);
            let p = f * s.smoothed_cov * f.transpose() + process_noise(time_s - s.time_s, q);
            return SmoothedState { time_s, state: f * s.smoothed, covariance: p };
        }
        let prev = &self.steps[i - 1];
        if i == self.steps.len() || (time_s - prev.time_s).abs() < 1e-12 {
            let f = transition(time_s - prev.time_s);
            let p = f * prev.smoothed_cov * f.transpose() + process_noise(time_s - prev.time_s, q);
            return SmoothedState { time_s, state: f * prev.smoothed, covariance: p };
        }
        let next = &self.steps[i];
        let q = next.psd;
        let f1 = transition(time_s - prev.time_s);
        let x_t = f1 * prev.filtered;
        let p_t = f1 * prev.filtered_cov * f1.transpose() + process_noise(time_s - prev.time_s, q);
        let f2 = transition(next.time_s - time_s);
        let x_n = f2 * x_t;
        let p_n = f2 * p_t * f2.transpose() + process_noise(next.time_s - time_s, q);
        let c = p_t * f2.transpose() * inverse_spd(&p_n);
        let state = x_t + c * (next.smoothed - x_n);
        let cov = p_t + c * (next.smoothed_cov - p_n) * c.transpose();
        SmoothedState { time_s, state, covariance: (cov + cov.transpose()) * 0.5 }
    }
}

/// The Kalman update of a predicted state `xp`, `pp` by a position
/// measurement with covariance `r`, its innovation and the inverse of the
/// innovation covariance: K = P Hᵀ S⁻¹ with H = [I 0 0], the covariance in
/// Joseph form for numerical symmetry.
fn update(xp: &Vec9, pp: &Mat9, innovation: &Vector3<f64>, s_inv: &Matrix3<f64>, r: &Matrix3<f64>) -> (Vec9, Mat9) {
    let pht: SMatrix<f64, 9, 3> = pp.fixed_view::<9, 3>(0, 0).into_owned();
    let k = pht * s_inv;
    let mut ikh = Mat9::identity();
    let kh = ikh.fixed_view::<9, 3>(0, 0) - k;
    ikh.fixed_view_mut::<9, 3>(0, 0).copy_from(&kh);
    (xp + k * innovation, ikh * pp * ikh.transpose() + k * r * k.transpose())
}

/// One filter-and-smoother pass.
struct Pass {
    steps: Vec<Step>,
    /// Positions (in the pass's input) the gate rejected.
    rejected: Vec<usize>,
    nis_sum: f64,
    accepted: usize,
}

/// Kalman filter and RTS smoother over time-sorted measurements, the
/// interval ending at input position `n` with the white-jerk PSD `psd(n)`;
/// gated (χ² of the model) from position `gate_from` on when given.
fn filter_smooth(
    sorted: &[&PositionMeasurement],
    model: &KinematicModel,
    psd: &dyn Fn(usize) -> f64,
    gate_from: Option<usize>,
) -> Option<Pass> {
    let first = *sorted.first()?;
    let (x, p) = initial_state(first, model);
    let mut steps: Vec<Step> = Vec::with_capacity(sorted.len());
    let mut rejected = Vec::new();
    let (mut nis_sum, mut accepted) = (0.0, 1usize);
    steps.push(Step {
        time_s: first.time_s,
        psd: model.jerk_psd_m2_per_s5,
        filtered: x,
        filtered_cov: p,
        smoothed: x,
        smoothed_cov: p,
    });
    for (n, m) in sorted.iter().enumerate().skip(1) {
        let last = steps.last().expect("non-empty");
        let dt = m.time_s - last.time_s;
        let q = psd(n);
        let f = transition(dt);
        let xp = f * last.filtered;
        let pp = f * last.filtered_cov * f.transpose() + process_noise(dt, q);
        let innovation = m.position_in_rig - xp.fixed_rows::<3>(0);
        let s: Matrix3<f64> = pp.fixed_view::<3, 3>(0, 0) + m.covariance_m2;
        let Some(s_inv) = s.try_inverse() else {
            rejected.push(n);
            continue;
        };
        let nis = (innovation.transpose() * s_inv * innovation)[(0, 0)];
        if gate_from.is_some_and(|w| n >= w) && nis > model.gate_chi2 {
            rejected.push(n);
            continue;
        }
        let (xf, pf) = update(&xp, &pp, &innovation, &s_inv, &m.covariance_m2);
        nis_sum += nis;
        accepted += 1;
        steps.push(Step { time_s: m.time_s, psd: q, filtered: xf, filtered_cov: pf, smoothed: xf, smoothed_cov: pf });
    }
    // RTS backward pass.
    for k in (0..steps.len().saturating_sub(1)).rev() {
        let dt = steps[k + 1].time_s - steps[k].time_s;
        let f = transition(dt);
        let xp = f * steps[k].filtered;
        let pp = f * steps[k].filtered_cov * f.transpose() + process_noise(dt, steps[k + 1].psd);
        let c = steps[k].filtered_cov * f.transpose() * inverse_spd(&pp);
        let xs = steps[k].filtered + c * (steps[k + 1].smoothed - xp);
        let ps = steps[k].filtered_cov + c * (steps[k + 1].smoothed_cov - pp) * c.transpose();
        steps[k].smoothed = xs;
        steps[k].smoothed_cov = (ps + ps.transpose()) * 0.5;
    }
    Some(Pass { steps, rejected, nis_sum, accepted })
}

/// Position covariance of a range measurement: σ along the ray from the
/// sensor at `sensor_in_rig`, σ_across·range across it (an angular σ in
/// radians times the range), plus an isotropic floor (the target's size).
pub fn ray_covariance(
    position_in_rig: &Vector3<f64>,
    sensor_in_rig: &Vector3<f64>,
    along_sigma_m: f64,
    across_sigma_rad: f64,
    floor_sigma_m: f64,
) -> Matrix3<f64> {
    let ray = position_in_rig - sensor_in_rig;
    let range = ray.norm().max(1e-3);
    let r = ray / range;
    let rrt = r * r.transpose();
    let across = (across_sigma_rad * range).powi(2);
    rrt * along_sigma_m.powi(2) + (Matrix3::identity() - rrt) * across + Matrix3::identity() * floor_sigma_m.powi(2)
}

#[cfg(test)]
impl KinematicModel {
    /// One mode, white-jerk PSD 5 m²/s⁵, the χ² gate 16: the model the
    /// clock and handover tests fit their tracks with.
    pub(crate) fn single_mode_for_tests() -> Self {
        Self {
            jerk_psd_m2_per_s5: 5.0,
            steady_jerk_psd_m2_per_s5: 0.0,
            mode_switch_s: 2.0,
            initial_velocity_sigma_mps: 10.0,
            initial_acceleration_sigma_mps2: 5.0,
            gate_chi2: 16.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn model() -> KinematicModel {
        KinematicModel {
            jerk_psd_m2_per_s5: 4.0,
            steady_jerk_psd_m2_per_s5: 0.0,
            mode_switch_s: 2.0,
            initial_velocity_sigma_mps: 15.0,
            initial_acceleration_sigma_mps2: 8.0,
            gate_chi2: 16.27,
        }
    }

    fn gauss(rng: &mut ChaCha8Rng) -> f64 {
        // Box–Muller.
        let (u1, u2): (f64, f64) = (rng.r#gen::<f64>().max(1e-12), rng.r#gen());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A curved flight p(t) = [10 cos ωt, 10 sin ωt, 2 + 0.3 t²/2] sampled at
    /// irregular times with 10 cm noise and a few gross outliers.
    #[test]
    fn smoother_recovers_position_velocity_acceleration() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let w = 0.5;
        let truth = |t: f64| {
            (
                Vector3::new(10.0 * (w * t).cos(), 10.0 * (w * t).sin(), 2.0 + 0.15 * t * t),
                Vector3::new(-10.0 * w * (w * t).sin(), 10.0 * w * (w * t).cos(), 0.3 * t),
                Vector3::new(-10.0 * w * w * (w * t).cos(), -10.0 * w * w * (w * t).sin(), 0.3),
            )
        };
        let sigma = 0.1;
        let mut meas = Vec::new();
        let mut t = 0.0;
        while t < 8.0 {
            t += 0.02 + 0.06 * rng.r#gen::<f64>();
            let (p, _, _) = truth(t);
            let noise = Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)) * sigma;
            meas.push(PositionMeasurement {
                time_s: t,
                position_in_rig: p + noise,
                covariance_m2: Matrix3::identity() * sigma * sigma,
            });
        }
        let n_clean = meas.len();
        for k in 0..4 {
            let tt = 2.0 + k as f64;
            meas.push(PositionMeasurement {
                time_s: tt,
                position_in_rig: truth(tt).0 + Vector3::new(3.0, -2.0, 1.0),
                covariance_m2: Matrix3::identity() * sigma * sigma,
            });
        }
        let traj = Trajectory::fit(&meas, model()).unwrap();
        assert_eq!(traj.rejected.len(), 4, "every gross outlier is gated: {:?}", traj.rejected);
        assert!(traj.rejected.iter().all(|&i| i >= n_clean));
        let (mut ep, mut ev, mut ea, mut n) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..70 {
            let tt = 0.5 + 0.1 * f64::from(k);
            let s = traj.state_at(tt);
            let (p, v, a) = truth(tt);
            ep += (s.position() - p).norm();
            ev += (s.velocity() - v).norm();
            ea += (s.acceleration() - a).norm();
            n += 1.0;
        }
        let (ep, ev, ea) = (ep / n, ev / n, ea / n);
        assert!(ep < 0.06, "mean position error {ep} m (noise σ {sigma})");
        assert!(ev < 0.25, "mean velocity error {ev} m/s");
        assert!(ea < 1.0, "mean acceleration error {ea} m/s²");
        // The NIS of a well-tuned filter is near its 3 degrees of freedom.
        let mean_nis = traj.nis_sum / traj.accepted as f64;
        assert!(mean_nis > 1.0 && mean_nis < 6.0, "mean NIS {mean_nis}");
    }

    #[test]
    fn covariance_grows_across_a_gap_and_shrinks_at_measurements() {
        let meas: Vec<_> = (0..40)
            .filter(|k| !(15..25).contains(k))
            .map(|k| {
                let t = f64::from(k) * 0.1;
                PositionMeasurement {
                    time_s: t,
                    position_in_rig: Vector3::new(2.0 * t, 0.0, 5.0),
                    covariance_m2: Matrix3::identity() * 0.01,
                }
            })
            .collect();
        let traj = Trajectory::fit(&meas, model()).unwrap();
        let at_meas = traj.state_at(1.0).position_sigma_m();
        let mid_gap = traj.state_at(1.95).position_sigma_m();
        let beyond = traj.state_at(5.0).position_sigma_m();
        assert!(mid_gap > 2.0 * at_meas, "{mid_gap} vs {at_meas}");
        assert!(beyond > mid_gap, "{beyond} vs {mid_gap}");
        // Constant velocity is interpolated exactly through the gap.
        let s = traj.state_at(1.95);
        assert!((s.position() - Vector3::new(3.9, 0.0, 5.0)).norm() < 0.05, "{:?}", s.position());
        assert!((s.velocity() - Vector3::new(2.0, 0.0, 0.0)).norm() < 0.1);
        assert!((traj.gap_to_nearest_s(1.95) - 0.55).abs() < 1e-9);
    }

    /// A turn at 5 m/s² that slows into a hover, seen at 15 Hz with 0.5 m
    /// of noise (a radar's), fitted with one mode and with two.
    #[test]
    fn a_hover_is_averaged_longer_with_two_modes_and_the_turn_keeps_its_fit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let smootherstep = |x: f64| {
            let x = x.clamp(0.0, 1.0);
            x * x * x * (x * (6.0 * x - 15.0) + 10.0)
        };
        let hover = Vector3::new(20.0, 5.0, 8.0);
        let path = |t: f64| {
            let w = 0.8 * t;
            hover + Vector3::new(8.0 * w.cos(), 8.0 * w.sin(), 0.0) * (1.0 - smootherstep((t - 3.0) / 3.0))
        };
        let sigma = 0.5;
        let meas: Vec<_> = (0..150)
            .map(|k| {
                let t = f64::from(k) / 15.0;
                let noise = Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)) * sigma;
                PositionMeasurement {
                    time_s: t,
                    position_in_rig: path(t) + noise,
                    covariance_m2: Matrix3::identity() * sigma * sigma,
                }
            })
            .collect();
        let one = KinematicModel { jerk_psd_m2_per_s5: 20.0, ..model() };
        let two = KinematicModel { steady_jerk_psd_m2_per_s5: 0.5, mode_switch_s: 2.0, ..one };
        assert!(!one.has_modes() && two.has_modes());
        let (fit1, fit2) = (Trajectory::fit(&meas, one).unwrap(), Trajectory::fit(&meas, two).unwrap());
        assert!(fit1.rejected.len() <= 3 && fit2.rejected.len() <= 3, "{:?} {:?}", fit1.rejected, fit2.rejected);
        let mean_error = |fit: &Trajectory, from: f64, to: f64| {
            let times: Vec<f64> = (0..40).map(|i| from + (to - from) * f64::from(i) / 39.0).collect();
            times.iter().map(|&t| (fit.state_at(t).position() - path(t)).norm()).sum::<f64>() / 40.0
        };
        let (hover1, hover2) = (mean_error(&fit1, 7.0, 9.5), mean_error(&fit2, 7.0, 9.5));
        let (turn1, turn2) = (mean_error(&fit1, 0.5, 2.5), mean_error(&fit2, 0.5, 2.5));
        let (sigma1, sigma2) = (fit1.state_at(8.0).position_sigma_m(), fit2.state_at(8.0).position_sigma_m());
        // The steady mode carries the hover, the manoeuvring one the turn.
        let psd_at = |fit: &Trajectory, t: f64| fit.steps[fit.steps.partition_point(|s| s.time_s <= t)].psd;
        assert!(psd_at(&fit2, 8.0) < 5.0, "hover PSD {}", psd_at(&fit2, 8.0));
        assert!(psd_at(&fit2, 1.5) > 10.0, "turn PSD {}", psd_at(&fit2, 1.5));
        // The σ of a CA smoother goes as the PSD to the 1/6: the hover's
        // PSD a sixth of the manoeuvre's makes it about 13 % smaller.
        assert!(sigma2 < 0.92 * sigma1, "hover σ: two modes {sigma2} m, one {sigma1} m");
        assert!(hover2 < 0.97 * hover1, "hover error: two modes {hover2} m, one {hover1} m");
        assert!(turn2 < 1.1 * turn1, "turn error: two modes {turn2} m, one {turn1} m");
        // Its σ is honest: the mean 3-D error of an isotropic σ is 1.6 σ.
        assert!(hover2 < 2.2 * sigma2, "hover error {hover2} m against σ {sigma2} m");
    }

    #[test]
    fn ray_covariance_is_anisotropic() {
        let c = ray_covariance(&Vector3::new(20.0, 0.0, 0.0), &Vector3::zeros(), 0.05, 0.01, 0.0);
        assert!((c[(0, 0)] - 0.0025).abs() < 1e-12);
        assert!((c[(1, 1)] - 0.04).abs() < 1e-12);
        assert!(c[(0, 1)].abs() < 1e-12);
    }
}
