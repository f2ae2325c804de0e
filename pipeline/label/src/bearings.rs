//! Image bearings in the drone's tracks: where the range sensors measure the
//! drone coarsely (a radar-only stretch: good range, a degree or more across
//! the ray), the aligned camera measures its direction to a pixel. Each
//! image cue that the track predicts is a bearing measurement, and the
//! tracks are refitted with them, so the camera fixes the direction and the
//! radar the range.
//!
//! A bearing is linearised as a position measurement on the camera ray
//! through the cue's pixel, at the point of the ray nearest the current
//! estimate: its covariance is tight across the ray (the cue's pixel σ, the
//! rotation and clock σ of the alignment, in metres at that range) and
//! `ALONG_RAY_SIGMA_M` along it, so it says nothing about the range.
//!
//! Association and refit alternate. A frame is associated only where the
//! current track predicts the drone's pixel to within
//! `max_pixel_sigma_px`, and a cue is taken only when it is the one
//! observation inside the χ² gate and a wider ambiguity gate (cues that
//! all fit on the drone, a large drone's two lights, are one observation at
//! their mean), so a moving distractor a dozen pixels away (a cloud edge, a
//! swaying branch) is never confused with the drone. The cue must also move
//! as the track moves (within `velocity_scale_px_per_s` plus 3σ of the
//! predicted image velocity) and faster than `static_px_per_s`: a drone
//! that hovers or flies along the ray cannot be told from a feature of the
//! scene by its motion (measured: a radar-only track braking into a hover
//! took a background blob for the drone, and 2 s of labels were 0.5–0.7 m
//! off while claiming 0.1 m). Only where the prediction is within a sixth
//! of the drone's projected size (3σ within its half-size) is a cue there
//! the drone's whatever its motion, as in the labels.
//! The first round associates where the range-only track is already
//! precise enough (next to a LiDAR stretch); each refit makes the
//! prediction precise a little farther along, and the next round reaches
//! there, until nothing changes.
//!
//! Only frames within a track's span where its range-only fit is coarser
//! than `bearing_min_sigma_m` take bearings: elsewhere the LiDAR is more
//! precise than the centre of a keypoint on the airframe, and beyond the
//! span nothing measures the range.

use nalgebra::{Isometry3, Matrix2, Matrix3, Point3, Vector2, Vector3};
use uavcast_geometry::MeiCamera;

use crate::cluster::Cluster;
use crate::cues::{CueSource, ImageMotion, cue_sigma_px};
use crate::kinematics::{PositionMeasurement, SmoothedState, Trajectory};
use crate::rotation::RotationUncertainty;
use crate::tracks::{BearingSupport, SensorNoise, Track, TrackParams, cluster_measurements};

/// σ of a bearing measurement along its ray, m: no range information.
const ALONG_RAY_SIGMA_M: f64 = 1.0e3;

/// What a bearing needs to know about the camera and the alignment.
pub(crate) struct BearingCamera<'a> {
    pub camera: &'a MeiCamera,
    /// The aligned extrinsic.
    pub camera_from_rig: Isometry3<f64>,
    /// Camera time + this = reference time, s.
    pub camera_offset_s: f64,
    pub offset_sigma_s: f64,
    pub rotation: RotationUncertainty,
    /// The drone's size, m (NaN: unknown).
    pub extent_m: f64,
    /// A cue's σ is 1 px plus this fraction of the drone's projected size.
    pub size_fraction: f64,
}

