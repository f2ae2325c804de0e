//! Photometric jitter of stage 1's RGB crops: each crop of each batch is
//! seen through another camera pipeline — tone curve, colour balance,
//! contrast, sharpness and sensor noise drawn afresh — so the detector
//! does not learn one renderer's look.
//!
//! Why (measured, `pipeline/estimator/RESULTS.md`, session 27): model L,
//! trained without it, on six unseen flights with every frame passed
//! through another camera pipeline (`uavcast-sim`'s `restyle_log`
//! example): with γ 0.75, contrast 0.75 and a warm cast its correct
//! detections went from 85.3 to 77.7 % and E0s from 6.7 to 10.9 m; with a
//! 0.9-px blur, noise and JPEG quality 65, to 79.8 % and 11.0 m.
//!
//! Only the RGB branch is jittered: the event branch is the log-intensity
//! change between frames, which a gain does not change and which the
//! crops' stored event frames cannot be recomputed for. Geometry is never
//! touched, so the box targets stay the labeller's.

use rand::Rng;
use serde::{Deserialize, Serialize};

/// The ranges a crop's jitter is drawn from (each factor log-uniform in
/// `e^±x`, or uniform in `[0, x]`). [`PhotometricJitter::off`] leaves
/// crops as they are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhotometricJitter {
    /// Probability that a crop is jittered at all.
    pub probability: f32,
    /// Tone curve `y = x^γ`, `γ = e^u`, `u ∈ ±gamma_log`.
    pub gamma_log: f32,
    /// Overall gain, `e^±gain_log`.
    pub gain_log: f32,
    /// Per-channel gain on top of it (colour cast), `e^±channel_log`.
    pub channel_log: f32,
    /// Contrast about the crop's mean, `e^±contrast_log`.
    pub contrast_log: f32,
    /// Gaussian blur σ in `[0, blur_px]` on half the jittered crops, px.
    pub blur_px: f32,
    /// Gaussian noise σ in `[0, noise]`, in units of the full range [0, 1].
    pub noise: f32,
}

impl PhotometricJitter {
    /// No jitter.
    pub fn off() -> Self {
        Self { probability: 0.0, gamma_log: 0.0, gain_log: 0.0, channel_log: 0.0, contrast_log: 0.0, blur_px: 0.0, noise: 0.0 }
    }

    /// The shipped recipe's ranges: γ 0.70–1.42, gain 0.78–1.28, colour
    /// cast ±12 %, contrast 0.67–1.49, blur up to 1 px, noise up to 4/255.
    pub fn standard() -> Self {
        Self {
            probability: 0.8,
            gamma_log: 0.35,
            gain_log: 0.25,
            channel_log: 0.12,
            contrast_log: 0.4,
            blur_px: 1.0,
            noise: 4.0 / 255.0,
        }
    }

    pub fn is_off(&self) -> bool {
        !(self.probability > 0.0)
    }

    /// Every range finite and non-negative, the probability in [0, 1].
    pub fn validate(&self) -> Result<(), String> {
        let ranges = [self.gamma_log, self.gain_log, self.channel_log, self.contrast_log, self.blur_px, self.noise];
        if !(0.0..=1.0).contains(&self.probability) || ranges.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(format!("photometric_jitter: expected a probability in [0, 1] and finite ranges ≥ 0, got {self:?}"));
        }
        Ok(())
    }

    /// Jitters one channel-first crop (`3 × side × side`, values in
    /// [−1, 1] as [`crate::samples::rgb_to_input`] gives) in place.
    pub fn apply<R: Rng>(&self, rgb: &mut [f32], side: usize, rng: &mut R) {
        let n = side * side;
        if self.is_off() || rgb.len() != 3 * n || !(rng.r#gen::<f32>() < self.probability) {
            return;
        }
        let sym = |rng: &mut R, x: f32| if x > 0.0 { rng.gen_range(-x..=x) } else { 0.0 };
        let gamma = sym(rng, self.gamma_log).exp();
        let gain = sym(rng, self.gain_log).exp();
        let channel: [f32; 3] = std::array::from_fn(|_| sym(rng, self.channel_log).exp());
        let contrast = sym(rng, self.contrast_log).exp();
        let blur = if self.blur_px > 0.0 && rng.r#gen::<bool>() { rng.gen_range(0.0..=self.blur_px) } else { 0.0 };
        let noise = if self.noise > 0.0 { rng.gen_range(0.0..=self.noise) } else { 0.0 };
        for (c, plane) in rgb.chunks_exact_mut(n).enumerate() {
            for v in plane.iter_mut() {
                let x = (0.5 * (*v + 1.0)).clamp(0.0, 1.0);
                *v = gain * channel[c] * x.powf(gamma);
            }
        }
        let mean = rgb.iter().sum::<f32>() / rgb.len() as f32;
        for v in rgb.iter_mut() {
            *v = mean + contrast * (*v - mean);
        }
        if blur > 0.05 {
            for plane in rgb.chunks_exact_mut(n) {
                gaussian_blur(plane, side, blur);
            }
        }
        for v in rgb.iter_mut() {
            let e = if noise > 0.0 { noise * standard_normal(rng) } else { 0.0 };
            *v = 2.0 * (*v + e).clamp(0.0, 1.0) - 1.0;
        }
    }
}

