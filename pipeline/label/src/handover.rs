//! Clocks from track continuity: the offset between two sensors' clocks
//! found where one hands the drone over to the other.
//!
//! Two sensors that see the drone one after the other, with little or no
//! overlap, leave too few clusters in common for [`crate::clock`] to time
//! one against the other's tracks: its extrapolation misses whatever the
//! drone did meanwhile (measured, seed 13, with its inlier minimum
//! lifted: the Avia timed against the Mid-360's track came out 60 ms off
//! on 10 clusters, the radar against the Mid-360's 51 ms off on 79, its
//! track extrapolated back through the drone's acceleration). Here the
//! clock offset δ (`t_a = t_b + δ`) is the one under
//! which the measurements of both tracks near where they meet fit **one**
//! trajectory of the kinematic model best. The cost of δ is the joint
//! fit's summed normalised innovation squared (NIS), each measurement the
//! gate rejects costing the gate: a δ that breaks the motion's continuity
//! (a jump in position, a kink in velocity) costs more. Its curvature at
//! the minimum gives δ's σ (the cost is −2 log L up to a constant); the
//! joint fit's excess over the two tracks fitted apart says whether they
//! are one target at all.

use crate::kinematics::{KinematicModel, PositionMeasurement, Trajectory};

/// Parameters of [`handover_offset`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandoverParams {
    /// δ is searched over ±this, s.
    pub max_offset_s: f64,
    /// Grid step of the coarse search, s (refined to a tenth of it).
    pub grid_step_s: f64,
    /// Largest gap between the two spans (at δ = 0 ± `max_offset_s`), s.
    pub max_gap_s: f64,
    /// Measurements within this of the meeting (the overlap, or the gap
    /// between the spans) take part, s.
    pub window_s: f64,
    /// Fewest measurements of each track in the window.
    pub min_measurements: usize,
    /// Largest σ of δ accepted, s.
    pub max_sigma_s: f64,
    /// Largest excess of the joint fit's cost over the two fitted apart,
    /// per measurement of the window (χ² units).
    pub max_excess_per_measurement: f64,
    /// Another local minimum of the cost must lie this far above the best
    /// (χ² units), or δ is ambiguous.
    pub min_ambiguity_margin: f64,
}

/// A clock offset from a handover: `t_a = t_b + offset_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Handover {
    pub offset_s: f64,
    pub sigma_s: f64,
    /// Measurements of track `a` and of track `b` in the window.
    pub measurements_a: usize,
    pub measurements_b: usize,
    /// Cost of the joint fit at the offset, and of the two fits apart.
    pub joint_cost: f64,
    pub separate_cost: f64,
    /// RMS distance of track `b`'s measurements to the joint fit, m.
    pub rms_b_m: f64,
}

/// NIS sum of a fit plus the gate for each rejected measurement.
fn cost(measurements: &[PositionMeasurement], model: KinematicModel) -> f64 {
    Trajectory::fit(measurements, model).map_or(f64::INFINITY, |t| t.nis_sum + model.gate_chi2 * t.rejected.len() as f64)
}

fn span(m: &[PositionMeasurement]) -> (f64, f64) {
    m.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), m| (lo.min(m.time_s), hi.max(m.time_s)))
}