/// Parameters of [`fuse_bearings`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct BearingParams {
    /// Frames where the range-only track's position σ exceeds this take bearings, m.
    pub min_sigma_m: f64,
    /// Frames whose predicted pixel σ exceeds this are not associated (yet), px.
    pub max_pixel_sigma_px: f64,
    /// χ² gate (2 degrees of freedom) of a cue against the predicted pixel.
    pub gate_chi2: f64,
    /// A cue inside the gate is taken only when every cue inside this
    /// wider χ² gate belongs to the same observation.
    pub ambiguity_chi2: f64,
    /// A cue must move within this (plus 3σ of the predicted image
    /// velocity) of the track's image velocity, px/s…
    pub velocity_scale_px_per_s: f64,
    /// …and faster than this: slower is what a feature of the scene shows,
    /// px/s.
    pub static_px_per_s: f64,
    /// Association and refit rounds at most.
    pub rounds: usize,
    /// A cue joins a tracklet within this of its extrapolated position
    /// (plus half the cue's size), px.
    pub link_gate_px: f64,
    /// Tracklets are associated in windows of this many cues…
    pub tracklet_min_points: usize,
    /// …where the track predicts the pixel at least this precisely, px.
    pub tracklet_max_pixel_sigma_px: f64,
}

/// One association: the observed pixel at its reference time.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Bearing {
    time_s: f64,
    pixel: Vector2<f64>,
    size_px: f64,
}

/// When a cue observes the drone: ORB and appearance blobs at frame k,
/// events in the middle of the interval before it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stencil {
    Frame,
    MidInterval,
}

/// Refits each track with the image bearings it predicts (see the module
/// docs); returns the number of bearings in the refitted tracks. `times_s`
/// are the camera stamps (camera clock), `cues` each frame's image motion.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fuse_bearings(
    tracks: &mut [Track],
    clusters: &[Cluster],
    noise: &[SensorNoise],
    track_params: &TrackParams,
    times_s: &[f64],
    cues: &[Vec<ImageMotion>],
    camera: &BearingCamera<'_>,
    params: &BearingParams,
) -> usize {
    let tracklets = if params.tracklet_min_points > 0 {
        tracklets::link(times_s, cues, camera.camera_offset_s, params.link_gate_px, params.tracklet_min_points)
    } else {
        Vec::new()
    };
    let velocities = tracklets::smoothed_velocities(&tracklets, cues, params.tracklet_min_points / 2);
    let mut used = 0;
    for track in tracks.iter_mut() {
        let range: Vec<PositionMeasurement> = track
            .clusters
            .iter()
            .flat_map(|&c| cluster_measurements(&clusters[c], &noise[clusters[c].sensor_index], track_params))
            .collect();
        let base = track.trajectory.clone();
        let (a, b) = base.span_s();
        let frames: Vec<usize> = (0..times_s.len())
            .filter(|&k| {
                let t = times_s[k] + camera.camera_offset_s;
                t >= a && t <= b && base.state_at(t).position_sigma_m() > params.min_sigma_m
            })
            .collect();
        if frames.is_empty() {
            continue;
        }
        let mut marked = vec![false; times_s.len()];
        for &k in &frames {
            marked[k] = true;
        }
        let mut current = base;
        let mut previous: Vec<Bearing> = Vec::new();
        for _ in 0..params.rounds {
            let mut bearings = associate(&current, &frames, times_s, cues, &velocities, camera, params);
            // Tracklets add the frames a single cue cannot settle; a frame
            // and stencil already taken keeps its per-frame bearing.
            let from_tracklets = tracklets::associate(&current, &marked, &tracklets, camera, params);
            for b in from_tracklets {
                if !bearings.iter().any(|a| a.time_s == b.time_s) {
                    bearings.push(b);
                }
            }
            bearings.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
            if bearings == previous {
                break;
            }
            let mut measurements = range.clone();
            measurements.extend(bearings.iter().filter_map(|b| bearing_measurement(&current, b, camera)));
            let Some(fitted) = Trajectory::fit(&measurements, track_params.model) else { break };
            current = fitted;
            previous = bearings;
        }
        used += previous.len();
        if !previous.is_empty() {
            let times_s = previous.iter().map(|b| b.time_s).collect();
            track.bearings = Some(BearingSupport { range_only: track.trajectory.clone(), times_s });
        }
        track.trajectory = current;
    }
    used
}

