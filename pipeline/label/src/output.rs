//! What a labelling run returns: one [`LabelRow`] per labelled camera frame
//! and a [`LabelSummary`] of the run, plus [`Progress`] reports on the way.

use serde::{Deserialize, Serialize};

use crate::cues::CueSource;

/// Pipeline stages, for progress reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Stage {
    /// First pass over the log (unit: bytes).
    ReadingRangeSensors,
    /// Per-sensor tracks, clock offsets, merged tracks (unit: steps).
    Tracking,
    /// Second pass: camera frames near the track (unit: bytes).
    ReadingCamera,
    /// Cross-modal alignment (unit: steps).
    Aligning,
    /// Emitting labels (unit: camera frames).
    Labelling,
}

/// A progress report: `done` of `total` units of the stage.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Progress {
    pub stage: Stage,
    pub done: u64,
    pub total: u64,
}

/// The image observation a label was snapped to.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImageEvidence {
    pub source: CueSource,
    /// The observed position, px.
    pub pixel: [f64; 2],
    /// Observed minus aligned projection, px.
    pub offset_px: [f64; 2],
    /// Event blob's larger box side (0 for ORB), px.
    pub size_px: f64,
}

/// One label: the drone at a camera frame's stamp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LabelRow {
    /// The camera frame's stamp (camera clock), ns.
    pub timestamp_ns: i64,
    /// Label pixel `[u, v]`: the aligned projection, fused with the matched
    /// image motion where they agree.
    pub pixel: [f64; 2],
    /// X3 in the rig frame at the frame's time (re-timed to the camera clock).
    pub position_in_rig_m: [f64; 3],
    pub velocity_in_rig_mps: [f64; 3],
    pub acceleration_in_rig_mps2: [f64; 3],
    /// Confidence in (0, 1]: track certainty times image agreement.
    pub score: f64,
    // ---- not in labels.csv ----
    /// Image velocity of the aligned projection, px/s.
    pub pixel_velocity_px_per_s: [f64; 2],
    /// 1σ of the label pixel, px.
    pub pixel_sigma_px: f64,
    /// 1σ (largest axis) of the smoothed position, m.
    pub position_sigma_m: f64,
    /// Distance from the camera, m.
    pub range_m: f64,
    /// Box extent evidence: the drone's size from its LiDAR clusters (m) and
    /// that size projected at this range (px).
    pub extent_m: f64,
    pub projected_size_px: f64,
    /// The image observation the pixel was snapped to, if any.
    pub evidence: Option<ImageEvidence>,
}

/// The clock of one range sensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorClockEstimate {
    pub name: String,
    pub topic: String,
    /// Camera clock minus this sensor's clock (at the log epoch), ns:
    /// `t_camera = t_sensor + offset_to_camera_ns`.
    pub offset_to_camera_ns: i64,
    /// Sensor clock minus reference clock rate error, ppm (0 when not estimated).
    pub drift_ppm: f64,
    /// Whether the offset was estimated (the reference sensor's is 0 by definition).
    pub estimated: bool,
    pub reference: bool,
    /// Clusters that agree with the reference tracks at the estimate.
    pub inliers: usize,
    /// Their RMS distance to the reference tracks, m.
    pub rms_m: f64,
    /// Set when a handover timed this sensor (it never saw the drone long
    /// enough while the sensors on a known clock did): the clock's σ, ms.
    /// `inliers` and `rms_m` are then the handover's measurements of this
    /// sensor and their RMS distance to the joint trajectory.
    #[serde(default)]
    pub handover_sigma_ms: Option<f64>,
    /// Set when this sensor was tracked only with its frames paired through
    /// the scans that miss the drone (it returns from it in a few scans:
    /// `LabelConfig::tknn_skip_s`).
    #[serde(default)]
    pub sparse_pairing: bool,
}

/// The camera correction the alignment found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RotationCorrection {
    /// Axis-angle ω (camera frame, rad): `camera_from_rig = exp(ω) · camera_from_rig(rig.yaml)`.
    pub axis_angle_rad: [f64; 3],
    /// |ω|, degrees.
    pub angle_deg: f64,
    /// 1σ of the rotation, degrees (NaN when not estimated).
    pub sigma_deg: f64,
}

