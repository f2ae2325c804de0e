//! Foreground cue for acquiring a small moving target with a static camera:
//! a per-pixel running Gaussian background (mean and variance of the grey
//! level, exponentially weighted), and per frame the pixels that lie more
//! than `threshold_sigma` background σ from the mean.
//!
//! Why beside events: an event frame (log-intensity change since each
//! pixel's last event) shows a slow target only at its leading and trailing
//! edges, and with a high analog gain at night the sensor noise fires events
//! everywhere. The background model compares each pixel with its own
//! history instead: a drone that moved a fraction of a pixel per frame still
//! differs from the sky seen there a second ago, and each pixel's threshold
//! scales with its own measured noise, so gain noise stays below it.
//! Foreground pixels update the background `foreground_learning_rate`
//! times slower than the rest (selective update), so a slow target is not
//! absorbed while it crosses a pixel.
//!
//! The result is an [`EventFrame`] grid of signed z-scores (rounded,
//! clamped to ±127; 0 = background) so [`EventFrame::blobs`] groups it:
//! a blob's `events` is then the sum of its |z|.

use crate::error::VisionError;
use crate::events::EventFrame;
use crate::image::GrayView;

/// Parameters of [`ForegroundModel`].
#[derive(Debug, Clone, PartialEq)]
pub struct ForegroundConfig {
    /// Weight of a new background frame in the running mean and variance
    /// (0.02 ≈ the last 50 frames).
    pub learning_rate: f32,
    /// The same for pixels flagged as foreground (selective update).
    pub foreground_learning_rate: f32,
    /// A pixel is foreground beyond this many background σ.
    pub threshold_sigma: f32,
    /// Floor of the background σ, grey levels (quantisation, compression).
    pub min_sigma: f32,
    /// σ assumed before the variance is learnt, grey levels.
    pub initial_sigma: f32,
    /// Frames after a (re)start during which nothing is foreground.
    pub warmup_frames: usize,
}

impl Default for ForegroundConfig {
    fn default() -> Self {
        Self {
            learning_rate: 0.02,
            foreground_learning_rate: 0.002,
            threshold_sigma: 4.0,
            min_sigma: 2.0,
            initial_sigma: 8.0,
            warmup_frames: 10,
        }
    }
}

impl ForegroundConfig {
    fn validate(&self) -> Result<(), VisionError> {
        let rate = |v: f32| v.is_finite() && v > 0.0 && v <= 1.0;
        if !rate(self.learning_rate) || !rate(self.foreground_learning_rate) {
            return Err(VisionError::invalid(
                "learning_rate",
                format!(
                    "foreground learning rates must lie in (0, 1], got {} and {}",
                    self.learning_rate, self.foreground_learning_rate
                ),
            ));
        }
        for (name, v) in [("threshold_sigma", self.threshold_sigma), ("min_sigma", self.min_sigma), ("initial_sigma", self.initial_sigma)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(VisionError::invalid(name, format!("must be positive, got {v}")));
            }
        }
        Ok(())
    }
}

/// The per-stream background state.
pub struct ForegroundModel {
    cfg: ForegroundConfig,
    width: usize,
    height: usize,
    mean: Vec<f32>,
    var: Vec<f32>,
    frames: usize,
}

impl ForegroundModel {
    /// A model that learns its background from the first frame on.
    pub fn new(cfg: ForegroundConfig) -> Result<Self, VisionError> {
        cfg.validate()?;
        Ok(Self { cfg, width: 0, height: 0, mean: Vec::new(), var: Vec::new(), frames: 0 })
    }

    /// Forgets the background (the next frame starts a new warm-up).
    pub fn reset(&mut self) {
        self.frames = 0;
    }

    /// Frames seen since the last (re)start.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Scores `gray` against the background, then learns it. A frame of a
    /// new size restarts the model.
    pub fn step(&mut self, gray: GrayView<'_>) -> Result<EventFrame, VisionError> {
        let mut frame = EventFrame::empty(1, 1)?;
        self.step_into(gray, &mut frame)?;
        Ok(frame)
    }

    /// As [`ForegroundModel::step`], writing into `frame` (resized as
    /// needed) so that a stream reuses one buffer.
    pub fn step_into(&mut self, gray: GrayView<'_>, frame: &mut EventFrame) -> Result<(), VisionError> {
        gray.validate()?;
        let (w, h) = (gray.width(), gray.height());
        if (w, h) != (self.width, self.height) || self.frames == 0 {
            self.width = w;
            self.height = h;
            self.mean.clear();
            for y in 0..h {
                self.mean.extend(gray.row_unchecked(y).iter().map(|&v| f32::from(v)));
            }
            self.var.clear();
            self.var.resize(w * h, self.cfg.initial_sigma * self.cfg.initial_sigma);
            self.frames = 1;
            return frame.reset(w, h);
        }
        // Every score is written below (0 where background).
        let scores = frame.resize_for_overwrite(w, h)?;
        let score = self.frames >= self.cfg.warmup_frames;
        let (a, a_fg) = (self.cfg.learning_rate, self.cfg.foreground_learning_rate);
        let k2 = self.cfg.threshold_sigma * self.cfg.threshold_sigma;
        let min_var = self.cfg.min_sigma * self.cfg.min_sigma;
        for y in 0..h {
            let row = gray.row_unchecked(y);
            let o = y * w;
            let (mean, var, out) = (&mut self.mean[o..o + w], &mut self.var[o..o + w], &mut scores[o..o + w]);
            for x in 0..w {
                let d = f32::from(row[x]) - mean[x];
                let v = var[x].max(min_var);
                let d2 = d * d;
                let fg = d2 > k2 * v;
                // Written for every pixel (the frame is not cleared first).
                out[x] = if score && fg { z_score(d, v) } else { 0 };
                let r = if fg { a_fg } else { a };
                mean[x] += r * d;
                var[x] += r * (d2 - var[x]);
            }
        }
        self.frames += 1;
        Ok(())
    }
}

