//! Image-space motion cues near the projected track: ORB motion states and
//! event-blob motion (uavcast-vision), from a second pass over the camera
//! topic.
//!
//! Every decoded frame feeds an [`EventSimulator`], whose event frame `E_k`
//! holds the log-intensity changes from frame `k−1` to `k`. Where the caller
//! predicts the drone (a crop `roi_k` around the projected track, wide
//! enough for the calibration and clock errors still unknown):
//!
//! * **ORB**: oriented FAST + rotated BRIEF on the crop, matched with
//!   cross-check across frames `k, k+1, k+2` — the paper's
//!   `X2_ORB = [o, w, (o'' − 2o' + o)/Δt²]` ([`motion_states`]); keypoints
//!   that do not move (static background) are dropped.
//! * **Events**: a moving target changes its pixels when it arrives (in
//!   `E_k`) and changes them back when it leaves (in `E_{k+1}`), with the
//!   opposite polarity whatever its contrast. The pixels whose polarity
//!   reverses between `E_k` and `E_{k+1}` are therefore the target *at frame
//!   k* — for fast motion (separate arrival and departure lobes) as for slow
//!   (overlapping ones). Their blobs give positions and sizes at frame `k`;
//!   mutual nearest blobs of frames `k` and `k+1` give the velocity, with the
//!   same forward difference as ORB.

use std::collections::VecDeque;
use std::io::Read;

use nalgebra::Vector2;
use uavcast_log::{LogReader, RosMessage, DEFAULT_REORDER_DEPTH};
use uavcast_vision::events::{BlobConfig, EventConfig, EventFrame, EventSimulator};
use uavcast_vision::orb::{Features, FlowConfig, MatchConfig, Orb, OrbConfig, ScoreType, StampedFeatures, motion_states};
use uavcast_vision::{GrayView, Rect};

use crate::ingest::Counting;
use crate::{LabelConfig, LabelError, Progress, Stage};

/// Where an image motion came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub enum CueSource {
    /// A keypoint matched through frames `k, k+1, k+2`.
    Orb,
    /// A blob of polarity reversals between `E_k` and `E_{k+1}`.
    Event,
}

/// One observed image motion at camera frame `k`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageMotion {
    pub source: CueSource,
    /// Position at frame `k`, px.
    pub position_px: Vector2<f64>,
    /// `(o_{k+1} − o_k)/Δt`, px/s.
    pub velocity_px_per_s: Vector2<f64>,
    /// ORB only: the second difference over `k … k+2`, px/s².
    pub acceleration_px_per_s2: Option<Vector2<f64>>,
    /// Events: the larger side of the blob's box; ORB: 0, px.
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
}

struct Held {
    index: usize,
    stamp_ns: i64,
    roi: Option<Rect>,
    features: Option<Features>,
    events: Option<EventFrame>,
    /// Event positions at this frame (centroid, box size), once `E_{k+1}` is in.
    event_positions: Option<Vec<(Vector2<f64>, f64)>>,
}

fn orb_config(config: &LabelConfig) -> OrbConfig {
    OrbConfig {
        n_features: config.orb_features,
        scale_factor: 1.3,
        n_levels: 3,
        edge_threshold: uavcast_vision::orb::MIN_EDGE_THRESHOLD,
        fast_threshold: config.orb_fast_threshold,
        score: ScoreType::Harris,
    }
}

/// Blobs of the pixels whose polarity reverses from `a` to `b` inside
/// `roi`: (centroid weighted by the smaller count, larger box side), px.
fn reversal_blobs(a: &EventFrame, b: &EventFrame, roi: Rect, config: &BlobConfig) -> Vec<(Vector2<f64>, f64)> {
    let mut counts = Vec::with_capacity(roi.area());
    let mut any = false;
    for y in roi.y..roi.bottom() {
        for x in roi.x..roi.right() {
            let (ca, cb) = (a.get(x, y).unwrap_or(0), b.get(x, y).unwrap_or(0));
            let c = if i16::from(ca) * i16::from(cb) < 0 { ca.unsigned_abs().min(cb.unsigned_abs()) as i8 } else { 0 };
            any |= c != 0;
            counts.push(c);
        }
    }
    if !any {
        return Vec::new();
    }
    let Ok(frame) = EventFrame::from_counts(roi.width, roi.height, counts) else { return Vec::new() };
    frame
        .blobs(config)
        .unwrap_or_default()
        .into_iter()
        .map(|blob| {
            let c = Vector2::new(f64::from(blob.centroid[0]) + roi.x as f64, f64::from(blob.centroid[1]) + roi.y as f64);
            (c, blob.bbox.width.max(blob.bbox.height) as f64)
        })
        .collect()
}

