//! Bearings on a synthetic flight: 1 s of LiDAR, then 5 s of radar alone at
//! ~40 m, a camera whose cues are the drone (in most frames) and a
//! distractor 12 px beside it moving as the drone does (in every frame).

use nalgebra::{Matrix3, UnitQuaternion, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::LabelConfig;

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let (u1, u2): (f64, f64) = (rng.r#gen::<f64>().max(1e-12), rng.r#gen());
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn path(t: f64) -> Vector3<f64> {
    Vector3::new(38.0 + 0.8 * t, -6.0 + 2.5 * t, 6.0 + 0.5 * (0.6 * t).sin())
}

struct Scene {
    clusters: Vec<Cluster>,
    noise: Vec<SensorNoise>,
    times_s: Vec<f64>,
    cues: Vec<Vec<ImageMotion>>,
    camera: MeiCamera,
    camera_from_rig: Isometry3<f64>,
}

fn scene(seed: u64) -> Scene {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = vec![
        SensorNoise::isotropic(Vector3::zeros(), 0.02, 0.002),
        SensorNoise { elevation_sigma_rad: 0.052, ..SensorNoise::isotropic(Vector3::zeros(), 0.3, 0.021) },
    ];
    let mut clusters = Vec::new();
    for k in 0..60 {
        let t = f64::from(k) * 0.1;
        let sensor = usize::from(t >= 1.0);
        let p = path(t);
        let l = noise[sensor].covariance(&p, 1.0, 0.0).cholesky().unwrap().l();
        let q = p + l * Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng));
        clusters.push(Cluster { sensor_index: sensor, ..Cluster::single_point(q, t, k as usize) });
    }
    let camera = MeiCamera::new(1.2, [700.0, 700.0, 640.0, 360.0], [-0.05, 0.01, 0.0, 0.0], [1280, 720]).unwrap();
    // Camera looking along rig +x: camera z = rig x, camera x = −rig y, camera y = −rig z.
    let level = Matrix3::from_columns(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
    let rig_from_camera = Isometry3::from_parts(
        nalgebra::Translation3::new(0.1, 0.0, 0.2),
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(level)),
    );
    let camera_from_rig = rig_from_camera.inverse();
    let times_s: Vec<f64> = (0..180).map(|k| f64::from(k) / 30.0).collect();
    let cues = times_s
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let at = |t: f64| camera.project(&(camera_from_rig * nalgebra::Point3::from(path(t))).coords).unwrap();
            let px = at(t);
            let velocity_px_per_s = (at(t + 1.0 / 30.0) - px) * 30.0;
            let blob = |position_px: Vector2<f64>| ImageMotion {
                source: CueSource::Blob,
                position_px,
                velocity_px_per_s,
                acceleration_px_per_s2: None,
                size_px: 0.0,
                bright: false,
            };
            let jitter = Vector2::new(rng.r#gen::<f64>() - 0.5, rng.r#gen::<f64>() - 0.5) * 0.6;
            let mut c = vec![blob(px + Vector2::new(8.5, -8.5) + jitter)];
            if k % 5 != 3 {
                c.push(blob(px + jitter));
            }
            c
        })
        .collect();
    Scene { clusters, noise, times_s, cues, camera, camera_from_rig }
}

fn params() -> BearingParams {
    BearingParams {
        min_sigma_m: 0.1,
        max_pixel_sigma_px: 2.5,
        gate_chi2: 9.21,
        ambiguity_chi2: 18.4,
        velocity_scale_px_per_s: 20.0,
        static_px_per_s: 5.0,
        rounds: 24,
        link_gate_px: 2.5,
        tracklet_min_points: 8,
        tracklet_max_pixel_sigma_px: 10.0,
    }
}

