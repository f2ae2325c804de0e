//! [`EventSimulator`]: events from consecutive grayscale frames, the way an
//! event camera makes them.
//!
//! Each pixel keeps a reference log intensity `L_ref`. When a new frame's
//! log intensity `L` differs from it by at least the contrast threshold
//! (`L - L_ref >= C+` or `L_ref - L >= C-`), the pixel fires
//! `n = floor(|L - L_ref| / C)` events of that polarity and `L_ref` moves by
//! exactly `n * C` towards `L` (whole multiples of the threshold, so the
//! remainder carries over to the next frame, as in ESIM and v2e).
//!
//! Intensities are mapped through the lin-log curve of v2e: linear below a
//! knee (default 20 grey levels), `ln(I)` above, so that dark pixels do not
//! turn sensor noise into bursts of events. The mapping is a 256-entry table
//! in Q12 fixed point (1/4096 log units): the per-pixel work is a table
//! look-up, integer arithmetic and one float multiply, no `ln()`.
//!
//! Optional, seeded noise models a real sensor: per-pixel threshold mismatch
//! (`C` drawn once per pixel from a normal distribution around the nominal
//! value) and shot noise (spurious single events at random pixels).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::VisionError;
use crate::events::contrast::{
    LOG_SCALE, MAX_THRESHOLD, MIN_THRESHOLD, PixelThresholds, Threshold, fire_per_pixel,
    fire_uniform, log_table,
};
use crate::events::frame::EventFrame;
use crate::events::noise::{add_shot_noise, mismatched_thresholds};
use crate::image::GrayView;

/// Parameters of an [`EventSimulator`].
#[derive(Debug, Clone, PartialEq)]
pub struct EventConfig {
    /// Contrast threshold for ON (brightening) events, in log-intensity units.
    pub positive_threshold: f32,
    /// Contrast threshold for OFF (darkening) events, in log-intensity units.
    pub negative_threshold: f32,
    /// Standard deviation of the per-pixel threshold mismatch, in log units
    /// (0 disables it). Each pixel's thresholds are drawn once per stream
    /// and clamped to at least 0.01.
    pub threshold_mismatch_sigma: f32,
    /// Probability, per pixel and per frame, of one spurious event of random
    /// polarity (0 disables shot noise). Noise events do not move the
    /// reference state.
    pub shot_noise_probability: f64,
    /// Grey level below which the intensity mapping is linear (lin-log knee);
    /// 0 gives a pure `ln(max(I, 1))`.
    pub linear_below: u8,
    /// Seed of the noise generator: equal seeds and inputs give equal events.
    pub seed: u64,
}

impl Default for EventConfig {
    fn default() -> Self {
        Self {
            positive_threshold: 0.25,
            negative_threshold: 0.25,
            threshold_mismatch_sigma: 0.0,
            shot_noise_probability: 0.0,
            linear_below: 20,
            seed: 0,
        }
    }
}

impl EventConfig {
    fn validate(&self) -> Result<(), VisionError> {
        for (name, c) in [
            ("positive_threshold", self.positive_threshold),
            ("negative_threshold", self.negative_threshold),
        ] {
            if !(MIN_THRESHOLD..=MAX_THRESHOLD).contains(&c) {
                return Err(VisionError::invalid(
                    name,
                    format!("must lie in [{MIN_THRESHOLD}, {MAX_THRESHOLD}] log units, found {c}"),
                ));
            }
        }
        let s = self.threshold_mismatch_sigma;
        if !(0.0..=1.0).contains(&s) {
            return Err(VisionError::invalid(
                "threshold_mismatch_sigma",
                format!("must lie in [0, 1] log units, found {s}"),
            ));
        }
        let p = self.shot_noise_probability;
        if !(0.0..1.0).contains(&p) {
            return Err(VisionError::invalid(
                "shot_noise_probability",
                format!("must lie in [0, 1), found {p}"),
            ));
        }
        Ok(())
    }
}

