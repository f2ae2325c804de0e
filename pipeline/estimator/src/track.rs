//! The small filters of the online estimator:
//!
//! * [`PixelTrack`]: an α-β (constant-velocity) tracker of the detection's
//!   pixel — it places the next frame's window, gates detections, and gives
//!   the image velocity used when ORB has no keypoint on the target;
//! * [`PositionFilter`]: a constant-velocity Kalman filter per rig axis
//!   (white-noise acceleration) over f3's 3-D positions: it smooths the
//!   per-frame regression and rejects single-frame outliers by a χ² gate.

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
pub struct FilterConfig {
    /// Acceleration noise spectral density, m²/s³.
    pub accel_psd: f64,
    /// σ of one f3 position, m (per axis, at `reference_range_m`).
    pub measurement_sigma_m: f64,
    /// σ grows linearly with range beyond this, m (monocular depth).
    pub reference_range_m: f64,
    /// χ² gate (1 dof per axis, summed: 3 dof).
    pub gate_chi2: f64,
    /// Consecutive gated-out measurements after which the filter restarts.
    pub max_rejections: u32,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self { accel_psd: 4.0, measurement_sigma_m: 0.8, reference_range_m: 15.0, gate_chi2: 16.3, max_rejections: 3 }
    }
}

/// Per-axis constant-velocity Kalman filter.
#[derive(Clone, Debug, PartialEq)]
pub struct PositionFilter {
    x: [[f64; 2]; 3],
    p: [[[f64; 2]; 2]; 3],
    last_ns: i64,
    rejections: u32,
}

impl PositionFilter {
    /// Starts at a measurement.
    pub fn start(cfg: &FilterConfig, timestamp_ns: i64, z: [f64; 3]) -> Self {
        let r = measurement_var(cfg, &z);
        Self { x: z.map(|v| [v, 0.0]), p: [[[r, 0.0], [0.0, 25.0]]; 3], last_ns: timestamp_ns, rejections: 0 }
    }

    fn predicted(&self, cfg: &FilterConfig, timestamp_ns: i64) -> ([[f64; 2]; 3], [[[f64; 2]; 2]; 3]) {
        let dt = ((timestamp_ns - self.last_ns) as f64 * 1e-9).max(0.0);
        let q = cfg.accel_psd;
        let (q11, q12, q22) = (q * dt.powi(3) / 3.0, q * dt * dt / 2.0, q * dt);
        let mut x = self.x;
        let mut p = self.p;
        for a in 0..3 {
            x[a] = [x[a][0] + dt * x[a][1], x[a][1]];
            let o = self.p[a];
            let p00 = o[0][0] + dt * (o[1][0] + o[0][1]) + dt * dt * o[1][1] + q11;
            let p01 = o[0][1] + dt * o[1][1] + q12;
            p[a] = [[p00, p01], [p01, o[1][1] + q22]];
        }
        (x, p)
    }

    /// Folds in a measurement; returns `false` when it was gated out (the
    /// filter then holds its prediction, or restarts at `z` after
    /// `max_rejections` in a row).
    pub fn update(&mut self, cfg: &FilterConfig, timestamp_ns: i64, z: [f64; 3]) -> bool {
        let (x, p) = self.predicted(cfg, timestamp_ns);
        let r = measurement_var(cfg, &z);
        let chi2: f64 = (0..3).map(|a| (z[a] - x[a][0]).powi(2) / (p[a][0][0] + r)).sum();
        if chi2 > cfg.gate_chi2 {
            self.rejections += 1;
            if self.rejections > cfg.max_rejections {
                *self = Self::start(cfg, timestamp_ns, z);
                return true;
            }
            (self.x, self.p, self.last_ns) = (x, p, timestamp_ns);
            return false;
        }
        for a in 0..3 {
            let s = p[a][0][0] + r;
            let k = [p[a][0][0] / s, p[a][1][0] / s];
            let innov = z[a] - x[a][0];
            self.x[a] = [x[a][0] + k[0] * innov, x[a][1] + k[1] * innov];
            let pa = p[a];
            self.p[a] = [
                [(1.0 - k[0]) * pa[0][0], (1.0 - k[0]) * pa[0][1]],
                [pa[1][0] - k[1] * pa[0][0], pa[1][1] - k[1] * pa[0][1]],
            ];
        }
        self.last_ns = timestamp_ns;
        self.rejections = 0;
        true
    }

    /// Current position, m.
    pub fn position(&self) -> [f64; 3] {
        self.x.map(|a| a[0])
    }

    /// Current velocity, m/s.
    pub fn velocity(&self) -> [f64; 3] {
        self.x.map(|a| a[1])
    }

    /// Largest per-axis position σ, m.
    pub fn position_sigma_m(&self) -> f64 {
        self.p.iter().map(|p| p[0][0]).fold(0.0, f64::max).sqrt()
    }
}

fn measurement_var(cfg: &FilterConfig, z: &[f64; 3]) -> f64 {
    let range = (z[0] * z[0] + z[1] * z[1] + z[2] * z[2]).sqrt();
    let s = cfg.measurement_sigma_m * (range / cfg.reference_range_m).max(1.0);
    s * s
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
        let cfg = FilterConfig::default();
        let truth = |k: i64| [2.0 + 0.1 * k as f64, 1.0, 10.0];
        let noise = |k: i64| ((k * 7919) % 13) as f64 / 13.0 - 0.5;
        let mut f = PositionFilter::start(&cfg, 0, truth(0));
        let (mut raw, mut filt) = (0.0, 0.0);
        for k in 1..=90i64 {
            let z = [truth(k)[0] + noise(k), truth(k)[1] - noise(k + 3), truth(k)[2] + noise(k + 5)];
            assert!(f.update(&cfg, k * 33_333_333, z));
            if k > 30 {
                raw += (z[0] - truth(k)[0]).powi(2);
                filt += (f.position()[0] - truth(k)[0]).powi(2);
            }
        }
        assert!(filt < 0.5 * raw, "filtered {filt} vs raw {raw}");
        assert!((f.velocity()[0] - 3.0).abs() < 0.5, "{:?}", f.velocity());
        assert!(!f.update(&cfg, 91 * 33_333_333, [40.0, 1.0, 10.0]));
    }
}
