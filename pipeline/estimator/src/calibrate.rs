//! σ calibration, label-free: after training, the online estimator runs the
//! trained model over the training logs' camera frames exactly as it would
//! serve them; each forecast made on a frame is compared with the
//! pseudo-label position at `t + horizon` (where a label exists). Per
//! horizon, first the weight `w` of the motion head's displacement against
//! the filter's constant-velocity one is fitted by least squares
//! ([`fit_head_weight`]; the online estimator forecasts
//! `w · d_head + (1 − w) · v · h`); then the factor `s` on the motion head's
//! σ is chosen so that 68.3 % of the weighed forecasts' errors fall within
//! the reported radius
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

use crate::online::{Estimate, RADIUS_68_PER_SIGMA, blended_displacement};
use crate::train::label_near;

/// The fraction a calibrated σ radius should hold.
pub const TARGET_COVERAGE: f64 = 0.6827;

/// One forecast against the label that followed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SigmaPair {
    /// Error of the forecast as it was made, m.
    pub error_m: f64,
    /// The head's per-axis σ the forecast was made with, m.
    pub head_sigma_m: f64,
    /// The filter's per-axis position σ, m.
    pub filter_sigma_m: f64,
    /// The label's displacement from the estimated position, m.
    pub target_m: [f64; 3],
    /// The motion head's and the constant-velocity displacement, m.
    pub head_m: [f64; 3],
    pub cv_m: [f64; 3],
    /// The forecast's longest displacement, m.
    pub cap_m: f64,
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
    /// The weight of the motion head against constant velocity (1 where
    /// there were too few pairs); `scale` is fitted to the weighed forecasts.
    #[serde(default)]
    pub head_weight: Vec<f32>,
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
        let Some(p) = estimate.position_m else { continue };
        if e.is_finite() && head.is_finite() && head > 0.0 {
            out[k].push(SigmaPair {
                error_m: e,
                head_sigma_m: head,
                filter_sigma_m: filter,
                target_m: [0, 1, 2].map(|a| l.position_in_rig_m[a] - p[a]),
                head_m: f.head_displacement_m,
                cv_m: f.cv_displacement_m,
                cap_m: f.cap_m,
            });
        }
    }
}

fn coverage(pairs: &[SigmaPair], scale: f64) -> f64 {
    if pairs.is_empty() {
        return f64::NAN;
    }
    pairs.iter().filter(|p| p.error_m <= p.radius(scale)).count() as f64 / pairs.len() as f64
}

/// The weight `w` in [0, 1] that minimises the summed squared error of
/// `w · head + (1 − w) · cv` against the targets (closed form, before the
/// cap); 1 (the head alone) when the two never differ.
pub fn fit_head_weight(pairs: &[SigmaPair]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for p in pairs {
        for a in 0..3 {
            let d = p.head_m[a] - p.cv_m[a];
            num += d * (p.target_m[a] - p.cv_m[a]);
            den += d * d;
        }
    }
    if den > 0.0 && num.is_finite() { (num / den).clamp(0.0, 1.0) } else { 1.0 }
}

