//! The training-data builder, part 1: one pass over a log's camera frames
//! with the labeller's rows → detector crops and per-frame records from
//! which [`crate::train`] derives the stage-2/3 and motion samples.
//!
//! For every camera frame (stamped before `until_ns`) the frame is decoded
//! and fed to the event simulator, so each frame's events come from its
//! predecessor exactly as online. Every crop is cut in the model's
//! **canonical camera** ([`crate::optics`]), as serving cuts its windows: a
//! window of `optics.window_px` native pixels resampled to the model's
//! `crop_px`, so a model trained on logs of several cameras (or fine-tuned
//! from a model trained on another) sees every drone at one angular
//! resolution. Pixel quantities the later stages read (probe origin, box
//! side, X2_ORB) are stored in canonical pixels; the labels stay native.
//! On the training camera itself the window is `crop_px` and nothing is
//! resampled. On labelled frames (every `frame_stride`-th, score ≥
//! `min_label_score`):
//!
//! * **positives**: `positives_per_frame` crops around the label pixel,
//!   displaced by a seeded uniform offset of up to `max_offset_fraction`
//!   of the window so the target is not always centred;
//!   the box is square with the labeller's *box-extent evidence*, never
//!   ground truth: the drone's LiDAR extent projected at its range
//!   (`projected_size_px`), widened to hold the label's own pixel
//!   uncertainty (side ≥ `2 · box_sigma_multiple · pixel_sigma_px`, so the
//!   drone lies inside the box when the label is off by up to that many σ
//!   per axis), at least `min_box_px` (native pixels);
//! * **negatives** (no box): windows on foreground blobs and on
//!   two-polarity event blobs farther than `negative_exclusion_px` from the
//!   label (clutter the online acquisition cues present to the model, which
//!   it must reject), and random windows elsewhere;
//! * a **probe**: one more offset crop, kept aside, on which the trained
//!   stage-1 model is run to give stage 2 its detected centres;
//! * X2_ORB from ORB matched through the last three frames in a window
//!   around the label pixel (the online estimator measures it around its
//!   track's prediction).
//!
//! Frames without a label give no samples (the drone may be there, unlabelled).

use std::io::Read;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use uavcast_label::LabelRow;
use uavcast_model::ModelConfig;
use uavcast_model::samples::{BoxTarget, DetectionSample, ShapeSample, events_to_input, rgb_to_input, shape_crop};
use uavcast_vision::Rect;

use crate::cues::{CueConfig, CueTracker};
use crate::error::{EstimatorError, Result};
use crate::frame::{CameraStream, FrameRef, event_crop, window};
use crate::optics::{Optics, resample_events, resample_rgb};

