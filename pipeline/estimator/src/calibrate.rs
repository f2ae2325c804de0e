//! σ calibration, label-free: after training, the online estimator runs the
//! trained model over the training logs' camera frames exactly as it would
//! serve them; each forecast made on a frame is compared with the
//! pseudo-label position at `t + horizon` (where a label exists). Per
//! horizon, the factor `s` on the motion head's σ is chosen so that 68.3 % of
//! these errors fall within the reported radius
//! `1.878 · hypot(s · σ_head, σ_filter)` — the online σ's own definition
//! ([`crate::online`]). The motion head's NLL fits σ to its training
//! inputs; online its inputs carry detection and filter errors it never saw,
//! which is what the factor absorbs.
//!
//! The errors are in-sample for the logs (the same flights trained the
//! model), so held-out coverage is expected somewhat below 68 %; the note
//! of each run reports both.

use serde::{Deserialize, Serialize};
use uavcast_label::LabelRow;

use crate::online::{Estimate, RADIUS_68_PER_SIGMA};
use crate::train::label_near;

/// The fraction a calibrated σ radius should hold.
pub const TARGET_COVERAGE: f64 = 0.6827;

/// One forecast against the label that followed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SigmaPair {
    pub error_m: f64,
    /// The head's per-axis σ the forecast was made with, m.
    pub head_sigma_m: f64,
    /// The filter's per-axis position σ, m.
    pub filter_sigma_m: f64,
}

impl SigmaPair {
    fn radius(&self, scale: f64) -> f64 {
        (scale * self.head_sigma_m).hypot(self.filter_sigma_m) * RADIUS_68_PER_SIGMA
    }
}

/// What the calibration found, per horizon.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SigmaCalibration {
    pub horizons_s: Vec<f32>,
    pub pairs: Vec<usize>,
    /// Fraction of errors within the reported σ before and after.
    pub coverage_before: Vec<f64>,
    pub coverage_after: Vec<f64>,
    /// The factors (1 where there were too few pairs).
    pub scale: Vec<f32>,
}

/// Collects the pairs of one estimate: for horizon `k`, the label nearest
/// `t + horizon` within `tolerance_s` (labels sorted by stamp).
pub fn collect_pairs(estimate: &Estimate, labels: &[LabelRow], tolerance_s: f64, out: &mut [Vec<SigmaPair>]) {
    for (k, f) in estimate.forecasts.iter().enumerate().take(out.len()) {
        let t = estimate.timestamp_ns + (f.horizon_s * 1e9).round() as i64;
        let Some(l) = label_near(labels, t, tolerance_s) else { continue };
        let e = (0..3).map(|a| (f.position_m[a] - l.position_in_rig_m[a]).powi(2)).sum::<f64>().sqrt();
        let head = f.head_sigma_m.max(0.0);
        let combined = f.sigma_m / RADIUS_68_PER_SIGMA;
        let filter = (combined * combined - head * head).max(0.0).sqrt();
        if e.is_finite() && head.is_finite() && head > 0.0 {
            out[k].push(SigmaPair { error_m: e, head_sigma_m: head, filter_sigma_m: filter });
        }
    }
}

fn coverage(pairs: &[SigmaPair], scale: f64) -> f64 {
    if pairs.is_empty() {
        return f64::NAN;
    }
    pairs.iter().filter(|p| p.error_m <= p.radius(scale)).count() as f64 / pairs.len() as f64
}

/// The factor per horizon that makes [`TARGET_COVERAGE`] of the pairs fall
/// inside the radius (bisection on a log scale over 1/100 … 1000; 1 with
/// fewer than `min_pairs`).
pub fn fit(horizons_s: &[f32], pairs: &[Vec<SigmaPair>], min_pairs: usize) -> SigmaCalibration {
    let mut c = SigmaCalibration { horizons_s: horizons_s.to_vec(), ..Default::default() };
    for p in pairs {
        c.pairs.push(p.len());
        c.coverage_before.push(coverage(p, 1.0));
        let scale = if p.len() < min_pairs {
            1.0
        } else {
            let (mut lo, mut hi) = (-2.0f64, 3.0f64); // log10 of the factor
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if coverage(p, 10f64.powf(mid)) < TARGET_COVERAGE { lo = mid } else { hi = mid }
            }
            10f64.powf(hi)
        };
        c.coverage_after.push(coverage(p, scale));
        c.scale.push(scale as f32);
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fitted_factor_puts_68_percent_of_errors_inside_the_radius() {
        // Head σ 1 m, no filter σ, errors 0.1 … 10 m uniformly: 68.3 % lie
        // below ~6.86 m, so s·1.878 ≈ 6.86 → s ≈ 3.65.
        let pairs: Vec<SigmaPair> =
            (1..=100).map(|i| SigmaPair { error_m: 0.1 * i as f64, head_sigma_m: 1.0, filter_sigma_m: 0.0 }).collect();
        let c = fit(&[1.0, 2.0], &[pairs.clone(), pairs[..3].to_vec()], 10);
        assert!((c.coverage_after[0] - 0.69).abs() < 0.011, "{c:?}");
        assert!(c.coverage_before[0] < 0.2);
        assert!((f64::from(c.scale[0]) - 6.9 / RADIUS_68_PER_SIGMA).abs() < 0.06, "{c:?}");
        assert_eq!(c.scale[1], 1.0, "too few pairs leave σ alone");
    }

    #[test]
    fn pairs_use_the_label_at_the_horizon_and_split_off_the_filter_sigma() {
        use crate::online::ForecastOut;
        let label = |t: i64, x: f64| crate::test_label(t, [x, 0.0, 0.0], 0.3);
        let labels = [label(1_000_000_000, 5.0), label(2_000_000_000, 9.0)];
        let head = 1.0;
        let filter = 0.5;
        let e = Estimate {
            timestamp_ns: 0,
            detected: true,
            pixel_box: None,
            position_m: Some([0.0; 3]),
            velocity_mps: None,
            forecasts: vec![
                ForecastOut { horizon_s: 1.0, position_m: [4.0, 0.0, 0.0], sigma_m: f64::hypot(head, filter) * RADIUS_68_PER_SIGMA, head_sigma_m: head },
                ForecastOut { horizon_s: 3.0, position_m: [0.0; 3], sigma_m: 1.0, head_sigma_m: head },
            ],
            source: None,
            windows: 1,
        };
        let mut out = vec![Vec::new(), Vec::new()];
        collect_pairs(&e, &labels, 0.021, &mut out);
        assert_eq!(out[0].len(), 1);
        assert!((out[0][0].error_m - 1.0).abs() < 1e-9 && (out[0][0].filter_sigma_m - filter).abs() < 1e-9);
        assert!(out[1].is_empty(), "no label at 3 s");
    }
}