/// Per horizon: the head weight ([`fit_head_weight`]), then the σ factor
/// that makes [`TARGET_COVERAGE`] of the weighed forecasts' errors fall
/// inside the radius (bisection on a log scale over 1/100 … 1000); weight
/// and factor 1 with fewer than `min_pairs`.
pub fn fit(horizons_s: &[f32], pairs: &[Vec<SigmaPair>], min_pairs: usize) -> SigmaCalibration {
    let mut c = SigmaCalibration { horizons_s: horizons_s.to_vec(), ..Default::default() };
    for p in pairs {
        c.pairs.push(p.len());
        c.coverage_before.push(coverage(p, 1.0));
        let w = if p.len() < min_pairs { 1.0 } else { fit_head_weight(p) };
        c.head_weight.push(w as f32);
        let p: Vec<SigmaPair> = p
            .iter()
            .map(|q| {
                let d = blended_displacement(q.head_m, q.cv_m, w, q.cap_m);
                let error_m = (0..3).map(|a| (d[a] - q.target_m[a]).powi(2)).sum::<f64>().sqrt();
                SigmaPair { error_m, ..*q }
            })
            .collect();
        let p = &p;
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
        // Head and constant velocity agree (weight 1), each 0.1·i m off the target.
        let pairs: Vec<SigmaPair> = (1..=100)
            .map(|i| {
                let d = [0.1 * i as f64, 0.0, 0.0];
                SigmaPair { error_m: d[0], head_sigma_m: 1.0, head_m: d, cv_m: d, cap_m: 100.0, ..Default::default() }
            })
            .collect();
        let c = fit(&[1.0, 2.0], &[pairs.clone(), pairs[..3].to_vec()], 10);
        assert!((c.coverage_after[0] - 0.69).abs() < 0.011, "{c:?}");
        assert!(c.coverage_before[0] < 0.2);
        assert!((f64::from(c.scale[0]) - 6.9 / RADIUS_68_PER_SIGMA).abs() < 0.06, "{c:?}");
        assert_eq!(c.scale[1], 1.0, "too few pairs leave σ alone");
        assert_eq!(c.head_weight, [1.0, 1.0]);
    }

    #[test]
    fn the_head_weight_is_the_least_squares_mix_of_head_and_constant_velocity() {
        // Targets on a circle; the head is off by +e, constant velocity by −e
        // on alternate axes (equal, independent errors): w = 1/2.
        let pair = |i: usize, head_err: f64, cv_err: f64| {
            let t = [(i as f64).cos() * 10.0, (i as f64).sin() * 10.0, 1.0];
            let (hx, cx) = if i % 2 == 0 { (head_err, 0.0) } else { (0.0, cv_err) };
            SigmaPair { target_m: t, head_m: [t[0] + hx, t[1], t[2]], cv_m: [t[0] + cx, t[1], t[2]], cap_m: 100.0, ..Default::default() }
        };
        let equal: Vec<SigmaPair> = (0..40).map(|i| pair(i, 2.0, -2.0)).collect();
        assert!((fit_head_weight(&equal) - 0.5).abs() < 1e-9);
        let head_right: Vec<SigmaPair> = (0..40).map(|i| pair(i, 0.0, 3.0)).collect();
        assert!((fit_head_weight(&head_right) - 1.0).abs() < 1e-9);
        let cv_right: Vec<SigmaPair> = (0..40).map(|i| pair(i, 3.0, 0.0)).collect();
        assert!(fit_head_weight(&cv_right).abs() < 1e-9);
        // The σ factor is fitted to the weighed forecasts: with w = 1/2 the
        // errors are 1 m, not the head's 2 m.
        let with_sigma: Vec<SigmaPair> = equal.iter().map(|p| SigmaPair { head_sigma_m: 1.0, error_m: 2.0, ..*p }).collect();
        let c = fit(&[1.0], &[with_sigma], 10);
        assert!((c.head_weight[0] - 0.5).abs() < 1e-6);
        assert!((f64::from(c.scale[0]) * RADIUS_68_PER_SIGMA - 1.0).abs() < 0.01, "{c:?}");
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
                ForecastOut {
                    horizon_s: 1.0,
                    position_m: [4.0, 0.0, 0.0],
                    sigma_m: f64::hypot(head, filter) * RADIUS_68_PER_SIGMA,
                    head_sigma_m: head,
                    head_displacement_m: [4.0, 0.0, 0.0],
                    cv_displacement_m: [3.0, 0.0, 0.0],
                    cap_m: 25.0,
                },
                ForecastOut { horizon_s: 3.0, position_m: [0.0; 3], sigma_m: 1.0, head_sigma_m: head, ..Default::default() },
            ],
            source: None,
            windows: 1,
        };
        let mut out = vec![Vec::new(), Vec::new()];
        collect_pairs(&e, &labels, 0.021, &mut out);
        assert_eq!(out[0].len(), 1);
        assert!((out[0][0].error_m - 1.0).abs() < 1e-9 && (out[0][0].filter_sigma_m - filter).abs() < 1e-9);
        assert_eq!((out[0][0].target_m, out[0][0].head_m, out[0][0].cv_m), ([5.0, 0.0, 0.0], [4.0, 0.0, 0.0], [3.0, 0.0, 0.0]));
        assert!(out[1].is_empty(), "no label at 3 s");
    }
}