/// Parameters of the data-set builder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetConfig {
    /// Seed of the crop offsets and negative windows.
    pub seed: u64,
    /// Use every k-th labelled frame.
    pub frame_stride: usize,
    pub positives_per_frame: usize,
    /// Largest offset of the target from the crop centre, per axis, as a fraction of the crop side.
    pub max_offset_fraction: f64,
    pub event_negatives_per_frame: usize,
    pub foreground_negatives_per_frame: usize,
    pub random_negatives_per_frame: usize,
    /// A negative window's centre lies at least this far from the label pixel, px.
    pub negative_exclusion_px: f64,
    /// Smallest box side, px.
    pub min_box_px: f64,
    /// The box reaches this many label σ (`pixel_sigma_px`) from its centre.
    pub box_sigma_multiple: f64,
    /// Labels with a lower score are skipped.
    pub min_label_score: f64,
    /// Airframe size classes, label-free: a log's drone is class k when the
    /// median LiDAR extent of its labels (`extent_m`) reaches k of these
    /// bounds, m (capped at the model's last class). The detector learns the
    /// class from appearance, and f3 reads its probabilities, so the range
    /// from apparent size can tell a 0.35 m quadcopter from a 0.9 m one.
    /// Measured label extents: 0.4–0.5 m for the simulator's mavic2 /
    /// mavic3 / phantom4 flights, 1.2–1.3 m for m300 (`examples/label_sizes`).
    #[serde(default = "default_size_class_bounds_m")]
    pub size_class_bounds_m: Vec<f64>,
    /// Light classes, label-free: a log whose median frame mean grey level
    /// (0–255) is below this is dark, and its class is its size class plus
    /// the number of size classes — when the model has classes for both
    /// lights (`num_classes ≥ 2 × (size_class_bounds_m.len() + 1)`). The
    /// detector boxes a drone smaller at night (its lit parts; measured with
    /// `examples/range_lab`: box r·α 0.35 m at night against 0.52 m by day
    /// for phantom4, 0.54 against 0.94–1.0 m for m300), so f3's size law
    /// needs to know. Simulator frames: mean grey ~15 at night, ~133 by day.
    #[serde(default = "default_night_below_grey")]
    pub night_below_grey: Option<f64>,
    /// Extra positives per labelled frame seen at another scale: a window
    /// of `crop_px / z` around the label resampled to `crop_px` (bilinear
    /// RGB, nearest events), box scaled by z, z log-uniform in
    /// `zoom_range` — so apparent size stops telling the airframe classes
    /// apart (0: none).
    #[serde(default)]
    pub zoomed_positives_per_frame: usize,
    #[serde(default = "default_zoom_range")]
    pub zoom_range: [f64; 2],
    /// Shape-head samples per labelled frame (models with a shape head):
    /// crops of the label's box ([`uavcast_model::samples::shape_crop`]),
    /// each with its centre moved by up to ±`SHAPE_CENTRE_JITTER` box sides
    /// and its side scaled by up to e^±`SHAPE_SCALE_JITTER` — the online
    /// estimator cuts them about a detection, which is neither exact.
    #[serde(default = "default_shape_samples_per_frame")]
    pub shape_samples_per_frame: usize,
    #[serde(skip)]
    pub cues: CueConfig,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            frame_stride: 1,
            positives_per_frame: 2,
            max_offset_fraction: 0.35,
            event_negatives_per_frame: 1,
            foreground_negatives_per_frame: 1,
            random_negatives_per_frame: 1,
            negative_exclusion_px: 64.0,
            min_box_px: 2.0,
            box_sigma_multiple: 2.0,
            min_label_score: 0.0,
            size_class_bounds_m: default_size_class_bounds_m(),
            night_below_grey: default_night_below_grey(),
            zoomed_positives_per_frame: 0,
            zoom_range: default_zoom_range(),
            shape_samples_per_frame: default_shape_samples_per_frame(),
            cues: CueConfig::default(),
        }
    }
}

impl DatasetConfig {
    /// The most bytes the samples of one labelled frame can take (f32
    /// values): its detection crops (positives, zoomed positives,
    /// negatives) and its probe, `(3 + 1) · crop_px²` values each, and with
    /// a shape head its shape crops.
    pub fn max_bytes_per_frame(&self, model: &ModelConfig) -> u64 {
        let crops = self.positives_per_frame
            + self.zoomed_positives_per_frame
            + self.event_negatives_per_frame
            + self.foreground_negatives_per_frame
            + self.random_negatives_per_frame
            + 1;
        let detection = 4 * model.crop_px * model.crop_px * std::mem::size_of::<f32>();
        let shape = model.shape_head.as_ref().map_or(0, |h| self.shape_samples_per_frame * h.crop_px * h.crop_px * std::mem::size_of::<f32>());
        (crops * detection + shape) as u64
    }
}

fn default_size_class_bounds_m() -> Vec<f64> {
    vec![0.8]
}

