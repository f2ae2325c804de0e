//! The labelling run, stage by stage:
//!
//! 1. [`crate::ingest`]: range scans → rig frame → static removal → clusters;
//!    camera stamps.
//! 2. Per range sensor, on its own clock: Temporal-KNN and tracks.
//! 3. The sensor with the best-supported tracks (a LiDAR first) is the
//!    reference clock; every other sensor's offset is estimated against its
//!    tracks ([`crate::clock`]), then against the merged tracks of the
//!    others; one that saw the drone only just before or after them is timed
//!    where those tracks are extrapolated; one still untimed, where its
//!    tracks hand the drone over to the others' ([`crate::handover`]), its
//!    clusters then as uncertain as that clock; a sensor whose offset cannot
//!    be estimated is left out rather than merged on a wrong clock
//!    ([`clocks`]).
//! 4. All sensors' frames merged by corrected stamp: Temporal-KNN, tracks,
//!    kinematics ([`crate::tracks`], [`crate::kinematics`]).
//! 5. Second pass: ORB and event cues in crops around the projected track
//!    ([`crate::cues`]).
//! 6. Alignment: camera rotation correction and camera clock offset
//!    ([`crate::align`]).
//! 7. Bearings: the tracks refitted with the aligned camera's cues where the
//!    range sensors alone are coarse ([`crate::bearings`]).
//! 8. One label per camera frame where the track is certain and the drone
//!    projects into the image.

use std::io::{Read, Seek, SeekFrom};

use nalgebra::{Isometry3, Point3, Vector2, Vector3};
use uavcast_geometry::{MeiCamera, Rig};
use uavcast_vision::Rect;

use crate::align::{AlignParams, AlignProblem, PositionSource, align, offset_profile};
use crate::bearings::{BearingCamera, fuse_bearings};
use crate::clock::ClockModel;
use crate::cluster::Cluster;
use crate::cues::{Crop, Cues, ImageMotion, collect_cues};
use crate::labels::{Labeller, Reject};
use crate::drone::{DroneTrajectory, drone_extent_m};
use crate::edges::{EdgeMap, EdgeRotation, StripAxis, align_edges, jackknife_sigma_rad};
use crate::ingest::{RangeData, read_range_data};
use crate::output::*;
use crate::rotation::RotationUncertainty;
use crate::tknn::{Frame, TknnStats, temporal_knn};
use crate::tracks::{SensorNoise, Track, TrackParams, build_tracks, nearest_centroid_links, refit};
use crate::{LabelConfig, LabelError};

mod clocks;
use clocks::estimate_clocks;

const NS: f64 = 1e-9;

fn noise_models(rig: &Rig, config: &LabelConfig) -> Vec<SensorNoise> {
    let lidar = rig.lidars.iter().map(|s| SensorNoise {
        origin_in_rig: s.rig_from_sensor.translation.vector,
        range_sigma_m: config.lidar_range_sigma_m,
        angle_sigma_rad: config.lidar_angle_sigma_rad,
        elevation_sigma_rad: config.lidar_angle_sigma_rad,
        up_in_rig: s.rig_from_sensor.rotation * Vector3::z(),
    });
    let radar = rig.radars.iter().map(|s| SensorNoise {
        origin_in_rig: s.rig_from_sensor.translation.vector,
        range_sigma_m: config.radar_range_sigma_m,
        angle_sigma_rad: config.radar_angle_sigma_rad,
        elevation_sigma_rad: config.radar_elevation_sigma_rad,
        up_in_rig: s.rig_from_sensor.rotation * Vector3::z(),
    });
    lidar.chain(radar).collect()
}

/// Frames (one per scan) of the given sensors, times through their clocks;
/// returns frames over indices into `clusters`.
fn frames_of(data: &RangeData, clusters: &[Cluster], clocks: &[Option<ClockModel>]) -> Vec<Frame> {
    let mut frames: Vec<Vec<Frame>> = data
        .scans
        .iter()
        .enumerate()
        .map(|(s, scans)| {
            let clock = clocks[s];
            scans
                .iter()
                .map(|sc| Frame {
                    sensor_index: s,
                    time_s: clock.map_or(f64::NAN, |c| c.to_reference((sc.stamp_ns - data.epoch_ns) as f64 * NS)),
                    clusters: Vec::new(),
                })
                .collect()
        })
        .collect();
    for (i, c) in clusters.iter().enumerate() {
        if clocks[c.sensor_index].is_some() {
            frames[c.sensor_index][c.scan_index].clusters.push(i);
        }
    }
    let mut all: Vec<Frame> = frames
        .into_iter()
        .enumerate()
        .filter(|(s, _)| clocks[*s].is_some())
        .flat_map(|(_, f)| f)
        .collect();
    all.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    all
}