impl RotationCorrection {
    /// The camera's `rig_from_camera` corrected: given the rig file's
    /// (`reported`), the one the alignment found,
    /// `rig_from_camera = reported · exp(ω)⁻¹` (the camera centre stays
    /// where the rig file puts it: only the rotation is estimated).
    pub fn corrected_rig_from_camera(&self, reported: &nalgebra::Isometry3<f64>) -> nalgebra::Isometry3<f64> {
        let e = nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::from(self.axis_angle_rad));
        nalgebra::Isometry3::from_parts(reported.translation, reported.rotation * e.inverse())
    }

    /// `rig` with its camera's extrinsic corrected
    /// ([`RotationCorrection::corrected_rig_from_camera`]); everything else,
    /// the camchain path included, as it was.
    pub fn aligned_rig(&self, rig: &uavcast_geometry::Rig) -> uavcast_geometry::Rig {
        let mut aligned = rig.clone();
        aligned.camera.rig_from_camera = self.corrected_rig_from_camera(&rig.camera.rig_from_camera);
        aligned
    }
}

/// Why camera frames got no label.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RejectCounts {
    /// No track near the frame's time.
    pub no_track: usize,
    /// A track, but the position is too uncertain (gap too long to bridge).
    pub uncertain: usize,
    /// The drone projects outside the image or behind the camera.
    pub not_visible: usize,
    /// LiDAR structure lies between the camera and the drone.
    pub occluded: usize,
}

/// What happened in a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LabelSummary {
    pub frames: usize,
    pub labelled: usize,
    pub rejected: RejectCounts,
    /// Labels whose pixel was snapped to image motion.
    pub snapped: usize,
    /// Whether the alignment ran and succeeded (`false` with `--no-align`
    /// or when too few frames matched).
    pub aligned: bool,
    pub rotation_correction: Option<RotationCorrection>,
    /// The rotation from static structure (LiDAR edges against image
    /// edges), when trusted; the alignment's prior.
    pub edge_rotation: Option<RotationCorrection>,
    /// The edge search's optimum, trusted or not.
    pub edge_candidate: Option<RotationCorrection>,
    /// Edge points used and the edge score's gain over the rig.yaml rotation
    /// (reported whether or not the edge rotation was trusted).
    pub edge_points: usize,
    pub edge_score_gain: f64,
    /// Largest edge score ±3 prior σ from the optimum over the optimum's
    /// (trusted below `edge_max_sharpness`: a sharp peak).
    pub edge_sharpness: f64,
    /// The edge rotation's σ per axis from a spatial jackknife (image
    /// strips left out in turn), degrees.
    #[serde(default)]
    pub edge_jackknife_sigma_deg: f64,
    /// `t_reference = t_camera + camera_to_reference_ns` (the reference
    /// range sensor's clock), ns.
    pub camera_to_reference_ns: i64,
    pub camera_offset_sigma_ns: f64,
    pub sensor_clocks: Vec<SensorClockEstimate>,
    /// Range points read, and those left after static removal.
    pub points_total: u64,
    pub points_moving: u64,
    pub clusters: usize,
    /// Temporal-KNN on the merged frames.
    pub tknn_vectors_kept: usize,
    pub tknn_rejected_gradient: usize,
    pub tknn_rejected_static: usize,
    /// Cluster points that Temporal-KNN linked over (per-sensor runs and the
    /// merged run together; its time is `seconds.temporal_knn`).
    pub tknn_points: u64,
    /// Selected drone tracks and their total duration, s.
    pub track_list: Vec<TrackInfo>,
    pub tracks: usize,
    pub track_seconds: f64,
    /// Image bearings the tracks were refitted with (`bearings`).
    #[serde(default)]
    pub bearings: usize,
    /// Alignment frames with cues, matched, and mean loss before and after.
    pub align_frames_considered: usize,
    pub align_frames_matched: usize,
    pub align_loss_initial: f64,
    pub align_loss_final: f64,
    /// Angular diameter of the directions the drone was matched in, degrees
    /// (below ~10° the rotation about that direction is barely observable).
    pub align_observed_spread_deg: f64,
    /// Highest loss of Algorithm 2's offset profile above its minimum.
    #[serde(default)]
    pub align_profile_depth: f64,
    /// Whether the images determined the camera clock (a deep enough
    /// profile); when not, `camera_offset_sigma_ns` is that of an offset
    /// uniform in ±`max_clock_offset_s`.
    #[serde(default)]
    pub camera_clock_determined: bool,
    /// Camera frames decoded in the second pass, ORB crops and their cost.
    pub frames_decoded: usize,
    pub orb_crops: usize,
    pub orb_seconds: f64,
    /// Event contrast threshold set from the image noise, log units.
    pub event_threshold: f64,
    /// Messages skipped (undecodable or out of stamp order).
    pub skipped_messages: usize,
    /// Wall-clock time of each stage.
    pub seconds: StageSeconds,
}

