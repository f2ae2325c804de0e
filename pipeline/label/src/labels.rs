//! One label per camera frame: the smoothed 3-D state at the frame's time on
//! the reference clock, projected with the aligned extrinsic, and snapped to
//! the frame's image motion where the two agree.
//!
//! Snapping is a precision-weighted fusion: the projection's pixel σ (the
//! smoothed position covariance through the projection Jacobian, plus the
//! rotation estimate's σ) against the observation's (1 px plus a fraction of
//! the drone's projected size, since a keypoint or event blob sits somewhere
//! on the silhouette). Only an observation within 3σ of the two (at most
//! `snap_max_px`) and with a consistent image velocity is used. Where that
//! gate reaches beyond the drone's half-size, only while the observation
//! moves faster than `static_cue_px_per_s` and the track faster than that
//! by 3σ of its image velocity (slower, a feature of the scene could pass
//! for the drone: a radar-only hover's velocity wanders by 6–15 px/s).
//!
//! A frame gets no label when the drone projects outside the image (or
//! behind the camera's valid sheet), when LiDAR structure (a tree crown, a
//! wall) lies on the camera's ray to it (image cues near structure are not
//! trusted to overrule that), or when, without image evidence, the
//! projection alone is less precise than `max_pixel_sigma_px`.
//!
//! Score = track certainty · image agreement, with track certainty
//! `exp(−(σ_p / σ_max)²)` (σ_p the smoothed position σ) and image agreement 1
//! when snapped, 0.8 without an observation, and lower as the observation
//! disagrees.

use nalgebra::{Isometry3, Matrix2, Point3, Vector3};

use crate::kinematics::SmoothedState;
use crate::static_map::{VoxelMap, structure_on_segment};
use uavcast_geometry::MeiCamera;

use crate::cues::{CueSource, ImageMotion, cue_sigma_px};
use crate::drone::DroneTrajectory;
use crate::output::{ImageEvidence, LabelRow};
use crate::rotation::RotationUncertainty;
use crate::LabelConfig;

/// Why a frame got no label.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reject {
    NoTrack,
    Uncertain,
    NotVisible,
    Occluded,
}

pub(crate) struct Labeller<'a> {
    pub camera: &'a MeiCamera,
    pub camera_from_rig: Isometry3<f64>,
    pub drone: &'a DroneTrajectory,
    pub config: &'a LabelConfig,
    /// The drone's size, m (NaN when unknown).
    pub extent_m: f64,
    /// The aligned camera rotation's uncertainty.
    pub rotation: RotationUncertainty,
    /// σ of the camera clock offset, s: a re-timed state is that uncertain
    /// along its velocity.
    pub offset_sigma_s: f64,
    /// LiDAR structure voxels, for occlusion along the camera ray.
    pub structure: &'a VoxelMap<()>,
    pub camera_in_rig: Vector3<f64>,
}