/// The size class of a log's drone: how many of `bounds_m` the median
/// finite, positive `extent_m` of `labels` reaches, capped at
/// `num_classes - 1` (0 without any extent).
pub fn size_class(labels: &[LabelRow], bounds_m: &[f64], num_classes: usize) -> usize {
    let mut extents: Vec<f64> = labels.iter().map(|l| l.extent_m).filter(|e| e.is_finite() && *e > 0.0).collect();
    if extents.is_empty() {
        return 0;
    }
    extents.sort_by(f64::total_cmp);
    let median = extents[extents.len() / 2];
    bounds_m.iter().filter(|&&b| median >= b).count().min(num_classes.saturating_sub(1))
}

fn default_shape_samples_per_frame() -> usize {
    2
}

/// A shape crop's centre moves by up to this many box sides per axis.
pub const SHAPE_CENTRE_JITTER: f64 = 0.15;
/// A shape crop's box side is scaled by up to e^± this.
pub const SHAPE_SCALE_JITTER: f64 = 0.25;

fn default_zoom_range() -> [f64; 2] {
    [0.5, 2.5]
}

fn default_night_below_grey() -> Option<f64> {
    Some(60.0)
}

/// A log's class from its size class and its median frame grey level
/// ([`DatasetConfig::night_below_grey`]).
pub fn log_class(size_class: usize, median_grey: f64, cfg: &DatasetConfig, num_classes: usize) -> usize {
    let sizes = cfg.size_class_bounds_m.len() + 1;
    match cfg.night_below_grey {
        Some(threshold) if num_classes >= 2 * sizes && median_grey < threshold => size_class + sizes,
        _ => size_class,
    }
}

/// The mean grey level of a frame (0–255).
fn mean_grey(frame: &FrameRef<'_>) -> f64 {
    frame.gray.iter().map(|&v| u64::from(v)).sum::<u64>() as f64 / frame.gray.len().max(1) as f64
}

/// One labelled frame, for stages 2, 3 and the motion head.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledFrame {
    pub label: LabelRow,
    /// ORB-measured image motion near the label pixel, when a keypoint
    /// moved there, in canonical pixels.
    pub x2_orb: Option<[f32; 6]>,
    /// An offset crop around the label (for the stage-1 model).
    pub probe: DetectionSample,
    /// The probe window's origin, canonical pixels.
    pub probe_origin_px: [f32; 2],
    /// The box side the positives use, canonical pixels.
    pub box_size_px: f32,
}

/// Apparent-size bins (box side, px) within which the shape head's classes
/// are balanced.
const SHAPE_SIZE_BINS_PX: [f32; 4] = [6.0, 9.0, 14.0, 20.0];

/// Weights the shape samples so that within each apparent-size bin every
/// size class weighs the same and apparent size tells the head nothing:
/// `1 / count(bin, class)`, scaled to mean 1. A bin without every class
/// present gets weight 0 (size alone would decide it) — unless the set
/// holds a single class, when every sample weighs 1.
pub(crate) fn balance_shape_weights(samples: &mut [ShapeSample]) {
    let bin = |s: &ShapeSample| SHAPE_SIZE_BINS_PX.iter().filter(|&&b| s.box_side_px >= b).count();
    let classes = samples.iter().map(|s| s.size_class).max().map_or(0, |m| m + 1);
    let mut counts = vec![vec![0usize; classes]; SHAPE_SIZE_BINS_PX.len() + 1];
    for s in samples.iter() {
        counts[bin(s)][s.size_class] += 1;
    }
    let present: Vec<bool> = (0..classes).map(|c| counts.iter().any(|b| b[c] > 0)).collect();
    if present.iter().filter(|&&p| p).count() < 2 {
        samples.iter_mut().for_each(|s| s.weight = 1.0);
        return;
    }
    for s in samples.iter_mut() {
        let b = &counts[bin(s)];
        let complete = (0..classes).all(|c| !present[c] || b[c] > 0);
        s.weight = if complete { 1.0 / b[s.size_class] as f32 } else { 0.0 };
    }
    let total: f32 = samples.iter().map(|s| s.weight).sum();
    let kept = samples.iter().filter(|s| s.weight > 0.0).count();
    if total > 0.0 {
        samples.iter_mut().for_each(|s| s.weight *= kept as f32 / total);
    }
}