/// Second pass: decodes the camera frames near the predicted track and
/// collects their cues. `roi_of(k)` is the crop of frame `k` (`None`: the
/// drone is not expected there). `stamps_ns` are the first pass's stamps.
pub(crate) fn collect_cues<R: Read>(
    log: R,
    total_bytes: u64,
    camera_topic: &str,
    stamps_ns: &[i64],
    roi_of: &dyn Fn(usize) -> Option<Rect>,
    config: &LabelConfig,
    progress: &mut dyn FnMut(Progress),
) -> Result<Cues, LabelError> {
    let n = stamps_ns.len();
    let mut cues = Cues { frames: vec![Vec::new(); n], ..Cues::default() };
    let wanted = |k: usize| (k.saturating_sub(2)..=(k + 2).min(n.saturating_sub(1))).any(|j| roi_of(j).is_some());
    let mut orb = Orb::new(orb_config(config)).map_err(|e| LabelError::config("orb_features", e.to_string()))?;
    let flow = FlowConfig { matching: MatchConfig::default(), max_displacement_px: Some(config.max_crop_half_px as f32) };
    let mut simulator = EventSimulator::new(EventConfig::default()).map_err(|e| LabelError::Log(e.to_string()))?;
    let blob_config = BlobConfig { link_radius: 2, min_pixels: 1 };
    let mut held: VecDeque<Held> = VecDeque::new();
    let count = std::rc::Rc::new(std::cell::Cell::new(0u64));
    let reader = LogReader::new(Counting { inner: log, count: count.clone() }).with_topics([camera_topic.to_owned()]);
    let mut last_index: Option<usize> = None;
    let mut last_report = 0u64;
    for item in reader.stamp_ordered(DEFAULT_REORDER_DEPTH) {
        let Ok(message) = item else { continue };
        let stamp_ns = message.message.stamp_ns();
        let Ok(k) = stamps_ns.binary_search(&stamp_ns) else { continue };
        if !wanted(k) {
            continue;
        }
        let image = match &message.message {
            RosMessage::CompressedImage(m) => m.to_dynamic_image(),
            RosMessage::Image(m) => m.to_dynamic_image(),
            _ => continue,
        };
        let Ok(image) = image else {
            cues.failed += 1;
            continue;
        };
        let gray = image.to_luma8();
        cues.decoded += 1;
        let view = GrayView::try_from_image(&gray).map_err(|e| LabelError::Image { timestamp_ns: stamp_ns, problem: e.to_string() })?;
        // A gap in the decoded sequence restarts the event camera and the chains.
        if last_index.is_none_or(|j| j + 1 != k) {
            simulator.reset();
            held.clear();
        }
        last_index = Some(k);
        let events = simulator.step(view).ok();
        let roi = roi_of(k);
        let mut h = Held { index: k, stamp_ns, roi, features: None, events, event_positions: None };
        if let Some(r) = roi {
            let t0 = std::time::Instant::now();
            h.features = orb.detect_and_compute_roi(view, r).ok();
            cues.orb_seconds += t0.elapsed().as_secs_f64();
            cues.orb_crops += 1;
        }
        held.push_back(h);
        if held.len() > 3 {
            held.pop_front();
        }
        let m = held.len();
        if m >= 2 {
            let (prev, last) = (&held[m - 2], &held[m - 1]);
            if let (Some(r), Some(a), Some(b)) = (prev.roi, &prev.events, &last.events) {
                let positions = reversal_blobs(a, b, r, &blob_config);
                held[m - 2].event_positions = Some(positions);
            }
        }
        if m == 3 {
            orb_cues(&held, &flow, config, &mut cues);
            event_cues(&held, config, &mut cues);
        }
        let done = count.get();
        if done - last_report > (1 << 22) {
            last_report = done;
            progress(Progress { stage: Stage::ReadingCamera, done, total: total_bytes });
        }
    }
    progress(Progress { stage: Stage::ReadingCamera, done: total_bytes, total: total_bytes });
    Ok(cues)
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
        if w.norm() < config.min_image_motion_px {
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
        });
    }
}

/// Event motion at the oldest of three held frames: its reversal blobs
/// paired (mutual nearest) with those of the next frame.
fn event_cues(held: &VecDeque<Held>, config: &LabelConfig, cues: &mut Cues) {
    let (cur, next) = (&held[0], &held[1]);
    let (Some(p0), Some(p1)) = (&cur.event_positions, &next.event_positions) else { return };
    let dt = (next.stamp_ns - cur.stamp_ns) as f64 * 1e-9;
    if dt <= 0.0 {
        return;
    }
    let max_disp = config.max_crop_half_px as f64;
    let nearest = |p: &Vector2<f64>, among: &[(Vector2<f64>, f64)]| {
        among.iter().enumerate().map(|(j, q)| (j, (q.0 - p).norm())).min_by(|a, b| a.1.total_cmp(&b.1))
    };
    for (i, (pos, size)) in p0.iter().enumerate() {
        let Some((j, d)) = nearest(pos, p1) else { continue };
        if d > max_disp || d < config.min_image_motion_px || nearest(&p1[j].0, p0).map(|x| x.0) != Some(i) {
            continue;
        }
        cues.frames[cur.index].push(ImageMotion {
            source: CueSource::Event,
            position_px: *pos,
            velocity_px_per_s: (p1[j].0 - pos) / dt,
            acceleration_px_per_s2: None,
            size_px: *size,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polarity_reversal_locates_the_target_at_the_middle_frame() {
        // A dark 3×3 square on a bright background at x = 10, 13, 16 in
        // frames k−1, k, k+1: E_k and E_{k+1} reverse polarity on the square
        // of frame k only.
        let frame = |x0: usize| {
            let mut g = image::GrayImage::from_pixel(40, 20, image::Luma([200]));
            for y in 8..11 {
                for x in x0..x0 + 3 {
                    g.put_pixel(x as u32, y, image::Luma([40]));
                }
            }
            g
        };
        let mut sim = EventSimulator::new(EventConfig::default()).unwrap();
        let frames: Vec<_> = [10, 13, 16].iter().map(|&x| frame(x)).collect();
        sim.step(GrayView::try_from_image(&frames[0]).unwrap()).unwrap();
        let ek = sim.step(GrayView::try_from_image(&frames[1]).unwrap()).unwrap();
        let ek1 = sim.step(GrayView::try_from_image(&frames[2]).unwrap()).unwrap();
        let blobs = reversal_blobs(&ek, &ek1, Rect::new(2, 1, 36, 18), &BlobConfig::default());
        assert_eq!(blobs.len(), 1, "{blobs:?}");
        assert!((blobs[0].0 - Vector2::new(14.0, 9.0)).norm() < 1e-6, "{blobs:?}");
        assert_eq!(blobs[0].1, 3.0);
    }
}
