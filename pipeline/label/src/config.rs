//! [`LabelConfig`]: every parameter of the labeller, with defaults chosen
//! from physics and sensor specifications rather than from one rig: drone
//! sizes (0.3–1 m), speeds (≤ 25 m/s) and accelerations (≤ 15 m/s²) of
//! multirotors, LiDAR noise of centimetres, radar noise of decimetres and a
//! degree, clock offsets of up to a few hundred milliseconds.

use crate::LabelError;

mod params;

/// Parameters of a labelling run. [`LabelConfig::default`] is what
/// `uavcast label` uses.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelConfig {
    // --- ablations -------------------------------------------------------
    /// Temporal-KNN gradient filtering (`--no-tknn` clears it: plain
    /// nearest-centroid linking instead).
    pub temporal_knn: bool,
    /// Cross-modal alignment (`--no-align` clears it: the rig.yaml extrinsic,
    /// no camera clock correction, no snapping to image motion).
    pub align: bool,

    // --- range points ----------------------------------------------------
    /// Returns closer than this to their sensor are dropped (self-returns,
    /// spurious near-field points), m.
    pub min_range_m: f64,
    /// Returns farther than this are dropped, m.
    pub max_range_m: f64,

    // --- static structure (per sensor) -------------------------------------
    /// Voxel edge of the occupancy map, m (about a drone's size).
    pub voxel_m: f64,
    /// Occupancy time slot, s.
    pub static_slot_s: f64,
    /// Half-width of the occupancy window, s (≤ 31 slots).
    pub static_half_window_s: f64,
    /// A voxel occupied in at least this many slots…
    pub static_min_slots: u32,
    /// …spread over at least this long is structure, s (a target that stays
    /// in one voxel longer than this is lost as structure).
    pub static_min_span_s: f64,
    /// …or over this fraction of the time the log offers around the point
    /// (short logs and log ends).
    pub static_min_span_fraction: f64,
    /// Occupancy that appeared or vanished is not structure (a hovering
    /// drone): with at least this long empty before or after it, s…
    pub static_hover_empty_s: f64,
    /// …lasting at most this long, s…
    pub static_hover_max_s: f64,
    /// …and occupying at least this fraction of the slots it spans.
    pub static_hover_min_density: f64,

    // --- clusters ------------------------------------------------------------
    /// Single-linkage radius, m.
    pub cluster_radius_m: f64,
    /// Clusters larger than this are not a drone, m.
    pub max_cluster_extent_m: f64,

    // --- Temporal-KNN (Algorithm 1) -------------------------------------------
    /// K: neighbours per cluster in frames t+Δt and t+Δt+1.
    pub tknn_k: usize,
    /// Δt, s.
    pub tknn_dt_s: f64,
    /// τ: largest mean temporal gradient g kept, m/s.
    pub tknn_tau_mps: f64,
    /// Sparse returns: frames t+Δt and t+Δt+1 are a sensor's first two
    /// within Δt + this that return near the cluster (0: the first frame at
    /// Δt and its next, as in the paper's Algorithm 1), s.
    pub tknn_skip_s: f64,
    /// Slower vectors are static, m/s.
    pub min_speed_mps: f64,
    /// Fastest plausible target, m/s (neighbour gates, kinematic limits).
    pub max_speed_mps: f64,
    /// Largest plausible acceleration, m/s².
    pub max_accel_mps2: f64,
    /// Noise allowance added to neighbour gates, m.
    pub gate_slack_m: f64,

    // --- measurement noise ------------------------------------------------
    /// LiDAR range σ, m.
    pub lidar_range_sigma_m: f64,
    /// LiDAR angular σ, rad.
    pub lidar_angle_sigma_rad: f64,
    /// Radar range σ, m.
    pub radar_range_sigma_m: f64,
    /// Radar azimuth σ, rad.
    pub radar_angle_sigma_rad: f64,
    /// Radar elevation σ, rad (single-chip 77 GHz radars resolve elevation
    /// with few virtual channels: a few degrees).
    pub radar_elevation_sigma_rad: f64,
    /// σ of a cluster centroid about the target's centre (size, visible side), m.
    pub target_sigma_m: f64,
    /// Once the drone's size E is known, refit the tracks with a cluster
    /// that spans e < E of it floored at (E − e)/√12: it sees only part of
    /// the airframe (few returns, or the sensor's field of view cutting it),
    /// and its centroid may be anywhere in the part it does not see.
    pub partial_view_floor: bool,
    /// Per-point time gap that splits a cluster into two measurements, s.
    pub split_gap_s: f64,

    // --- kinematics -------------------------------------------------------
    /// White-jerk power spectral density of the constant-acceleration model, m²/s⁵.
    pub jerk_psd_m2_per_s5: f64,
    /// The steady mode's PSD (hovering, cruising), m²/s⁵: each interval's
    /// noise is the mixture of the two modes that an IMM pass gives it
    /// (`kinematics::modes`); 0 (or ≥ `jerk_psd_m2_per_s5`) keeps one mode.
    pub steady_jerk_psd_m2_per_s5: f64,
    /// Mean time between switches of the two modes, s.
    pub mode_switch_s: f64,
    /// A label's position σ is at least this fraction of the drone's size
    /// (its LiDAR extent): the bias of the returns' centroid, which lasts
    /// as long as the view of the airframe does.
    pub centroid_sigma_fraction: f64,
    /// χ² gate (3 dof) for measurements and association.
    pub gate_chi2: f64,
    /// Fewest clusters of a tracklet.
    pub min_tracklet_clusters: usize,
    /// Tracklets this close in time may merge, s.
    pub link_gap_s: f64,
    /// Tracks gather gated clusters this far beyond their ends, s.
    pub grow_s: f64,
    /// ... and only while the track's extrapolated position σ is within
    /// this, m (beyond, the gate is metres wide and takes clutter).
    pub grow_max_sigma_m: f64,
    /// Fewest clusters of a track.
    pub min_track_clusters: usize,
    /// Shortest track, s.
    pub min_track_duration_s: f64,
    /// Slowest mean speed of a track (else it is structure), m/s.
    pub min_mean_speed_mps: f64,
    /// A label needs a smoothed position σ at most this, m (how far gaps
    /// are bridged).
    pub max_position_sigma_m: f64,

    // --- clocks -------------------------------------------------------------
    /// Largest clock offset searched, s (range sensors and camera).
    pub max_clock_offset_s: f64,
    /// Grid step of the offset search, s.
    pub clock_grid_step_s: f64,
    /// Inlier distance of the range-sensor offset search, σ units of the
    /// sensor's noise.
    pub clock_inlier_sigma: f64,
    /// Fewest inliers for a range-sensor offset.
    pub clock_min_inliers: usize,
    /// Spans longer than this also estimate a drift, s.
    pub drift_min_span_s: f64,
    /// A range sensor whose clock the reference tracks' spans do not give
    /// (too few clusters where both see the drone) is timed against those
    /// tracks up to this far beyond their spans, extrapolated by the
    /// kinematic model, s (0: within the spans only).
    pub clock_extrapolate_s: f64,
    /// … while the extrapolated position σ stays within this, m. (0.5 s
    /// and 0.3 m reached 0.25 s past seed 3's LiDAR track and found 4 of the
    /// radar's clusters, too few; 0.8 s and 1 m found 13.)
    pub clock_extrapolate_max_sigma_m: f64,
    /// A range sensor left without a clock is timed where its tracks and
    /// those of the sensors on a known clock (or of another such sensor)
    /// hand the drone over: the offset under which both fit one trajectory
    /// ([`crate::handover`]). Chains through sensors that never see the
    /// drone while the reference does.
    pub clock_handover: bool,
    /// Largest σ of a handover's offset, s. The sensor's clusters carry
    /// that σ times the drone's speed, so labels resting on them say how
    /// uncertain they are.
    pub clock_handover_max_sigma_s: f64,
    /// The handover's measurements: those within this of where the two
    /// tracks meet, s.
    pub clock_handover_window_s: f64,

    // --- rotation from static structure --------------------------------------
    /// Use LiDAR occluding edges against image edges as the rotation prior of
    /// the alignment.
    pub edge_alignment: bool,
    /// Angular bin of the LiDAR range images, degrees.
    pub edge_bin_deg: f64,
    /// A neighbour this many times farther (or empty) makes an occluding edge.
    pub edge_range_jump: f64,
    /// Edge points used (a uniform subsample), at most.
    pub edge_max_points: usize,
    /// σ of the edge rotation as the alignment's prior, degrees.
    pub edge_prior_sigma_deg: f64,
    /// The edge rotation is trusted when the score ±3 prior σ away from the
    /// optimum is below this fraction of the optimum's on every axis…
    pub edge_max_sharpness: f64,
    /// …and the optimum's score is at least this many times the score of
    /// the rig.yaml rotation.
    pub edge_min_gain: f64,
    /// Time over which the drone's frames in Algorithm 2 are not independent,
    /// s: within it they share the same range returns and the same offset of
    /// the returns' centroid from the airframe's centre (a few points on one
    /// side of a large drone), so the sum over frames counts one error about
    /// `align_frame_correlation_s × frame rate` times. Against a trusted edge
    /// rotation, the prior's weight is multiplied by that count (its σ
    /// divided by the square root); the wide prior without one is a bound,
    /// not a measurement, and stays. The offset profile's confidence region
    /// (`align_profile_delta_loss`) is widened by the same count. 0: frames
    /// are independent.
    pub align_frame_correlation_s: f64,

    // --- image cues and alignment (Algorithm 2) ----------------------------
    /// Largest extrinsic rotation error searched, degrees.
    pub max_rotation_error_deg: f64,
    /// Half-size of the ORB / event crop around the predicted drone, px,
    /// before adding the margins for rotation and clock errors.
    pub crop_half_px: usize,
    /// Largest crop half-size, px.
    pub max_crop_half_px: usize,
    /// ORB features per crop.
    pub orb_features: usize,
    /// FAST threshold of ORB.
    pub orb_fast_threshold: u8,
    /// Flow vectors shorter than this have no direction for the cosine term, px.
    pub min_image_motion_px: f64,
    /// ORB matches moving less than this are background (keypoints sit on
    /// integer pixels), px per frame.
    pub min_orb_motion_px: f64,
    /// Event blobs moving less than this are not tracked targets, px per frame.
    pub min_event_motion_px: f64,
    /// A crop with more event blobs than this is noise (no event cues).
    pub max_event_blobs: usize,
    /// Centre–surround contrast over its robust spread for an appearance blob.
    pub blob_min_snr: f64,
    /// Appearance blobs kept per crop.
    pub max_blobs_per_crop: usize,
    /// Appearance blobs of consecutive frames link within the expected
    /// motion plus this, px.
    pub blob_link_px: f64,
    /// A dark event blob's position is the centroid of the events that this
    /// interval's log-intensity change makes on its own (each pixel
    /// `floor(|L_k − L_{k−1}| / C)`), not of the event frame's: an event
    /// pixel's reference carries the remainder of earlier changes, so an
    /// edge that darkens over several frames fires late, and the
    /// event-weighted centroid trails the mid-interval position (measured,
    /// session 26: 0.99 px behind it on seed 22, against 0.08 px for this
    /// one, and the camera clock 25.1 ms off through it). A light keeps
    /// the event frame's (see `cues::event_cues`). false: the event frame's
    /// for every blob.
    pub event_interval_centroid: bool,
    /// σ of a light's offset from the drone's centre along its flight, as a
    /// fraction of the drone's size from the range sensors (lights on the
    /// arms, a third of the size either side: 1/6); the camera clock's σ
    /// takes what that offset does to the clock where the matched cues are
    /// bright (see `AlignParams::light_offset_sigma_m`). 0: no such term.
    pub light_offset_fraction: f64,
    /// λ of the alignment loss `1 − cos + λ‖X2 − X2_ORB‖²`.
    pub align_lambda: f64,
    /// Scales that make the X2 components commensurate: position px,
    /// velocity px/s, acceleration px/s².
    pub x2_scale: [f64; 3],
    /// A frame's loss is capped at this (outlier pairs count once), unitless.
    pub align_loss_cap: f64,
    /// The alignment uses the track only where its position σ is at most
    /// this, m (radar-only stretches are too coarse to calibrate a camera).
    pub align_max_position_sigma_m: f64,
    /// Offsets within this loss of the best (per independent frame: times
    /// the frames that share one error, see `align_frame_correlation_s`)
    /// are consistent with the images: their spread is the reported clock
    /// (and rotation) uncertainty.
    pub align_profile_delta_loss: f64,
    /// The offset profile must rise this far above its minimum somewhere in
    /// ±`max_clock_offset_s` (per independent frame, as
    /// `align_profile_delta_loss`) for the images to determine the clock;
    /// flatter, the clock is reported unknown (σ of an offset uniform in
    /// the range). Measured depths per independent frame: 24–87 on 16
    /// full-rig logs whose clock came out within 25 ms; 3.7 (seed 13, 143 ms
    /// off) and 2.3 (an Avia-only rig, 201 ms off) where it did not.
    pub align_min_profile_depth: f64,
    /// Fewest matched frames for an alignment.
    pub align_min_frames: usize,
    /// Largest distance between the aligned projection and an image
    /// observation that still snaps the label, px.
    pub snap_max_px: f64,
    /// Keypoint-to-centre σ of an image observation, as a fraction of the
    /// drone's projected size (plus 1 px). The alignment uses the same σ as
    /// its position scale's floor (`AlignParams::size_fraction`): a cue on a
    /// large drone's light or arm is not at its centre.
    pub snap_size_fraction: f64,
    /// A label without image evidence needs its projection this precise, px.
    pub max_pixel_sigma_px: f64,
    /// Label frames where the track alone is too coarse (σ above
    /// `max_position_sigma_m`, at most `image_fusion_max_sigma_m`) when an
    /// image observation agrees: the position is then put on the camera ray
    /// through the observed pixel, and must reach `max_position_sigma_m`.
    pub image_fusion: bool,
    pub image_fusion_max_sigma_m: f64,
    /// After the alignment, refit the tracks with the camera's cues as
    /// bearing measurements where the range sensors alone are coarser than
    /// `bearing_min_sigma_m` (see `bearings`): the camera fixes the
    /// direction of a radar-only stretch, the radar its range.
    pub bearings: bool,
    pub bearing_min_sigma_m: f64,
    /// A frame is associated only where the track predicts the drone's
    /// pixel this precisely, px: a distractor more than ~5× this away is
    /// never taken for the drone.
    pub bearing_max_pixel_sigma_px: f64,
    /// χ² gates (2 degrees of freedom) of a cue against the prediction:
    /// inside the first to be taken, and no other observation inside the
    /// second.
    pub bearing_gate_chi2: f64,
    pub bearing_ambiguity_chi2: f64,
    /// A cue, or a track, slower than this in the image cannot be told by
    /// its motion from a feature of the scene: no snapping, no bearing,
    /// px/s.
    pub static_cue_px_per_s: f64,
    /// Association and refit rounds at most.
    pub bearing_rounds: usize,
    /// Image tracklets (see `bearings::tracklets`): a cue is linked to the
    /// previous frame's within this (plus half its size), px; windows of
    /// `bearing_tracklet_min_points` linked cues are associated where the
    /// track predicts the pixel within `bearing_tracklet_max_pixel_sigma_px`
    /// (0 points: no tracklets).
    pub bearing_link_gate_px: f64,
    pub bearing_tracklet_min_points: usize,
    pub bearing_tracklet_max_pixel_sigma_px: f64,
    /// A frame the range sensors alone could not label is labelled only
    /// with a bearing within this of it, s (infinite: no limit).
    pub bearing_max_gap_s: f64,
    /// Keep this many pixels inside the image border for a label, px.
    pub image_margin_px: f64,
    /// The drone is occluded when the camera's ray to it crosses at least
    /// this many LiDAR structure voxels.
    pub occlusion_min_voxels: usize,
    /// Return [`crate::Diagnostics`] with the output (costs one more grid pass).
    pub diagnostics: bool,
}

