//! Forecasting baselines computed from the *same* current estimates a method
//! produced, so that only the forecasting differs:
//!
//! * `cv-extrapolation`: velocity from a least-squares line through the
//!   detections of the last `window_s`, forecast `p + v·K`;
//! * `ca-extrapolation`: velocity and acceleration from a least-squares
//!   parabola, forecast `p + v·K + a·K²/2`;
//! * `kalman-cv`: a constant-velocity Kalman filter with continuous
//!   white-noise acceleration (Stone Soup's `ConstantVelocity`, spectral
//!   density `q`), forecast by the filter's prediction, σ from its covariance.

use nalgebra::{Matrix2, Vector2, Vector3};

use crate::{FrameEstimate, HORIZONS_S};

/// Baseline parameters.
#[derive(Clone, Debug)]
pub struct BaselineConfig {
    /// Fit window of the CV extrapolation, seconds.
    pub cv_window_s: f64,
    /// Fit window of the CA extrapolation, seconds.
    pub ca_window_s: f64,
    /// Kalman process-noise spectral density, m²/s³.
    pub kalman_q: f64,
    /// Kalman measurement noise σ, metres.
    pub kalman_measurement_sigma_m: f64,
    /// A track (or fit) restarts after a detection gap this long, seconds.
    pub max_gap_s: f64,
}

impl Default for BaselineConfig {
    fn default() -> Self {
        Self { cv_window_s: 0.5, ca_window_s: 1.0, kalman_q: 0.15, kalman_measurement_sigma_m: 0.5, max_gap_s: 1.0 }
    }
}

fn seconds(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

/// Least-squares polynomial fit of degree 1 or 2 of positions against time
/// relative to `t0`; returns (velocity, acceleration) at `t0`.
fn fit(samples: &[(f64, Vector3<f64>)], degree: usize) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let n = degree + 1;
    if samples.len() < n + 1 {
        return None;
    }
    let span = samples.iter().map(|s| s.0).fold(f64::INFINITY, f64::min).abs();
    if span < 1e-3 {
        return None;
    }
    let mut ata = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut atb = nalgebra::DMatrix::<f64>::zeros(n, 3);
    for (tau, p) in samples {
        let basis: Vec<f64> = (0..n).map(|k| tau.powi(k as i32)).collect();
        for r in 0..n {
            for c in 0..n {
                ata[(r, c)] += basis[r] * basis[c];
            }
            for axis in 0..3 {
                atb[(r, axis)] += basis[r] * p[axis];
            }
        }
    }
    let coeffs = ata.lu().solve(&atb)?;
    let velocity = Vector3::new(coeffs[(1, 0)], coeffs[(1, 1)], coeffs[(1, 2)]);
    let acceleration = if degree == 2 {
        Vector3::new(coeffs[(2, 0)], coeffs[(2, 1)], coeffs[(2, 2)]) * 2.0
    } else {
        Vector3::zeros()
    };
    Some((velocity, acceleration))
}

/// Extrapolation baseline: `degree` 1 is constant velocity, 2 constant
/// acceleration.
pub fn extrapolation(estimates: &[FrameEstimate], degree: usize, config: &BaselineConfig) -> Vec<FrameEstimate> {
    let window_s = if degree == 1 { config.cv_window_s } else { config.ca_window_s };
    let detections: Vec<(i64, Vector3<f64>)> =
        estimates.iter().filter_map(|e| e.position_m.map(|p| (e.timestamp_ns, p))).collect();
    estimates
        .iter()
        .map(|e| {
            let Some(p) = e.position_m else { return FrameEstimate::not_detected(e.timestamp_ns) };
            let end = detections.partition_point(|(t, _)| *t <= e.timestamp_ns);
            let mut window: Vec<(f64, Vector3<f64>)> = Vec::new();
            let mut last_t = e.timestamp_ns;
            for &(t, q) in detections[..end].iter().rev() {
                let age_s = seconds(e.timestamp_ns - t);
                if age_s > window_s || seconds(last_t - t) > config.max_gap_s {
                    break;
                }
                window.push((-age_s, q));
                last_t = t;
            }
            let mut out = FrameEstimate { timestamp_ns: e.timestamp_ns, position_m: Some(p), forecasts: [None; 5] };
            if let Some((v, a)) = fit(&window, degree) {
                for (slot, k) in out.forecasts.iter_mut().zip(HORIZONS_S) {
                    *slot = Some((p + v * k + a * (k * k / 2.0), f64::NAN));
                }
            }
            out
        })
        .collect()
}

