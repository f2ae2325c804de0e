//! Per-stream image cues shared by the data-set builder and the online
//! estimator, so the model sees the same inputs in training and serving:
//!
//! * the event frame of each camera frame (simulated from the previous
//!   frame by [`EventSimulator`], or a real event frame when one is given);
//! * candidate event blobs over the whole frame: two-polarity blobs — a
//!   moving target darkens the pixels it arrives on and brightens those it
//!   leaves — no larger than a drone can be;
//! * candidate foreground blobs over the whole frame (the coarse acquisition
//!   pass): pixels that stand out of their own running background
//!   ([`uavcast_vision::foreground`]), drone-sized, most significant first;
//! * X2_ORB: ORB keypoints matched through the last three frames inside a
//!   crop around where the target is expected; the moving keypoint nearest
//!   the expected pixel gives `(u, v, u̇, v̇, ü, v̈)` at the current frame
//!   (px, px/s, px/s²). A tiny drone often carries no keypoint: then the
//!   state is `None` and callers fall back to their pixel track.

use uavcast_vision::events::{BlobConfig, EventBlob, EventConfig, EventFrame, EventSimulator};
use uavcast_vision::foreground::{ForegroundConfig, ForegroundModel};
use uavcast_vision::orb::{FlowConfig, MatchConfig, OrbConfig, OrbMotionState, OrbTracker, ScoreType};
use uavcast_vision::saliency::{SaliencyConfig, SaliencyMap};

use crate::error::{EstimatorError, Result};
use crate::frame::{FrameRef, window};

/// Parameters of the cues.
#[derive(Clone, Debug, PartialEq)]
pub struct CueConfig {
    /// Contrast thresholds etc. of the simulated event camera.
    pub events: EventConfig,
    /// The running background of the foreground cue.
    pub foreground: ForegroundConfig,
    /// Chebyshev link radius of foreground pixels.
    pub foreground_link_radius: usize,
    /// Fewest pixels of a foreground blob.
    pub foreground_min_pixels: usize,
    /// The spatial contrast of the salient-blob cue.
    pub saliency: SaliencyConfig,
    /// Fewest pixels of a salient blob (single pixels are sensor noise).
    pub salient_min_pixels: usize,
    /// Chebyshev link radius of blob pixels (bridges a fragmented target).
    pub blob_link_radius: usize,
    /// Fewest active pixels of a candidate blob.
    pub blob_min_pixels: usize,
    /// Largest box side of a candidate blob, px (larger is scene motion).
    pub blob_max_side_px: usize,
    /// Smaller polarity's events at least this fraction of the larger's.
    pub blob_polarity_balance: f32,
    /// Side of the ORB crop around the expected pixel, px.
    pub orb_window_px: usize,
    /// ORB keypoints per crop.
    pub orb_features: usize,
    /// FAST threshold.
    pub orb_fast_threshold: u8,
    /// A keypoint counts for the target within this distance of the expected pixel, px.
    pub orb_radius_px: f32,
    /// Keypoints moving less than this per frame are background, px.
    pub orb_min_motion_px: f32,
}

impl Default for CueConfig {
    fn default() -> Self {
        Self {
            events: EventConfig::default(),
            foreground: ForegroundConfig::default(),
            foreground_link_radius: 2,
            foreground_min_pixels: 2,
            saliency: SaliencyConfig::default(),
            salient_min_pixels: 3,
            blob_link_radius: 3,
            blob_min_pixels: 2,
            blob_max_side_px: 48,
            blob_polarity_balance: 0.25,
            orb_window_px: 96,
            orb_features: 60,
            orb_fast_threshold: 12,
            orb_radius_px: 12.0,
            orb_min_motion_px: 0.5,
        }
    }
}

/// The per-stream cue state.
pub struct CueTracker {
    cfg: CueConfig,
    simulator: EventSimulator,
    orb: OrbTracker,
    /// Whether the ORB tracker saw the previous frame.
    orb_continuous: bool,
    events: EventFrame,
    background: ForegroundModel,
    foreground: EventFrame,
    saliency: SaliencyMap,
    salient: EventFrame,
}

