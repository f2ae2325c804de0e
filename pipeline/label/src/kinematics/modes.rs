//! Two motion modes for the kinematics: *steady* (hovering or cruising: a
//! small white-jerk PSD) and *manoeuvring* (the configured PSD), switching
//! as a Markov chain that jumps to its stationary (uniform) distribution at
//! the rate 1/τ.
//!
//! An interacting-multiple-model (IMM) filter runs forward over the
//! measurements, gating each on the manoeuvring mode's prediction (the
//! single-model filter's gate), and Kim's backward recursion turns the
//! filtered mode probabilities into smoothed ones. The process noise of the
//! interval that ends at a step is then the moment-matched mixture of the
//! modes' noises, `Σ μ_j Q(q_j) = Q(Σ μ_j q_j)` (Q is linear in q), which
//! the single RTS pass of [`super::Trajectory::fit`] uses. A hover seen by a
//! coarse radar alone is thus averaged over as many scans as the data say
//! it lasted, while a manoeuvre keeps the wide noise it needs.

use nalgebra::{Matrix3, Vector3};

use super::{KinematicModel, Mat9, PositionMeasurement, Vec9, initial_state, process_noise, transition, update};

const MODES: usize = 2;

/// `t[i][j]`: probability of mode `j` `dt` seconds after mode `i`.
fn switching(dt: f64, tau_s: f64) -> [[f64; MODES]; MODES] {
    let stay = (-dt.abs() / tau_s).exp();
    let stationary = 1.0 / MODES as f64;
    let mut t = [[stationary * (1.0 - stay); MODES]; MODES];
    for (i, row) in t.iter_mut().enumerate() {
        row[i] += stay;
    }
    t
}

/// What the mode pass decided, by position in the time-sorted input.
pub(super) struct ModeFit {
    /// Positions of the measurements the gate accepted, in time order.
    pub accepted: Vec<usize>,
    /// Positions of those it rejected.
    pub rejected: Vec<usize>,
    /// Per accepted measurement: the white-jerk PSD of the interval that
    /// ends there (the first one's is unused), m²/s⁵.
    pub psd: Vec<f64>,
}

/// The mode pass over time-sorted measurements; `None` when there are none.
/// The first `warmup` measurements are not gated (as in the single-model
/// filter).
pub(super) fn fit_modes(sorted: &[&PositionMeasurement], model: &KinematicModel, warmup: usize) -> Option<ModeFit> {
    let q = [model.steady_jerk_psd_m2_per_s5, model.jerk_psd_m2_per_s5];
    let first = *sorted.first()?;
    let (x0, p0) = initial_state(first, model);
    let (mut x, mut p, mut mu) = ([x0; MODES], [p0; MODES], [1.0 / MODES as f64; MODES]);
    let mut times = vec![first.time_s];
    let mut filtered = vec![mu];
    let mut predicted = vec![mu];
    let (mut accepted, mut rejected) = (vec![0], Vec::new());
    for (n, m) in sorted.iter().enumerate().skip(1) {
        let dt = m.time_s - times.last().copied().unwrap_or(first.time_s);
        let t = switching(dt, model.mode_switch_s);
        let f = transition(dt);
        let mut c = [0.0; MODES];
        let mut xp = [Vec9::zeros(); MODES];
        let mut pp = [Mat9::zeros(); MODES];
        for j in 0..MODES {
            c[j] = (0..MODES).map(|i| t[i][j] * mu[i]).sum::<f64>().max(1e-300);
            let w: [f64; MODES] = std::array::from_fn(|i| t[i][j] * mu[i] / c[j]);
            let xm: Vec9 = (0..MODES).map(|i| x[i] * w[i]).sum();
            let mut pm = Mat9::zeros();
            for i in 0..MODES {
                let d = x[i] - xm;
                pm += (p[i] + d * d.transpose()) * w[i];
            }
            xp[j] = f * xm;
            pp[j] = f * pm * f.transpose() + process_noise(dt, q[j]);
        }
        let mut s_inv = [Matrix3::zeros(); MODES];
        let mut log_det = [0.0; MODES];
        let mut ok = true;
        for j in 0..MODES {
            let s: Matrix3<f64> = pp[j].fixed_view::<3, 3>(0, 0) + m.covariance_m2;
            match s.cholesky() {
                Some(ch) => {
                    log_det[j] = 2.0 * ch.l().diagonal().iter().map(|d| d.ln()).sum::<f64>();
                    s_inv[j] = ch.inverse();
                }
                None => ok = false,
            }
        }
        let innovation: [Vector3<f64>; MODES] =
            std::array::from_fn(|j| m.position_in_rig - xp[j].fixed_rows::<3>(0));
        let nis: [f64; MODES] = std::array::from_fn(|j| (innovation[j].transpose() * s_inv[j] * innovation[j])[(0, 0)]);
        if !ok || (n >= warmup && nis[MODES - 1] > model.gate_chi2) {
            rejected.push(n);
            continue;
        }
        let mut log_post = [0.0; MODES];
        for j in 0..MODES {
            let (xf, pf) = update(&xp[j], &pp[j], &innovation[j], &s_inv[j], &m.covariance_m2);
            x[j] = xf;
            p[j] = (pf + pf.transpose()) * 0.5;
            log_post[j] = c[j].ln() - 0.5 * (nis[j] + log_det[j]);
        }
        let top = log_post.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let total: f64 = log_post.iter().map(|l| (l - top).exp()).sum();
        for j in 0..MODES {
            mu[j] = (log_post[j] - top).exp() / total;
        }
        times.push(m.time_s);
        filtered.push(mu);
        predicted.push(c);
        accepted.push(n);
    }
    // Kim's backward recursion for the mode probabilities.
    let mut smoothed = filtered.clone();
    for k in (0..smoothed.len().saturating_sub(1)).rev() {
        let t = switching(times[k + 1] - times[k], model.mode_switch_s);
        let mut s = [0.0; MODES];
        for (j, sj) in s.iter_mut().enumerate() {
            *sj = filtered[k][j]
                * (0..MODES).map(|i| t[j][i] * smoothed[k + 1][i] / predicted[k + 1][i].max(1e-300)).sum::<f64>();
        }
        let total: f64 = s.iter().sum();
        if total > 0.0 && total.is_finite() {
            smoothed[k] = s.map(|v| v / total);
        }
    }
    let psd = smoothed.iter().map(|mu| (0..MODES).map(|j| mu[j] * q[j]).sum()).collect();
    Some(ModeFit { accepted, rejected, psd })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn switching_rows_are_distributions_that_forget_with_time() {
        for dt in [0.0, 0.05, 1.0, 30.0] {
            let t = switching(dt, 2.0);
            for row in t {
                assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            }
        }
        assert!((switching(0.0, 2.0)[0][0] - 1.0).abs() < 1e-12);
        assert!((switching(60.0, 2.0)[0][1] - 0.5).abs() < 1e-6);
    }
}