/// Median position error over the radar stretch (1.2–5.8 s), m, and the
/// largest pixel error of the track's projection there, px.
fn errors(s: &Scene, track: &Track) -> (f64, f64) {
    let px = |q: Vector3<f64>| s.camera.project(&(s.camera_from_rig * nalgebra::Point3::from(q)).coords).unwrap();
    let times = (0..47).map(|i| 1.2 + f64::from(i) * 0.1);
    let mut e: Vec<f64> = times.clone().map(|t| (track.trajectory.state_at(t).position() - path(t)).norm()).collect();
    e.sort_by(f64::total_cmp);
    let worst_px = times.map(|t| (px(track.trajectory.state_at(t).position()) - px(path(t))).norm()).fold(0.0, f64::max);
    (e[e.len() / 2], worst_px)
}

/// The range-only track of the scene and the one refitted with bearings,
/// and the number of bearings, with the one-mode kinematics (the
/// manoeuvring PSD throughout): the coarse radar-only track these tests are
/// about. With the default two modes the smooth flights here are steady
/// and the radar-only σ is smaller
/// (`two_modes_make_the_radar_alone_precise_enough_to_tell_the_distractor`).
fn fuse(s: &Scene, extent_m: f64) -> (Track, Track, usize) {
    fuse_with(s, extent_m, &params(), &one_mode())
}

fn one_mode() -> LabelConfig {
    LabelConfig { steady_jerk_psd_m2_per_s5: 0.0, ..LabelConfig::default() }
}

fn fuse_with(s: &Scene, extent_m: f64, params: &BearingParams, config: &LabelConfig) -> (Track, Track, usize) {
    let tp = config.track_params();
    let meas: Vec<_> = s.clusters.iter().flat_map(|c| cluster_measurements(c, &s.noise[c.sensor_index], &tp)).collect();
    let track = Track { clusters: (0..s.clusters.len()).collect(), trajectory: Trajectory::fit(&meas, tp.model).unwrap(), bearings: None };
    let camera = BearingCamera {
        camera: &s.camera,
        camera_from_rig: s.camera_from_rig,
        camera_offset_s: 0.0,
        offset_sigma_s: 0.002,
        rotation: crate::rotation::RotationUncertainty::isotropic(0.0005),
        extent_m,
        size_fraction: 0.25,
    };
    let mut tracks = vec![track.clone()];
    let used = fuse_bearings(&mut tracks, &s.clusters, &s.noise, &tp, &s.times_s, &s.cues, &camera, params);
    (track, tracks.remove(0), used)
}

#[test]
fn bearings_fix_the_direction_of_a_radar_only_stretch() {
    for seed in [11, 21, 31, 41, 51] {
        let s = scene(seed);
        let (range_only, fused, used) = fuse(&s, 0.4);
        let (before_m, before_px) = errors(&s, &range_only);
        let (after_m, after_px) = errors(&s, &fused);
        assert!(before_px > 5.0, "seed {seed}: the radar alone is coarse: up to {before_px:.1} px off");
        assert!(after_m < 0.5 * before_m, "seed {seed}: bearings fix the direction: {before_m:.3} → {after_m:.3} m");
        // The drone's cue is in 4 of 5 frames after the first second (~115), the distractor never.
        assert!(used >= 100, "seed {seed}: {used} bearings");
        assert!(after_px < 3.0, "seed {seed}: the track never follows the distractor 12 px away: worst {after_px:.2} px");
    }
}

#[test]
fn radar_from_the_start_is_too_coarse_to_tell_the_distractor() {
    // Radar alone from the start: the prediction is never within
    // `max_pixel_sigma_px`, so the cue 12 px beside the drone cannot be
    // told from it and nothing is associated.
    let mut s = scene(12);
    for c in &mut s.clusters {
        c.sensor_index = 1;
    }
    let (range_only, fused, used) = fuse(&s, 0.4);
    assert_eq!(used, 0);
    assert_eq!(errors(&s, &range_only), errors(&s, &fused));
}

