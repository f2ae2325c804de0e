//! Image-space motion cues near the projected track: ORB motion states and
//! event-blob motion (uavcast-vision), from a second pass over the camera
//! topic.
//!
//! Every decoded frame feeds an [`EventSimulator`], whose event frame `E_k`
//! holds the log-intensity changes from frame `k−1` to `k`. Where the caller
//! expects the drone (a [`Crop`] around the projected track, wide enough for
//! the calibration and clock errors still unknown):
//!
//! * **ORB** (the paper's cue): oriented FAST + rotated BRIEF on the crop,
//!   matched with cross-check across frames `k, k+1, k+2` — the paper's
//!   `X2_ORB = [o, w, (o'' − 2o' + o)/Δt²]` ([`motion_states`]). Keypoints
//!   are integer pixels, so matches that move less than
//!   `min_orb_motion_px` are background jitter and dropped.
//! * **Events**: a moving target darkens the pixels it arrives on and
//!   brightens those it leaves (or the reverse), so its blob in `E_k` holds
//!   both polarities in equal measure, arranged symmetrically about its
//!   position at the *middle* of the interval: the event-weighted centroid is
//!   the target's position at `(t_{k−1} + t_k)/2`, for fast motion (two lobes,
//!   linked by a radius that follows the expected motion) as for slow (two
//!   crescents). For a dark target (its OFF lobe leads) the weights are the
//!   events of this interval's change alone (`interval_centroid`,
//!   `LabelConfig::event_interval_centroid`): the event frame's pixels also
//!   fire on the remainders their references carry, as an edge darkens over
//!   several frames, and that centroid trails the mid-interval position. A
//!   light (its ON lobe leads) keeps the event frame's centroid (see
//!   `event_cues`). Blobs of `E_k` and `E_{k+1}` paired as mutual nearest
//!   (within the expected motion) give the velocity over `t_{k−1} … t_{k+1}`.
//!   Blobs of one polarity only (edges of a brightness change, noise) are
//!   not targets. The contrast threshold is set from the sensor noise, like
//!   an event camera's bias: five robust σ of the log-intensity change
//!   between the first two consecutive frames (never below the simulator's
//!   default), so a noisy night image does not drown the crop in events; a
//!   crop with more blobs than `max_event_blobs` is noise and gives none.
//! * **Appearance blobs** ([`crate::blob`]) at the size the LiDAR track
//!   predicts, for a drone that does not move in the image (hovering, or
//!   flying along the line of sight): position at `t_k`, velocity from the
//!   nearest blob of the same polarity in frame `k+1`.

use std::collections::VecDeque;
use std::io::Read;

use nalgebra::Vector2;
use uavcast_log::{LogReader, RosMessage, DEFAULT_REORDER_DEPTH};
use uavcast_vision::events::{BlobConfig, EventBlob, EventConfig, EventFrame, EventSimulator, match_blobs};
use uavcast_vision::orb::{Features, FlowConfig, MatchConfig, Orb, OrbConfig, ScoreType, StampedFeatures, motion_states};
use uavcast_vision::{GrayView, Rect};

use crate::blob::{Blob, find_blobs};
use crate::ingest::Counting;
use crate::{LabelConfig, LabelError, Progress, Stage};

/// Where an image motion came from, which also fixes its time stencil.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum CueSource {
    /// A keypoint matched through frames `k, k+1, k+2`: position at `t_k`,
    /// velocity `(o_{k+1} − o_k)/(t_{k+1} − t_k)`, acceleration the second
    /// difference over the three frames.
    Orb,
    /// An event blob of `E_k` paired with one of `E_{k+1}`: position at
    /// `(t_{k−1} + t_k)/2`, velocity over `t_{k−1} … t_{k+1}`.
    Event,
    /// A centre–surround blob at frame `k` linked to one at `k+1`:
    /// position at `t_k`, velocity `(b_{k+1} − b_k)/(t_{k+1} − t_k)`.
    Blob,
}