/// Temporal-KNN (or, `--no-tknn`, nearest-centroid links) and the tracks.
/// Where that finds no track and `sparse` marks a sensor, again with the
/// marked sensors' frames paired through the scans that miss the drone
/// (`LabelConfig::tknn_skip_s`): only as a fallback, since where the paper's
/// pairing tracks, skipping adds clutter links (measured: skipping for
/// every sensor lost the drone's track on 6 of 32 logs, and skipping for a
/// sensor with no track of its own in the merged tracking too cost seed 7
/// 14 labels).
fn link_and_track(clusters: &[Cluster], frames: &[Frame], noise: &[SensorNoise], config: &LabelConfig, sparse: &[bool]) -> Linked {
    if !config.temporal_knn {
        let v = nearest_centroid_links(clusters, frames, config.max_speed_mps, config.gate_slack_m);
        let stats = TknnStats { kept: v.len(), ..TknnStats::default() };
        let tracks = build_tracks(clusters, &v, noise, &config.track_params());
        return Linked { tracks, stats, tknn_seconds: 0.0, tknn_points: 0, sparse: false };
    }
    let points: u64 = frames.iter().flat_map(|f| &f.clusters).map(|&c| clusters[c].points.len() as u64).sum();
    let run = |sparse: &[bool]| {
        let t0 = std::time::Instant::now();
        let (vectors, stats) = temporal_knn(clusters, frames, &config.tknn_params(), sparse);
        let tknn_seconds = t0.elapsed().as_secs_f64();
        let tracks = build_tracks(clusters, &vectors, noise, &config.track_params());
        Linked { tracks, stats, tknn_seconds, tknn_points: points, sparse: !sparse.is_empty() }
    };
    let dense = run(&[]);
    if !dense.tracks.is_empty() || !(config.tknn_skip_s > 0.0) || !sparse.contains(&true) {
        return dense;
    }
    let retry = run(sparse);
    let (tknn_seconds, tknn_points) = (dense.tknn_seconds + retry.tknn_seconds, 2 * points);
    let found = if retry.tracks.is_empty() { dense } else { retry };
    Linked { tknn_seconds, tknn_points, ..found }
}

/// What [`link_and_track`] found.
struct Linked {
    tracks: Vec<Track>,
    stats: TknnStats,
    /// Temporal-KNN alone: s, cluster points.
    tknn_seconds: f64,
    tknn_points: u64,
    /// Whether the tracks needed the sparse pairing.
    sparse: bool,
}

/// The clusters of the sensors on a known clock, their times put on the
/// reference clock.
fn retimed(data: &RangeData, clocks: &[Option<ClockModel>]) -> Vec<Cluster> {
    data.clusters
        .iter()
        .filter_map(|c| {
            let clock = clocks[c.sensor_index]?;
            let mut c = c.clone();
            c.time_s = clock.to_reference(c.sensor_time_s);
            Some(c)
        })
        .collect()
}