/// Counts of what the builder did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DatasetStats {
    pub frames_read: usize,
    pub frames_skipped: usize,
    pub frames_labelled: usize,
    pub positives: usize,
    pub event_negatives: usize,
    #[serde(default)]
    pub foreground_negatives: usize,
    pub random_negatives: usize,
    pub orb_states: usize,
}

impl DatasetStats {
    /// Adds `other`'s counts.
    pub fn add(&mut self, o: &DatasetStats) {
        self.frames_read += o.frames_read;
        self.frames_skipped += o.frames_skipped;
        self.frames_labelled += o.frames_labelled;
        self.positives += o.positives;
        self.event_negatives += o.event_negatives;
        self.foreground_negatives += o.foreground_negatives;
        self.random_negatives += o.random_negatives;
        self.orb_states += o.orb_states;
    }
}

/// Samples of one log.
#[derive(Clone, Debug)]
pub struct LogDataset {
    pub detection: Vec<DetectionSample>,
    pub frames: Vec<LabelledFrame>,
    /// Shape-head samples (weight 1; the trainer balances them).
    pub shape: Vec<ShapeSample>,
    pub stats: DatasetStats,
    /// The log's class ([`log_class`]: size, and light when the model has
    /// classes for it), the class of every box.
    pub class: usize,
    /// The median over its frames of each frame's mean grey level (0–255).
    pub median_grey: f64,
    /// The log's camera against the model's canonical camera.
    pub optics: Optics,
}

/// Crop inputs of `rect` (any square side) of the frame resampled to the
/// model's `crop_px`, with the boxes given (in `rect`'s units).
fn resampled_crop_sample(cfg: &ModelConfig, frame: &FrameRef<'_>, counts: &[i8], rect: Rect, boxes: Vec<BoxTarget>) -> Result<DetectionSample> {
    let s = cfg.crop_px as u32;
    let rgb = image::RgbImage::from_raw(rect.width as u32, rect.height as u32, frame.rgb_crop(rect))
        .ok_or_else(|| EstimatorError::Frame("zoomed crop: RGB size".into()))?;
    let rgb = image::imageops::resize(&rgb, s, s, image::imageops::FilterType::Triangle).into_raw();
    let events = event_crop(counts, frame.width, rect);
    let n = cfg.crop_px;
    let scale = rect.width as f64 / n as f64;
    let events: Vec<i8> = (0..n * n)
        .map(|i| {
            let (x, y) = (((i % n) as f64 + 0.5) * scale, ((i / n) as f64 + 0.5) * scale);
            events[(y as usize).min(rect.height - 1) * rect.width + (x as usize).min(rect.width - 1)]
        })
        .collect();
    Ok(DetectionSample { rgb: rgb_to_input(cfg, &rgb)?, event: events_to_input(cfg, &events)?, boxes })
}

/// Crop inputs of the square `rect` of the frame, resampled to the model's
/// `crop_px` as serving resamples its windows ([`crate::optics`]; nothing
/// is resampled when `rect` is `crop_px` across), with the boxes given.
fn crop_sample(cfg: &ModelConfig, frame: &FrameRef<'_>, counts: &[i8], rect: Rect, boxes: Vec<BoxTarget>) -> Result<DetectionSample> {
    let s = cfg.crop_px;
    Ok(DetectionSample {
        rgb: rgb_to_input(cfg, &resample_rgb(&frame.rgb_crop(rect), rect.width, s))?,
        event: events_to_input(cfg, &resample_events(&event_crop(counts, frame.width, rect), rect.width, s))?,
        boxes,
    })
}

/// The side of a label's square box, px: the projected LiDAR extent, at
/// least `2 · box_sigma_multiple` label σ, at least `min_box_px` (a
/// non-finite extent or σ counts as absent).
pub fn box_side_px(label: &LabelRow, cfg: &DatasetConfig) -> f64 {
    let finite = |v: f64| if v.is_finite() && v > 0.0 { v } else { 0.0 };
    finite(label.projected_size_px).max(2.0 * cfg.box_sigma_multiple * finite(label.pixel_sigma_px)).max(cfg.min_box_px)
}

