//! ORB flow and the image-space motion states `X2_ORB` of the paper
//! (section III-D): matched keypoints give flow vectors
//! `w = o(t + dt) - o(t)`, and chains of matches over three frames give
//! `X2_ORB = [o(t), w, (o(t + 2dt) - 2 o(t + dt) + o(t)) / dt^2]`.
//!
//! Frames carry their own stamps. With unequal intervals `dt1`, `dt2` the
//! acceleration is the non-uniform second difference
//! `2 ((o2 - o1) / dt2 - (o1 - o0) / dt1) / (dt1 + dt2)`, which equals the
//! paper's expression when `dt1 == dt2`.

use std::collections::VecDeque;

use crate::error::VisionError;
use crate::image::{GrayView, Rect};
use crate::orb::matcher::{MatchConfig, match_descriptors_where};
use crate::orb::{Features, Orb, OrbConfig};

/// How keypoints are matched from one frame to the next.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlowConfig {
    /// Descriptor matching rules.
    pub matching: MatchConfig,
    /// Only pair keypoints at most this many pixels apart (`None`: any).
    pub max_displacement_px: Option<f32>,
}

/// A keypoint matched from one frame into the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowVector {
    /// Keypoint index in the earlier frame.
    pub from: usize,
    /// Keypoint index in the later frame.
    pub to: usize,
    /// Position `[x, y]` in the earlier frame, pixels.
    pub from_px: [f32; 2],
    /// Position `[x, y]` in the later frame, pixels.
    pub to_px: [f32; 2],
    /// Descriptor distance in bits.
    pub distance: u32,
}

impl FlowVector {
    /// `w = to - from`, pixels.
    pub fn displacement_px(&self) -> [f32; 2] {
        [
            self.to_px[0] - self.from_px[0],
            self.to_px[1] - self.from_px[1],
        ]
    }
}

/// Flow vectors from `prev` to `next`, in `prev` keypoint order.
pub fn flow_vectors(
    prev: &Features,
    next: &Features,
    config: &FlowConfig,
) -> Result<Vec<FlowVector>, VisionError> {
    let (pk, nk) = (prev.keypoints(), next.keypoints());
    let limit = config.max_displacement_px;
    if let Some(r) = limit
        && !(r >= 0.0 && r.is_finite())
    {
        let reason = format!("must be finite and non-negative, found {r}");
        return Err(VisionError::invalid("max_displacement_px", reason));
    }
    let admissible = |q: usize, t: usize| {
        limit.is_none_or(|r| {
            let (dx, dy) = (nk[t].x - pk[q].x, nk[t].y - pk[q].y);
            dx * dx + dy * dy <= r * r
        })
    };
    let matches = match_descriptors_where(
        prev.descriptors(),
        next.descriptors(),
        &config.matching,
        admissible,
    )?;
    Ok(matches
        .into_iter()
        .map(|m| FlowVector {
            from: m.query,
            to: m.train,
            from_px: [pk[m.query].x, pk[m.query].y],
            to_px: [nk[m.train].x, nk[m.train].y],
            distance: m.distance,
        })
        .collect())
}

/// One keypoint tracked over frames `t`, `t + dt1`, `t + dt1 + dt2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbMotionState {
    /// Keypoint indices `k, k', k''` in the three frames.
    pub keypoints: [usize; 3],
    /// Stamps of the three frames, nanoseconds.
    pub timestamps_ns: [i64; 3],
    /// `o(t)`, pixels.
    pub position_px: [f32; 2],
    /// `w = o(t + dt1) - o(t)`, pixels (the paper's flow vector).
    pub displacement_px: [f32; 2],
    /// `w / dt1`, pixels per second.
    pub velocity_px_per_s: [f32; 2],
    /// Second difference over the three frames, pixels per second squared.
    pub acceleration_px_per_s2: [f32; 2],
    /// Descriptor distances of the two matches, bits.
    pub match_distances: [u32; 2],
}

impl OrbMotionState {
    /// `X2_ORB = [o_x, o_y, w_x, w_y, a_x, a_y]` exactly as the paper's
    /// equation stacks it: position (px), flow over one interval (px) and
    /// acceleration (px/s^2).
    pub fn paper_state(&self) -> [f32; 6] {
        let (o, w, a) = (
            self.position_px,
            self.displacement_px,
            self.acceleration_px_per_s2,
        );
        [o[0], o[1], w[0], w[1], a[0], a[1]]
    }
}

/// Features of one frame with its stamp.
#[derive(Debug, Clone, Copy)]
pub struct StampedFeatures<'a> {
    /// The frame's stamp, nanoseconds (strictly increasing along a stream).
    pub timestamp_ns: i64,
    /// Its ORB features.
    pub features: &'a Features,
}