/// The cues of `frames` that the trajectory predicts: per frame and stencil,
/// the cues near the prediction, kept when they are one observation (see
/// the module docs).
fn associate(
    trajectory: &Trajectory,
    frames: &[usize],
    times_s: &[f64],
    cues: &[Vec<ImageMotion>],
    velocities: &[Vec<Option<Vector2<f64>>>],
    camera: &BearingCamera<'_>,
    params: &BearingParams,
) -> Vec<Bearing> {
    let mut out = Vec::new();
    for &k in frames {
        for stencil in [Stencil::Frame, Stencil::MidInterval] {
            let Some(t) = tracklets::cue_time_s(times_s, k, stencil, camera.camera_offset_s) else { continue };
            let state = trajectory.state_at(t);
            let Some(prediction) = predict(camera, &state) else { continue };
            if prediction.cov_px.symmetric_eigenvalues().max().sqrt() > params.max_pixel_sigma_px {
                continue;
            }
            // A cue in a tracklet moves at its tracklet's fitted velocity.
            let moves_along = |(i, c): (usize, &ImageMotion)| {
                prediction.moves_along(velocities[k][i].unwrap_or(c.velocity_px_per_s), params)
            };
            // Cues within the ambiguity gate are one observation when
            // they all fit on the drone (a large drone's two lights); their
            // mean stands for them. Anything else there is ambiguous.
            let near: Vec<(usize, &ImageMotion, f64)> = cues[k]
                .iter()
                .enumerate()
                .filter(|(_, c)| stencil_of(c.source) == stencil)
                .map(|(i, c)| (i, c, prediction.chi2(&c.position_px, c.size_px, camera)))
                .filter(|(_, _, d)| *d <= params.ambiguity_chi2)
                .collect();
            // Within the drone's own half-size about a precise prediction a
            // cue is the drone's, as in the labels; a wider gate needs the
            // motion to tell.
            let sigma_px = prediction.cov_px.symmetric_eigenvalues().max().max(0.0).sqrt();
            let by_motion = !(3.0 * sigma_px <= 0.5 * prediction.drone_px(camera));
            if !near.iter().any(|&(i, c, d)| d <= params.gate_chi2 && (!by_motion || moves_along((i, c)))) {
                continue;
            }
            let span = near.iter().map(|(_, c, _)| prediction.span_px(c.size_px, camera)).fold(0.0, f64::max);
            let one = near.iter().all(|(_, a, _)| near.iter().all(|(_, b, _)| (a.position_px - b.position_px).norm() <= span));
            if one {
                let pixel = near.iter().map(|(_, c, _)| c.position_px).sum::<Vector2<f64>>() / near.len() as f64;
                let size_px = near.iter().map(|(_, c, _)| c.size_px).fold(0.0, f64::max);
                out.push(Bearing { time_s: t, pixel, size_px });
            }
        }
    }
    out
}

fn stencil_of(source: CueSource) -> Stencil {
    match source {
        CueSource::Orb | CueSource::Blob => Stencil::Frame,
        CueSource::Event => Stencil::MidInterval,
    }
}

/// A state's projection with its pixel covariance.
struct Prediction {
    pixel: Vector2<f64>,
    cov_px: Matrix2<f64>,
    px_per_m: f64,
    velocity_px_per_s: Vector2<f64>,
    /// The largest σ of the image velocity (from the state's velocity σ), px/s.
    velocity_sigma_px_per_s: f64,
}

impl Prediction {
    /// The pixel σ of a cue of `cue_size_px` (0: none) at this prediction.
    fn cue_sigma_px(&self, cue_size_px: f64, camera: &BearingCamera<'_>) -> f64 {
        cue_sigma_px(cue_size_px, camera.extent_m * self.px_per_m, camera.size_fraction)
    }

    /// The drone's projected size here, px (0: size unknown).
    fn drone_px(&self, camera: &BearingCamera<'_>) -> f64 {
        if camera.extent_m.is_finite() { camera.extent_m * self.px_per_m } else { 0.0 }
    }