/// The offset `t_a = t_b + δ` under which track measurements `a` (on clock
/// a) and `b` (on clock b) are best one trajectory of `model`; `None` when
/// they do not meet, too few measurements lie near the meeting, δ is
/// uncertain or ambiguous, or the two are not one target.
pub fn handover_offset(
    a: &[PositionMeasurement],
    b: &[PositionMeasurement],
    model: KinematicModel,
    params: &HandoverParams,
) -> Option<Handover> {
    let ((a0, a1), (b0, b1)) = (span(a), span(b));
    if !(a0 <= a1 && b0 <= b1) {
        return None;
    }
    // Gap between the spans at the most favourable δ.
    let gap = (b0 - a1).max(a0 - b1) - params.max_offset_s;
    if gap > params.max_gap_s {
        return None;
    }
    // The meeting: the overlap, or the gap between the spans (at δ = 0),
    // grown by the search range and the window.
    let (inner, outer) = (a0.max(b0), a1.min(b1));
    let (lo, hi) = (inner.min(outer), inner.max(outer));
    let margin = params.window_s + params.max_offset_s;
    let near = |m: &&PositionMeasurement| m.time_s >= lo - margin && m.time_s <= hi + margin;
    let a_w: Vec<PositionMeasurement> = a.iter().filter(near).copied().collect();
    let b_w: Vec<PositionMeasurement> = b.iter().filter(near).copied().collect();
    if a_w.len() < params.min_measurements || b_w.len() < params.min_measurements {
        return None;
    }
    let separate_cost = cost(&a_w, model) + cost(&b_w, model);
    // Both tracks' measurements on clock a, b's shifted by δ.
    let joined = |delta: f64| -> Vec<PositionMeasurement> {
        a_w.iter().copied().chain(b_w.iter().map(|m| PositionMeasurement { time_s: m.time_s + delta, ..*m })).collect()
    };
    let joint = |delta: f64| cost(&joined(delta), model);
    // Coarse grid over the whole range, then a fine one about its minimum.
    let steps = (params.max_offset_s / params.grid_step_s).round() as i64;
    let coarse: Vec<(f64, f64)> = (-steps..=steps)
        .map(|i| {
            let d = i as f64 * params.grid_step_s;
            (d, joint(d))
        })
        .collect();
    let (best_i, &(best_d, _)) = coarse.iter().enumerate().min_by(|x, y| x.1.1.total_cmp(&y.1.1))?;
    let fine_step = params.grid_step_s / 10.0;
    let fine: Vec<(f64, f64)> = (-10..=10)
        .map(|i| {
            let d = best_d + f64::from(i) * fine_step;
            (d, joint(d))
        })
        .collect();
    let (k, &(offset_s, joint_cost)) = fine.iter().enumerate().min_by(|x, y| x.1.1.total_cmp(&y.1.1))?;
    if !joint_cost.is_finite() || k == 0 || k == fine.len() - 1 {
        return None; // the fine minimum at its grid's edge: the coarse one was not the basin
    }
    // Curvature by a parabola through the fine grid within ±3 steps.
    let pts: Vec<(f64, f64)> =
        fine[k.saturating_sub(3)..(k + 4).min(fine.len())].iter().map(|&(d, c)| (d - offset_s, c - joint_cost)).collect();
    let sigma_s = parabola_sigma(&pts)?;
    // Ambiguity: the best coarse cost outside ±(3σ + two steps) of the minimum.
    let away = 3.0 * sigma_s + 2.0 * params.grid_step_s;
    let rival = coarse
        .iter()
        .enumerate()
        .filter(|(i, (d, _))| (d - offset_s).abs() > away && i.abs_diff(best_i) > 1)
        .filter(|(i, (_, c))| {
            // A local minimum of the coarse grid.
            let left = i.checked_sub(1).map_or(f64::INFINITY, |j| coarse[j].1);
            let right = coarse.get(i + 1).map_or(f64::INFINITY, |r| r.1);
            *c <= left && *c <= right
        })
        .map(|(_, (_, c))| *c)
        .fold(f64::INFINITY, f64::min);
    let n = (a_w.len() + b_w.len()) as f64;
    let accepted = sigma_s <= params.max_sigma_s
        && rival - joint_cost >= params.min_ambiguity_margin
        && joint_cost - separate_cost <= params.max_excess_per_measurement * n;
    if !accepted {
        return None;
    }
    let all = joined(offset_s);
    let fit = Trajectory::fit(&all, model)?;
    let shifted = &all[a_w.len()..];
    let rms_b_m = (shifted.iter().map(|m| (fit.state_at(m.time_s).position() - m.position_in_rig).norm_squared()).sum::<f64>()
        / shifted.len() as f64)
        .sqrt();
    Some(Handover {
        offset_s,
        sigma_s,
        measurements_a: a_w.len(),
        measurements_b: b_w.len(),
        joint_cost,
        separate_cost,
        rms_b_m,
    })
}