#[test]
fn two_modes_make_the_radar_alone_precise_enough_to_tell_the_distractor() {
    // The scene above with the default kinematics: the steady mode carries
    // the smooth flight, the radar-only prediction is within
    // `max_pixel_sigma_px`, and the drone's cue is taken from the start —
    // never the distractor 12 px beside it.
    let mut s = scene(12);
    for c in &mut s.clusters {
        c.sensor_index = 1;
    }
    let (range_only, fused, used) = fuse_with(&s, 0.4, &params(), &LabelConfig::default());
    let sigma = |track: &Track| track.trajectory.state_at(3.0).position_sigma_m();
    let (one_mode, _, none) = fuse(&s, 0.4);
    assert_eq!(none, 0);
    assert!(sigma(&range_only) < 0.9 * sigma(&one_mode), "radar-only σ {:.3} m, one mode {:.3} m", sigma(&range_only), sigma(&one_mode));
    let (before_m, _) = errors(&s, &range_only);
    let (after_m, after_px) = errors(&s, &fused);
    assert!(used >= 100, "{used} bearings");
    assert!(after_m < 0.5 * before_m, "{before_m:.3} → {after_m:.3} m");
    assert!(after_px < 1.0, "the track never follows the distractor 12 px away: worst {after_px:.2} px");
}

/// Replaces every frame's cues by two, `half_px` left and right of the
/// drone's true pixel.
fn cues_either_side(s: &mut Scene, half_px: f64) {
    for (k, c) in s.cues.iter_mut().enumerate() {
        let centre = s.camera.project(&(s.camera_from_rig * nalgebra::Point3::from(path(s.times_s[k]))).coords).unwrap();
        let at = |dx: f64| ImageMotion { position_px: centre + Vector2::new(dx, 0.0), ..c[0] };
        *c = vec![at(half_px), at(-half_px)];
    }
}

#[test]
fn two_cues_in_the_gate_are_no_bearing() {
    // Every frame: two cues 6 px either side of the drone and none on it.
    let mut s = scene(13);
    cues_either_side(&mut s, 6.0);
    let (_, _, used) = fuse(&s, 0.4);
    assert_eq!(used, 0);
}

#[test]
fn two_lights_of_a_large_drone_are_one_bearing_at_their_mean() {
    // A 0.8-m drone (6 px at 40 m) shows two lights 2.5 px either side of
    // its centre, and no distractor.
    let mut s = scene(14);
    cues_either_side(&mut s, 2.5);
    let (range_only, fused, used) = fuse(&s, 0.8);
    let (before_m, _) = errors(&s, &range_only);
    let (after_m, after_px) = errors(&s, &fused);
    assert!(used >= 100, "{used} bearings");
    assert!(after_m < 0.5 * before_m, "{before_m:.3} → {after_m:.3} m");
    assert!(after_px < 1.5, "the track follows the centre, not a light: worst {after_px:.2} px");
}

/// The scene of `seed` with the drone hovering at `hover`: 1 s of LiDAR,
/// then a finer radar alone (σ 0.1 m, 0.015 rad); every frame's one cue is
/// still, `offset_px` from the drone's pixel.
fn hover_scene(seed: u64, hover: Vector3<f64>, offset_px: Vector2<f64>) -> Scene {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = scene(seed);
    s.noise[1] = SensorNoise::isotropic(Vector3::zeros(), 0.1, 0.015);
    for c in &mut s.clusters {
        let l = s.noise[c.sensor_index].covariance(&hover, 1.0, 0.0).cholesky().unwrap().l();
        let q = hover + l * Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng));
        *c = Cluster { sensor_index: c.sensor_index, ..Cluster::single_point(q, c.time_s, c.scan_index) };
    }
    let px = s.camera.project(&(s.camera_from_rig * nalgebra::Point3::from(hover)).coords).unwrap();
    for c in &mut s.cues {
        *c = vec![ImageMotion { position_px: px + offset_px, velocity_px_per_s: Vector2::zeros(), ..c[0] }];
    }
    s
}