/// The crop of camera frame `k`: the projected track over the possible
/// camera offsets, grown by the rotation margin and the crop half-size, and
/// the image motion expected over one frame interval.
#[allow(clippy::too_many_arguments)]
fn crop_for(
    t_cam_s: f64,
    frame_dt_s: f64,
    drone: &dyn PositionSource,
    camera: &MeiCamera,
    camera_from_rig: &Isometry3<f64>,
    offsets_s: &[f64],
    rotation_margin_rad: f64,
    extent_m: f64,
    config: &LabelConfig,
) -> Option<Crop> {
    let (mut lo, mut hi) = (Vector2::repeat(f64::INFINITY), Vector2::repeat(f64::NEG_INFINITY));
    let mut margin: f64 = 0.0;
    let mut motion: f64 = 0.0;
    let mut px_per_m = f64::NAN;
    for d in offsets_s {
        let Some(p) = drone.position_at(t_cam_s + d) else { continue };
        let pc = (camera_from_rig * Point3::from(p)).coords;
        let Some((px, j)) = camera.project_with_jacobian(&pc) else { continue };
        if let Some(q) = drone.position_at(t_cam_s + d + frame_dt_s) {
            let qc = (camera_from_rig * Point3::from(q)).coords;
            if let Some(qx) = camera.project_unbounded(&qc) {
                motion = motion.max((qx - px).norm());
            }
        }
        // Pixels per radian at this point: the Jacobian's largest singular value times the range.
        let px_per_rad = j.singular_values().max() * pc.norm();
        px_per_m = j.singular_values().max();
        margin = margin.max(px_per_rad * rotation_margin_rad);
        lo = lo.inf(&px);
        hi = hi.sup(&px);
    }
    if !lo.x.is_finite() {
        return None;
    }
    let half = config.crop_half_px as f64 + margin;
    let (w, h) = (f64::from(camera.width_px), f64::from(camera.height_px));
    let cap = config.max_crop_half_px as f64;
    let centre = (lo + hi) / 2.0;
    let half_w = ((hi.x - lo.x) / 2.0 + half).min(cap);
    let half_h = ((hi.y - lo.y) / 2.0 + half).min(cap);
    let x0 = (centre.x - half_w).max(0.0);
    let y0 = (centre.y - half_h).max(0.0);
    let x1 = (centre.x + half_w).min(w);
    let y1 = (centre.y + half_h).min(h);
    let min = 2.0 * uavcast_vision::orb::MIN_EDGE_THRESHOLD as f64 + 2.0;
    if x1 - x0 < min || y1 - y0 < min {
        return None;
    }
    let rect = Rect::new(x0 as usize, y0 as usize, (x1 - x0) as usize, (y1 - y0) as usize);
    Some(Crop { rect, motion_px: motion, size_px: extent_m * px_per_m })
}