/// A standard normal draw (Box–Muller).
fn standard_normal<R: Rng>(rng: &mut R) -> f32 {
    let u1: f32 = rng.gen_range(f32::EPSILON..1.0);
    let u2: f32 = rng.r#gen();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

/// Separable Gaussian blur of a `side × side` plane, edges clamped.
fn gaussian_blur(plane: &mut [f32], side: usize, sigma_px: f32) {
    let radius = (3.0 * sigma_px).ceil() as isize;
    let kernel: Vec<f32> = (-radius..=radius).map(|i| (-(i * i) as f32 / (2.0 * sigma_px * sigma_px)).exp()).collect();
    let total: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / total).collect();
    let last = side as isize - 1;
    let mut tmp = vec![0.0f32; plane.len()];
    for y in 0..side {
        for x in 0..side {
            tmp[y * side + x] = (-radius..=radius)
                .zip(&kernel)
                .map(|(d, k)| k * plane[y * side + (x as isize + d).clamp(0, last) as usize])
                .sum();
        }
    }
    for y in 0..side {
        for x in 0..side {
            plane[y * side + x] = (-radius..=radius)
                .zip(&kernel)
                .map(|(d, k)| k * tmp[(y as isize + d).clamp(0, last) as usize * side + x])
                .sum();
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    /// A 16×16 crop: grey sky with a dark 4×4 drone in the middle.
    fn crop() -> Vec<f32> {
        let side = 16;
        let mut v = vec![0.4f32; 3 * side * side];
        for c in 0..3 {
            for y in 6..10 {
                for x in 6..10 {
                    v[c * side * side + y * side + x] = -0.6;
                }
            }
        }
        v
    }

    #[test]
    fn off_leaves_the_crop_as_it_is() {
        let mut v = crop();
        PhotometricJitter::off().apply(&mut v, 16, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(v, crop());
    }

    #[test]
    fn jitter_changes_the_look_keeps_the_range_and_the_target_darker_than_the_sky() {
        let jitter = PhotometricJitter { probability: 1.0, ..PhotometricJitter::standard() };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut changed = 0;
        for _ in 0..50 {
            let mut v = crop();
            jitter.apply(&mut v, 16, &mut rng);
            assert!(v.iter().all(|x| (-1.0..=1.0).contains(x)), "values leave [-1, 1]");
            if v.iter().zip(crop()).any(|(a, b)| (a - b).abs() > 0.02) {
                changed += 1;
            }
            // The drone's centre stays darker than the sky's corner in every channel.
            for c in 0..3 {
                let p = &v[c * 256..(c + 1) * 256];
                assert!(p[8 * 16 + 8] < p[0], "channel {c}: drone {} sky {}", p[8 * 16 + 8], p[0]);
            }
        }
        assert_eq!(changed, 50);
    }

    #[test]
    fn the_same_seed_gives_the_same_jitter() {
        let jitter = PhotometricJitter::standard();
        let (mut a, mut b) = (crop(), crop());
        jitter.apply(&mut a, 16, &mut ChaCha8Rng::seed_from_u64(3));
        jitter.apply(&mut b, 16, &mut ChaCha8Rng::seed_from_u64(3));
        assert_eq!(a, b);
    }

    #[test]
    fn blur_spreads_the_target_and_keeps_the_mean() {
        let side = 16;
        let mut plane: Vec<f32> = crop()[..side * side].iter().map(|x| 0.5 * (x + 1.0)).collect();
        let before: f32 = plane.iter().sum();
        gaussian_blur(&mut plane, side, 1.0);
        let after: f32 = plane.iter().sum();
        assert!((before - after).abs() < 1e-3, "{before} {after}");
        // A pixel next to the drone's edge darkens, the centre brightens.
        assert!(plane[8 * side + 5] < 0.7 - 0.05 && plane[8 * side + 8] > 0.2 + 0.05);
    }

    #[test]
    fn validate_rejects_a_negative_range() {
        assert!(PhotometricJitter { blur_px: -1.0, ..PhotometricJitter::standard() }.validate().is_err());
        assert!(PhotometricJitter::standard().validate().is_ok());
    }
}