/// `(d / √v)` rounded half away from zero and clamped to ±127, as
/// `f32::round` would give it, without its library call (x86-64's baseline
/// has no rounding instruction): the clamp first (it commutes with rounding
/// at integer bounds), then truncation and the fraction, both exact in this
/// range. NaN gives 0, as the cast of a rounded NaN does.
#[inline(always)]
fn z_score(d: f32, v: f32) -> i8 {
    let z = (d / v.sqrt()).clamp(-127.0, 127.0);
    let t = z as i32;
    let f = z - t as f32;
    (t + i32::from(f >= 0.5) - i32::from(f <= -0.5)) as i8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::BlobConfig;

    fn noisy_sky(w: usize, h: usize, t: u64) -> Vec<u8> {
        // Deterministic ±6-level noise around 120 (σ ≈ 3.5).
        (0..w * h)
            .map(|i| {
                let r = (i as u64).wrapping_mul(6_364_136_223_846_793_005).wrapping_add(t.wrapping_mul(1_442_695_040_888_963_407));
                (120 + ((r >> 33) % 13) as i64 - 6) as u8
            })
            .collect()
    }

    #[test]
    fn a_slow_dark_target_is_foreground_and_noise_is_not() {
        let (w, h) = (64, 48);
        let mut m = ForegroundModel::new(ForegroundConfig::default()).unwrap();
        let mut last = None;
        for t in 0..60u64 {
            let mut img = noisy_sky(w, h, t);
            // A 3 × 3 dark target moving 0.25 px per frame.
            let x0 = 10 + (t / 4) as usize;
            for y in 20..23 {
                for x in x0..x0 + 3 {
                    img[y * w + x] = 40;
                }
            }
            let f = m.step(GrayView::from_packed(w, h, &img).unwrap()).unwrap();
            last = Some((f, x0));
        }
        let (f, x0) = last.unwrap();
        let blobs = f.blobs(&BlobConfig { link_radius: 1, min_pixels: 1 }).unwrap();
        assert_eq!(blobs.len(), 1, "{blobs:?}");
        let c = blobs[0].centroid;
        assert!((c[0] - (x0 as f32 + 1.0)).abs() <= 1.0 && (c[1] - 21.0).abs() <= 1.0, "{c:?} vs x0 {x0}");
        assert!(blobs[0].negative_events > 0 && blobs[0].positive_events == 0);
    }

    #[test]
    fn nothing_is_foreground_during_warm_up_and_a_new_size_restarts() {
        let mut m = ForegroundModel::new(ForegroundConfig::default()).unwrap();
        let img = vec![0u8; 16 * 16];
        let bright = vec![255u8; 16 * 16];
        m.step(GrayView::from_packed(16, 16, &img).unwrap()).unwrap();
        let f = m.step(GrayView::from_packed(16, 16, &bright).unwrap()).unwrap();
        assert_eq!(f.active_pixels(), 0);
        let small = vec![0u8; 8 * 8];
        m.step(GrayView::from_packed(8, 8, &small).unwrap()).unwrap();
        assert_eq!(m.frames(), 1);
    }

    /// The z-score rounds as `f32::round` does, at ties, near the clamp,
    /// at infinities and NaN, and on a dense sweep.
    #[test]
    fn the_z_score_rounds_as_f32_round() {
        let reference = |d: f32, v: f32| (d / v.sqrt()).round().clamp(-127.0, 127.0) as i8;
        let mut cases: Vec<(f32, f32)> = vec![(0.5, 1.0), (-0.5, 1.0), (1.5, 1.0), (-2.5, 1.0), (126.5, 1.0), (-127.5, 1.0), (300.0, 1.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 0.0), (f32::NAN, 1.0)];
        cases.extend([0.49999997f32, 0.50000006, -0.49999997, 2.4999998, 126.49999].map(|d| (d, 1.0)));
        for i in 0..200_000 {
            let d = (i as f32 - 100_000.0) * 0.0137;
            cases.push((d, 0.25 + (i % 97) as f32 * 0.31));
        }
        for (d, v) in cases {
            assert_eq!(z_score(d, v), reference(d, v), "d {d} v {v}");
        }
    }

    #[test]
    fn bad_rates_are_refused() {
        assert!(ForegroundModel::new(ForegroundConfig { learning_rate: 0.0, ..Default::default() }).is_err());
        assert!(ForegroundModel::new(ForegroundConfig { threshold_sigma: f32::NAN, ..Default::default() }).is_err());
    }
}
