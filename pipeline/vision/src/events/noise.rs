//! Seeded sensor noise of the event simulator: per-pixel contrast-threshold
//! mismatch (drawn once per stream) and shot noise (spurious single events
//! at random pixels, drawn per frame).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::events::contrast::{PixelThresholds, Threshold};

/// Per-pixel thresholds for `n` pixels, each drawn from a normal
/// distribution around the nominal value (`sigma` in log units), clamped to
/// the accepted range by [`Threshold::from_log`].
pub(crate) fn mismatched_thresholds(
    n: usize,
    positive: f32,
    negative: f32,
    sigma: f32,
    rng: &mut ChaCha8Rng,
) -> PixelThresholds {
    let mut t = PixelThresholds {
        positive_units: Vec::with_capacity(n),
        positive_inv: Vec::with_capacity(n),
        negative_units: Vec::with_capacity(n),
        negative_inv: Vec::with_capacity(n),
    };
    let mut draw = |mean: f32| -> Threshold {
        // sigma is validated finite and positive, so Normal::new succeeds;
        // fall back to the nominal threshold rather than panic regardless.
        let c = Normal::new(mean, sigma).map_or(mean, |d| d.sample(rng));
        Threshold::from_log(c)
    };
    for _ in 0..n {
        let p = draw(positive);
        let q = draw(negative);
        t.positive_units.push(p.units);
        t.positive_inv.push(p.inv);
        t.negative_units.push(q.units);
        t.negative_inv.push(q.inv);
    }
    t
}

/// Adds spurious single events with probability `p` per pixel, visiting
/// only the noisy pixels (geometric gaps between them).
pub(crate) fn add_shot_noise(counts: &mut [i8], p: f64, rng: &mut ChaCha8Rng) {
    let ln_q = (1.0 - p).ln();
    let mut i = 0usize;
    loop {
        // 1 - u lies in (0, 1], so the logarithm is finite.
        let u: f64 = rng.r#gen();
        let gap = ((1.0 - u).ln() / ln_q).floor();
        if !gap.is_finite() || gap >= (counts.len() - i) as f64 {
            break;
        }
        i += gap as usize;
        let delta: i8 = if rng.r#gen::<bool>() { 1 } else { -1 };
        counts[i] = counts[i].saturating_add(delta).clamp(-127, 127);
        i += 1;
        if i >= counts.len() {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::events::{EventConfig, EventFrame, EventSimulator};
    use crate::image::GrayView;

    fn flat(w: usize, h: usize, v: u8) -> Vec<u8> {
        vec![v; w * h]
    }

    #[test]
    fn noise_is_seeded_and_has_the_requested_rate() {
        let cfg = EventConfig {
            shot_noise_probability: 0.01,
            threshold_mismatch_sigma: 0.03,
            seed: 7,
            ..EventConfig::default()
        };
        let (w, h) = (200, 100);
        let a = flat(w, h, 120);
        let run = |cfg: EventConfig| {
            let mut sim = EventSimulator::new(cfg).unwrap();
            let v = GrayView::from_packed(w, h, &a).unwrap();
            sim.step(v).unwrap();
            (0..10).map(|_| sim.step(v).unwrap()).collect::<Vec<_>>()
        };
        let first = run(cfg.clone());
        let again = run(cfg.clone());
        assert_eq!(first, again);
        let other = run(EventConfig { seed: 8, ..cfg });
        assert_ne!(first, other);
        let active: usize = first.iter().map(EventFrame::active_pixels).sum();
        let expected = 0.01 * (w * h * 10) as f64;
        // Binomial with n = 200 000, p = 0.01: sd = 44.5, allow about 5 sd.
        assert!(
            (active as f64 - expected).abs() < 230.0,
            "{active} vs {expected}"
        );
        let pos: u64 = first.iter().map(EventFrame::positive_events).sum();
        assert!((pos as f64 / active as f64 - 0.5).abs() < 0.05);
    }

    #[test]
    fn mismatch_spreads_the_response_of_a_uniform_step() {
        let (w, h) = (100, 100);
        let cfg = EventConfig {
            threshold_mismatch_sigma: 0.05,
            seed: 3,
            ..EventConfig::default()
        };
        let mut sim = EventSimulator::new(cfg).unwrap();
        let a = flat(w, h, 100);
        sim.step(GrayView::from_packed(w, h, &a).unwrap()).unwrap();
        // ln(1.3) = 0.262: just above the nominal 0.25, so with mismatch only
        // pixels whose threshold came out below 0.262 fire (about 60 %).
        let b = flat(w, h, 130);
        let e = sim.step(GrayView::from_packed(w, h, &b).unwrap()).unwrap();
        let fraction = e.active_pixels() as f64 / (w * h) as f64;
        assert!((0.45..0.75).contains(&fraction), "{fraction}");
        // Without mismatch every pixel fires exactly once.
        let mut sim = EventSimulator::new(EventConfig::default()).unwrap();
        sim.step(GrayView::from_packed(w, h, &a).unwrap()).unwrap();
        let e = sim.step(GrayView::from_packed(w, h, &b).unwrap()).unwrap();
        assert_eq!(e.active_pixels(), w * h);
    }
}