/// One observed image motion attached to camera frame `k`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageMotion {
    pub source: CueSource,
    /// Position, px (at the time the source's stencil says).
    pub position_px: Vector2<f64>,
    pub velocity_px_per_s: Vector2<f64>,
    /// ORB only, px/s².
    pub acceleration_px_per_s2: Option<Vector2<f64>>,
    /// Events: the blob's larger box side less the motion over the
    /// interval (the target's own extent); ORB: 0. px.
    pub size_px: f64,
    /// Brighter than its surround (an appearance blob of positive
    /// contrast; an event blob whose brightening lobe leads its motion):
    /// by night the drone's lights, which sit on its arms, not at its
    /// centre (see `AlignParams::light_offset_sigma_m`). ORB: false.
    pub bright: bool,
}

/// A cue's pixel σ: 1 px plus `size_fraction` of the drone's size there —
/// the cue's own extent when it has one (an event blob), else the drone's
/// projected size (NaN or negative: unknown, 0) — since a keypoint, light or
/// blob sits somewhere on the silhouette, px.
pub(crate) fn cue_sigma_px(cue_size_px: f64, drone_size_px: f64, size_fraction: f64) -> f64 {
    let size = if cue_size_px > 0.0 { cue_size_px } else { drone_size_px.max(0.0) };
    1.0 + size_fraction * if size.is_finite() { size } else { 0.0 }
}

/// Where to look in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crop {
    pub rect: Rect,
    /// Expected image motion per frame interval, px (links event lobes).
    pub motion_px: f64,
    /// Expected size of the drone, px (NaN: unknown, no appearance cue).
    pub size_px: f64,
}

/// The cues of every camera frame, indexed like the stamps.
#[derive(Clone, Debug, Default)]
pub struct Cues {
    pub frames: Vec<Vec<ImageMotion>>,
    /// Frames decoded, and frames that failed to decode.
    pub decoded: usize,
    pub failed: usize,
    /// Time spent in ORB (extraction and matching), s.
    pub orb_seconds: f64,
    /// Crops ORB ran on.
    pub orb_crops: usize,
    /// The event contrast threshold chosen from the noise, log units.
    pub event_threshold: f32,
    /// Mean of the decoded frames (the static camera's background), row
    /// major, and its size; empty without frames.
    pub background: Vec<f32>,
    pub background_size: (usize, usize),
}

struct Held {
    index: usize,
    stamp_ns: i64,
    features: Option<Features>,
    /// Two-polarity blobs of `E_k` in the crop, image coordinates.
    blobs: Vec<EventBlob>,
    /// Per blob, its centroid from this interval's change alone
    /// ([`interval_centroid`]; `None`: not computed).
    interval_centroids: Vec<Option<[f32; 2]>>,
    /// Appearance blobs in the crop.
    appearance: Vec<Blob>,
    /// Expected motion per frame, px.
    motion_px: f64,
}

fn orb_config(config: &LabelConfig) -> OrbConfig {
    OrbConfig {
        n_features: config.orb_features,
        scale_factor: 1.2,
        // Drones are small: the full-resolution level is where they are.
        n_levels: 1,
        edge_threshold: uavcast_vision::orb::MIN_EDGE_THRESHOLD,
        fast_threshold: config.orb_fast_threshold,
        score: ScoreType::Harris,
    }
}

/// Five robust σ of the per-pixel log-intensity change between two
/// consecutive frames (a sparse grid of pixels), clamped to
/// [default, 2] log units.
fn noise_threshold(simulator: &EventSimulator, a: &image::GrayImage, b: &image::GrayImage) -> f32 {
    let default = EventConfig::default().positive_threshold;
    let mut d: Vec<f32> = a
        .pixels()
        .zip(b.pixels())
        .step_by(7)
        .map(|(p, q)| (simulator.log_intensity(q.0[0]) - simulator.log_intensity(p.0[0])).abs())
        .collect();
    if d.is_empty() {
        return default;
    }
    let mid = d.len() / 2;
    d.select_nth_unstable_by(mid, f32::total_cmp);
    (5.0 * 1.4826 * d[mid]).clamp(default, 2.0)
}