/// Per-axis constant-velocity Kalman filter over the detections.
pub fn kalman_cv(estimates: &[FrameEstimate], config: &BaselineConfig) -> Vec<FrameEstimate> {
    let r = config.kalman_measurement_sigma_m.powi(2);
    let q = config.kalman_q;
    let process = |dt: f64| Matrix2::new(dt.powi(3) / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt) * q;
    // State per axis: [p, v] and its covariance.
    let mut state: Option<([Vector2<f64>; 3], Matrix2<f64>, i64)> = None;
    estimates
        .iter()
        .map(|e| {
            let Some(z) = e.position_m else { return FrameEstimate::not_detected(e.timestamp_ns) };
            let (mut x, mut cov) = match state {
                Some((x, cov, t_prev)) if seconds(e.timestamp_ns - t_prev) <= config.max_gap_s => {
                    let dt = seconds(e.timestamp_ns - t_prev).max(0.0);
                    let f = Matrix2::new(1.0, dt, 0.0, 1.0);
                    (x.map(|xa| f * xa), f * cov * f.transpose() + process(dt))
                }
                _ => ([0, 1, 2].map(|a| Vector2::new(z[a], 0.0)), Matrix2::new(r, 0.0, 0.0, 100.0)),
            };
            // Same H = [1 0] and covariance on every axis: one gain.
            let s = cov[(0, 0)] + r;
            let gain = Vector2::new(cov[(0, 0)], cov[(1, 0)]) / s;
            for (axis, xa) in x.iter_mut().enumerate() {
                let innovation = z[axis] - xa[0];
                *xa += gain * innovation;
            }
            cov = (Matrix2::identity() - Matrix2::new(gain[0], 0.0, gain[1], 0.0)) * cov;
            state = Some((x, cov, e.timestamp_ns));
            let position = Vector3::new(x[0][0], x[1][0], x[2][0]);
            let velocity = Vector3::new(x[0][1], x[1][1], x[2][1]);
            let mut out = FrameEstimate { timestamp_ns: e.timestamp_ns, position_m: Some(position), forecasts: [None; 5] };
            for (slot, k) in out.forecasts.iter_mut().zip(HORIZONS_S) {
                let f = Matrix2::new(1.0, k, 0.0, 1.0);
                let predicted = f * cov * f.transpose() + process(k);
                // 3-D σ: the RMS radius of an isotropic per-axis Gaussian.
                *slot = Some((position + velocity * k, (3.0 * predicted[(0, 0)]).sqrt()));
            }
            out
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize, v: Vector3<f64>, a: Vector3<f64>) -> Vec<FrameEstimate> {
        (0..n)
            .map(|i| {
                let t = i as f64 / 30.0;
                FrameEstimate {
                    timestamp_ns: (t * 1e9) as i64,
                    position_m: Some(v * t + a * (t * t / 2.0)),
                    forecasts: [None; 5],
                }
            })
            .collect()
    }

    #[test]
    fn extrapolations_are_exact_on_their_own_motion_model() {
        let v = Vector3::new(3.0, -1.0, 0.5);
        let a = Vector3::new(0.0, 0.4, -0.2);
        let cv = extrapolation(&line(60, v, Vector3::zeros()), 1, &BaselineConfig::default());
        let last = cv.last().unwrap();
        let t = 59.0 / 30.0;
        let (p5, _) = last.forecasts[4].unwrap();
        assert!((p5 - v * (t + 5.0)).norm() < 1e-6, "{p5:?}");
        let ca = extrapolation(&line(60, v, a), 2, &BaselineConfig::default());
        let (p3, _) = ca.last().unwrap().forecasts[2].unwrap();
        let want = v * (t + 3.0) + a * ((t + 3.0) * (t + 3.0) / 2.0);
        assert!((p3 - want).norm() < 1e-6, "{p3:?} vs {want:?}");
        // The first frame has no history: no forecast, but still a position.
        assert!(cv[0].forecasts[0].is_none() && cv[0].position_m.is_some());
    }

    #[test]
    fn kalman_converges_to_constant_velocity_and_grows_sigma_with_horizon() {
        let v = Vector3::new(5.0, 0.0, -2.0);
        let out = kalman_cv(&line(150, v, Vector3::zeros()), &BaselineConfig::default());
        let last = out.last().unwrap();
        let t = 149.0 / 30.0;
        let (p1, s1) = last.forecasts[0].unwrap();
        let (_, s5) = last.forecasts[4].unwrap();
        assert!((p1 - v * (t + 1.0)).norm() < 0.05, "{p1:?}");
        assert!(s5 > s1 && s1 > 0.0);
    }
}
