//! What each stage of the labeller takes from a [`LabelConfig`].

use super::LabelConfig;
use crate::bearings::BearingParams;
use crate::clock::OffsetParams;
use crate::cluster::ClusterParams;
use crate::handover::HandoverParams;
use crate::kinematics::KinematicModel;
use crate::static_map::StaticParams;
use crate::tknn::TknnParams;
use crate::tracks::TrackParams;

impl LabelConfig {
    pub(crate) fn static_params(&self) -> StaticParams {
        StaticParams {
            voxel_m: self.voxel_m,
            slot_s: self.static_slot_s,
            half_window_s: self.static_half_window_s,
            min_slots: self.static_min_slots,
            min_span_s: self.static_min_span_s,
            min_span_fraction: self.static_min_span_fraction,
            hover_empty_s: self.static_hover_empty_s,
            hover_max_s: self.static_hover_max_s,
            hover_min_density: self.static_hover_min_density,
        }
    }

    pub(crate) fn cluster_params(&self) -> ClusterParams {
        ClusterParams { radius_m: self.cluster_radius_m, max_extent_m: self.max_cluster_extent_m, min_points: 1 }
    }

    pub(crate) fn tknn_params(&self) -> TknnParams {
        TknnParams {
            k: self.tknn_k,
            dt_s: self.tknn_dt_s,
            tau_mps: self.tknn_tau_mps,
            max_speed_mps: self.max_speed_mps,
            min_speed_mps: self.min_speed_mps,
            gate_slack_m: self.gate_slack_m,
            skip_s: self.tknn_skip_s,
        }
    }

    pub(crate) fn kinematic_model(&self) -> KinematicModel {
        KinematicModel {
            jerk_psd_m2_per_s5: self.jerk_psd_m2_per_s5,
            steady_jerk_psd_m2_per_s5: self.steady_jerk_psd_m2_per_s5,
            mode_switch_s: self.mode_switch_s,
            initial_velocity_sigma_mps: self.max_speed_mps / 2.0,
            initial_acceleration_sigma_mps2: self.max_accel_mps2 / 2.0,
            gate_chi2: self.gate_chi2,
        }
    }

    pub(crate) fn track_params(&self) -> TrackParams {
        TrackParams {
            model: self.kinematic_model(),
            target_sigma_m: self.target_sigma_m,
            partial_view_extent_m: f64::NAN,
            split_gap_s: self.split_gap_s,
            min_tracklet_clusters: self.min_tracklet_clusters,
            link_gap_s: self.link_gap_s,
            grow_s: self.grow_s,
            grow_max_sigma_m: self.grow_max_sigma_m,
            min_track_clusters: self.min_track_clusters,
            min_track_duration_s: self.min_track_duration_s,
            min_mean_speed_mps: self.min_mean_speed_mps,
            max_speed_mps: self.max_speed_mps,
            max_accel_mps2: self.max_accel_mps2,
        }
    }

    pub(crate) fn bearing_params(&self) -> BearingParams {
        BearingParams {
            min_sigma_m: self.bearing_min_sigma_m,
            max_pixel_sigma_px: self.bearing_max_pixel_sigma_px,
            gate_chi2: self.bearing_gate_chi2,
            ambiguity_chi2: self.bearing_ambiguity_chi2,
            velocity_scale_px_per_s: self.x2_scale[1],
            static_px_per_s: self.static_cue_px_per_s,
            rounds: self.bearing_rounds,
            link_gate_px: self.bearing_link_gate_px,
            tracklet_min_points: self.bearing_tracklet_min_points,
            tracklet_max_pixel_sigma_px: self.bearing_tracklet_max_pixel_sigma_px,
        }
    }

    pub(crate) fn offset_params(&self) -> OffsetParams {
        OffsetParams {
            max_offset_s: self.max_clock_offset_s,
            grid_step_s: self.clock_grid_step_s,
            inlier_sigma: self.clock_inlier_sigma,
            max_speed_mps: self.max_speed_mps,
            min_inliers: self.clock_min_inliers,
            drift_min_span_s: self.drift_min_span_s,
            extrapolate_s: 0.0,
            extrapolate_max_sigma_m: 0.0,
        }
    }

    /// [`Self::offset_params`] with the reference tracks extrapolated
    /// beyond their spans: for a sensor whose clock the spans alone do not
    /// give. Twice the inliers are needed, since an extrapolation carries
    /// the track's end state, which a drone entering a field of view can
    /// bias (measured: seed 13's Mid-360 timed 142 ms off on 6 inliers).
    pub(crate) fn offset_params_extrapolated(&self) -> OffsetParams {
        OffsetParams {
            extrapolate_s: self.clock_extrapolate_s,
            extrapolate_max_sigma_m: self.clock_extrapolate_max_sigma_m,
            min_inliers: 2 * self.clock_min_inliers,
            ..self.offset_params()
        }
    }

    /// Parameters of a clock handover ([`crate::handover`]): the offset
    /// search of the range sensors, meetings up to the extrapolation's
    /// reach apart, half the offset search's inliers on each side (the
    /// continuity of the motion carries the rest).
    pub(crate) fn handover_params(&self) -> HandoverParams {
        HandoverParams {
            max_offset_s: self.max_clock_offset_s,
            grid_step_s: 0.01,
            max_gap_s: self.clock_extrapolate_s,
            window_s: self.clock_handover_window_s,
            min_measurements: self.clock_min_inliers.div_ceil(2).max(3),
            max_sigma_s: self.clock_handover_max_sigma_s,
            max_excess_per_measurement: 2.0,
            min_ambiguity_margin: 9.0,
        }
    }

    /// σ per axis of an edge rotation, degrees: its spatial jackknife's
    /// ([`crate::edges::jackknife_sigma_rad`]), at least
    /// `edge_prior_sigma_deg` (a jackknife of four strips has three degrees
    /// of freedom and can come out small by chance).
    pub(crate) fn edge_sigma_deg(&self, jackknife_sigma_deg: f64) -> f64 {
        if jackknife_sigma_deg.is_finite() { self.edge_prior_sigma_deg.max(jackknife_sigma_deg) } else { self.edge_prior_sigma_deg }
    }

    /// σ of a trusted edge rotation (its own σ per axis, degrees) as
    /// Algorithm 2's prior: divided by the square root of the number of
    /// camera frames that share one error (see
    /// [`Self::align_frame_correlation_s`]), rad.
    pub(crate) fn edge_prior_sigma_rad(&self, edge_sigma_deg: f64, frame_dt_s: f64) -> f64 {
        edge_sigma_deg.to_radians() / self.correlated_frames(frame_dt_s).sqrt()
    }

    /// How many camera frames share one error in Algorithm 2's loss (at least
    /// 1): the loss summed over frames counts it that many times, so a
    /// difference of loss means that much less (the offset profile's
    /// confidence region widens by it, the edge prior weighs it more).
    pub(crate) fn correlated_frames(&self, frame_dt_s: f64) -> f64 {
        (self.align_frame_correlation_s / frame_dt_s).max(1.0)
    }
}