/// The two-polarity blobs of an event frame inside a crop, in image
/// coordinates (none when the crop holds more than `max_blobs`: noise).
fn target_blobs(events: &EventFrame, crop: &Crop, max_blobs: usize) -> Vec<EventBlob> {
    let Ok(part) = events.crop(crop.rect) else { return Vec::new() };
    let link = (crop.motion_px.ceil() as usize + 1).clamp(1, 12);
    let config = BlobConfig { link_radius: link, min_pixels: 2 };
    let (dx, dy) = (crop.rect.x, crop.rect.y);
    let all = part.blobs(&config).unwrap_or_default();
    if all.len() > max_blobs {
        return Vec::new();
    }
    all.into_iter()
        .filter(|b| {
            let (p, n) = (b.positive_events, b.negative_events);
            p.min(n) * 4 >= p.max(n)
        })
        .map(|mut b| {
            b.bbox = Rect::new(b.bbox.x + dx, b.bbox.y + dy, b.bbox.width, b.bbox.height);
            b.centroid = [b.centroid[0] + dx as f32, b.centroid[1] + dy as f32];
            b.positive_centroid = b.positive_centroid.map(|c| [c[0] + dx as f32, c[1] + dy as f32]);
            b.negative_centroid = b.negative_centroid.map(|c| [c[0] + dx as f32, c[1] + dy as f32]);
            b
        })
        .collect()
}

/// The centroid of an event blob from this interval's log-intensity change
/// alone: over the blob's box (one pixel wider), each pixel weighs
/// `floor(|L_k − L_{k−1}| / C)`, the events the change from frame `k−1` to
/// `k` makes without the reference's carried remainder. `None` without any.
fn interval_centroid(simulator: &EventSimulator, previous: &image::GrayImage, current: &image::GrayImage, blob: &EventBlob) -> Option<[f32; 2]> {
    let c = simulator.config().positive_threshold.min(simulator.config().negative_threshold);
    if !(c > 0.0) || previous.dimensions() != current.dimensions() {
        return None;
    }
    let (w, h) = (current.width() as usize, current.height() as usize);
    let r = blob.bbox;
    let (x0, y0) = (r.x.saturating_sub(1), r.y.saturating_sub(1));
    let (x1, y1) = ((r.x + r.width + 1).min(w), (r.y + r.height + 1).min(h));
    let (mut sw, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
    for y in y0..y1 {
        for x in x0..x1 {
            let a = simulator.log_intensity(previous.as_raw()[y * w + x]);
            let b = simulator.log_intensity(current.as_raw()[y * w + x]);
            let n = ((b - a).abs() / c).floor();
            if n >= 1.0 {
                sw += f64::from(n);
                sx += f64::from(n) * x as f64;
                sy += f64::from(n) * y as f64;
            }
        }
    }
    (sw > 0.0).then(|| [(sx / sw) as f32, (sy / sw) as f32])
}

/// Second pass: decodes the camera frames near the predicted track and
/// collects their cues. `crop_of(k)` says where to look in frame `k`
/// (`None`: the drone is not expected there). `stamps_ns` are the first
/// pass's stamps, sorted.
pub(crate) fn collect_cues<R: Read>(
    log: R,
    total_bytes: u64,
    camera_topic: &str,
    stamps_ns: &[i64],
    crop_of: &(dyn Fn(usize) -> Option<Crop> + Sync),
    config: &LabelConfig,
    progress: &mut dyn FnMut(Progress),
) -> Result<Cues, LabelError> {
    let n = stamps_ns.len();
    let wanted = |k: usize| (k.saturating_sub(2)..=(k + 2).min(n.saturating_sub(1))).any(|j| crop_of(j).is_some());
    let mut pass = CameraPass::new(n, crop_of, config)?;
    let count = std::rc::Rc::new(std::cell::Cell::new(0u64));
    let reader = LogReader::new(Counting { inner: log, count: count.clone() }).with_topics([camera_topic.to_owned()]);
    let mut last_report = 0u64;
    // Decoding is the larger half of a frame's work and needs nothing but
    // the message: it runs on its own thread, a few frames ahead of the
    // cues (`DECODE_AHEAD` messages queued), which see the frames in the
    // order read. The decoded queue is unbounded but holds at most the
    // messages in flight, since a message is only sent after the frames
    // already decoded have been handled.
    const DECODE_AHEAD: usize = 3;
    std::thread::scope(|scope| -> Result<(), LabelError> {
        let (raw_tx, raw_rx) = std::sync::mpsc::sync_channel::<(usize, i64, RosMessage)>(DECODE_AHEAD);
        let (gray_tx, gray_rx) = std::sync::mpsc::channel::<(usize, i64, Option<image::GrayImage>)>();
        scope.spawn(move || {
            for (k, stamp_ns, message) in raw_rx {
                let image = match &message {
                    RosMessage::CompressedImage(m) => m.to_dynamic_image(),
                    RosMessage::Image(m) => m.to_dynamic_image(),
                    _ => continue,
                };
                if gray_tx.send((k, stamp_ns, image.ok().map(|i| crate::luma::to_luma8(&i)))).is_err() {
                    return;
                }
            }
        });
        for item in reader.stamp_ordered(DEFAULT_REORDER_DEPTH) {
            let Ok(message) = item else { continue };
            let stamp_ns = message.message.stamp_ns();
            let Ok(k) = stamps_ns.binary_search(&stamp_ns) else { continue };
            if !wanted(k) || !matches!(message.message, RosMessage::CompressedImage(_) | RosMessage::Image(_)) {
                continue;
            }
            if raw_tx.send((k, stamp_ns, message.message)).is_err() {
                break;
            }
            while let Ok((k, stamp_ns, gray)) = gray_rx.try_recv() {
                pass.frame(k, stamp_ns, gray)?;
            }
            let done = count.get();
            if done - last_report > (1 << 22) {
                last_report = done;
                progress(Progress { stage: Stage::ReadingCamera, done, total: total_bytes });
            }
        }
        drop(raw_tx);
        for (k, stamp_ns, gray) in gray_rx {
            pass.frame(k, stamp_ns, gray)?;
        }
        Ok(())
    })?;
    progress(Progress { stage: Stage::ReadingCamera, done: total_bytes, total: total_bytes });
    Ok(pass.finish())
}

/// The camera pass's state across frames: the event camera, the ORB
/// extractor, the last three frames' features and blobs, and the cues so far.
struct CameraPass<'a> {
    cues: Cues,
    crop_of: &'a (dyn Fn(usize) -> Option<Crop> + Sync),
    config: &'a LabelConfig,
    orb: Orb,
    flow: FlowConfig,
    simulator: EventSimulator,
    /// The first decoded frame, kept until the noise calibration.
    first: Option<(usize, image::GrayImage)>,
    calibrated: bool,
    held: VecDeque<Held>,
    last_index: Option<usize>,
    /// The previous decoded frame (consecutive to the next one, else cleared).
    previous_gray: Option<image::GrayImage>,
}

