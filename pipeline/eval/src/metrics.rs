//! RMSE / MAE tables and the contract's `metrics.json`.
//!
//! `Dx, Dy, Dz` are the per-axis errors of the current position, `E0s` its
//! Euclidean error, `EKs` the Euclidean error of the K-second forecast against
//! ground truth at the later time. Each entry averages over the frames where
//! it is defined (a detection, and ground truth at the needed time).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::{FrameEstimate, HORIZONS_S, TruthTrack};

/// One error table (`rmse` or `mae`); `null` where no frame qualified.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorTable {
    #[serde(rename = "Dx")]
    pub dx: Option<f64>,
    #[serde(rename = "Dy")]
    pub dy: Option<f64>,
    #[serde(rename = "Dz")]
    pub dz: Option<f64>,
    #[serde(rename = "E0s")]
    pub e0s: Option<f64>,
    #[serde(rename = "E1s")]
    pub e1s: Option<f64>,
    #[serde(rename = "E2s")]
    pub e2s: Option<f64>,
    #[serde(rename = "E3s")]
    pub e3s: Option<f64>,
    #[serde(rename = "E4s")]
    pub e4s: Option<f64>,
    #[serde(rename = "E5s")]
    pub e5s: Option<f64>,
}

impl ErrorTable {
    /// The forecast entry for horizon index `k` (0 = 1 s).
    pub fn horizon(&self, k: usize) -> Option<f64> {
        [self.e1s, self.e2s, self.e3s, self.e4s, self.e5s].get(k).copied().flatten()
    }
}

/// One row of metrics.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodRow {
    pub method: String,
    /// Frames with a detection and ground truth.
    pub frames: usize,
    pub rmse: ErrorTable,
    pub mae: ErrorTable,
    /// Which subset of the logs (e.g. `all`, `day`, `night`, `mavic2`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<String>,
    /// Detected frames / eligible frames.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection_rate: Option<f64>,
    /// Per horizon, the fraction of forecast errors within 1σ (≈ 0.68 when
    /// σ is calibrated for 1-D; see [`crate::metrics`] docs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub within_1_sigma: Option<[Option<f64>; 5]>,
}

/// The whole file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricsFile {
    pub rows: Vec<MethodRow>,
}

#[derive(Default)]
struct Accumulator {
    sq: f64,
    abs: f64,
    n: usize,
}

impl Accumulator {
    fn add(&mut self, e: f64) {
        self.sq += e * e;
        self.abs += e.abs();
        self.n += 1;
    }
    fn rmse(&self) -> Option<f64> {
        (self.n > 0).then(|| (self.sq / self.n as f64).sqrt())
    }
    fn mae(&self) -> Option<f64> {
        (self.n > 0).then(|| self.abs / self.n as f64)
    }
}

/// Scores one method's estimates. `eligible(timestamp_ns, truth_position)`
/// selects the frames that count (e.g. drone visible and within 50 m);
/// detection rate is over eligible frames.
pub fn score(
    method: &str,
    estimates: &[FrameEstimate],
    truth: &TruthTrack,
    eligible: &dyn Fn(i64, &Vector3<f64>) -> bool,
) -> MethodRow {
    let mut axes: [Accumulator; 3] = Default::default();
    let mut e0 = Accumulator::default();
    let mut horizons: [Accumulator; 5] = Default::default();
    let mut within: [(usize, usize); 5] = [(0, 0); 5];
    let (mut eligible_frames, mut frames) = (0, 0);
    for e in estimates {
        let Some(truth_now) = truth.position_at(e.timestamp_ns) else { continue };
        if !eligible(e.timestamp_ns, &truth_now) {
            continue;
        }
        eligible_frames += 1;
        let Some(p) = e.position_m else { continue };
        frames += 1;
        let d = p - truth_now;
        for (acc, v) in axes.iter_mut().zip(d.iter()) {
            acc.add(*v);
        }
        e0.add(d.norm());
        for (k, (forecast, horizon_s)) in e.forecasts.iter().zip(HORIZONS_S).enumerate() {
            let Some((q, sigma)) = forecast else { continue };
            let Some(truth_later) = truth.position_at(e.timestamp_ns + (horizon_s * 1e9) as i64) else { continue };
            let err = (q - truth_later).norm();
            horizons[k].add(err);
            if sigma.is_finite() {
                within[k].1 += 1;
                if err <= *sigma {
                    within[k].0 += 1;
                }
            }
        }
    }
    let table = |f: &dyn Fn(&Accumulator) -> Option<f64>| ErrorTable {
        dx: f(&axes[0]),
        dy: f(&axes[1]),
        dz: f(&axes[2]),
        e0s: f(&e0),
        e1s: f(&horizons[0]),
        e2s: f(&horizons[1]),
        e3s: f(&horizons[2]),
        e4s: f(&horizons[3]),
        e5s: f(&horizons[4]),
    };
    let calibrated = within.map(|(hit, n)| (n > 0).then(|| hit as f64 / n as f64));
    MethodRow {
        method: method.to_string(),
        frames,
        rmse: table(&Accumulator::rmse),
        mae: table(&Accumulator::mae),
        split: None,
        detection_rate: (eligible_frames > 0).then(|| frames as f64 / eligible_frames as f64),
        within_1_sigma: calibrated.iter().any(Option::is_some).then_some(calibrated),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmse_and_mae_follow_their_definitions() {
        let truth = TruthTrack::new(
            (0..=400).map(|i| (i * 50_000_000, Vector3::new(i as f64 * 0.5, 0.0, 10.0))).collect(),
            100_000_000,
        )
        .unwrap();
        // Errors of +1 m and −3 m in x on two frames, forecasts 2 m off at 1 s.
        let frame = |t_ns: i64, dx: f64| {
            let p = truth.position_at(t_ns).unwrap() + Vector3::new(dx, 0.0, 0.0);
            let later = truth.position_at(t_ns + 1_000_000_000).unwrap();
            FrameEstimate {
                timestamp_ns: t_ns,
                position_m: Some(p),
                forecasts: [Some((later + Vector3::new(0.0, 2.0, 0.0), 1.0)), None, None, None, None],
            }
        };
        let estimates = vec![frame(1_000_000_000, 1.0), frame(2_000_000_000, -3.0), FrameEstimate::not_detected(3_000_000_000)];
        let row = score("m", &estimates, &truth, &|_, _| true);
        assert_eq!(row.frames, 2);
        assert!((row.rmse.dx.unwrap() - 5f64.sqrt()).abs() < 1e-9);
        assert!((row.mae.dx.unwrap() - 2.0).abs() < 1e-9);
        assert!((row.rmse.e0s.unwrap() - 5f64.sqrt()).abs() < 1e-9);
        assert!((row.rmse.e1s.unwrap() - 2.0).abs() < 1e-9);
        assert_eq!(row.rmse.e2s, None);
        assert!((row.detection_rate.unwrap() - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(row.within_1_sigma.unwrap()[0], Some(0.0));
        let json = serde_json::to_value(MetricsFile { rows: vec![row] }).unwrap();
        assert!(json["rows"][0]["rmse"]["E0s"].is_number() && json["rows"][0]["rmse"]["E2s"].is_null());
    }
}
