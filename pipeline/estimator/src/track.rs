//! The small filters of the online estimator:
//!
//! * [`PixelTrack`]: an α-β (constant-velocity) tracker of the detection's
//!   pixel — it places the next frame's window, gates detections, and gives
//!   the image velocity used when ORB has no keypoint on the target;
//! * [`PositionFilter`]: a constant-velocity Kalman filter (white-noise
//!   acceleration) over f3's 3-D positions, whose measurement covariance is
//!   long along the viewing ray and thin across it: it smooths the
//!   per-frame range regression over many frames while following the
//!   well-measured direction, and rejects single-frame outliers by a χ² gate.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Parameters of [`PixelTrack`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PixelTrackConfig {
    /// Position gain α.
    pub alpha: f64,
    /// Velocity gain β.
    pub beta: f64,
    /// Gate radius around the prediction right after a detection, px.
    pub gate_px: f64,
    /// Gate growth per missed frame, px.
    pub gate_growth_px: f64,
    /// Misses after which the track is dropped.
    pub max_misses: u32,
}

impl Default for PixelTrackConfig {
    fn default() -> Self {
        Self { alpha: 0.7, beta: 0.3, gate_px: 12.0, gate_growth_px: 6.0, max_misses: 15 }
    }
}

/// An α-β pixel tracker.
#[derive(Clone, Debug, PartialEq)]
pub struct PixelTrack {
    pub position_px: [f64; 2],
    pub velocity_px_per_s: [f64; 2],
    pub last_ns: i64,
    pub start_ns: i64,
    pub hits: u32,
    pub misses: u32,
}

impl PixelTrack {
    /// A track started at a detection.
    pub fn start(timestamp_ns: i64, position_px: [f64; 2]) -> Self {
        Self { position_px, velocity_px_per_s: [0.0; 2], last_ns: timestamp_ns, start_ns: timestamp_ns, hits: 1, misses: 0 }
    }

    /// Predicted pixel at `timestamp_ns`.
    pub fn predict(&self, timestamp_ns: i64) -> [f64; 2] {
        let dt = (timestamp_ns - self.last_ns) as f64 * 1e-9;
        [0, 1].map(|i| self.position_px[i] + self.velocity_px_per_s[i] * dt)
    }

    /// Gate radius now.
    pub fn gate_px(&self, cfg: &PixelTrackConfig) -> f64 {
        cfg.gate_px + cfg.gate_growth_px * f64::from(self.misses)
    }

    /// Seconds since the track started.
    pub fn age_s(&self, timestamp_ns: i64) -> f64 {
        (timestamp_ns - self.start_ns) as f64 * 1e-9
    }

    /// Folds in a detection at `timestamp_ns`.
    pub fn update(&mut self, cfg: &PixelTrackConfig, timestamp_ns: i64, z: [f64; 2]) {
        let dt = (timestamp_ns - self.last_ns) as f64 * 1e-9;
        if dt <= 0.0 {
            return;
        }
        let pred = self.predict(timestamp_ns);
        for i in 0..2 {
            let r = z[i] - pred[i];
            self.position_px[i] = pred[i] + cfg.alpha * r;
            self.velocity_px_per_s[i] += cfg.beta * r / dt;
        }
        self.last_ns = timestamp_ns;
        self.hits += 1;
        self.misses = 0;
    }

    /// Records a frame without a detection; `false` once the track is lost.
    pub fn miss(&mut self, cfg: &PixelTrackConfig) -> bool {
        self.misses += 1;
        self.misses <= cfg.max_misses
    }

    /// The fallback image-motion state `(u, v, u̇, v̇, 0, 0)` at `timestamp_ns`.
    pub fn motion_state(&self, timestamp_ns: i64) -> [f32; 6] {
        let p = self.predict(timestamp_ns);
        let v = self.velocity_px_per_s;
        [p[0] as f32, p[1] as f32, v[0] as f32, v[1] as f32, 0.0, 0.0]
    }
}

/// Parameters of [`PositionFilter`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FilterConfig {
    /// Acceleration noise spectral density, m²/s³ (per axis).
    pub accel_psd: f64,
    /// σ of one f3 position along the viewing ray, as a fraction of the
    /// range (monocular range from apparent size: ~10 % measured).
    pub range_sigma_fraction: f64,
    /// σ of one f3 position across the viewing ray, rad × range (the
    /// detected pixel's noise).
    pub lateral_sigma_rad: f64,
    /// Least σ in any direction, m.
    pub min_sigma_m: f64,
    /// χ² gate (3 dof).
    pub gate_chi2: f64,
    /// Consecutive gated-out measurements after which the filter restarts.
    pub max_rejections: u32,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            accel_psd: 4.0,
            range_sigma_fraction: 0.10,
            lateral_sigma_rad: 0.004,
            min_sigma_m: 0.2,
            gate_chi2: 16.3,
            max_rejections: 3,
        }
    }
}