impl<'a> CameraPass<'a> {
    fn new(n: usize, crop_of: &'a (dyn Fn(usize) -> Option<Crop> + Sync), config: &'a LabelConfig) -> Result<Self, LabelError> {
        Ok(Self {
            cues: Cues { frames: vec![Vec::new(); n], ..Cues::default() },
            crop_of,
            config,
            orb: Orb::new(orb_config(config)).map_err(|e| LabelError::config("orb_features", e.to_string()))?,
            flow: FlowConfig { matching: MatchConfig::default(), max_displacement_px: Some(config.max_crop_half_px as f32) },
            simulator: EventSimulator::new(EventConfig::default()).map_err(|e| LabelError::Log(e.to_string()))?,
            first: None,
            calibrated: false,
            held: VecDeque::new(),
            last_index: None,
            previous_gray: None,
        })
    }

    /// Frame `k` (stamped `stamp_ns`), decoded to grey, or `None` where it
    /// failed to decode.
    fn frame(&mut self, k: usize, stamp_ns: i64, gray: Option<image::GrayImage>) -> Result<(), LabelError> {
        let Some(gray) = gray else {
            self.cues.failed += 1;
            return Ok(());
        };
        let config = self.config;
        let cues = &mut self.cues;
        cues.decoded += 1;
        let (w, h) = (gray.width() as usize, gray.height() as usize);
        if cues.background.is_empty() {
            cues.background = vec![0.0; w * h];
            cues.background_size = (w, h);
        }
        if cues.background_size == (w, h) {
            for (acc, p) in cues.background.iter_mut().zip(gray.as_raw()) {
                *acc += f32::from(*p);
            }
        }
        let view = GrayView::try_from_image(&gray)
            .map_err(|e| LabelError::Image { timestamp_ns: stamp_ns, problem: e.to_string() })?;
        // A gap in the decoded sequence restarts the event camera and the chains.
        if self.last_index.is_none_or(|j| j + 1 != k) {
            self.simulator.reset();
            self.held.clear();
            self.previous_gray = None;
        }
        self.last_index = Some(k);
        if !self.calibrated {
            match &self.first {
                Some((j, previous)) if *j + 1 == k => {
                    let threshold = noise_threshold(&self.simulator, previous, &gray);
                    let events = EventConfig { positive_threshold: threshold, negative_threshold: threshold, ..EventConfig::default() };
                    self.simulator = EventSimulator::new(events).map_err(|e| LabelError::Log(e.to_string()))?;
                    let pv = GrayView::try_from_image(previous)
                        .map_err(|e| LabelError::Image { timestamp_ns: stamp_ns, problem: e.to_string() })?;
                    let _ = self.simulator.step(pv);
                    self.calibrated = true;
                    cues.event_threshold = threshold;
                }
                _ => self.first = Some((k, gray.clone())),
            }
        }
        let events = self.simulator.step(view).ok();
        let mut h = Held {
            index: k,
            stamp_ns,
            features: None,
            blobs: Vec::new(),
            interval_centroids: Vec::new(),
            appearance: Vec::new(),
            motion_px: 0.0,
        };
        if let Some(crop) = (self.crop_of)(k) {
            let t0 = std::time::Instant::now();
            h.features = self.orb.detect_and_compute_roi(view, crop.rect).ok();
            cues.orb_seconds += t0.elapsed().as_secs_f64();
            cues.orb_crops += 1;
            h.motion_px = crop.motion_px;
            if crop.size_px.is_finite() {
                h.appearance = find_blobs(&view, crop.rect, crop.size_px, config.blob_min_snr, config.max_blobs_per_crop);
            }
            if let Some(ev) = &events {
                // The first frame after a restart has no events.
                if self.held.back().is_some() {
                    h.blobs = target_blobs(ev, &crop, config.max_event_blobs);
                    if let Some(previous) = self.previous_gray.as_ref().filter(|_| config.event_interval_centroid) {
                        h.interval_centroids = h.blobs.iter().map(|b| interval_centroid(&self.simulator, previous, &gray, b)).collect();
                    }
                }
            }
        }
        self.previous_gray = Some(gray);
        let held = &mut self.held;
        held.push_back(h);
        if held.len() > 3 {
            held.pop_front();
        }
        if held.len() >= 2 {
            appearance_cues(&held[held.len() - 2], &held[held.len() - 1], config, cues);
        }
        if held.len() == 3 {
            orb_cues(held, &self.flow, config, cues);
            event_cues(held, config, cues);
        }
        Ok(())
    }

