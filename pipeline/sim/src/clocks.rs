//! Sensor clocks. The camera's clock is the reference: ground truth and
//! camera stamps are in it. Every LiDAR and radar stamps with its own clock,
//! `sensor_ns = reference_ns + offset_ns + drift_ppm·1e-6·(reference_ns −
//! start_ns)`, with a seeded offset of 20–200 ms (either sign) and a drift of
//! 5–50 ppm (either sign), and fires on a schedule that is periodic in *its*
//! clock. `log_time` is the recording host's arrival time: event end plus a
//! per-sensor transport latency and a little jitter.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Reference time of the first instant of every log: 2023-11-14 22:13:20 UTC.
pub const LOG_START_NS: i64 = 1_700_000_000_000_000_000;

/// Reference seconds since the log start → reference stamp (ns).
pub(crate) fn reference_ns(t_s: f64) -> i64 {
    LOG_START_NS + (t_s * 1e9).round() as i64
}

/// One sensor's clock relative to the reference (camera) clock.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorClock {
    /// Sensor reading minus reference reading at the log start, ns.
    pub offset_ns: i64,
    /// Rate error in parts per million (positive: the sensor clock runs fast).
    pub drift_ppm: f64,
}

impl SensorClock {
    /// The reference clock itself.
    pub const REFERENCE: SensorClock = SensorClock {
        offset_ns: 0,
        drift_ppm: 0.0,
    };

    /// A seeded clock: |offset| in 20–200 ms, |drift| in 5–50 ppm.
    pub(crate) fn random(rng: &mut ChaCha8Rng) -> Self {
        let sign = |rng: &mut ChaCha8Rng| if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        let offset_ms: f64 = sign(rng) * rng.gen_range(20.0..200.0);
        let drift_ppm = sign(rng) * rng.gen_range(5.0..50.0);
        Self {
            offset_ns: (offset_ms * 1e6).round() as i64,
            drift_ppm,
        }
    }

    /// The sensor's reading at reference time `t_s` (seconds since the log
    /// start), ns.
    pub fn sensor_ns(&self, t_s: f64) -> i64 {
        LOG_START_NS + self.offset_ns + (t_s * 1e9 * (1.0 + self.drift_ppm * 1e-6)).round() as i64
    }

    /// Reference seconds since the log start at which the sensor reads
    /// `sensor_ns` (the inverse of [`Self::sensor_ns`]).
    pub fn reference_s(&self, sensor_ns: i64) -> f64 {
        (sensor_ns - LOG_START_NS - self.offset_ns) as f64 * 1e-9 / (1.0 + self.drift_ppm * 1e-6)
    }

    /// Seconds of reference time per second of sensor time.
    pub fn reference_per_sensor_s(&self) -> f64 {
        1.0 / (1.0 + self.drift_ppm * 1e-6)
    }

    /// Frame start stamps (sensor clock) of a sensor that fires every
    /// `period_ns` of its own clock with the given phase, for frames whose
    /// reference start lies in `[t0_s, t1_s)`.
    pub(crate) fn frame_stamps(
        &self,
        period_ns: i64,
        phase_ns: i64,
        t0_s: f64,
        t1_s: f64,
    ) -> Vec<i64> {
        let first = self.sensor_ns(t0_s) - phase_ns;
        let mut k = first.div_euclid(period_ns);
        let mut out = Vec::new();
        loop {
            let stamp = k * period_ns + phase_ns;
            let t = self.reference_s(stamp);
            if t >= t1_s {
                break;
            }
            if t >= t0_s {
                out.push(stamp);
            }
            k += 1;
        }
        out
    }
}

/// Arrival of messages at the recording host.
#[derive(Clone, Debug)]
pub(crate) struct Recorder {
    jitter: Normal<f64>,
}

impl Recorder {
    pub fn new() -> Self {
        Self {
            jitter: Normal::new(0.0, 0.4e-3).unwrap_or_else(|_| unreachable!("σ is positive")),
        }
    }

    /// `log_time` for data complete at reference time `t_end_s`, delivered
    /// after `latency_s` (± jitter, never less than 0.2 ms).
    pub fn log_time_ns(&self, rng: &mut ChaCha8Rng, t_end_s: f64, latency_s: f64) -> u64 {
        let delay = (latency_s + self.jitter.sample(rng)).max(0.2e-3);
        reference_ns(t_end_s + delay) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Stream, stream_rng};

    #[test]
    fn clock_maps_invert_and_offsets_are_in_range() {
        let mut rng = stream_rng(3, Stream::Clocks);
        for _ in 0..50 {
            let c = SensorClock::random(&mut rng);
            assert!(
                (20_000_000..=200_000_000).contains(&c.offset_ns.abs()),
                "{c:?}"
            );
            assert!((5.0..=50.0).contains(&c.drift_ppm.abs()));
            for t in [0.0, 1.234_567_891, 19.99] {
                assert!((c.reference_s(c.sensor_ns(t)) - t).abs() < 2e-9);
            }
            // 20 s of drift is up to a millisecond
            let drift = (c.sensor_ns(20.0) - c.sensor_ns(0.0)) - 20_000_000_000;
            assert!((drift as f64 - c.drift_ppm * 20e3).abs() < 2.0);
        }
    }

    #[test]
    fn frames_are_periodic_in_the_sensor_clock() {
        let c = SensorClock {
            offset_ns: -150_000_000,
            drift_ppm: 40.0,
        };
        let stamps = c.frame_stamps(100_000_000, 37_000_000, 0.0, 2.0);
        assert_eq!(stamps.len(), 20);
        assert!(stamps.windows(2).all(|w| w[1] - w[0] == 100_000_000));
        assert!(c.reference_s(stamps[0]) >= 0.0 && c.reference_s(stamps[0]) < 0.1);
        assert_eq!(stamps[0].rem_euclid(100_000_000), 37_000_000);
    }
}