/// Runs the whole labeller on a log (see the module docs).
pub fn label_log<R: Read + Seek>(
    mut log: R,
    rig: &Rig,
    camera: &MeiCamera,
    config: &LabelConfig,
    progress: &mut dyn FnMut(Progress),
) -> Result<LabelOutput, LabelError> {
    config.validate()?;
    let total_bytes = log.seek(SeekFrom::End(0))?;
    log.seek(SeekFrom::Start(0))?;
    let clock = std::time::Instant::now();
    let lap = |since: &mut std::time::Instant| {
        let s = since.elapsed().as_secs_f64();
        *since = std::time::Instant::now();
        s
    };
    let mut since = clock;
    let data = read_range_data(&mut log, total_bytes, rig, config, progress)?;
    let read_range_s = lap(&mut since);
    let noise = noise_models(rig, config);
    let mut summary = LabelSummary {
        frames: data.camera_stamps_ns.len(),
        skipped_messages: data.skipped_messages,
        clusters: data.clusters.len(),
        points_total: data.scans.iter().flatten().map(|s| s.total_points as u64).sum(),
        points_moving: data.scans.iter().flatten().map(|s| s.moving_points as u64).sum(),
        ..LabelSummary::default()
    };

    // Clocks, then merged tracking.
    progress(Progress { stage: Stage::Tracking, done: 0, total: 2 });
    let clocks = estimate_clocks(&data, rig, &noise, config);
    summary.seconds.read_range_sensors = read_range_s;
    summary.seconds.per_sensor_tracking = clocks.tracking_s;
    summary.seconds.clock_offsets = clocks.offsets_s;
    lap(&mut since);
    // Only sensors on a known clock take part: the track builder grows
    // tracks over every cluster it is given, and a cluster on an unknown
    // clock sits at the wrong time (measured: a radar 171 ms off put labels
    // 1–1.4 m off along the flight).
    let mut clusters = retimed(&data, &clocks.models);
    clocks.set_clock_sigma(&mut clusters);
    let frames = frames_of(&data, &clusters, &clocks.models);
    progress(Progress { stage: Stage::Tracking, done: 1, total: 2 });
    let Linked { mut tracks, stats, tknn_seconds: merged_tknn_seconds, tknn_points: merged_tknn_points, .. } =
        link_and_track(&clusters, &frames, &noise, config, &clocks.sparse);
    summary.tknn_vectors_kept = stats.kept;
    summary.tknn_rejected_gradient = stats.rejected_gradient;
    summary.tknn_rejected_static = stats.rejected_static;
    summary.seconds.temporal_knn = clocks.tknn_seconds + merged_tknn_seconds;
    summary.tknn_points = clocks.tknn_points + merged_tknn_points;
    summary.tracks = tracks.len();
    summary.track_seconds = tracks.iter().map(Track::duration_s).sum();
    summary.seconds.merged_tracking = lap(&mut since);
    progress(Progress { stage: Stage::Tracking, done: 2, total: 2 });
    let extent_m = drone_extent_m(&tracks, &clusters);
    let track_params = TrackParams {
        partial_view_extent_m: if config.partial_view_floor { extent_m } else { f64::NAN },
        ..config.track_params()
    };
    if track_params.partial_view_extent_m.is_finite() {
        for t in &mut tracks {
            refit(t, &clusters, &noise, &track_params);
        }
    }
    // The labeller sees the track as far as an image observation may still
    // make a label of it; crops are placed wherever a label may be; the
    // alignment uses only the well-measured parts of the track.
    let label_sigma_m = if config.image_fusion && config.align {
        config.max_position_sigma_m.max(config.image_fusion_max_sigma_m)
    } else {
        config.max_position_sigma_m
    };
    let mut drone = DroneTrajectory { tracks, max_position_sigma_m: label_sigma_m, max_extrapolation_s: config.grow_s };
    let sampled = drone.sampled(0.002, label_sigma_m);
    let sampled_precise = drone.sampled(0.002, config.align_max_position_sigma_m);
    let camera_from_rig = rig.camera.rig_from_camera.inverse();
    let times_s: Vec<f64> = data.camera_stamps_ns.iter().map(|t| (t - data.epoch_ns) as f64 * NS).collect();

    // Cues and alignment.
    let mut correction = nalgebra::UnitQuaternion::identity();
    let mut camera_offset_s = 0.0;
    let mut rotation_uncertainty = RotationUncertainty::zero();
    let mut cues = Cues { frames: vec![Vec::new(); times_s.len()], ..Cues::default() };
    let mut diagnostics = None;
    if config.align && !drone.tracks.is_empty() {
        let m = config.max_clock_offset_s;
        let offsets: Vec<f64> = (-4..=4).map(|i| f64::from(i) * m / 4.0).collect();
        let rot = config.max_rotation_error_deg.to_radians();
        let frame_dt_s = median_interval_s(&times_s);
        let rois: Vec<Option<Crop>> = times_s
            .iter()
            .map(|&t| crop_for(t, frame_dt_s, &sampled, camera, &camera_from_rig, &offsets, rot, extent_m, config))
            .collect();
        log.seek(SeekFrom::Start(0))?;
        cues = collect_cues(&mut log, total_bytes, &rig.camera.topic, &data.camera_stamps_ns, &|k| rois[k], config, progress)?;
        summary.seconds.read_camera = lap(&mut since);
        summary.frames_decoded = cues.decoded;
        summary.orb_crops = cues.orb_crops;
        summary.orb_seconds = cues.orb_seconds;
        summary.event_threshold = f64::from(cues.event_threshold);
        progress(Progress { stage: Stage::Aligning, done: 0, total: 1 });
        // Rotation from static structure, the alignment's prior when trusted.
        let candidate = if config.edge_alignment { edge_rotation(&data, &cues, camera, &camera_from_rig, config) } else { None };
        if let Some(c) = &candidate {
            let e = &c.rotation;
            summary.edge_points = e.points;
            summary.edge_score_gain = e.score / e.score_uncorrected.max(1e-9);
            summary.edge_sharpness = c.sharpness;
            summary.edge_jackknife_sigma_deg = c.jackknife_sigma_deg;
            let w = e.correction.scaled_axis();
            summary.edge_candidate = Some(RotationCorrection {
                axis_angle_rad: [w.x, w.y, w.z],
                angle_deg: w.norm().to_degrees(),
                sigma_deg: config.edge_sigma_deg(c.jackknife_sigma_deg),
            });
            if c.trusted {
                summary.edge_rotation = summary.edge_candidate.clone();
            }
        }
        let edge = candidate.filter(|c| c.trusted);
        let (prior_rotation_rad, prior_sigma, grid_at_prior) = match &edge {
            Some(c) => {
                let sigma_deg = config.edge_sigma_deg(c.jackknife_sigma_deg);
                (c.rotation.correction.scaled_axis(), config.edge_prior_sigma_rad(sigma_deg, frame_dt_s), true)
            }
            None => (nalgebra::Vector3::zeros(), rot / 2.0, false),
        };
        let params = AlignParams {
            max_offset_s: config.max_clock_offset_s,
            grid_step_s: config.clock_grid_step_s.max(0.005),
            max_rotation_rad: rot,
            prior_rotation_rad,
            prior_rotation_sigma_rad: prior_sigma,
            correlated_frames: config.correlated_frames(frame_dt_s),
            prior_sigma_per_correlated_frame: grid_at_prior,
            grid_at_prior_rotation: grid_at_prior,
            lambda: config.align_lambda,
            scale: config.x2_scale,
            loss_cap: config.align_loss_cap,
            profile_delta_loss: config.align_profile_delta_loss * config.correlated_frames(frame_dt_s),
            min_profile_depth: config.align_min_profile_depth * config.correlated_frames(frame_dt_s),
            min_frames: config.align_min_frames,
            min_motion_px: config.min_image_motion_px,
            light_offset_sigma_m: if extent_m.is_finite() { config.light_offset_fraction * extent_m } else { 0.0 },
            size_fraction: config.snap_size_fraction,
        };
        let sizes_px: Vec<f64> = rois.iter().map(|r| r.map_or(f64::NAN, |c| c.size_px)).collect();
        let problem =
            AlignProblem::new(camera, camera_from_rig, &times_s, &cues.frames, &sampled_precise, params).with_drone_sizes(&sizes_px);
        summary.align_frames_considered = problem.frames_considered();
        if config.diagnostics {
            diagnostics = Some(Diagnostics {
                offset_profile: offset_profile(&problem),
                cues_per_frame: cues
                    .frames
                    .iter()
                    .map(|f| {
                        let orb = f.iter().filter(|c| c.source == crate::cues::CueSource::Orb).count();
                        (orb, f.len() - orb)
                    })
                    .collect(),
                camera_times_s: times_s.clone(),
                cues: cues.frames.clone(),
                track: sampled_precise.clone(),
                rejects: Vec::new(),
                track_members: Vec::new(),
            });
        }
        if let Some(a) = align(&problem) {
            correction = a.rotation_correction;
            camera_offset_s = a.camera_offset_s;
            summary.aligned = true;
            summary.align_frames_matched = a.frames_matched;
            summary.align_loss_initial = a.loss_initial;
            summary.align_loss_final = a.loss_final;
            summary.align_observed_spread_deg = a.observed_spread_deg;
            summary.align_profile_depth = a.profile_depth;
            summary.camera_clock_determined = a.clock_determined;
            summary.camera_offset_sigma_ns = a.offset_sigma_s * 1e9;
            let w = a.rotation_correction.scaled_axis();
            // On a trusted edge prior the drone's frames, which share their
            // errors, sharpen the rotation little (17 logs: mean error 0.062°
            // for the edge alone, 0.054° after Algorithm 2, whose local σ
            // said 0.004–0.010°): the edge's jackknife σ is the floor.
            let floor_deg = edge.as_ref().map(|c| c.jackknife_sigma_deg).filter(|s| s.is_finite()).unwrap_or(0.0);
            rotation_uncertainty = a.rotation_uncertainty.floored(floor_deg.to_radians());
            summary.rotation_correction = Some(RotationCorrection {
                axis_angle_rad: [w.x, w.y, w.z],
                angle_deg: w.norm().to_degrees(),
                sigma_deg: rotation_uncertainty.max_sigma_rad().to_degrees(),
            });
        } else if let Some(c) = &edge {
            // Too few drone matches for Algorithm 2: the structure's rotation
            // alone (the clock offset stays unknown: 0).
            correction = c.rotation.correction;
            summary.rotation_correction = summary.edge_rotation.clone();
            let sigma_deg = summary.rotation_correction.as_ref().map_or(0.0, |r| r.sigma_deg);
            rotation_uncertainty = RotationUncertainty::isotropic(sigma_deg.to_radians());
        }
        progress(Progress { stage: Stage::Aligning, done: 1, total: 1 });
        summary.seconds.align = lap(&mut since);
    }
    summary.camera_to_reference_ns = (camera_offset_s * 1e9).round() as i64;
    summary.sensor_clocks = clocks.estimates;
    for (s, est) in summary.sensor_clocks.iter_mut().enumerate() {
        // t_ref = t_s + o_s (at the epoch) and t_ref = t_cam + δ ⇒ t_cam = t_s + o_s − δ.
        if let Some(c) = clocks.models[s] {
            est.offset_to_camera_ns = ((c.to_reference(0.0) - camera_offset_s) * 1e9).round() as i64;
        }
    }

    let camera_from_rig_aligned = Isometry3::from_parts(
        nalgebra::Translation3::from(correction * camera_from_rig.translation.vector),
        correction * camera_from_rig.rotation,
    );
    // Without Algorithm 2 (too few drone matches: a hover gives no image
    // motion) the camera clock is unknown within ±max_clock_offset_s: a
    // uniform σ, so that a moving drone's labels say how uncertain they are
    // (measured: seed 13's alignment matched nothing, its clock was 143 ms
    // off, and labels of a drone at 2–3.5 m/s were 0.6–0.95 m off claiming
    // 0.04–0.07 m).
    if config.align && !summary.aligned {
        summary.camera_offset_sigma_ns = config.max_clock_offset_s / 3f64.sqrt() * 1e9;
    }
    let offset_sigma_s = summary.camera_offset_sigma_ns * 1e-9;
    // Image bearings where the range sensors alone are coarse, only on an
    // aligned camera (its rotation and clock known).
    if config.align && config.bearings && summary.aligned {
        let camera = BearingCamera {
            camera,
            camera_from_rig: camera_from_rig_aligned,
            camera_offset_s,
            offset_sigma_s,
            rotation: rotation_uncertainty,
            extent_m,
            size_fraction: config.snap_size_fraction,
        };
        let params = config.bearing_params();
        summary.bearings =
            fuse_bearings(&mut drone.tracks, &clusters, &noise, &track_params, &times_s, &cues.frames, &camera, &params);
        summary.seconds.bearings = lap(&mut since);
    }

    if let Some(d) = diagnostics.as_mut() {
        d.track_members = drone.tracks.iter().flat_map(|t| &t.clusters).map(|&c| clusters[c].clone()).collect();
    }

    // Labels.
    let labeller = Labeller {
        camera,
        camera_from_rig: camera_from_rig_aligned,
        drone: &drone,
        config,
        extent_m,
        rotation: rotation_uncertainty,
        offset_sigma_s,
        structure: &data.structure,
        camera_in_rig: rig.camera.rig_from_camera.translation.vector,
    };
    let n = times_s.len();
    let mut rows = Vec::new();
    for (k, (&t, &stamp_ns)) in times_s.iter().zip(&data.camera_stamps_ns).enumerate() {
        let frame_cues: &[ImageMotion] = if config.align { &cues.frames[k] } else { &[] };
        let previous = k.checked_sub(1).map(|j| times_s[j] + camera_offset_s);
        match labeller.label(stamp_ns, t + camera_offset_s, previous, frame_cues) {
            Ok(row) => {
                summary.snapped += usize::from(row.evidence.is_some());
                rows.push(row);
            }
            Err(reason) if diagnostics.is_some() && reason != Reject::NoTrack => {
                if let Some(d) = diagnostics.as_mut() {
                    d.rejects.push((stamp_ns, format!("{reason:?}")));
                }
                count_reject(&mut summary.rejected, reason);
            }
            Err(reason) => count_reject(&mut summary.rejected, reason),
        }
        if k % 64 == 0 || k + 1 == n {
            progress(Progress { stage: Stage::Labelling, done: k as u64 + 1, total: n as u64 });
        }
    }
    summary.labelled = rows.len();
    summary.seconds.labels = lap(&mut since);
    let n_sensors = rig.range_sensors().count();
    summary.track_list = drone
        .tracks
        .iter()
        .map(|t| {
            let (a, b) = t.span_s();
            let to_ns = |s: f64| data.epoch_ns + ((s - camera_offset_s) * 1e9).round() as i64;
            let states: Vec<_> = t.trajectory.smoothed().collect();
            let mut per_sensor = vec![0; n_sensors];
            for &c in &t.clusters {
                per_sensor[clusters[c].sensor_index] += 1;
            }
            TrackInfo {
                start_ns: to_ns(a),
                end_ns: to_ns(b),
                clusters: t.clusters.len(),
                clusters_per_sensor: per_sensor,
                mean_range_m: states.iter().map(|s| s.position().norm()).sum::<f64>() / states.len().max(1) as f64,
                mean_speed_mps: states.iter().map(|s| s.velocity().norm()).sum::<f64>() / states.len().max(1) as f64,
            }
        })
        .collect();
    Ok(LabelOutput { rows, summary, diagnostics })
}