/// One selected drone track.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrackInfo {
    /// First and last measurement, camera clock, ns.
    pub start_ns: i64,
    pub end_ns: i64,
    pub clusters: usize,
    /// Clusters per range sensor (rig order: LiDARs, then radars).
    pub clusters_per_sensor: Vec<usize>,
    pub mean_range_m: f64,
    pub mean_speed_mps: f64,
}

/// Wall-clock seconds per stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageSeconds {
    pub read_range_sensors: f64,
    pub per_sensor_tracking: f64,
    pub clock_offsets: f64,
    pub merged_tracking: f64,
    /// Temporal-KNN alone (inside the two tracking stages).
    pub temporal_knn: f64,
    pub read_camera: f64,
    pub align: f64,
    #[serde(default)]
    pub bearings: f64,
    pub labels: f64,
}

/// Labels and summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LabelOutput {
    pub rows: Vec<LabelRow>,
    pub summary: LabelSummary,
    /// With [`crate::LabelConfig::diagnostics`]: the alignment's inner workings.
    pub diagnostics: Option<Diagnostics>,
}

/// How the alignment saw the log.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Diagnostics {
    /// Grid stage: (camera offset δ s, capped loss, rotation ω rad).
    pub offset_profile: Vec<(f64, f64, [f64; 3])>,
    /// Image cues per camera frame (ORB, event).
    pub cues_per_frame: Vec<(usize, usize)>,
    /// What the alignment saw, to re-run it: camera stamps (s since the
    /// epoch, camera clock), the cues of each frame and the drone's sampled
    /// positions (reference clock).
    pub camera_times_s: Vec<f64>,
    #[serde(skip)]
    pub cues: Vec<Vec<crate::cues::ImageMotion>>,
    pub track: crate::drone::SampledTrajectory,
    /// Why each unlabelled camera frame got no label: (stamp ns, reason).
    pub rejects: Vec<(i64, String)>,
    /// The clusters of the drone's tracks after the bearings stage (times on
    /// the reference clock).
    #[serde(skip)]
    pub track_members: Vec<crate::cluster::Cluster>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

    #[test]
    fn the_correction_takes_the_rig_files_extrinsic_back_to_the_true_one() {
        // As the simulator perturbs it: reported = true · exp(axis · angle).
        let truth = Isometry3::from_parts(
            Translation3::new(0.12, 0.0, 0.22),
            UnitQuaternion::from_euler_angles(-1.9, 0.1, -1.6),
        );
        let error = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.8, 0.5).normalize() * 1.7f64.to_radians());
        let reported = Isometry3::from_parts(truth.translation, truth.rotation * error);
        let w = error.scaled_axis();
        let c = RotationCorrection { axis_angle_rad: [w.x, w.y, w.z], angle_deg: w.norm().to_degrees(), sigma_deg: 0.05 };
        let fixed = c.corrected_rig_from_camera(&reported);
        assert!(fixed.rotation.angle_to(&truth.rotation) < 1e-12);
        assert_eq!(fixed.translation, truth.translation);
        // No correction, no change.
        let none = RotationCorrection { axis_angle_rad: [0.0; 3], angle_deg: 0.0, sigma_deg: 0.0 };
        assert!(none.corrected_rig_from_camera(&reported).rotation.angle_to(&reported.rotation) < 1e-15);
    }
}