/// The per-stream state of an event camera simulated from frames.
#[derive(Debug, Clone)]
pub struct EventSimulator {
    config: EventConfig,
    lut: [i16; 256],
    positive: Threshold,
    negative: Threshold,
    rng: ChaCha8Rng,
    state: Option<StreamState>,
}

#[derive(Debug, Clone)]
struct StreamState {
    width: usize,
    height: usize,
    reference: Vec<i16>,
    mismatch: Option<PixelThresholds>,
    log_row: Vec<i16>,
}

impl EventSimulator {
    /// A simulator with no frame seen yet.
    pub fn new(config: EventConfig) -> Result<Self, VisionError> {
        config.validate()?;
        Ok(Self {
            lut: log_table(config.linear_below),
            positive: Threshold::from_log(config.positive_threshold),
            negative: Threshold::from_log(config.negative_threshold),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            state: None,
            config,
        })
    }

    /// The configuration this simulator was made with.
    pub fn config(&self) -> &EventConfig {
        &self.config
    }

    /// The log intensity (in log units) the simulator assigns to a grey level.
    pub fn log_intensity(&self, grey: u8) -> f32 {
        f32::from(self.lut[usize::from(grey)]) / LOG_SCALE
    }

    /// Forgets the stream: the next frame only initialises the reference.
    /// The noise generator restarts from the seed, so a reset stream
    /// reproduces its events.
    pub fn reset(&mut self) {
        self.state = None;
        self.rng = ChaCha8Rng::seed_from_u64(self.config.seed);
    }

    /// Feeds the next frame and returns the events it causes.
    ///
    /// The first frame of a stream initialises the reference and yields an
    /// empty event frame. Every later frame must have the same size.
    pub fn step(&mut self, gray: GrayView<'_>) -> Result<EventFrame, VisionError> {
        let mut frame = EventFrame::empty(1, 1)?;
        self.step_into(gray, &mut frame)?;
        Ok(frame)
    }

    /// As [`EventSimulator::step`], writing into `frame` (resized as needed)
    /// so that a stream reuses one buffer.
    pub fn step_into(
        &mut self,
        gray: GrayView<'_>,
        frame: &mut EventFrame,
    ) -> Result<(), VisionError> {
        gray.validate()?;
        let (width, height) = (gray.width(), gray.height());
        let Some(state) = self.state.as_mut() else {
            let state = self.start_stream(gray);
            self.state = Some(state);
            frame.reset(width, height)?;
            return Ok(());
        };
        if (state.width, state.height) != (width, height) {
            return Err(VisionError::SizeMismatch {
                expected_width: state.width,
                expected_height: state.height,
                actual_width: width,
                actual_height: height,
            });
        }
        // Every count is overwritten below, so the buffer is only resized.
        let counts = frame.resize_for_overwrite(width, height)?;
        for y in 0..height {
            let log_row = &mut state.log_row[..width];
            for (l, &g) in log_row.iter_mut().zip(gray.row_unchecked(y)) {
                *l = self.lut[usize::from(g)];
            }
            let span = y * width..(y + 1) * width;
            let reference = &mut state.reference[span.clone()];
            let out = &mut counts[span.clone()];
            match &state.mismatch {
                None => fire_uniform(log_row, reference, out, self.positive, self.negative),
                Some(t) => fire_per_pixel(log_row, reference, out, t, span),
            }
        }
        let p = self.config.shot_noise_probability;
        if p > 0.0 {
            add_shot_noise(counts, p, &mut self.rng);
        }
        Ok(())
    }