/// σ of a −2 log L cost `c(d) ≈ d²/σ²` from points `(d, c)` about its
/// minimum: least squares of `c = k·d² + m·d + e`, σ = 1/√k.
fn parabola_sigma(pts: &[(f64, f64)]) -> Option<f64> {
    if pts.len() < 3 {
        return None;
    }
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for &(d, c) in pts {
        let row = nalgebra::Vector3::new(d * d, d, 1.0);
        ata += row * row.transpose();
        atb += row * c;
    }
    let k = (ata.try_inverse()? * atb).x;
    (k > 0.0).then(|| 1.0 / k.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    /// A drone that accelerates through the handover.
    fn path(t: f64) -> Vector3<f64> {
        Vector3::new(30.0 - 0.4 * t * t, 5.0 + 2.0 * t, 4.0 + 0.5 * (0.8 * t).sin())
    }

    fn model() -> KinematicModel {
        KinematicModel::single_mode_for_tests()
    }

    fn params() -> HandoverParams {
        HandoverParams {
            max_offset_s: 0.3,
            grid_step_s: 0.01,
            max_gap_s: 0.8,
            window_s: 1.5,
            min_measurements: 4,
            max_sigma_s: 0.02,
            max_excess_per_measurement: 2.0,
            min_ambiguity_margin: 9.0,
        }
    }

    /// Measurements of `path` on a sensor clock `t_sensor = t − offset`
    /// at `hz` over true times `[t0, t1]`, with deterministic noise σ.
    fn seen(t0: f64, t1: f64, hz: f64, offset: f64, sigma: f64, seed: u64) -> Vec<PositionMeasurement> {
        let mut state = seed;
        let mut noise = || {
            // Sum of four uniforms, scaled to unit variance.
            (0..4)
                .map(|_| {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                })
                .sum::<f64>()
                * 3f64.sqrt()
        };
        let n = ((t1 - t0) * hz).floor() as usize;
        (0..=n)
            .map(|k| {
                let t = t0 + k as f64 / hz;
                let p = path(t) + Vector3::new(noise(), noise(), noise()) * sigma;
                PositionMeasurement { time_s: t - offset, position_in_rig: p, covariance_m2: Matrix3::identity() * sigma * sigma }
            })
            .collect()
    }

    #[test]
    fn an_offset_is_recovered_from_a_short_overlap_of_an_accelerating_drone() {
        // Sensor a (the clock of t): 0–5 s; sensor b, 137 ms behind: 4.6–9 s.
        let a = seen(0.0, 5.0, 10.0, 0.0, 0.05, 1);
        let b = seen(4.6, 9.0, 5.0, -0.137, 0.05, 2);
        let h = handover_offset(&a, &b, model(), &params()).expect("a handover");
        assert!((h.offset_s + 0.137).abs() < 3.0 * h.sigma_s.max(0.002), "{h:?}");
        assert!(h.sigma_s < 0.02, "{h:?}");
    }

    #[test]
    fn a_handover_across_a_gap_is_timed_by_the_motion_model() {
        // No overlap: a ends at 5 s, b starts at 5.3 s (true time).
        let a = seen(0.0, 5.0, 10.0, 0.0, 0.03, 3);
        let b = seen(5.3, 9.0, 10.0, 0.08, 0.03, 4);
        let h = handover_offset(&a, &b, model(), &params()).expect("a handover");
        assert!((h.offset_s - 0.08).abs() < 3.0 * h.sigma_s.max(0.002), "{h:?}");
    }

    #[test]
    fn two_different_targets_are_not_joined() {
        let a = seen(0.0, 5.0, 10.0, 0.0, 0.05, 5);
        let mut b = seen(4.0, 9.0, 10.0, 0.0, 0.05, 6);
        for m in &mut b {
            m.position_in_rig += Vector3::new(0.0, 0.0, 6.0); // six metres above
        }
        assert!(handover_offset(&a, &b, model(), &params()).is_none());
    }

    #[test]
    fn spans_far_apart_are_not_joined() {
        let a = seen(0.0, 3.0, 10.0, 0.0, 0.05, 7);
        let b = seen(6.0, 9.0, 10.0, 0.0, 0.05, 8);
        assert!(handover_offset(&a, &b, model(), &params()).is_none());
    }
}