    fn finish(mut self) -> Cues {
        if self.cues.decoded > 0 {
            let inv = 1.0 / self.cues.decoded as f32;
            self.cues.background.iter_mut().for_each(|v| *v *= inv);
        }
        self.cues
    }
}

/// ORB states of the oldest of three consecutive held frames.
fn orb_cues(held: &VecDeque<Held>, flow: &FlowConfig, config: &LabelConfig, cues: &mut Cues) {
    let (a, b, c) = (&held[0], &held[1], &held[2]);
    let (Some(fa), Some(fb), Some(fc)) = (&a.features, &b.features, &c.features) else { return };
    let t0 = std::time::Instant::now();
    let frames = [
        StampedFeatures { timestamp_ns: a.stamp_ns, features: fa },
        StampedFeatures { timestamp_ns: b.stamp_ns, features: fb },
        StampedFeatures { timestamp_ns: c.stamp_ns, features: fc },
    ];
    let Ok(states) = motion_states(frames, flow) else { return };
    cues.orb_seconds += t0.elapsed().as_secs_f64();
    for s in states {
        let w = Vector2::new(f64::from(s.displacement_px[0]), f64::from(s.displacement_px[1]));
        if w.norm() < config.min_orb_motion_px {
            continue;
        }
        cues.frames[a.index].push(ImageMotion {
            source: CueSource::Orb,
            position_px: Vector2::new(f64::from(s.position_px[0]), f64::from(s.position_px[1])),
            velocity_px_per_s: Vector2::new(f64::from(s.velocity_px_per_s[0]), f64::from(s.velocity_px_per_s[1])),
            acceleration_px_per_s2: Some(Vector2::new(
                f64::from(s.acceleration_px_per_s2[0]),
                f64::from(s.acceleration_px_per_s2[1]),
            )),
            size_px: 0.0,
            bright: false,
        });
    }
}