    /// Squared Mahalanobis distance of a cue at `position_px` of
    /// `cue_size_px` from the prediction (its σ and the cue's together).
    fn chi2(&self, position_px: &Vector2<f64>, cue_size_px: f64, camera: &BearingCamera<'_>) -> f64 {
        let obs = self.cue_sigma_px(cue_size_px, camera);
        let cov = self.cov_px + Matrix2::identity() * obs * obs;
        let d = position_px - self.pixel;
        cov.try_inverse().map_or(f64::INFINITY, |inv| (d.transpose() * inv * d)[(0, 0)])
    }

    /// How far apart two cues may be and still be one observation: the
    /// cue's own size, the drone's projected size or 3 cue σ, px.
    fn span_px(&self, cue_size_px: f64, camera: &BearingCamera<'_>) -> f64 {
        cue_size_px.max(self.drone_px(camera)).max(3.0 * self.cue_sigma_px(cue_size_px, camera))
    }

    /// Whether an image velocity is faster than a feature of the scene
    /// (`static_px_per_s`) and within the velocity scale plus 3σ of the
    /// predicted one.
    fn moves_along(&self, velocity_px_per_s: Vector2<f64>, params: &BearingParams) -> bool {
        velocity_px_per_s.norm() > params.static_px_per_s
            && (velocity_px_per_s - self.velocity_px_per_s).norm()
                <= params.velocity_scale_px_per_s + 3.0 * self.velocity_sigma_px_per_s
    }
}

fn predict(camera: &BearingCamera<'_>, state: &SmoothedState) -> Option<Prediction> {
    let p_cam = (camera.camera_from_rig * Point3::from(state.position())).coords;
    let (pixel, j) = camera.camera.project_with_jacobian(&p_cam)?;
    let r = camera.camera_from_rig.rotation.to_rotation_matrix();
    let cov_cam = r.matrix() * state.covariance.fixed_view::<3, 3>(0, 0) * r.matrix().transpose();
    let px_per_m = j.singular_values().max();
    let (velocity_px_per_s, velocity_sigma_px_per_s) = state.image_velocity(&j, &r);
    let extra = (velocity_px_per_s.norm() * camera.offset_sigma_s).powi(2);
    let cov_px = j * cov_cam * j.transpose()
        + camera.rotation.pixel_covariance_px2(&j, &p_cam)
        + Matrix2::identity() * extra;
    Some(Prediction { pixel, cov_px, px_per_m, velocity_px_per_s, velocity_sigma_px_per_s })
}

/// The bearing as a position measurement on its ray (see the module docs),
/// linearised at `trajectory`'s position at the bearing's time.
fn bearing_measurement(trajectory: &Trajectory, b: &Bearing, camera: &BearingCamera<'_>) -> Option<PositionMeasurement> {
    let state = trajectory.state_at(b.time_s);
    let prediction = predict(camera, &state)?;
    let ray_cam = camera.camera.lift(&b.pixel)?.into_inner();
    let rig_from_camera = camera.camera_from_rig.inverse();
    let d: Vector3<f64> = rig_from_camera.rotation * ray_cam;
    let origin = rig_from_camera.translation.vector;
    let along = d.dot(&(state.position() - origin));
    if !(along > 0.5) {
        return None;
    }
    let obs = prediction.cue_sigma_px(b.size_px, camera);
    let across = (obs / prediction.px_per_m).powi(2) + (state.velocity().norm() * camera.offset_sigma_s).powi(2);
    let ddt = d * d.transpose();
    // Where the rotation's error puts the point of the ray (rig frame).
    let r_rig = rig_from_camera.rotation.to_rotation_matrix();
    let rotation_m2 = r_rig.matrix() * camera.rotation.point_covariance_m2(&(ray_cam * along)) * r_rig.matrix().transpose();
    let covariance = ddt * ALONG_RAY_SIGMA_M.powi(2) + (Matrix3::identity() - ddt) * across + rotation_m2;
    Some(PositionMeasurement { time_s: b.time_s, position_in_rig: origin + d * along, covariance_m2: covariance })
}

mod tracklets;

#[cfg(test)]
mod tests;