impl Labeller<'_> {
    /// The label of the frame at `reference_time_s` (the previous frame's
    /// time places event cues, which observe the mid-interval position).
    pub fn label(
        &self,
        stamp_ns: i64,
        reference_time_s: f64,
        previous_reference_time_s: Option<f64>,
        cues: &[ImageMotion],
    ) -> Result<LabelRow, Reject> {
        let cfg = self.config;
        let Some(track) = self.drone.track_at(reference_time_s) else {
            let any = self.drone.tracks.iter().any(|t| {
                let (a, b) = t.span_s();
                reference_time_s >= a - self.drone.max_extrapolation_s && reference_time_s <= b + self.drone.max_extrapolation_s
            });
            return Err(if any { Reject::Uncertain } else { Reject::NoTrack });
        };
        let state = track.trajectory.state_at(reference_time_s);
        let p_rig = state.position();
        let pc = (self.camera_from_rig * Point3::from(p_rig)).coords;
        let Some((pixel, j)) = self.camera.project_with_jacobian(&pc) else { return Err(Reject::NotVisible) };
        let m = cfg.image_margin_px;
        let size = self.camera.size_px();
        if pixel.x < m || pixel.y < m || pixel.x >= size.x - m || pixel.y >= size.y - m {
            return Err(Reject::NotVisible);
        }
        // Occlusion: LiDAR structure between the camera and the drone (the
        // last metre before the drone and the first metre after the camera
        // excluded: the drone's own returns, the rig).
        let to_drone = p_rig - self.camera_in_rig;
        let range = to_drone.norm();
        let occluded = range > 2.0 + cfg.voxel_m && {
            let dir = to_drone / range;
            let a = self.camera_in_rig + dir;
            let b = p_rig - dir * (1.0 + cfg.voxel_m);
            structure_on_segment(self.structure, &[a.x, a.y, a.z], &[b.x, b.y, b.z], cfg.voxel_m) >= cfg.occlusion_min_voxels
        };
        if occluded {
            return Err(Reject::Occluded);
        }
        let r_cam = self.camera_from_rig.rotation.to_rotation_matrix();
        let cov_cam = r_cam.matrix() * state.covariance.fixed_view::<3, 3>(0, 0) * r_cam.matrix().transpose();
        let cov_px: Matrix2<f64> = j * cov_cam * j.transpose();
        let px_per_m = j.singular_values().max();
        let projected_size_px = if self.extent_m.is_finite() { self.extent_m * px_per_m } else { f64::NAN };
        let (pixel_velocity, pixel_velocity_sigma) = state.image_velocity(&j, &r_cam);
        // The track is seen to move in the image: faster than a feature of
        // the scene by 3σ of its image velocity.
        let track_moves = pixel_velocity.norm() > cfg.static_cue_px_per_s + 3.0 * pixel_velocity_sigma;
        // Re-timing by an uncertain clock offset moves the state along its
        // velocity; and the returns' centroid is off the airframe's centre
        // by a part of its size that lasts as long as the view does, so no
        // number of scans averages it away.
        let centroid_sigma = if self.extent_m.is_finite() { cfg.centroid_sigma_fraction * self.extent_m } else { 0.0 };
        let retimed_sigma = |s: &SmoothedState| {
            s.position_sigma_m().hypot(s.velocity().norm() * self.offset_sigma_s).hypot(centroid_sigma)
        };
        let position_sigma = retimed_sigma(&state);
        // Between `max_position_sigma_m` and `image_fusion_max_sigma_m` (a
        // radar-only stretch: good range, coarse angles) the label needs an
        // image observation, which then fixes the direction (see below).
        let needs_image = position_sigma > cfg.max_position_sigma_m;
        // Where the range sensors alone were too coarse for a label and
        // bearings made it precise, a bearing must be near: past the last
        // one the refit drifts with the radar while its σ still claims the
        // bearings' precision (measured: seed 14, 0.45–1.44 m off 0.2–0.5 s
        // after the last bearing, claiming 0.14–0.26 m).
        if let Some(support) = &track.bearings {
            let alone_sigma = retimed_sigma(&support.range_only.state_at(reference_time_s));
            if alone_sigma > cfg.max_position_sigma_m && !support.near(reference_time_s, cfg.bearing_max_gap_s) {
                return Err(Reject::Uncertain);
            }
        }
        if needs_image && (!cfg.image_fusion || position_sigma > cfg.image_fusion_max_sigma_m) {
            return Err(Reject::Uncertain);
        }
        let sigma_pred = ((cov_px + self.rotation.pixel_covariance_px2(&j, &pc)).symmetric_eigenvalues().max().max(0.0)
            + (pixel_velocity.norm() * self.offset_sigma_s).powi(2))
        .sqrt();

        // The prediction on each cue's stencil: ORB observes frame k, events
        // the middle of the previous interval.
        let mid_pixel = previous_reference_time_s.and_then(|tp| {
            let s = self.drone.state_at(tp)?;
            let q = (self.camera_from_rig * Point3::from(s.position())).coords;
            Some((self.camera.project_unbounded(&q)? + pixel) * 0.5)
        });
        let predicted = |c: &ImageMotion| match c.source {
            CueSource::Orb | CueSource::Blob => Some(pixel),
            CueSource::Event => mid_pixel,
        };
        // Snap to the closest agreeing observation.
        let obs_sigma = |c: &ImageMotion| cue_sigma_px(c.size_px, projected_size_px, cfg.snap_size_fraction);
        let offset = |c: &ImageMotion| predicted(c).map(|p| c.position_px - p);
        // Within 3σ of the combined uncertainty (at most `snap_max_px`), and
        // moving consistently. Within the drone's own half-size about a
        // precise prediction a cue is the drone's; a wider gate needs the
        // motion to tell, so cue and track must move: a drone that does not
        // move in the image cannot be told by its motion from a feature of
        // the scene (measured: a track braking into a hover snapped to a
        // background blob 7 px from the drone).
        let by_motion = needs_image || !(3.0 * sigma_pred <= 0.5 * projected_size_px);
        let agree = |c: &ImageMotion| {
            let dv = (c.velocity_px_per_s - pixel_velocity).norm();
            if by_motion && (!track_moves || c.velocity_px_per_s.norm() <= cfg.static_cue_px_per_s) {
                return false;
            }
            let gate = (3.0 * sigma_pred.hypot(obs_sigma(c))).min(cfg.snap_max_px);
            offset(c).is_some_and(|d| d.norm() <= gate) && dv <= 3.0 * cfg.x2_scale[1]
        };
        let best = cues.iter().filter(|c| agree(c)).min_by(|a, b| {
            let d = |c: &ImageMotion| offset(c).map_or(f64::INFINITY, |d| d.norm());
            d(a).total_cmp(&d(b))
        });
        // A coarse track takes its direction from the image, so the
        // observation must be unambiguous: the only agreeing cue, and moving
        // as the track moves within one velocity scale. (Without the static
        // test above, a radar-only hover took a background blob 4–11 px off
        // for the drone and gave 3 s of labels 0.55 m off.)
        let best = if needs_image {
            let agreeing: Vec<&ImageMotion> = cues.iter().filter(|c| agree(c)).collect();
            best.filter(|c| agreeing.len() == 1 && (c.velocity_px_per_s - pixel_velocity).norm() <= cfg.x2_scale[1])
        } else {
            best
        };
        let (label_px, evidence, image_agreement, sigma_px) = match best.and_then(|c| Some((c, offset(c)?))) {
            Some((c, off)) => {
                let (wp, wo) = (1.0 / sigma_pred.max(0.3).powi(2), 1.0 / obs_sigma(c).powi(2));
                let fused = pixel + off * (wo / (wp + wo));
                let ev = ImageEvidence {
                    source: c.source,
                    pixel: [c.position_px.x, c.position_px.y],
                    offset_px: [off.x, off.y],
                    size_px: c.size_px,
                };
                let d = off.norm() / cfg.snap_max_px;
                (fused, Some(ev), 1.0 - 0.3 * d * d, (1.0 / (wp + wo)).sqrt())
            }
            None => {
                // Without image evidence the projection must be precise
                // enough by itself, and the view must be free.
                if needs_image || sigma_pred > cfg.max_pixel_sigma_px {
                    return Err(Reject::Uncertain);
                }
                (pixel, None, 0.8, sigma_pred)
            }
        };
        // An imprecise track with an image observation: the drone is on the
        // camera ray through the label pixel, at the point of that ray the
        // track's covariance makes likeliest (the range is what a radar
        // measures well); σ from the distance along the ray and the pixel
        // and rotation uncertainty across it.
        let (p_rig, position_sigma) = if needs_image {
            let rig_from_camera = self.camera_from_rig.inverse();
            let Some(ray) = self.camera.lift(&label_px) else { return Err(Reject::Uncertain) };
            let d = rig_from_camera.rotation * ray.into_inner();
            let origin = rig_from_camera.translation.vector;
            // The track's covariance with what `retimed_sigma` adds to it:
            // the clock's σ along the velocity and the centroid floor.
            let v = state.velocity();
            let cov: nalgebra::Matrix3<f64> = state.covariance.fixed_view::<3, 3>(0, 0).into_owned()
                + v * v.transpose() * self.offset_sigma_s.powi(2)
                + nalgebra::Matrix3::identity() * centroid_sigma.powi(2);
            let Some(info) = cov.try_inverse() else { return Err(Reject::Uncertain) };
            let dd = (d.transpose() * info * d)[(0, 0)];
            if !(dd > 0.0) {
                return Err(Reject::Uncertain);
            }
            let s_along = (d.transpose() * info * (p_rig - origin))[(0, 0)] / dd;
            let fused = origin + d * s_along;
            let across = sigma_px / px_per_m.max(1e-9);
            let rotation_across = self.rotation.across_ray_sigma_rad(&ray.into_inner()) * s_along;
            let sigma = (1.0 / dd + across * across + rotation_across.powi(2)).sqrt();
            if sigma > cfg.max_position_sigma_m {
                return Err(Reject::Uncertain);
            }
            (fused, sigma)
        } else {
            (p_rig, position_sigma)
        };
        let pc = (self.camera_from_rig * Point3::from(p_rig)).coords;
        let certainty = (-(position_sigma / cfg.max_position_sigma_m).powi(2)).exp();
        let v = state.velocity();
        let a = state.acceleration();
        Ok(LabelRow {
            timestamp_ns: stamp_ns,
            pixel: [label_px.x, label_px.y],
            position_in_rig_m: [p_rig.x, p_rig.y, p_rig.z],
            velocity_in_rig_mps: [v.x, v.y, v.z],
            acceleration_in_rig_mps2: [a.x, a.y, a.z],
            score: (certainty * image_agreement).clamp(1e-6, 1.0),
            pixel_velocity_px_per_s: [pixel_velocity.x, pixel_velocity.y],
            pixel_sigma_px: sigma_px,
            position_sigma_m: position_sigma,
            range_m: pc.norm(),
            extent_m: self.extent_m,
            projected_size_px,
            evidence,
        })
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix3, Vector2};

    use super::*;
    use crate::kinematics::{PositionMeasurement, Trajectory};
    use crate::tracks::Track;

    /// A drone flying away from the camera at 10 m/s (3 m/s across), seen
    /// by a radar-like sensor at 15 Hz (0.1 m in range, 0.8 m across): too
    /// coarse for a label without the image, fine along the camera ray.
    fn receding_track(config: &LabelConfig) -> (DroneTrajectory, impl Fn(f64) -> (Vector3<f64>, Vector3<f64>)) {
        let truth = |t: f64| (Vector3::new(3.0 * t - 3.0, 0.5, 20.0 + 10.0 * t), Vector3::new(3.0, 0.0, 10.0));
        let measurements: Vec<PositionMeasurement> = (0..45)
            .map(|k| {
                let t = k as f64 / 15.0;
                let p = truth(t).0;
                let r = p.normalize();
                PositionMeasurement {
                    time_s: t,
                    position_in_rig: p,
                    covariance_m2: Matrix3::identity() * 0.64 + r * r.transpose() * (0.01 - 0.64),
                }
            })
            .collect();
        let trajectory = Trajectory::fit(&measurements, config.kinematic_model()).expect("a track");
        let drone = DroneTrajectory {
            tracks: vec![Track { clusters: Vec::new(), trajectory, bearings: None }],
            max_position_sigma_m: config.image_fusion_max_sigma_m,
            max_extrapolation_s: config.grow_s,
        };
        (drone, truth)
    }

    /// A coarse track labelled through an image cue is put on the cue's
    /// ray, which removes the clock's error across the ray but not along
    /// it: at 10 m/s away from the camera a clock σ of 50 ms is 0.5 m of
    /// range, so the label is refused, and with 5 ms it is given.
    #[test]
    fn a_label_on_the_cue_ray_keeps_the_clock_sigma_along_it() {
        let config = LabelConfig::default();
        let camera = MeiCamera::new(1.2, [700.0, 700.0, 640.0, 360.0], [-0.05, 0.01, 0.0, 0.0], [1280, 720]).unwrap();
        let (drone, truth) = receding_track(&config);
        let structure = VoxelMap::default();
        let t = 1.5;
        let (p, v) = truth(t);
        let (pixel, j) = camera.project_with_jacobian(&p).expect("in view");
        let cue = ImageMotion {
            source: CueSource::Blob,
            position_px: pixel,
            velocity_px_per_s: j * v,
            acceleration_px_per_s2: None,
            size_px: 3.0,
            bright: false,
        };
        let label = |offset_sigma_s: f64| {
            let labeller = Labeller {
                camera: &camera,
                camera_from_rig: Isometry3::identity(),
                drone: &drone,
                config: &config,
                extent_m: 0.35,
                rotation: RotationUncertainty::isotropic(0.001),
                offset_sigma_s,
                structure: &structure,
                camera_in_rig: Vector3::zeros(),
            };
            labeller.label(1_500_000_000, t, Some(t - 1.0 / 30.0), std::slice::from_ref(&cue))
        };
        let precise = label(0.005).expect("a 5-ms clock gives a label");
        assert!(precise.evidence.is_some(), "the label comes through the cue");
        let error_m = (Vector3::from(precise.position_in_rig_m) - p).norm();
        assert!(error_m < 0.15 && precise.position_sigma_m <= config.max_position_sigma_m, "{error_m} m, σ {}", precise.position_sigma_m);
        assert!((Vector2::from(precise.pixel) - pixel).norm() < 1.0);
        assert_eq!(label(0.05).err(), Some(Reject::Uncertain));
    }
}