/// Event motion at the middle of three held frames `k−1, k, k+1`: blobs of
/// `E_k` paired with blobs of `E_{k+1}`.
fn event_cues(held: &VecDeque<Held>, config: &LabelConfig, cues: &mut Cues) {
    let (prev, cur, next) = (&held[0], &held[1], &held[2]);
    let span_s = (next.stamp_ns - prev.stamp_ns) as f64 * 1e-9;
    if span_s <= 0.0 || cur.blobs.is_empty() || next.blobs.is_empty() {
        return;
    }
    let reach = 2.0 * cur.motion_px.max(next.motion_px) + config.blob_link_px;
    for m in match_blobs(&cur.blobs, &next.blobs, reach as f32) {
        let b = &cur.blobs[m.previous];
        let d = Vector2::new(f64::from(m.displacement_px[0]), f64::from(m.displacement_px[1]));
        if d.norm() < config.min_event_motion_px {
            continue;
        }
        // Centroids sit mid-interval, so the displacement spans half of
        // each interval around frame k.
        let velocity = d / (0.5 * span_s);
        let swept = b.bbox.width.max(b.bbox.height) as f64;
        // A bright target brightens the pixels it arrives on: its ON lobe leads.
        let bright = match (b.positive_centroid, b.negative_centroid) {
            (Some(p), Some(n)) => Vector2::new(f64::from(p[0] - n[0]), f64::from(p[1] - n[1])).dot(&d) > 0.0,
            _ => false,
        };
        // A dark target's position: the centroid of this interval's own
        // change (see the module docs). A light keeps the event frame's: it
        // sits off the airframe's centre anyway, and where it leads the
        // centre the trailing centroid offsets part of that (measured: with
        // this interval's centroid for lights too, seed 9's night M300 clock
        // went 31.8 → 40.6 ms off and its median 1.18 → 1.31 px; the lights'
        // offset is in the clock σ, `AlignParams::light_offset_sigma_m`).
        let centroid = if bright { b.centroid } else { cur.interval_centroids.get(m.previous).copied().flatten().unwrap_or(b.centroid) };
        cues.frames[cur.index].push(ImageMotion {
            source: CueSource::Event,
            position_px: Vector2::new(f64::from(centroid[0]), f64::from(centroid[1])),
            velocity_px_per_s: velocity,
            acceleration_px_per_s2: None,
            size_px: (swept - d.norm()).max(1.0),
            bright,
        });
    }
}