impl Default for LabelConfig {
    fn default() -> Self {
        Self {
            temporal_knn: true,
            align: true,
            min_range_m: 1.5,
            max_range_m: 150.0,
            voxel_m: 0.5,
            static_slot_s: 0.5,
            static_half_window_s: 8.0,
            static_min_slots: 4,
            static_min_span_s: 6.0,
            static_min_span_fraction: 0.6,
            static_hover_empty_s: 2.0,
            static_hover_max_s: 8.0,
            static_hover_min_density: 0.7,
            cluster_radius_m: 0.6,
            max_cluster_extent_m: 2.0,
            tknn_k: 2,
            tknn_dt_s: 0.2,
            tknn_tau_mps: 3.0,
            tknn_skip_s: 0.8,
            min_speed_mps: 0.5,
            max_speed_mps: 25.0,
            max_accel_mps2: 15.0,
            gate_slack_m: 0.6,
            lidar_range_sigma_m: 0.03,
            lidar_angle_sigma_rad: 0.002,
            radar_range_sigma_m: 0.3,
            radar_angle_sigma_rad: 0.021,
            radar_elevation_sigma_rad: 0.052,
            target_sigma_m: 0.1,
            partial_view_floor: true,
            split_gap_s: 0.01,
            jerk_psd_m2_per_s5: 20.0,
            steady_jerk_psd_m2_per_s5: 0.2,
            mode_switch_s: 2.0,
            centroid_sigma_fraction: 0.1,
            gate_chi2: 16.27,
            min_tracklet_clusters: 4,
            link_gap_s: 1.0,
            grow_s: 1.0,
            grow_max_sigma_m: 2.5,
            min_track_clusters: 10,
            min_track_duration_s: 1.0,
            min_mean_speed_mps: 0.3,
            max_position_sigma_m: 0.3,
            max_clock_offset_s: 0.3,
            clock_grid_step_s: 0.004,
            clock_inlier_sigma: 3.5,
            clock_min_inliers: 6,
            drift_min_span_s: 60.0,
            clock_extrapolate_s: 0.8,
            clock_extrapolate_max_sigma_m: 1.0,
            clock_handover: true,
            clock_handover_max_sigma_s: 0.05,
            clock_handover_window_s: 1.5,
            edge_alignment: true,
            edge_bin_deg: 0.2,
            edge_range_jump: 1.3,
            edge_max_points: 4000,
            edge_prior_sigma_deg: 0.1,
            edge_max_sharpness: 0.99,
            edge_min_gain: 1.3,
            align_frame_correlation_s: 0.3,
            max_rotation_error_deg: 4.0,
            crop_half_px: 24,
            max_crop_half_px: 160,
            orb_features: 60,
            orb_fast_threshold: 12,
            min_image_motion_px: 0.3,
            min_orb_motion_px: 1.5,
            min_event_motion_px: 0.3,
            max_event_blobs: 12,
            blob_min_snr: 6.0,
            max_blobs_per_crop: 6,
            blob_link_px: 3.0,
            event_interval_centroid: true,
            light_offset_fraction: 1.0 / 6.0,
            align_lambda: 1.0,
            x2_scale: [3.0, 20.0, 2000.0],
            align_loss_cap: 4.0,
            align_max_position_sigma_m: 0.12,
            align_profile_delta_loss: 0.45,
            align_min_profile_depth: 9.0,
            align_min_frames: 20,
            snap_max_px: 12.0,
            snap_size_fraction: 0.25,
            max_pixel_sigma_px: 4.0,
            image_fusion: true,
            image_fusion_max_sigma_m: 2.0,
            bearings: true,
            bearing_min_sigma_m: 0.1,
            bearing_max_pixel_sigma_px: 2.5,
            bearing_gate_chi2: 9.21,
            bearing_ambiguity_chi2: 18.4,
            static_cue_px_per_s: 5.0,
            bearing_rounds: 24,
            bearing_link_gate_px: 2.5,
            // Off: measured in session 15 (pipeline/label/RESULTS.md), with
            // 8 points and a 0.1-s gap seed 14 gained 14 labels and seed
            // 7 lost 17, and seed 6's median went 0.38 → 0.44 px.
            bearing_tracklet_min_points: 0,
            bearing_tracklet_max_pixel_sigma_px: 10.0,
            bearing_max_gap_s: f64::INFINITY,
            image_margin_px: 2.0,
            occlusion_min_voxels: 3,
            diagnostics: false,
        }
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), LabelError> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(LabelError::config(field, format!("must be a positive number, got {v}"))) }
}