/// Constant-velocity Kalman filter over 3-D position (white-noise
/// acceleration), with a measurement covariance shaped by the camera: long
/// along the viewing ray (range is what one camera measures worst), thin
/// across it.
#[derive(Clone, Debug, PartialEq)]
pub struct PositionFilter {
    /// (position, velocity), m, m/s.
    x: Vector6<f64>,
    p: Matrix6<f64>,
    last_ns: i64,
    rejections: u32,
}

impl PositionFilter {
    /// Starts at a measurement `z` seen from the camera centre `origin`.
    pub fn start(cfg: &FilterConfig, timestamp_ns: i64, z: [f64; 3], origin: [f64; 3]) -> Self {
        let r = measurement_cov(cfg, &z, &origin);
        let mut p = Matrix6::zeros();
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        p.fixed_view_mut::<3, 3>(3, 3).copy_from(&(Matrix3::identity() * 25.0));
        let mut x = Vector6::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&Vector3::from(z));
        Self { x, p, last_ns: timestamp_ns, rejections: 0 }
    }

    fn predicted(&self, cfg: &FilterConfig, timestamp_ns: i64) -> (Vector6<f64>, Matrix6<f64>) {
        let dt = ((timestamp_ns - self.last_ns) as f64 * 1e-9).max(0.0);
        let q = cfg.accel_psd;
        let mut f = Matrix6::identity();
        f.fixed_view_mut::<3, 3>(0, 3).copy_from(&(Matrix3::identity() * dt));
        let i3 = Matrix3::<f64>::identity();
        let mut qm = Matrix6::zeros();
        qm.fixed_view_mut::<3, 3>(0, 0).copy_from(&(i3 * (q * dt.powi(3) / 3.0)));
        qm.fixed_view_mut::<3, 3>(0, 3).copy_from(&(i3 * (q * dt * dt / 2.0)));
        qm.fixed_view_mut::<3, 3>(3, 0).copy_from(&(i3 * (q * dt * dt / 2.0)));
        qm.fixed_view_mut::<3, 3>(3, 3).copy_from(&(i3 * (q * dt)));
        (f * self.x, f * self.p * f.transpose() + qm)
    }

    /// Folds in a measurement `z` seen from `origin`; returns `false` when
    /// it was gated out (the filter then holds its prediction, or restarts
    /// at `z` after `max_rejections` in a row).
    pub fn update(&mut self, cfg: &FilterConfig, timestamp_ns: i64, z: [f64; 3], origin: [f64; 3]) -> bool {
        let (x, p) = self.predicted(cfg, timestamp_ns);
        let s = p.fixed_view::<3, 3>(0, 0) + measurement_cov(cfg, &z, &origin);
        let Some(s_inv) = s.try_inverse() else {
            *self = Self::start(cfg, timestamp_ns, z, origin);
            return true;
        };
        let innov = Vector3::from(z) - x.fixed_rows::<3>(0);
        let chi2 = (innov.transpose() * s_inv * innov)[(0, 0)];
        if chi2 > cfg.gate_chi2 {
            self.rejections += 1;
            if self.rejections > cfg.max_rejections {
                *self = Self::start(cfg, timestamp_ns, z, origin);
                return true;
            }
            (self.x, self.p, self.last_ns) = (x, p, timestamp_ns);
            return false;
        }
        // K = P Hᵀ S⁻¹ with H = [I 0].
        let k = p.fixed_view::<6, 3>(0, 0) * s_inv;
        self.x = x + k * innov;
        let mut kh = Matrix6::zeros();
        kh.fixed_view_mut::<6, 3>(0, 0).copy_from(&k);
        self.p = (Matrix6::identity() - kh) * p;
        self.p = 0.5 * (self.p + self.p.transpose());
        self.last_ns = timestamp_ns;
        self.rejections = 0;
        true
    }

    /// Current position, m.
    pub fn position(&self) -> [f64; 3] {
        [self.x[0], self.x[1], self.x[2]]
    }

    /// Current velocity, m/s.
    pub fn velocity(&self) -> [f64; 3] {
        [self.x[3], self.x[4], self.x[5]]
    }

    /// RMS per-axis position σ, m (√(trace / 3) of the position covariance).
    pub fn position_sigma_m(&self) -> f64 {
        (self.p.fixed_view::<3, 3>(0, 0).trace() / 3.0).max(0.0).sqrt()
    }
}