impl CueTracker {
    /// A fresh stream.
    pub fn new(cfg: CueConfig) -> Result<Self> {
        let orb = OrbConfig {
            n_features: cfg.orb_features,
            scale_factor: 1.2,
            // Drones are small: only the full-resolution level carries them.
            n_levels: 1,
            edge_threshold: uavcast_vision::orb::MIN_EDGE_THRESHOLD,
            fast_threshold: cfg.orb_fast_threshold,
            score: ScoreType::Harris,
        };
        let flow = FlowConfig {
            matching: MatchConfig { cross_check: true, max_distance: Some(64), ratio: None },
            max_displacement_px: Some(cfg.orb_window_px as f32 / 2.0),
        };
        Ok(Self {
            simulator: EventSimulator::new(cfg.events.clone())?,
            orb: OrbTracker::new(orb, flow)?,
            orb_continuous: false,
            events: EventFrame::empty(1, 1)?,
            background: ForegroundModel::new(cfg.foreground.clone())?,
            foreground: EventFrame::empty(1, 1)?,
            saliency: SaliencyMap::new(cfg.saliency.clone())?,
            salient: EventFrame::empty(1, 1)?,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &CueConfig {
        &self.cfg
    }

    /// Feeds the frame's luma to the event simulator and the background
    /// model (always, so the next frame's cues are right) and returns this
    /// frame's event counts: the real ones when given (same size as the
    /// frame), else the simulated.
    pub fn events(&mut self, frame: &FrameRef<'_>, real: Option<&[i8]>) -> Result<&EventFrame> {
        let gray = frame.gray_view()?;
        self.simulator.step_into(gray, &mut self.events)?;
        self.background.step_into(gray, &mut self.foreground)?;
        if let Some(counts) = real {
            if counts.len() != frame.width * frame.height {
                return Err(EstimatorError::Frame(format!(
                    "event frame has {} counts for a {}×{} image",
                    counts.len(),
                    frame.width,
                    frame.height
                )));
            }
            self.events = EventFrame::from_counts(frame.width, frame.height, counts.to_vec())?;
        }
        Ok(&self.events)
    }

    /// The current event frame (after [`CueTracker::events`]).
    pub fn event_frame(&self) -> &EventFrame {
        &self.events
    }

    /// Two-polarity, drone-sized blobs of the current event frame, most events first.
    pub fn candidate_blobs(&self) -> Result<Vec<EventBlob>> {
        let c = &self.cfg;
        let blobs = self.events.blobs(&BlobConfig { link_radius: c.blob_link_radius, min_pixels: c.blob_min_pixels })?;
        Ok(blobs
            .into_iter()
            .filter(|b| {
                let (p, n) = (b.positive_events as f32, b.negative_events as f32);
                b.bbox.width.max(b.bbox.height) <= c.blob_max_side_px && p.min(n) >= c.blob_polarity_balance * p.max(n)
            })
            .collect())
    }

    /// Drone-sized blobs of this frame's foreground (after
    /// [`CueTracker::events`]), largest summed |z| first.
    pub fn foreground_blobs(&self) -> Result<Vec<EventBlob>> {
        let c = &self.cfg;
        drone_sized_blobs(&self.foreground, c.foreground_link_radius, c.foreground_min_pixels, c.blob_max_side_px)
    }

    /// Drone-sized salient blobs of `frame` (computed on this call: the
    /// cue is used only while acquiring), largest summed |z| first.
    pub fn salient_blobs(&mut self, frame: &FrameRef<'_>) -> Result<Vec<EventBlob>> {
        self.saliency.compute_into(frame.gray_view()?, &mut self.salient)?;
        let c = &self.cfg;
        drone_sized_blobs(&self.salient, c.foreground_link_radius, c.salient_min_pixels, c.blob_max_side_px)
    }

    /// X2_ORB at this frame near `expected_px`; `expected_px = None` (no
    /// target expected) breaks the ORB chain.
    pub fn orb_state(&mut self, frame: &FrameRef<'_>, expected_px: Option<[f64; 2]>) -> Result<Option<[f32; 6]>> {
        let Some(p) = expected_px else {
            self.orb.reset();
            self.orb_continuous = false;
            return Ok(None);
        };
        let Some(roi) = window(p[0], p[1], self.cfg.orb_window_px, frame.width, frame.height) else {
            return Ok(None);
        };
        let states = self.orb.push(frame.timestamp_ns, frame.gray_view()?, Some(roi))?;
        self.orb_continuous = true;
        Ok(nearest_moving(&states, p, self.cfg.orb_radius_px, self.cfg.orb_min_motion_px))
    }
}

/// The blobs of a z-score grid (foreground or saliency) no larger than
/// `max_side_px`, largest summed |z| first.
fn drone_sized_blobs(scores: &EventFrame, link_radius: usize, min_pixels: usize, max_side_px: usize) -> Result<Vec<EventBlob>> {
    let mut blobs: Vec<EventBlob> = scores
        .blobs(&BlobConfig { link_radius, min_pixels })?
        .into_iter()
        .filter(|b| b.bbox.width.max(b.bbox.height) <= max_side_px)
        .collect();
    blobs.sort_by_key(|b| std::cmp::Reverse(b.events));
    Ok(blobs)
}

/// The state at the triple's last frame of the moving keypoint nearest `p`.
fn nearest_moving(states: &[OrbMotionState], p: [f64; 2], radius_px: f32, min_motion_px: f32) -> Option<[f32; 6]> {
    let mut best: Option<(f32, [f32; 6])> = None;
    for s in states {
        let [t0, t1, t2] = s.timestamps_ns;
        let (dt1, dt2) = ((t1 - t0) as f32 * 1e-9, (t2 - t1) as f32 * 1e-9);
        let now: [[f32; 2]; 2] = std::array::from_fn(|i| {
            // o2 = o1 + v2·dt2 with v2 = v1 + a·(dt1 + dt2)/2, reported at t2.
            let v2 = s.velocity_px_per_s[i] + s.acceleration_px_per_s2[i] * (dt1 + dt2) / 2.0;
            let o2 = s.position_px[i] + s.displacement_px[i] + v2 * dt2;
            [o2, v2 + s.acceleration_px_per_s2[i] * dt2 / 2.0]
        });
        let moved = s.displacement_px[0].hypot(s.displacement_px[1]);
        let d = (now[0][0] - p[0] as f32).hypot(now[1][0] - p[1] as f32);
        if moved < min_motion_px || d > radius_px {
            continue;
        }
        let state = [now[0][0], now[1][0], now[0][1], now[1][1], s.acceleration_px_per_s2[0], s.acceleration_px_per_s2[1]];
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, state));
        }
    }
    best.map(|(_, s)| s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_orb_state_is_moved_to_the_last_frame_of_the_triple() {
        let s = OrbMotionState {
            keypoints: [0, 0, 0],
            timestamps_ns: [0, 100_000_000, 200_000_000],
            position_px: [100.0, 50.0],
            displacement_px: [2.0, 0.0],
            velocity_px_per_s: [20.0, 0.0],
            acceleration_px_per_s2: [0.0, 0.0],
            match_distances: [0, 0],
        };
        let x = nearest_moving(&[s], [104.0, 50.0], 3.0, 0.5).unwrap();
        assert!((x[0] - 104.0).abs() < 1e-4 && (x[2] - 20.0).abs() < 1e-4, "{x:?}");
        assert!(nearest_moving(&[s], [120.0, 50.0], 3.0, 0.5).is_none());
        assert!(nearest_moving(&[s], [104.0, 50.0], 3.0, 5.0).is_none());
    }
}