/// Motion states of every keypoint matched through three frames
/// (`t`, `t + dt1`, `t + dt1 + dt2`), in frame-`t` keypoint order.
pub fn motion_states(
    frames: [StampedFeatures<'_>; 3],
    config: &FlowConfig,
) -> Result<Vec<OrbMotionState>, VisionError> {
    let [f0, f1, f2] = frames;
    check_order(f0.timestamp_ns, f1.timestamp_ns)?;
    check_order(f1.timestamp_ns, f2.timestamp_ns)?;
    let first = flow_vectors(f0.features, f1.features, config)?;
    let second = flow_vectors(f1.features, f2.features, config)?;
    Ok(chain(
        &first,
        &second,
        f1.features.len(),
        [f0.timestamp_ns, f1.timestamp_ns, f2.timestamp_ns],
    ))
}

fn check_order(previous_ns: i64, next_ns: i64) -> Result<(), VisionError> {
    if next_ns <= previous_ns {
        return Err(VisionError::NonIncreasingTimestamps {
            previous_ns,
            next_ns,
        });
    }
    Ok(())
}

/// Joins flow `t -> t+1` with flow `t+1 -> t+2` through the shared frame.
fn chain(
    first: &[FlowVector],
    second: &[FlowVector],
    middle_len: usize,
    stamps: [i64; 3],
) -> Vec<OrbMotionState> {
    let mut by_from: Vec<Option<&FlowVector>> = vec![None; middle_len];
    for f in second {
        if let Some(slot) = by_from.get_mut(f.from) {
            *slot = Some(f);
        }
    }
    let dt1 = (stamps[1] - stamps[0]) as f64 * 1e-9;
    let dt2 = (stamps[2] - stamps[1]) as f64 * 1e-9;
    let mut out = Vec::new();
    for a in first {
        let Some(Some(b)) = by_from.get(a.to) else {
            continue;
        };
        let o0 = a.from_px.map(f64::from);
        let o1 = a.to_px.map(f64::from);
        let o2 = b.to_px.map(f64::from);
        let w = [o1[0] - o0[0], o1[1] - o0[1]];
        let acc = |i: usize| 2.0 * ((o2[i] - o1[i]) / dt2 - (o1[i] - o0[i]) / dt1) / (dt1 + dt2);
        out.push(OrbMotionState {
            keypoints: [a.from, a.to, b.to],
            timestamps_ns: stamps,
            position_px: a.from_px,
            displacement_px: [w[0] as f32, w[1] as f32],
            velocity_px_per_s: [(w[0] / dt1) as f32, (w[1] / dt1) as f32],
            acceleration_px_per_s2: [acc(0) as f32, acc(1) as f32],
            match_distances: [a.distance, b.distance],
        });
    }
    out
}

/// Per-stream ORB tracking: feed frames in stamp order and receive the
/// motion states of the triple ending at each frame (from the third frame
/// on). Each frame is extracted and matched once.
#[derive(Debug, Clone)]
pub struct OrbTracker {
    orb: Orb,
    flow: FlowConfig,
    history: VecDeque<(i64, Features)>,
    /// Flow between the two frames in `history`.
    last_flow: Option<Vec<FlowVector>>,
}

impl OrbTracker {
    /// A tracker with its own extractor.
    pub fn new(orb: OrbConfig, flow: FlowConfig) -> Result<Self, VisionError> {
        Ok(Self {
            orb: Orb::new(orb)?,
            flow,
            history: VecDeque::with_capacity(2),
            last_flow: None,
        })
    }

    /// Extracts ORB on the frame (or on `roi` of it, e.g. around a predicted
    /// track) and returns the new motion states.
    pub fn push(
        &mut self,
        timestamp_ns: i64,
        image: GrayView<'_>,
        roi: Option<Rect>,
    ) -> Result<Vec<OrbMotionState>, VisionError> {
        if let Some((last, _)) = self.history.back() {
            check_order(*last, timestamp_ns)?;
        }
        let features = match roi {
            Some(r) => self.orb.detect_and_compute_roi(image, r)?,
            None => self.orb.detect_and_compute(image)?,
        };
        self.push_features(timestamp_ns, features)
    }

    /// As [`OrbTracker::push`] with features extracted elsewhere.
    pub fn push_features(
        &mut self,
        timestamp_ns: i64,
        features: Features,
    ) -> Result<Vec<OrbMotionState>, VisionError> {
        let Some((last_ns, last)) = self.history.back() else {
            self.history.push_back((timestamp_ns, features));
            return Ok(Vec::new());
        };
        check_order(*last_ns, timestamp_ns)?;
        let flow = flow_vectors(last, &features, &self.flow)?;
        let states = match (&self.last_flow, self.history.front()) {
            (Some(previous), Some((first_ns, _))) if self.history.len() == 2 => chain(
                previous,
                &flow,
                last.len(),
                [*first_ns, *last_ns, timestamp_ns],
            ),
            _ => Vec::new(),
        };
        self.last_flow = Some(flow);
        self.history.push_back((timestamp_ns, features));
        if self.history.len() > 2 {
            self.history.pop_front();
        }
        Ok(states)
    }

    /// Forgets the stream.
    pub fn reset(&mut self) {
        self.history.clear();
        self.last_flow = None;
    }

    /// Features of the most recent frame.
    pub fn latest_features(&self) -> Option<&Features> {
        self.history.back().map(|(_, f)| f)
    }
}