/// σ²_across·I + (σ²_range − σ²_across)·d dᵀ for the ray d from `origin` to `z`.
fn measurement_cov(cfg: &FilterConfig, z: &[f64; 3], origin: &[f64; 3]) -> Matrix3<f64> {
    let rel = Vector3::from(*z) - Vector3::from(*origin);
    let range = rel.norm();
    let along = (cfg.range_sigma_fraction * range).max(cfg.min_sigma_m);
    let across = (cfg.lateral_sigma_rad * range).max(cfg.min_sigma_m);
    let d = if range > 1e-9 { rel / range } else { Vector3::z() };
    Matrix3::identity() * across.powi(2) + d * d.transpose() * (along.powi(2) - across.powi(2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_track_learns_a_constant_velocity() {
        let cfg = PixelTrackConfig::default();
        let mut t = PixelTrack::start(0, [100.0, 100.0]);
        for k in 1..=30i64 {
            t.update(&cfg, k * 33_000_000, [100.0 + 3.3 * k as f64, 100.0]);
        }
        assert!((t.velocity_px_per_s[0] - 100.0).abs() < 2.0, "{:?}", t.velocity_px_per_s);
        let p = t.predict(31 * 33_000_000);
        assert!((p[0] - (100.0 + 3.3 * 31.0)).abs() < 0.5);
        assert!((0..cfg.max_misses).all(|_| t.miss(&cfg)));
        assert!(!t.miss(&cfg));
    }

    #[test]
    fn position_filter_smooths_noise_and_gates_outliers() {
        // Noise of ±0.5 m on every axis at 10 m: 3 % of range across the ray.
        let cfg = FilterConfig { lateral_sigma_rad: 0.03, ..FilterConfig::default() };
        let truth = |k: i64| [2.0 + 0.1 * k as f64, 1.0, 10.0];
        let noise = |k: i64| ((k * 7919) % 13) as f64 / 13.0 - 0.5;
        let mut f = PositionFilter::start(&cfg, 0, truth(0), [0.0; 3]);
        let (mut raw, mut filt) = (0.0, 0.0);
        for k in 1..=90i64 {
            let z = [truth(k)[0] + noise(k), truth(k)[1] - noise(k + 3), truth(k)[2] + noise(k + 5)];
            assert!(f.update(&cfg, k * 33_333_333, z, [0.0; 3]));
            if k > 30 {
                raw += (z[0] - truth(k)[0]).powi(2);
                filt += (f.position()[0] - truth(k)[0]).powi(2);
            }
        }
        assert!(filt < 0.5 * raw, "filtered {filt} vs raw {raw}");
        assert!((f.velocity()[0] - 3.0).abs() < 0.5, "{:?}", f.velocity());
        assert!(!f.update(&cfg, 91 * 33_333_333, [40.0, 1.0, 10.0], [0.0; 3]));
    }

    #[test]
    fn range_noise_is_averaged_while_the_ray_direction_is_followed() {
        // 30 m out along +x, crossing at 3 m/s along y; ±3 m of range noise
        // (along the ray), ±0.1 m across it.
        let cfg = FilterConfig::default();
        let truth = |k: i64| Vector3::new(30.0, -3.0 + 0.1 * k as f64, 2.0);
        let noise = |k: i64| ((k * 7919) % 13) as f64 / 12.0 - 0.5;
        let measure = |k: i64| {
            let p = truth(k);
            let d = p.normalize();
            let across = d.cross(&Vector3::z()).normalize();
            p + d * (6.0 * noise(k)) + across * (0.2 * noise(k + 5))
        };
        let z0: [f64; 3] = measure(0).into();
        let mut f = PositionFilter::start(&cfg, 0, z0, [0.0; 3]);
        let (mut raw_range, mut filt_range, mut filt_across) = (0.0, 0.0, 0.0f64);
        for k in 1..=90i64 {
            f.update(&cfg, k * 33_333_333, measure(k).into(), [0.0; 3]);
            if k > 30 {
                let (t, e) = (truth(k), Vector3::from(f.position()) - truth(k));
                let d = t.normalize();
                raw_range += (measure(k) - t).dot(&d).powi(2);
                filt_range += e.dot(&d).powi(2);
                filt_across = filt_across.max((e - d * e.dot(&d)).norm());
            }
        }
        assert!(filt_range < 0.3 * raw_range, "range error² {filt_range} vs raw {raw_range}");
        assert!(filt_across < 0.3, "across-ray error {filt_across} m");
        assert!((f.velocity()[1] - 3.0).abs() < 0.6, "{:?}", f.velocity());
    }
}