#[test]
fn a_hovering_drone_takes_no_bearing_from_a_static_feature() {
    // 1 s of LiDAR, then a finer radar alone (precise enough for the
    // prediction to be within `max_pixel_sigma_px`, coarser than
    // `min_sigma_m`), the drone hovering at ~35 m; the camera does not see
    // it, only a static blob 2 px beside it — the one cue in the gate,
    // which a hover cannot tell from the drone by motion.
    let s = hover_scene(15, Vector3::new(34.0, 4.0, 8.0), Vector2::new(2.0, 0.0));
    let (range_only, fused, used) = fuse(&s, 0.4);
    assert_eq!(used, 0);
    let t = 4.0;
    assert_eq!(range_only.trajectory.state_at(t).position(), fused.trajectory.state_at(t).position());
}

#[test]
fn a_tracklet_fixes_a_radar_only_stretch_that_single_frames_cannot() {
    // Radar alone from the start, as above, but the camera shows the drone
    // as a blob at whole-pixel centroids (one-frame velocities jump by
    // 30 px/s) and a still feature of the scene 5 px from its path halfway;
    // no moving distractor. A single frame's prediction is never precise
    // enough; windows of the drone's tracklet are, and the feature is no
    // rival since it does not move.
    for seed in [16, 26, 36] {
        let mut s = scene(seed);
        for c in &mut s.clusters {
            c.sensor_index = 1;
        }
        let px = |t: f64| s.camera.project(&(s.camera_from_rig * nalgebra::Point3::from(path(t))).coords).unwrap();
        let feature = px(3.0) + Vector2::new(0.0, 5.0);
        let mut previous = px(0.0).map(f64::round);
        for (k, c) in s.cues.iter_mut().enumerate() {
            let at = px(s.times_s[k]).map(f64::round);
            let velocity_px_per_s = (at - previous) * 30.0;
            previous = at;
            let blob = |position_px, velocity_px_per_s| ImageMotion { position_px, velocity_px_per_s, ..c[0] };
            *c = vec![blob(at, velocity_px_per_s), blob(feature, Vector2::zeros())];
        }
        let (range_only, fused, used) = fuse(&s, 0.4);
        let (before_m, before_px) = errors(&s, &range_only);
        let (after_m, after_px) = errors(&s, &fused);
        assert!(used >= 60, "seed {seed}: {used} bearings");
        assert!(after_m < 0.5 * before_m, "seed {seed}: {before_m:.3} → {after_m:.3} m");
        assert!(after_px < 0.5 * before_px, "seed {seed}: worst {before_px:.1} → {after_px:.1} px");
        let support = fused.bearings.as_ref().expect("bearings recorded");
        assert!(support.near(3.0, 0.1) && !support.near(-1.0, 0.1));
        // Without tracklets nothing is associated.
        let (_, _, none) = fuse_with(&s, 0.4, &BearingParams { tracklet_min_points: 0, ..params() }, &one_mode());
        assert_eq!(none, 0, "seed {seed}: single frames alone");
    }
}

#[test]
fn a_hovering_drone_takes_bearings_inside_its_own_silhouette() {
    // The hover above, but a 1.2-m drone at ~21 m (40 px across): the
    // radar-only prediction is within a sixth of the drone's size, so a
    // still cue there is on the drone whatever its motion, as in the
    // labels. The camera sees it at its true pixel, without motion.
    let hover = Vector3::new(20.0, 3.0, 5.0);
    let s = hover_scene(17, hover, Vector2::zeros());
    let error = |track: &Track| (track.trajectory.state_at(4.0).position() - hover).norm();
    let (range_only, fused, used) = fuse(&s, 1.2);
    assert!(used >= 60, "{used} bearings");
    assert!(error(&fused) < 0.5 * error(&range_only), "{:.3} → {:.3} m", error(&range_only), error(&fused));
    // A 0.4-m drone there (13 px): the prediction is not within a sixth of
    // it, so the still cue cannot be told from the scene.
    let (_, _, small) = fuse(&s, 0.4);
    assert_eq!(small, 0);
}