fn count_reject(counts: &mut RejectCounts, reason: Reject) {
    match reason {
        Reject::NoTrack => counts.no_track += 1,
        Reject::Uncertain => counts.uncertain += 1,
        Reject::NotVisible => counts.not_visible += 1,
        Reject::Occluded => counts.occluded += 1,
    }
}

/// The rotation correction from LiDAR occluding edges against the edges of
/// the mean camera frame; `None` without enough structure or when the
/// optimum is not clearly better than the rig.yaml rotation and sharp.
fn edge_rotation(
    data: &RangeData,
    cues: &Cues,
    camera: &MeiCamera,
    camera_from_rig: &Isometry3<f64>,
    config: &LabelConfig,
) -> Option<EdgeCandidate> {
    let (w, h) = cues.background_size;
    if cues.background.is_empty() || w < 8 || h < 8 {
        return None;
    }
    let mut points: Vec<Vector3<f64>> =
        data.range_images.iter().flat_map(|r| r.edge_points(config.edge_range_jump as f32)).collect();
    if points.len() < 200 {
        return None;
    }
    // A uniform, deterministic subsample.
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)).then(a.z.total_cmp(&b.z)));
    let stride = points.len().div_ceil(config.edge_max_points.max(1));
    let points: Vec<Vector3<f64>> = points.into_iter().step_by(stride).collect();
    let maps: Vec<EdgeMap> = [6usize, 3, 1].iter().map(|&b| EdgeMap::new(&cues.background, w, h, b)).collect();
    let max = config.max_rotation_error_deg;
    let levels = [((max / 6.0).to_radians(), 6), ((max / 24.0).to_radians(), 5), ((max / 96.0).to_radians(), 4)];
    let e = align_edges(&points, camera, camera_from_rig, &maps, &levels)?;
    // Trusted only when the optimum is sharp: ±3 prior σ away on every axis
    // the score must drop.
    let fine = maps.last()?;
    let at = |dw: Vector3<f64>| {
        let iso = Isometry3::from_parts(nalgebra::Translation3::identity(), nalgebra::UnitQuaternion::from_scaled_axis(e.correction.scaled_axis() + dw));
        align_edges(&points, camera, &(iso * camera_from_rig), std::slice::from_ref(fine), &[(0.0, 0)]).map_or(0.0, |x| x.score)
    };
    let d = 3.0 * config.edge_prior_sigma_deg.to_radians();
    let sharpness = [Vector3::x(), Vector3::y(), Vector3::z()]
        .iter()
        .map(|a| at(a * d).max(at(-a * d)) / e.score.max(1e-12))
        .fold(0.0, f64::max);
    let gain = e.score / e.score_uncorrected.max(1e-9);
    let trusted = sharpness < config.edge_max_sharpness && gain >= config.edge_min_gain && e.points >= 200;
    // Strips of columns and of rows: a biased structure is a tree or a
    // roof line (measured: with the Avia alone, seed 6's edges were 0.33°
    // off; column strips gave 0.12°, row strips 0.21°). The larger σ.
    let jackknife_sigma_deg = [StripAxis::Columns, StripAxis::Rows]
        .iter()
        .map(|&axis| {
            jackknife_sigma_rad(&points, camera, camera_from_rig, &e.correction, &maps[1..], &levels[1..], 4, axis)
                .map_or(f64::NAN, f64::to_degrees)
        })
        .fold(f64::NAN, f64::max);
    Some(EdgeCandidate { rotation: e, sharpness, trusted, jackknife_sigma_deg })
}

/// The edge search's result, trusted or not (reported either way).
struct EdgeCandidate {
    rotation: EdgeRotation,
    /// Largest score ratio ±3 prior σ away from the optimum over the optimum
    /// (below `edge_max_sharpness` on every axis: a sharp peak).
    sharpness: f64,
    trusted: bool,
    /// σ per axis from the spatial jackknife ([`jackknife_sigma_rad`]),
    /// degrees (NaN: too few points).
    jackknife_sigma_deg: f64,
}

/// The median interval between consecutive stamps, s.
fn median_interval_s(times_s: &[f64]) -> f64 {
    let mut d: Vec<f64> = times_s.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0).collect();
    if d.is_empty() {
        return 1.0 / 30.0;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}