impl LabelConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), LabelError> {
        let positives = [
            ("min_range_m", self.min_range_m),
            ("max_range_m", self.max_range_m),
            ("voxel_m", self.voxel_m),
            ("static_slot_s", self.static_slot_s),
            ("static_half_window_s", self.static_half_window_s),
            ("static_min_span_s", self.static_min_span_s),
            ("static_min_span_fraction", self.static_min_span_fraction),
            ("static_hover_empty_s", self.static_hover_empty_s),
            ("static_hover_max_s", self.static_hover_max_s),
            ("cluster_radius_m", self.cluster_radius_m),
            ("max_cluster_extent_m", self.max_cluster_extent_m),
            ("tknn_dt_s", self.tknn_dt_s),
            ("tknn_tau_mps", self.tknn_tau_mps),
            ("max_speed_mps", self.max_speed_mps),
            ("max_accel_mps2", self.max_accel_mps2),
            ("lidar_range_sigma_m", self.lidar_range_sigma_m),
            ("lidar_angle_sigma_rad", self.lidar_angle_sigma_rad),
            ("radar_range_sigma_m", self.radar_range_sigma_m),
            ("radar_angle_sigma_rad", self.radar_angle_sigma_rad),
            ("radar_elevation_sigma_rad", self.radar_elevation_sigma_rad),
            ("target_sigma_m", self.target_sigma_m),
            ("split_gap_s", self.split_gap_s),
            ("jerk_psd_m2_per_s5", self.jerk_psd_m2_per_s5),
            ("mode_switch_s", self.mode_switch_s),
            ("gate_chi2", self.gate_chi2),
            ("max_position_sigma_m", self.max_position_sigma_m),
            ("image_fusion_max_sigma_m", self.image_fusion_max_sigma_m),
            ("align_max_position_sigma_m", self.align_max_position_sigma_m),
            ("max_clock_offset_s", self.max_clock_offset_s),
            ("clock_grid_step_s", self.clock_grid_step_s),
            ("clock_inlier_sigma", self.clock_inlier_sigma),
            ("drift_min_span_s", self.drift_min_span_s),
            ("max_rotation_error_deg", self.max_rotation_error_deg),
            ("edge_bin_deg", self.edge_bin_deg),
            ("edge_range_jump", self.edge_range_jump),
            ("edge_prior_sigma_deg", self.edge_prior_sigma_deg),
            ("edge_max_sharpness", self.edge_max_sharpness),
            ("edge_min_gain", self.edge_min_gain),
            ("align_lambda", self.align_lambda),
            ("align_loss_cap", self.align_loss_cap),
            ("snap_max_px", self.snap_max_px),
            ("max_pixel_sigma_px", self.max_pixel_sigma_px),
            ("snap_size_fraction", self.snap_size_fraction),
            ("grow_max_sigma_m", self.grow_max_sigma_m),
            ("bearing_min_sigma_m", self.bearing_min_sigma_m),
            ("bearing_max_pixel_sigma_px", self.bearing_max_pixel_sigma_px),
            ("bearing_gate_chi2", self.bearing_gate_chi2),
            ("static_cue_px_per_s", self.static_cue_px_per_s),
            ("bearing_link_gate_px", self.bearing_link_gate_px),
            ("bearing_tracklet_max_pixel_sigma_px", self.bearing_tracklet_max_pixel_sigma_px),
        ];
        for (field, v) in positives {
            positive(field, v)?;
        }
        for (i, v) in self.x2_scale.iter().enumerate() {
            positive(["x2_scale[0]", "x2_scale[1]", "x2_scale[2]"][i], *v)?;
        }
        if !(self.centroid_sigma_fraction >= 0.0 && self.centroid_sigma_fraction <= 1.0) {
            return Err(LabelError::config("centroid_sigma_fraction", "must be in [0, 1]"));
        }
        if !(self.steady_jerk_psd_m2_per_s5 >= 0.0 && self.steady_jerk_psd_m2_per_s5.is_finite()) {
            return Err(LabelError::config("steady_jerk_psd_m2_per_s5", "must be a finite number ≥ 0 (0: one mode)"));
        }
        if self.min_range_m >= self.max_range_m {
            return Err(LabelError::config("min_range_m", format!("must be below max_range_m ({})", self.max_range_m)));
        }
        if self.static_half_window_s / self.static_slot_s > 31.0 {
            return Err(LabelError::config("static_half_window_s", "may span at most 31 slots"));
        }
        if self.static_min_span_s > 2.0 * self.static_half_window_s {
            return Err(LabelError::config("static_min_span_s", "must fit in the window (2 × static_half_window_s)"));
        }
        if !(self.static_hover_min_density > 0.0 && self.static_hover_min_density <= 1.0) {
            return Err(LabelError::config("static_hover_min_density", "must be in (0, 1]"));
        }
        if !(self.tknn_skip_s >= 0.0 && self.tknn_skip_s.is_finite()) {
            return Err(LabelError::config("tknn_skip_s", format!("must be a finite number ≥ 0 (0: no skipping), got {}", self.tknn_skip_s)));
        }
        if self.tknn_k == 0 || self.tknn_k > 64 {
            return Err(LabelError::config("tknn_k", format!("must be 1–64, got {}", self.tknn_k)));
        }
        if self.min_speed_mps < 0.0 || self.min_speed_mps >= self.max_speed_mps {
            return Err(LabelError::config("min_speed_mps", "must be ≥ 0 and below max_speed_mps"));
        }
        if self.orb_features == 0 {
            return Err(LabelError::config("orb_features", "must be at least 1"));
        }
        if self.crop_half_px < 24 || self.max_crop_half_px < self.crop_half_px {
            return Err(LabelError::config("crop_half_px", "must be ≥ 24 px (ORB's border) and ≤ max_crop_half_px"));
        }
        if !(self.clock_extrapolate_s >= 0.0 && self.clock_extrapolate_s <= 10.0) {
            return Err(LabelError::config("clock_extrapolate_s", "must be in [0, 10] s"));
        }
        if !(self.clock_handover_max_sigma_s > 0.0 && self.clock_handover_max_sigma_s <= 1.0) {
            return Err(LabelError::config("clock_handover_max_sigma_s", "must be in (0, 1] s"));
        }
        if !(self.clock_handover_window_s > 0.0 && self.clock_handover_window_s <= 60.0) {
            return Err(LabelError::config("clock_handover_window_s", "must be in (0, 60] s"));
        }
        if !(self.clock_extrapolate_max_sigma_m >= 0.0) {
            return Err(LabelError::config("clock_extrapolate_max_sigma_m", "must be ≥ 0 m"));
        }
        if !(self.bearing_max_gap_s > 0.0) {
            return Err(LabelError::config("bearing_max_gap_s", "must be positive (infinite: no limit)"));
        }
        if !(self.bearing_ambiguity_chi2 >= self.bearing_gate_chi2) {
            return Err(LabelError::config("bearing_ambiguity_chi2", "must be at least bearing_gate_chi2"));
        }
        if !(self.align_frame_correlation_s >= 0.0 && self.align_frame_correlation_s <= 10.0) {
            return Err(LabelError::config("align_frame_correlation_s", "must be in [0, 10] s"));
        }
        if !(self.light_offset_fraction >= 0.0 && self.light_offset_fraction <= 1.0) {
            return Err(LabelError::config("light_offset_fraction", "must be in [0, 1] (0: no light term)"));
        }
        if !(self.image_margin_px >= 0.0) {
            return Err(LabelError::config("image_margin_px", "must be ≥ 0"));
        }
        for (field, v) in [("align_profile_delta_loss", self.align_profile_delta_loss), ("align_min_profile_depth", self.align_min_profile_depth)] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(LabelError::config(field, "must be finite and ≥ 0 (0: off)"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_bad_values_name_the_field() {
        LabelConfig::default().validate().unwrap();
        let bad = LabelConfig { tknn_tau_mps: -1.0, ..LabelConfig::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("tknn_tau_mps"));
        let bad = LabelConfig { tknn_k: 0, ..LabelConfig::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("tknn_k"));
        let bad = LabelConfig { static_half_window_s: 40.0, ..LabelConfig::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("static_half_window_s"));
    }

    #[test]
    fn the_edge_prior_narrows_by_the_frames_that_share_one_error() {
        let config = LabelConfig::default();
        let own_deg = config.edge_prior_sigma_deg;
        let own = own_deg.to_radians();
        // 0.3 s of 30-Hz frames: 9 frames, σ / 3.
        assert!((config.edge_prior_sigma_rad(own_deg, 1.0 / 30.0) / own - 1.0 / 3.0).abs() < 1e-9);
        // 60 Hz: 18 frames.
        assert!((config.edge_prior_sigma_rad(own_deg, 1.0 / 60.0) / own - 1.0 / 18f64.sqrt()).abs() < 1e-9);
        // Frames slower than the correlation time are independent.
        assert_eq!(config.edge_prior_sigma_rad(own_deg, 0.5), own);
        let independent = LabelConfig { align_frame_correlation_s: 0.0, ..LabelConfig::default() };
        assert_eq!(independent.edge_prior_sigma_rad(own_deg, 1.0 / 30.0), own);
        assert!(LabelConfig { align_frame_correlation_s: -0.1, ..LabelConfig::default() }.validate().is_err());
        // The edge's σ: its jackknife's, never below the configured floor.
        assert_eq!(config.edge_sigma_deg(0.3), 0.3);
        assert_eq!(config.edge_sigma_deg(0.01), own_deg);
        assert_eq!(config.edge_sigma_deg(f64::NAN), own_deg);
    }
}