    fn start_stream(&mut self, gray: GrayView<'_>) -> StreamState {
        let (width, height) = (gray.width(), gray.height());
        let mut reference = Vec::with_capacity(width * height);
        for y in 0..height {
            reference.extend(
                gray.row_unchecked(y)
                    .iter()
                    .map(|&g| self.lut[usize::from(g)]),
            );
        }
        let sigma = self.config.threshold_mismatch_sigma;
        let mismatch = (sigma > 0.0).then(|| {
            let (pos, neg) = (
                self.config.positive_threshold,
                self.config.negative_threshold,
            );
            mismatched_thresholds(width * height, pos, neg, sigma, &mut self.rng)
        });
        StreamState {
            width,
            height,
            reference,
            mismatch,
            log_row: vec![0; width],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(w: usize, h: usize, v: u8) -> Vec<u8> {
        vec![v; w * h]
    }

    #[test]
    fn first_frame_is_silent_and_brightening_fires_whole_multiples() {
        let mut sim = EventSimulator::new(EventConfig::default()).unwrap();
        let (w, h) = (8, 4);
        let a = flat(w, h, 100);
        let e = sim.step(GrayView::from_packed(w, h, &a).unwrap()).unwrap();
        assert_eq!(e.total_events(), 0);
        // ln(200/100) = 0.693 = 2.77 thresholds of 0.25: two ON events per pixel.
        let mut b = flat(w, h, 100);
        b[w + 3] = 200;
        b[2 * w + 5] = 40; // ln(40/100) = -0.916: three OFF events.
        let e = sim.step(GrayView::from_packed(w, h, &b).unwrap()).unwrap();
        assert_eq!(e.get(3, 1), Some(2));
        assert_eq!(e.get(5, 2), Some(-3));
        assert_eq!(e.active_pixels(), 2);
        assert_eq!((e.positive_events(), e.negative_events()), (2, 3));
        // The remainder carries over: 0.693 - 0.5 = 0.193 left, so a further
        // rise to 230 (+0.14, total 0.333 over the new reference) fires once.
        b[w + 3] = 230;
        let e = sim.step(GrayView::from_packed(w, h, &b).unwrap()).unwrap();
        assert_eq!(e.get(3, 1), Some(1));
        // Holding the frame steady fires nothing.
        let e = sim.step(GrayView::from_packed(w, h, &b).unwrap()).unwrap();
        assert_eq!(e.total_events(), 0);
    }

    #[test]
    fn thresholds_are_configurable_and_asymmetric() {
        let cfg = EventConfig {
            positive_threshold: 0.5,
            negative_threshold: 0.1,
            ..EventConfig::default()
        };
        let mut sim = EventSimulator::new(cfg).unwrap();
        let a = flat(4, 1, 100);
        sim.step(GrayView::from_packed(4, 1, &a).unwrap()).unwrap();
        let b = [200u8, 60, 100, 100]; // +0.693 -> 1 ON; -0.511 -> 5 OFF
        let e = sim.step(GrayView::from_packed(4, 1, &b).unwrap()).unwrap();
        assert_eq!(e.counts(), &[1, -5, 0, 0]);
    }

    #[test]
    fn size_change_and_bad_config_are_errors() {
        let mut sim = EventSimulator::new(EventConfig::default()).unwrap();
        let a = flat(4, 4, 10);
        sim.step(GrayView::from_packed(4, 4, &a).unwrap()).unwrap();
        let b = flat(2, 8, 10);
        assert!(matches!(
            sim.step(GrayView::from_packed(2, 8, &b).unwrap()),
            Err(VisionError::SizeMismatch { .. })
        ));
        for cfg in [
            EventConfig {
                positive_threshold: 0.0,
                ..EventConfig::default()
            },
            EventConfig {
                negative_threshold: f32::NAN,
                ..EventConfig::default()
            },
            EventConfig {
                threshold_mismatch_sigma: -0.1,
                ..EventConfig::default()
            },
            EventConfig {
                shot_noise_probability: 1.0,
                ..EventConfig::default()
            },
        ] {
            assert!(matches!(
                EventSimulator::new(cfg),
                Err(VisionError::InvalidParameter { .. })
            ));
        }
        let empty = image::GrayImage::new(0, 0);
        assert!(sim.step(GrayView::from(&empty)).is_err());
    }
}