/// Appearance blobs of frame `k` linked to the nearest blob of the same
/// polarity in frame `k+1` (within the expected motion plus a few pixels).
fn appearance_cues(cur: &Held, next: &Held, config: &LabelConfig, cues: &mut Cues) {
    let dt = (next.stamp_ns - cur.stamp_ns) as f64 * 1e-9;
    if dt <= 0.0 {
        return;
    }
    let reach = cur.motion_px.max(next.motion_px) * 2.0 + config.blob_link_px;
    for b in &cur.appearance {
        let nearest = next
            .appearance
            .iter()
            .filter(|o| o.contrast.signum() == b.contrast.signum())
            .map(|o| (o, (o.position_px - b.position_px).norm()))
            .min_by(|x, y| x.1.total_cmp(&y.1));
        let Some((o, d)) = nearest else { continue };
        if d > reach {
            continue;
        }
        cues.frames[cur.index].push(ImageMotion {
            source: CueSource::Blob,
            position_px: b.position_px,
            velocity_px_per_s: (o.position_px - b.position_px) / dt,
            acceleration_px_per_s2: None,
            size_px: 0.0,
            bright: b.contrast > 0.0,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A camera topic of seven frames, the fourth corrupt: the decoder
    /// thread hands every wanted frame back once, and the corrupt one is
    /// counted, not decoded.
    #[test]
    fn the_camera_pass_decodes_every_wanted_frame_once_and_counts_the_corrupt() {
        use uavcast_log::{CompressedImage, Encoding, Header, LogWriter};
        let stamps_ns: Vec<i64> = (0..7).map(|k| 1_000_000_000 + k * 33_000_000).collect();
        let mut writer = LogWriter::new(std::io::Cursor::new(Vec::new()), Encoding::Ros2Cdr).unwrap();
        for (k, &stamp_ns) in stamps_ns.iter().enumerate() {
            let data = if k == 3 {
                b"\xff\xd8 not a jpeg".to_vec()
            } else {
                let mut g = image::GrayImage::from_pixel(64, 48, image::Luma([200]));
                for y in 20..24 {
                    for x in 10 + 3 * k as u32..14 + 3 * k as u32 {
                        g.put_pixel(x, y, image::Luma([30]));
                    }
                }
                let mut png = std::io::Cursor::new(Vec::new());
                image::DynamicImage::ImageLuma8(g).write_to(&mut png, image::ImageFormat::Png).unwrap();
                png.into_inner()
            };
            let header = Header { stamp_ns, frame_id: "cam0".into(), ..Header::default() };
            let message = RosMessage::CompressedImage(CompressedImage { header, format: "png".into(), data });
            writer.write("/cam0/image/compressed", stamp_ns as u64, &message).unwrap();
        }
        let bytes = writer.finish().unwrap().into_inner();
        // A crop on every frame: all seven are wanted.
        let crop = Crop { rect: Rect::new(4, 4, 56, 40), motion_px: 3.0, size_px: 4.0 };
        let config = LabelConfig::default();
        let all = |_k: usize| Some(crop);
        let cues = collect_cues(std::io::Cursor::new(&bytes), bytes.len() as u64, "/cam0/image/compressed", &stamps_ns, &all, &config, &mut |_| {})
            .unwrap();
        assert_eq!((cues.decoded, cues.failed, cues.orb_crops), (6, 1, 6));
        assert_eq!(cues.background_size, (64, 48));
        // The mean of six frames of 200 grey with a dark square: bright where no square passed.
        assert!((cues.background[0] - 200.0).abs() < 1e-3, "{}", cues.background[0]);
        let first_two = |k: usize| (k <= 1).then_some(crop);
        let cues = collect_cues(std::io::Cursor::new(&bytes), bytes.len() as u64, "/cam0/image/compressed", &stamps_ns, &first_two, &config, &mut |_| {})
            .unwrap();
        // Wanted: frames within two of a crop, 0..=3; frame 3 is the corrupt one.
        assert_eq!((cues.decoded, cues.failed, cues.orb_crops), (3, 1, 2));
    }

    /// A dark 3×3 square on a bright background moving 5 px per frame: the
    /// blob of `E_k` (two lobes) is centred halfway between its positions
    /// at frames k−1 and k.
    #[test]
    fn event_blob_centroid_is_the_mid_interval_position() {
        let frame = |x0: usize| {
            let mut g = image::GrayImage::from_pixel(60, 20, image::Luma([200]));
            for y in 8..11 {
                for x in x0..x0 + 3 {
                    g.put_pixel(x as u32, y, image::Luma([40]));
                }
            }
            g
        };
        let mut sim = EventSimulator::new(EventConfig::default()).unwrap();
        sim.step(GrayView::try_from_image(&frame(10)).unwrap()).unwrap();
        let ek = sim.step(GrayView::try_from_image(&frame(15)).unwrap()).unwrap();
        let crop = Crop { rect: Rect::new(2, 1, 50, 18), motion_px: 5.0, size_px: 3.0 };
        let blobs = target_blobs(&ek, &crop, 10);
        assert_eq!(blobs.len(), 1, "the two lobes are linked: {blobs:?}");
        // Square centres at x = 11 and 16: the midpoint is 13.5, y = 9.
        assert!((blobs[0].centroid[0] - 13.5).abs() < 1e-4 && (blobs[0].centroid[1] - 9.0).abs() < 1e-4, "{blobs:?}");
        // Unlinked (radius 1) they are two one-polarity blobs: no target.
        let crop = Crop { rect: Rect::new(2, 1, 50, 18), motion_px: 0.0, size_px: 3.0 };
        assert!(target_blobs(&ek, &crop, 10).is_empty());
    }

    /// A dark drone with soft edges (a 3-px ramp, as the lens blurs it)
    /// moving 1.3 px a frame: an edge pixel darkens over several frames, and
    /// fires once the change its reference has carried passes the threshold,
    /// so the event frame's centroid trails the mid-interval position; the
    /// interval's own change is symmetric about it.
    #[test]
    fn the_interval_centroid_does_not_trail_a_soft_edged_target() {
        const NOISE: f64 = 8.0;
        let (length, ramp, speed) = (7.0, 3.0, 1.3);
        let left = |k: usize| 10.0 + speed * k as f64;
        // Sensor noise, ±NOISE grey levels, from a fixed-seed generator.
        let noise = std::cell::Cell::new(0x2545_f491_4f6c_dd1du64);
        let jitter = || {
            let mut z = noise.get();
            z ^= z << 13;
            z ^= z >> 7;
            z ^= z << 17;
            noise.set(z);
            (z % 1000) as f64 / 1000.0 - 0.5
        };
        let frame = |k: usize| {
            let x0 = left(k);
            let mut g = image::GrayImage::from_pixel(80, 12, image::Luma([200]));
            for x in 0..80 {
                let u = x as f64 - x0;
                let cover = ((u + ramp / 2.0) / ramp).clamp(0.0, 1.0).min(((length - u) + ramp / 2.0) / ramp).clamp(0.0, 1.0);
                for y in 4..8 {
                    g.put_pixel(x, y, image::Luma([(200.0 - 160.0 * cover + NOISE * 2.0 * jitter()).round() as u8]));
                }
            }
            g
        };
        let mut sim = EventSimulator::new(EventConfig::default()).unwrap();
        // A link radius that joins the two crescents, 7 px apart.
        let crop = Crop { rect: Rect::new(1, 1, 78, 10), motion_px: 7.0, size_px: 7.0 };
        let (mut trail_frame, mut trail_interval, mut n) = (0.0, 0.0, 0.0);
        let mut previous = frame(0);
        sim.step(GrayView::try_from_image(&previous).unwrap()).unwrap();
        for k in 1..36 {
            let current = frame(k);
            let events = sim.step(GrayView::try_from_image(&current).unwrap()).unwrap();
            let mid = 0.5 * (left(k - 1) + left(k)) + length / 2.0;
            if k >= 4 {
                for b in target_blobs(&events, &crop, 10) {
                    let c = interval_centroid(&sim, &previous, &current, &b).unwrap();
                    trail_frame += f64::from(b.centroid[0]) - mid;
                    trail_interval += f64::from(c[0]) - mid;
                    n += 1.0;
                }
            }
            previous = current;
        }
        assert!(n >= 25.0, "{n} blobs");
        let (frame_px, interval_px) = (trail_frame / n, trail_interval / n);
        eprintln!("mean offset along the motion: event frame {frame_px:.2} px, this interval's change {interval_px:.2} px");
        // (Measured on simulator logs, session 26: 0.99 px behind, against
        // 0.08 px for the interval's own change.)
        assert!(frame_px < -0.2, "the event frame's centroid trails: {frame_px:.2} px");
        assert!(interval_px.abs() < 0.1 && interval_px.abs() < frame_px.abs() / 4.0, "the interval's centroid is centred: {interval_px:.2} px");
    }
}