/// The box of a target at `pixel` with side `size` inside `rect`, clipped to
/// the crop; `None` when the centre falls outside.
pub fn box_in_crop(rect: Rect, pixel: [f64; 2], size: f64, class: usize) -> Option<BoxTarget> {
    let s = rect.width as f64;
    let (cx, cy) = ((pixel[0] - rect.x as f64) / s, (pixel[1] - rect.y as f64) / s);
    if !(0.0..1.0).contains(&cx) || !(0.0..1.0).contains(&cy) {
        return None;
    }
    let half = size / s / 2.0;
    let (x0, x1, y0, y1) = ((cx - half).max(0.0), (cx + half).min(1.0), (cy - half).max(0.0), (cy + half).min(1.0));
    let c = [(x0 + x1) / 2.0, (y0 + y1) / 2.0, x1 - x0, y1 - y0].map(|v| v as f32);
    Some(BoxTarget { cxcywh: c, class })
}

/// Builds the samples of one log from its labels (sorted by stamp or not),
/// its crops cut through `optics` (the log's camera against the model's
/// canonical camera; [`Optics::native`] cuts `crop_px` windows as they are).
#[allow(clippy::too_many_arguments)]
pub fn build_log_dataset<R: Read>(
    log: R,
    camera_topic: &str,
    labels: &[LabelRow],
    model: &ModelConfig,
    cfg: &DatasetConfig,
    optics: Optics,
    until_ns: Option<i64>,
    progress: &mut dyn FnMut(usize),
) -> Result<LogDataset> {
    if cfg.frame_stride == 0 || !(0.0..0.5).contains(&cfg.max_offset_fraction) {
        return Err(EstimatorError::config("frame_stride/max_offset_fraction", "need stride ≥ 1 and offset fraction in [0, 0.5)"));
    }
    if !(cfg.box_sigma_multiple.is_finite() && cfg.box_sigma_multiple >= 0.0 && cfg.min_box_px.is_finite() && cfg.min_box_px > 0.0) {
        return Err(EstimatorError::config("box_sigma_multiple/min_box_px", "need a finite σ multiple ≥ 0 and a positive smallest box"));
    }
    let [lo, hi] = cfg.zoom_range;
    if cfg.zoomed_positives_per_frame > 0 && !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo) {
        return Err(EstimatorError::config("zoom_range", format!("need 0 < min ≤ max, got {:?}", cfg.zoom_range)));
    }
    // The size class places the boxes; the light, known after the pass,
    // may move every box to the dark class of that size (below).
    let class = size_class(labels, &cfg.size_class_bounds_m, model.num_classes);
    let mut greys = Vec::new();
    let mut by_stamp: Vec<&LabelRow> = labels.iter().filter(|l| l.score >= cfg.min_label_score).collect();
    by_stamp.sort_by_key(|l| l.timestamp_ns);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut cues = CueTracker::new(cfg.cues.clone())?;
    let mut out = LogDataset {
        detection: Vec::new(),
        frames: Vec::new(),
        shape: Vec::new(),
        stats: DatasetStats::default(),
        class,
        median_grey: f64::NAN,
        optics,
    };
    // Native pixels across a window the model sees as `crop_px`.
    let s = optics.window_px;
    let to_canonical = |v: [f32; 6]| v.map(|c| optics.to_canonical(c));
    let mut labelled_seen = 0usize;
    let mut previous_labelled = false;
    for frame in CameraStream::new(log, camera_topic, None, until_ns) {
        let frame = match frame {
            Ok(f) => f,
            Err(EstimatorError::Image { .. }) => {
                out.stats.frames_skipped += 1;
                cues = CueTracker::new(cfg.cues.clone())?;
                continue;
            }
            Err(e) => return Err(e),
        };
        out.stats.frames_read += 1;
        progress(out.stats.frames_read);
        let view = frame.as_ref()?;
        greys.push(mean_grey(&view));
        cues.events(&view, None)?;
        let label = by_stamp.binary_search_by_key(&frame.timestamp_ns, |l| l.timestamp_ns).ok().map(|i| by_stamp[i]);
        let Some(label) = label else {
            if previous_labelled {
                cues.orb_state(&view, None)?;
            }
            previous_labelled = false;
            continue;
        };
        previous_labelled = true;
        let x2_orb = cues.orb_state(&view, Some(label.pixel))?.map(to_canonical);
        labelled_seen += 1;
        if !(labelled_seen - 1).is_multiple_of(cfg.frame_stride) {
            continue;
        }
        out.stats.frames_labelled += 1;
        out.stats.orb_states += usize::from(x2_orb.is_some());
        let size = box_side_px(label, cfg);
        let size = if size.is_finite() { size.min(s as f64) } else { cfg.min_box_px };
        let counts = cues.event_frame().counts().to_vec();
        let max_off = cfg.max_offset_fraction * s as f64;
        let offset_crop = |rng: &mut ChaCha8Rng| -> Option<(Rect, BoxTarget)> {
            let (dx, dy) = (rng.gen_range(-max_off..=max_off), rng.gen_range(-max_off..=max_off));
            let rect = window(label.pixel[0] + dx, label.pixel[1] + dy, s, view.width, view.height)?;
            box_in_crop(rect, label.pixel, size, class).map(|b| (rect, b))
        };
        for _ in 0..cfg.positives_per_frame {
            if let Some((rect, b)) = offset_crop(&mut rng) {
                out.detection.push(crop_sample(model, &view, &counts, rect, vec![b])?);
                out.stats.positives += 1;
            }
        }
        for _ in 0..cfg.zoomed_positives_per_frame {
            let [lo, hi] = cfg.zoom_range.map(f64::ln);
            let z = (lo + rng.gen_range(0.0..=1.0) * (hi - lo)).exp();
            let side = ((s as f64 / z).round() as usize).max(4);
            let off = cfg.max_offset_fraction * side as f64;
            let (dx, dy) = (rng.gen_range(-off..=off), rng.gen_range(-off..=off));
            let Some(rect) = window(label.pixel[0] + dx, label.pixel[1] + dy, side, view.width, view.height) else { continue };
            if let Some(b) = box_in_crop(rect, label.pixel, size, class) {
                out.detection.push(resampled_crop_sample(model, &view, &counts, rect, vec![b])?);
                out.stats.positives += 1;
            }
        }
        if let Some(head) = &model.shape_head {
            for _ in 0..cfg.shape_samples_per_frame {
                let j = SHAPE_CENTRE_JITTER * size;
                let centre = [label.pixel[0] + rng.gen_range(-j..=j), label.pixel[1] + rng.gen_range(-j..=j)];
                let side = size * rng.gen_range(-SHAPE_SCALE_JITTER..=SHAPE_SCALE_JITTER).exp();
                if let Some(crop) = shape_crop(head, view.rgb, view.width, view.height, centre, side) {
                    let box_side_px = optics.to_canonical(side as f32);
                    out.shape.push(ShapeSample { crop, size_class: class.min(head.size_classes - 1), box_side_px, weight: 1.0 });
                }
            }
        }
        let far = |c: [f64; 2]| (c[0] - label.pixel[0]).hypot(c[1] - label.pixel[1]) >= cfg.negative_exclusion_px;
        // Negatives on the cue blobs the online acquisition would window.
        let cue_blobs = [(cues.candidate_blobs()?, cfg.event_negatives_per_frame, false), (cues.foreground_blobs()?, cfg.foreground_negatives_per_frame, true)];
        for (blobs, limit, foreground) in cue_blobs {
            for blob in blobs.iter().filter(|b| far(b.centroid.map(f64::from))).take(limit) {
                if let Some(rect) = window(f64::from(blob.centroid[0]), f64::from(blob.centroid[1]), s, view.width, view.height)
                    && box_in_crop(rect, label.pixel, size, class).is_none()
                {
                    out.detection.push(crop_sample(model, &view, &counts, rect, Vec::new())?);
                    *if foreground { &mut out.stats.foreground_negatives } else { &mut out.stats.event_negatives } += 1;
                }
            }
        }
        for _ in 0..cfg.random_negatives_per_frame {
            for _attempt in 0..8 {
                let c = [rng.gen_range(0.0..view.width as f64), rng.gen_range(0.0..view.height as f64)];
                let Some(rect) = window(c[0], c[1], s, view.width, view.height) else { break };
                if far(c) && box_in_crop(rect, label.pixel, size, class).is_none() {
                    out.detection.push(crop_sample(model, &view, &counts, rect, Vec::new())?);
                    out.stats.random_negatives += 1;
                    break;
                }
            }
        }
        if let Some((rect, b)) = offset_crop(&mut rng) {
            out.frames.push(LabelledFrame {
                label: label.clone(),
                x2_orb,
                probe: crop_sample(model, &view, &counts, rect, vec![b])?,
                probe_origin_px: [rect.x as f32, rect.y as f32].map(|c| optics.to_canonical(c)),
                box_size_px: optics.to_canonical(size as f32),
            });
        }
    }
    greys.sort_by(f64::total_cmp);
    out.median_grey = greys.get(greys.len() / 2).copied().unwrap_or(f64::NAN);
    out.class = log_class(class, out.median_grey, cfg, model.num_classes);
    if out.class != class {
        let probes = out.frames.iter_mut().map(|f| &mut f.probe);
        for b in out.detection.iter_mut().chain(probes).flat_map(|s| s.boxes.iter_mut()) {
            b.class = out.class;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_are_clipped_to_the_crop_and_need_the_centre_inside() {
        let r = Rect::new(100, 50, 64, 64);
        let b = box_in_crop(r, [132.0, 82.0], 8.0, 0).unwrap();
        assert!((b.cxcywh[0] - 0.5).abs() < 1e-6 && (b.cxcywh[2] - 0.125).abs() < 1e-6);
        let edge = box_in_crop(r, [101.0, 60.0], 8.0, 0).unwrap();
        assert!(edge.cxcywh[0] - edge.cxcywh[2] / 2.0 >= 0.0 && edge.cxcywh[2] < 0.125);
        assert!(box_in_crop(r, [99.0, 60.0], 8.0, 0).is_none());
        assert_eq!(box_in_crop(r, [132.0, 82.0], 8.0, 1).unwrap().class, 1);
    }

    fn with_extent(extent_m: f64) -> LabelRow {
        crate::test_label(0, [0.0; 3], extent_m)
    }

    #[test]
    fn the_size_class_follows_the_median_lidar_extent() {
        let bounds = [0.8];
        let small: Vec<LabelRow> = [0.4, 0.45, 1.3, 0.5, f64::NAN].map(with_extent).into();
        let large: Vec<LabelRow> = [1.2, 1.3, 0.4, 1.25].map(with_extent).into();
        assert_eq!(size_class(&small, &bounds, 2), 0, "one outlier does not move the median");
        assert_eq!(size_class(&large, &bounds, 2), 1);
        assert_eq!(size_class(&large, &bounds, 1), 0, "capped at the model's last class");
        assert_eq!(size_class(&[with_extent(f64::NAN)], &bounds, 2), 0, "no extent: class 0");
        assert_eq!(size_class(&[], &bounds, 2), 0);
    }

    #[test]
    fn a_zoomed_crop_is_resampled_to_the_model_side_with_its_box_scaled() {
        // A 64 × 64 frame, dark but for a bright 6 × 6 square at (29..35, 29..35)
        // and one event pixel at (33, 33).
        let (w, h) = (64, 64);
        let mut rgb = vec![10u8; 3 * w * h];
        for y in 29..35 {
            for x in 29..35 {
                rgb[3 * (y * w + x)..3 * (y * w + x) + 3].fill(250);
            }
        }
        let gray = vec![10u8; w * h];
        let mut counts = vec![0i8; w * h];
        counts[33 * w + 33] = 4;
        let frame = FrameRef::new(0, w, h, &gray, &rgb).unwrap();
        let cfg = ModelConfig::tiny(uavcast_model::EncoderKind::Mamba); // 16-px crops
        // A 32-px window (zoom 0.5) about the square's centre.
        let rect = window(32.0, 32.0, 32, w, h).unwrap();
        let b = box_in_crop(rect, [32.0, 32.0], 6.0, 0).unwrap();
        assert!((b.cxcywh[2] - 6.0 / 32.0).abs() < 1e-6, "box in the window's units: {:?}", b.cxcywh);
        let sample = resampled_crop_sample(&cfg, &frame, &counts, rect, vec![b]).unwrap();
        let n = cfg.crop_px;
        assert_eq!((sample.rgb.len(), sample.event.len()), (3 * n * n, n * n));
        let red = |x: usize, y: usize| sample.rgb[y * n + x];
        assert!(red(8, 8) > 0.5 && red(0, 0) < -0.8 && red(15, 15) < -0.8, "the square shrinks to the crop's centre");
        assert_eq!(sample.event.iter().filter(|&&e| e != 0.0).count(), 1, "nearest-neighbour events keep one pixel");
    }

    #[test]
    fn dark_logs_get_the_dark_class_of_their_size_when_the_model_has_one() {
        let cfg = DatasetConfig::default();
        assert_eq!((log_class(0, 15.0, &cfg, 4), log_class(1, 15.0, &cfg, 4)), (2, 3));
        assert_eq!((log_class(0, 133.0, &cfg, 4), log_class(1, 133.0, &cfg, 4)), (0, 1));
        assert_eq!(log_class(1, 15.0, &cfg, 2), 1, "no room for light classes: size only");
        assert_eq!(log_class(0, f64::NAN, &cfg, 4), 0, "no frames: day");
        assert_eq!(log_class(1, 15.0, &DatasetConfig { night_below_grey: None, ..cfg }, 4), 1);
    }
}

#[cfg(test)]
mod shape_weight_tests {
    use super::{ShapeSample, balance_shape_weights};

    fn sample(size_class: usize, box_side_px: f32) -> ShapeSample {
        ShapeSample { crop: Vec::new(), size_class, box_side_px, weight: 1.0 }
    }

    #[test]
    fn within_each_size_bin_the_classes_weigh_the_same_and_a_one_class_bin_nothing() {
        let mut s: Vec<ShapeSample> = (0..10).map(|_| sample(0, 10.0)).chain((0..30).map(|_| sample(1, 12.0))).collect();
        s.extend((0..5).map(|_| sample(0, 3.0)));
        balance_shape_weights(&mut s);
        let total = |c: usize, lo: f32, hi: f32| s.iter().filter(|x| x.size_class == c && (lo..hi).contains(&x.box_side_px)).map(|x| x.weight).sum::<f32>();
        assert!((total(0, 9.0, 14.0) - total(1, 9.0, 14.0)).abs() < 1e-4);
        assert_eq!(total(0, 0.0, 6.0), 0.0);
        let kept: Vec<f32> = s.iter().map(|x| x.weight).filter(|w| *w > 0.0).collect();
        assert!((kept.iter().sum::<f32>() / kept.len() as f32 - 1.0).abs() < 1e-5);
        let mut one: Vec<ShapeSample> = (0..4).map(|i| sample(0, 3.0 + 5.0 * i as f32)).collect();
        one[0].weight = 0.3;
        balance_shape_weights(&mut one);
        assert!(one.iter().all(|x| x.weight == 1.0));
    }
}
