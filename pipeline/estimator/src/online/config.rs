//! The online estimator's parameters ([`EstimatorConfig`]) with the
//! measurements behind their defaults, and the acquisition cue choice.

use serde::{Deserialize, Serialize};

use crate::cues::CueConfig;
use crate::track::{FilterConfig, PixelTrackConfig};

/// Parameters of the online estimator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EstimatorConfig {
    /// Least `object_prob` of a query inside the track gate.
    pub object_threshold: f32,
    /// Least `object_prob` of a query that starts or restarts a track.
    pub acquisition_threshold: f32,
    /// Which blobs place cue windows (`None`: no cue windows).
    pub acquisition_cue: Option<AcquisitionCue>,
    /// Most cue windows per frame while no track is held, or while the
    /// track is coasting on misses (acquisition and re-acquisition).
    pub max_cue_windows: usize,
    /// Most cue windows per frame while the track was detected on the
    /// previous frame (fewer model calls than acquisition; at least one
    /// keeps a track that locked onto clutter from shutting out the moving
    /// target).
    pub cue_windows_while_tracking: usize,
    /// Bonus of a query inside the track's gate over one outside when
    /// choosing (added to `object_prob`): the track is preferred, but a
    /// clearly more confident detection elsewhere takes over. Only a
    /// cue-supported query (see `support_radius_px`) earns it, so a track
    /// that slid onto something static does not hold against the moving
    /// drone.
    pub gate_preference: f32,
    /// A query is cue-supported when a blob of the acquisition cue lies
    /// within this many pixels of its centre (every query is, without a
    /// cue). Measured with `examples/lock_lab` on ten unseen flights
    /// (session 7): correct detections had a foreground blob within 8 px
    /// on 86–99 % of frames, detections stuck on clutter on 0–4 %, while
    /// the drone was the largest foreground blob.
    #[serde(default = "default_support_radius_px")]
    pub support_radius_px: f64,
    /// Bonus of a cue-supported query over one that is not (added to
    /// `object_prob`, in or out of the gate).
    #[serde(default)]
    pub support_preference: f32,
    /// After this many accepted detections in a row without cue support
    /// (see `support_radius_px`), frames are reported "not detected" until
    /// a supported one comes (the track itself goes on); 0: never. A drone
    /// wholly hidden behind a tree left the track on clutter the detector
    /// scores 0.94 (s218: 302 of 304 hidden frames reported, RMSE 39 m).
    /// Measured with model I (session 8): 15 takes E0s on s211–s220 from
    /// 11.85 to 8.99 m, but drones that are no foreground for a while
    /// (hovering, say) lose 1.7–3.4 % of the frames with a correct
    /// detection. Session 33 (model A, twenty unseen flights, 15 190
    /// detections): 30 cuts the detections off the drone from 2 212 to
    /// 1 124 but correct detections from 0.917 to 0.873; **90** (3 s at 30
    /// fps, the default) cuts them to 1 442 (a track that slid onto a
    /// ground patch as the drone left 50 m: 632 → 83 on s833) for 0.917 →
    /// 0.915, E0s, E3s and E5s the same within 0.05 m. A drone that shows
    /// no foreground for longer (a hover of more than 3 s) is reported
    /// again once it moves.
    #[serde(default = "default_max_unsupported_frames")]
    pub max_unsupported_frames: usize,
    /// Past `max_unsupported_frames`, a detection is still reported when
    /// its `object_prob` reaches this (1 or more: never, the default). A
    /// drone that does not move scores 0.95–0.97 (`hover_lab`); measured
    /// in session 33 with 90 frames, 0.9 keeps 0.917 correct detections but
    /// 1 778 off the drone (1 442 without it): clutter scores that too.
    #[serde(default = "default_unsupported_report_prob")]
    pub unsupported_report_prob: f32,
    /// Models with a shape head: the track's size evidence counts as at
    /// most this many crops' worth (the summed log-probabilities scaled by
    /// `min(1, n / crops)`), so a track whose crops mostly say the wrong
    /// class is not certain of it; 0: every crop counts (the plain sum).
    #[serde(default)]
    pub shape_evidence_crops: usize,
    /// Models with a shape head: feed the track's shape evidence to f3
    /// (default); `false` leaves f3 the detector's class (the ablation).
    #[serde(default = "yes")]
    pub use_shape_evidence: bool,
    /// Seconds from the stream's first frame during which, while no track
    /// is held, salient blobs place still windows (0: never). Measured with
    /// the shipped model on twenty unseen 30-s flights (session 33,
    /// `pipeline/estimator/RESULTS.md`): correct detections 0.889 → 0.918
    /// (s821–s824), 0.908 → 0.920 (s831–s838), 0.876 → 0.915 (s839–s846),
    /// the day flights that hover from the first frame up to 100 %, with no
    /// detection off the drone added; a stream-long window (1e9) gave the
    /// same estimates on these flights.
    #[serde(default = "default_still_acquisition_s")]
    pub still_acquisition_s: f64,
    /// Most still windows per frame.
    #[serde(default = "default_still_windows")]
    pub still_windows: usize,
    /// The salient blobs still windows visit in turn, most salient first;
    /// a frame with more salient blobs than this places none (a night
    /// scene's lamps: measured with `examples/still_lab`, session 33, the
    /// first 3 s of nine night flights held 31–74 salient blobs, and the
    /// detector scored a window on a lamp ≥ 0.6 on 66–100 % of them, while
    /// day flights held 0–4).
    #[serde(default = "default_still_candidates")]
    pub still_candidates: usize,
    /// Least `object_prob` of a query in a still window that starts a
    /// track (with `acquisition_threshold`, the larger holds): a drone's
    /// window scored 0.95–0.97 on the day flights of `still_lab`, a
    /// salient patch of ground beside it up to 0.69.
    #[serde(default = "default_still_threshold")]
    pub still_threshold: f32,
    /// Sweep windows per frame while there is no track (0: none).
    pub sweep_windows: usize,
    /// Smooth f3's positions with [`PositionFilter`].
    pub smoothing: bool,
    /// Longest forecast displacement per second of horizon, m/s: the
    /// fastest airframe served (DJI's M300 RTK flies at most 23 m/s) with a
    /// margin. Measured on ten unseen flights (session 6, one model):
    /// forecast RMSE at 3 / 5 s 20.33 / 30.07 m without the cap, 18.49 /
    /// 26.76 m with it.
    #[serde(default = "default_max_speed_mps")]
    pub max_speed_mps: f64,
    /// Serve a camera of another angular resolution than the model's
    /// training camera through a canonical camera at the training one
    /// (`crate::optics`; only where the model records it). Measured on the
    /// simulator's compact rig (session 21, model L, twenty unseen flights):
    /// E0s 11.26 / 13.99 → 9.06 / 12.94 m, correct detections 83.9 → 85.8 %
    /// (c201–c210), within 1σ 0.50–0.64 → 0.65–0.76, splits losing to a
    /// baseline 12 → 3, at a forecast cost on c201–c210 (E5s 20.36 → 23.75
    /// m); `false` serves every camera at its own pixels.
    #[serde(default = "yes")]
    pub canonical_camera: bool,
    pub pixel_track: PixelTrackConfig,
    pub filter: FilterConfig,
    #[serde(skip)]
    pub cues: CueConfig,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            object_threshold: 0.5,
            acquisition_threshold: 0.6,
            acquisition_cue: Some(AcquisitionCue::Foreground),
            max_cue_windows: 2,
            // 2, not 1: measured on two validation logs (seeds 205/206, not
            // trained on), one cue window beside a locked track let the
            // track stay on a night light (25 % of detections on the drone,
            // E0s 21.8 m); two let the moving drone take over (E0s 8.2 m).
            cue_windows_while_tracking: 2,
            gate_preference: 0.15,
            support_radius_px: default_support_radius_px(),
            support_preference: 0.0,
            max_unsupported_frames: default_max_unsupported_frames(),
            unsupported_report_prob: default_unsupported_report_prob(),
            shape_evidence_crops: 0,
            use_shape_evidence: true,
            still_acquisition_s: default_still_acquisition_s(),
            still_windows: default_still_windows(),
            still_candidates: default_still_candidates(),
            still_threshold: default_still_threshold(),
            sweep_windows: 0,
            canonical_camera: true,
            smoothing: true,
            max_speed_mps: default_max_speed_mps(),
            pixel_track: PixelTrackConfig::default(),
            filter: FilterConfig::default(),
            cues: CueConfig::default(),
        }
    }
}

fn yes() -> bool {
    true
}

fn default_max_speed_mps() -> f64 {
    25.0
}

fn default_max_unsupported_frames() -> usize {
    90
}

fn default_unsupported_report_prob() -> f32 {
    1.0
}

fn default_still_acquisition_s() -> f64 {
    3.0
}

fn default_still_windows() -> usize {
    4
}

fn default_still_candidates() -> usize {
    4
}

fn default_still_threshold() -> f32 {
    0.9
}

fn default_support_radius_px() -> f64 {
    8.0
}

/// The blobs cue windows are placed on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AcquisitionCue {
    /// Pixels standing out of their running background (static camera).
    Foreground,
    /// Two-polarity event blobs.
    Events,
}
