//! LiDAR firing patterns: where shot `i` points, in the sensor frame (x
//! forward, y left, z up), as a function of the sensor's own clock.
//!
//! * Livox Avia: two Risley prisms turning in opposite directions at
//!   incommensurate rates (311.7 Hz and −247.3 Hz) deflect six lasers into a
//!   rosette: `q(τ) = ½(e^{iω₁τ} + e^{−iω₂τ+iφ})`, azimuth `35.2°·Re q`,
//!   elevation `38.6°·Im q` (70.4° × 77.2° FOV); each laser's rosette is
//!   offset by 1.2°. Petals pass through the centre, so the point density is
//!   highest near the boresight, and because the rates are incommensurate the
//!   petals precess: no two 100 ms scans are alike (non-repetitive).
//!   160 000 shots/s (6 × 26.7 kHz).
//! * Livox Mid-360: four lasers 90° apart on a head turning at 2.5 rev/s
//!   (each laser sweeps 90° of azimuth per 100 ms frame, together 360°),
//!   each swept in elevation over −7°…52° by a triangle wave at 1537.3 Hz,
//!   incommensurate with the shot rate, so successive sweeps interleave.
//!   150 000 shots/s (4 × 37.5 kHz).
//!
//! Shot rates: the datasheets give 240 000 (Avia) and 200 000 (Mid-360)
//! points/s; at those rates a 20 s log of a built-up scene holds ~80 MB of
//! points alone. The rates here keep a 20 s log under ~60 MB and still give
//! tens of drone returns per Avia scan at 10 m and well under one at 80 m
//! (see the lidar tests); the patterns are otherwise unchanged.

use std::f64::consts::{PI, TAU};

use nalgebra::Vector3;

/// A LiDAR's firing pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ScanPattern {
    Avia,
    Mid360,
}

/// One shot: its time after the pattern origin (sensor clock), direction and
/// laser line.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Shot {
    pub time_s: f64,
    pub dir_in_sensor: Vector3<f64>,
    pub line: u8,
}

const AVIA_F1_HZ: f64 = 311.7;
const AVIA_F2_HZ: f64 = 247.3;
const AVIA_HALF_FOV_DEG: [f64; 2] = [35.2, 38.6];
const AVIA_LASER_OFFSET_DEG: f64 = 1.2;
const MID360_HEAD_HZ: f64 = 2.5;
const MID360_SWEEP_HZ: f64 = 1537.3;
const MID360_ELEVATION_DEG: [f64; 2] = [-7.0, 52.0];

impl ScanPattern {
    /// Shots per second.
    pub fn shot_rate_hz(self) -> f64 {
        match self {
            Self::Avia => 160_000.0,
            Self::Mid360 => 150_000.0,
        }
    }

    /// Number of lasers (lines).
    pub fn lines(self) -> u8 {
        match self {
            Self::Avia => 6,
            Self::Mid360 => 4,
        }
    }

    /// Beam divergence (full angles, rad): along the horizontal and the
    /// vertical axis of the sensor.
    pub fn divergence_rad(self) -> [f64; 2] {
        match self {
            Self::Avia => [0.28f64.to_radians(), 0.03f64.to_radians()],
            Self::Mid360 => [0.18f64.to_radians(), 0.18f64.to_radians()],
        }
    }

    /// Shot number `index` counted from the pattern origin.
    pub fn shot(self, index: u64) -> Shot {
        let time_s = index as f64 / self.shot_rate_hz();
        let line = (index % u64::from(self.lines())) as u8;
        let (az, el) = match self {
            Self::Avia => {
                let (a1, a2) = (TAU * AVIA_F1_HZ * time_s, -TAU * AVIA_F2_HZ * time_s + 0.7);
                let (re, im) = (0.5 * (a1.cos() + a2.cos()), 0.5 * (a1.sin() + a2.sin()));
                let off_angle = f64::from(line) * PI / 3.0;
                let off = AVIA_LASER_OFFSET_DEG;
                (
                    (AVIA_HALF_FOV_DEG[0] - off) * re + off * off_angle.cos(),
                    (AVIA_HALF_FOV_DEG[1] - off) * im + off * off_angle.sin(),
                )
            }
            Self::Mid360 => {
                let head = 360.0 * MID360_HEAD_HZ * time_s + 90.0 * f64::from(line);
                let phase = (MID360_SWEEP_HZ * time_s + 0.25 * f64::from(line)).fract();
                let tri = 1.0 - (2.0 * phase - 1.0).abs();
                let [lo, hi] = MID360_ELEVATION_DEG;
                (
                    (head + 180.0).rem_euclid(360.0) - 180.0,
                    lo + (hi - lo) * tri,
                )
            }
        };
        let (az, el) = (az.to_radians(), el.to_radians());
        Shot {
            time_s,
            dir_in_sensor: Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()),
            line,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn angles(d: &Vector3<f64>) -> (f64, f64) {
        (d.y.atan2(d.x).to_degrees(), d.z.asin().to_degrees())
    }

    #[test]
    fn avia_stays_in_its_fov_and_does_not_repeat() {
        let p = ScanPattern::Avia;
        let per_scan = (p.shot_rate_hz() * 0.1) as u64;
        let (mut max_az, mut max_el) = (0.0f64, 0.0f64);
        for i in 0..per_scan {
            let (az, el) = angles(&p.shot(i).dir_in_sensor);
            max_az = max_az.max(az.abs());
            max_el = max_el.max(el.abs());
        }
        assert!(max_az <= 35.2 + 1e-9 && max_az > 34.0, "{max_az}");
        assert!(max_el <= 38.6 + 1e-9 && max_el > 37.0, "{max_el}");
        // the next scan's shots are not the previous scan's
        let moved = (0..per_scan)
            .step_by(97)
            .filter(|&i| {
                (p.shot(i).dir_in_sensor - p.shot(i + per_scan).dir_in_sensor).norm() > 1e-3
            })
            .count();
        assert!(moved as f64 > 0.95 * (per_scan / 97) as f64);
        // denser near the boresight than at 25° off-axis
        let count = |c: f64| {
            (0..per_scan)
                .filter(|&i| {
                    (angles(&p.shot(i).dir_in_sensor).0 - c).abs() < 2.0
                        && angles(&p.shot(i).dir_in_sensor).1.abs() < 2.0
                })
                .count()
        };
        assert!(
            count(0.0) > 3 * count(25.0),
            "{} vs {}",
            count(0.0),
            count(25.0)
        );
    }

    #[test]
    fn mid360_covers_its_elevation_band_all_round_each_frame() {
        let p = ScanPattern::Mid360;
        let per_scan = (p.shot_rate_hz() * 0.1) as u64;
        let mut az_bins = [0usize; 36];
        let (mut lo, mut hi) = (90.0f64, -90.0f64);
        for i in 0..per_scan {
            let (az, el) = angles(&p.shot(i).dir_in_sensor);
            az_bins[(((az + 180.0) / 10.0) as usize).min(35)] += 1;
            lo = lo.min(el);
            hi = hi.max(el);
        }
        assert!(az_bins.iter().all(|&n| n > 300), "{az_bins:?}");
        assert!(
            (lo + 7.0).abs() < 0.2 && (hi - 52.0).abs() < 0.2,
            "{lo} {hi}"
        );
    }
}
