//! Algorithm 2 on synthetic logs whose camera error, clock offset and cues are known.

use super::*;

fn camera() -> MeiCamera {
    MeiCamera::new(1.2, [700.0, 700.0, 640.0, 360.0], [-0.05, 0.01, 0.0, 0.0], [1280, 720]).unwrap()
}

/// A camera looking along rig +x: camera z = rig x, camera x = −rig y,
/// camera y = −rig z.
fn forward_rig_from_camera() -> Isometry3<f64> {
    let level = Matrix3::from_columns(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
    Isometry3::from_parts(
        nalgebra::Translation3::new(0.1, 0.0, 0.2),
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(level)),
    )
}

/// An ORB cue at frame k from the pixels at `t_k`, `t_{k+1}`, `t_{k+2}`:
/// forward differences for the velocity, their difference for the
/// acceleration.
fn orb_cue(times_s: [f64; 3], px: [Vector2<f64>; 3]) -> ImageMotion {
    let v1 = (px[1] - px[0]) / (times_s[1] - times_s[0]);
    let v2 = (px[2] - px[1]) / (times_s[2] - times_s[1]);
    ImageMotion {
        source: CueSource::Orb,
        position_px: px[0],
        velocity_px_per_s: v1,
        acceleration_px_per_s2: Some((v2 - v1) * (2.0 / (times_s[2] - times_s[0]))),
        size_px: 0.0,
        bright: false,
    }
}

/// A free rotation (σ 2°) within ±4°, offsets within ±0.3 s.
fn params() -> AlignParams {
    AlignParams {
        max_offset_s: 0.3,
        grid_step_s: 0.01,
        max_rotation_rad: 4f64.to_radians(),
        prior_rotation_rad: Vector3::zeros(),
        prior_rotation_sigma_rad: 2f64.to_radians(),
        correlated_frames: 1.0,
        prior_sigma_per_correlated_frame: false,
        grid_at_prior_rotation: false,
        lambda: 1.0,
        scale: [3.0, 60.0, 2000.0],
        loss_cap: 4.0,
        profile_delta_loss: 1.0,
        min_profile_depth: 20.0,
        min_frames: 20,
        size_fraction: 0.0,
        min_motion_px: 0.3,
        light_offset_sigma_m: 0.0,
    }
}

/// A synthetic log: a drone on a curved path, a camera whose rig.yaml
/// rotation is 1.5° off and whose clock is 83 ms behind; cues are the
/// true projections (with 0.5 px noise) plus static and random clutter.
#[test]
fn recovers_rotation_and_clock_offset() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let cam = camera();
    let rig_from_camera = forward_rig_from_camera();
    let error = UnitQuaternion::from_scaled_axis(Vector3::new(0.6, -0.5, 0.62).normalize() * 1.5f64.to_radians());
    // rig.yaml reports rig_from_camera · error; the truth is camera_from_rig(true) = error · camera_from_rig(yaml).
    let reported = Isometry3::from_parts(rig_from_camera.translation, rig_from_camera.rotation * error);
    let camera_from_rig_reported = reported.inverse();
    let camera_from_rig_true = rig_from_camera.inverse();
    let path = |t: f64| Vector3::new(25.0 + 5.0 * (0.5 * t).sin(), -12.0 + 2.5 * t, 8.0 + 3.0 * (0.8 * t).cos());
    let offset = 0.083; // t_ref = t_cam + offset
    let times: Vec<f64> = (0..300).map(|k| f64::from(k) / 30.0).collect();
    let truth_px = |t_cam: f64| {
        let p = camera_from_rig_true * nalgebra::Point3::from(path(t_cam + offset));
        cam.project(&p.coords).unwrap()
    };
    let mut cues = vec![Vec::new(); times.len()];
    for k in 0..times.len() - 2 {
        if k % 5 == 2 {
            continue; // missed detections
        }
        let (t0, t1, t2) = (times[k], times[k + 1], times[k + 2]);
        let mut noise = || Vector2::new(rng.r#gen::<f64>() - 0.5, rng.r#gen::<f64>() - 0.5);
        let (u0, u1, u2) = (truth_px(t0) + noise(), truth_px(t1) + noise(), truth_px(t2) + noise());
        cues[k].push(orb_cue([t0, t1, t2], [u0, u1, u2]));
        // Clutter: a random mover near the drone.
        let c = u0 + Vector2::new(rng.r#gen::<f64>() * 80.0 - 40.0, rng.r#gen::<f64>() * 80.0 - 40.0);
        cues[k].push(ImageMotion {
            source: CueSource::Orb,
            position_px: c,
            velocity_px_per_s: Vector2::new(rng.r#gen::<f64>() * 200.0 - 100.0, rng.r#gen::<f64>() * 200.0 - 100.0),
            acceleration_px_per_s2: Some(Vector2::zeros()),
            size_px: 0.0,
            bright: false,
        });
    }
    let track = |t: f64| (-1.0..12.0).contains(&t).then(|| path(t));
    let params = params();
    let problem = AlignProblem::new(&cam, camera_from_rig_reported, &times, &cues, &track, params);
    let a = align(&problem).unwrap();
    let residual = (a.rotation_correction * error.inverse()).angle().to_degrees();
    assert!(residual < 0.05, "rotation off by {residual}° ({a:?})");
    assert!((a.camera_offset_s - offset).abs() < 0.002, "{a:?}");
    assert!(a.frames_matched > 200, "{a:?}");
    assert!(a.loss_final < a.loss_initial, "{a:?}");
    assert!(a.clock_determined && a.offset_sigma_s < 0.02, "{a:?}");
}

/// A large drone (28 px) whose image cues are keypoints on its
/// silhouette, 7 px from the centre the track projects to (two lights,
/// alternately): with the fixed 3-px position scale the fit bends the
/// clock and rotation to reach them; scaled by the drone's size every
/// frame matches and the clock and rotation come out right.
#[test]
fn cues_on_a_large_drone_match_within_its_size() {
    let cam = camera();
    let camera_from_rig = forward_rig_from_camera().inverse();
    let path = |t: f64| Vector3::new(20.0 + 2.0 * (0.5 * t).sin(), -6.0 + 1.5 * t, 6.0 + 1.0 * (0.8 * t).cos());
    let offset = -0.12;
    let times: Vec<f64> = (0..240).map(|k| f64::from(k) / 30.0).collect();
    let px = |t_cam: f64| cam.project(&(camera_from_rig * nalgebra::Point3::from(path(t_cam + offset))).coords).unwrap();
    let mut cues = vec![Vec::new(); times.len()];
    for k in 0..times.len() - 2 {
        let light = if (k / 10) % 2 == 0 { Vector2::new(5.0, -5.0) } else { Vector2::new(-5.0, 5.0) };
        let (t0, t1, t2) = (times[k], times[k + 1], times[k + 2]);
        let cue = orb_cue([t0, t1, t2], [px(t0), px(t1), px(t2)]);
        cues[k].push(ImageMotion { position_px: cue.position_px + light, ..cue });
    }
    let sizes = vec![28.0; times.len()];
    let track = |t: f64| (-1.0..9.0).contains(&t).then(|| path(t));
    let params = |size_fraction: f64| AlignParams {
        max_rotation_rad: 2f64.to_radians(),
        prior_rotation_sigma_rad: 0.1f64.to_radians(),
        grid_at_prior_rotation: true,
        scale: [3.0, 20.0, 2000.0],
        size_fraction,
        ..params()
    };
    let fixed = AlignProblem::new(&cam, camera_from_rig, &times, &cues, &track, params(0.0)).with_drone_sizes(&sizes);
    // Measured: the fixed scale trades the light offsets for a clock
    // 117 ms off and a 0.7° rotation, matching half the frames.
    let f = align(&fixed).expect("fixed scale");
    assert!((f.camera_offset_s - offset).abs() > 0.05 && f.frames_matched < 180, "{f:?}");
    let sized = AlignProblem::new(&cam, camera_from_rig, &times, &cues, &track, params(0.25)).with_drone_sizes(&sizes);
    let a = align(&sized).expect("matched within the drone's size");
    assert!(a.frames_matched > 200, "{a:?}");
    assert!((a.camera_offset_s - offset).abs() < 0.01, "{a:?}");
    assert!(a.rotation_correction.angle().to_degrees() < 0.05, "{a:?}");
}

/// A steady, straight flight across the view, far away: a clock offset
/// moves every projection along the flight as a small rotation does, so
/// with a free rotation the profile is flat and the clock is reported
/// unknown (σ of an offset uniform in ±0.3 s), the rotation σ spanning what
/// the profile's rotations span. The same log flown on a curve tells both.
#[test]
fn a_flat_profile_leaves_the_clock_unknown() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let cam = camera();
    let camera_from_rig = forward_rig_from_camera().inverse();
    let offset = 0.1;
    let times: Vec<f64> = (0..240).map(|k| f64::from(k) / 30.0).collect();
    let run = |path: &(dyn Fn(f64) -> Vector3<f64> + Sync), rng: &mut rand_chacha::ChaCha8Rng| {
        let px = |t_cam: f64| cam.project(&(camera_from_rig * nalgebra::Point3::from(path(t_cam + offset))).coords).unwrap();
        let mut cues = vec![Vec::new(); times.len()];
        for k in 0..times.len() - 2 {
            let mut noise = || Vector2::new(rng.r#gen::<f64>() - 0.5, rng.r#gen::<f64>() - 0.5);
            let (t0, t1, t2) = (times[k], times[k + 1], times[k + 2]);
            cues[k].push(orb_cue([t0, t1, t2], [px(t0) + noise(), px(t1) + noise(), px(t2) + noise()]));
        }
        let track = |t: f64| (-1.0..9.0).contains(&t).then(|| path(t));
        let params = AlignParams { max_rotation_rad: 3f64.to_radians(), prior_rotation_sigma_rad: 1.5f64.to_radians(), ..params() };
        align(&AlignProblem::new(&cam, camera_from_rig, &times, &cues, &track, params)).unwrap()
    };
    let straight = run(&|t| Vector3::new(40.0, -4.0 + 1.0 * t, 6.0), &mut rng);
    assert!(!straight.clock_determined && straight.profile_depth < 20.0, "{straight:?}");
    assert!(straight.offset_sigma_s >= 0.3 / 3f64.sqrt(), "{straight:?}");
    assert!(straight.rotation_sigma_deg() > 0.2, "{straight:?}");
    let curved = run(&|t| Vector3::new(25.0 + 5.0 * (0.5 * t).sin(), -10.0 + 2.5 * t, 8.0 + 3.0 * (0.8 * t).cos()), &mut rng);
    assert!(curved.clock_determined && curved.profile_depth > 100.0, "{curved:?}");
    assert!((curved.camera_offset_s - offset).abs() < 0.01 && curved.offset_sigma_s < 0.02, "{curved:?}");
}

/// A drone circling in a narrow cone (3 m across at 30 m, about 6°) with
/// cue errors shared over 0.3-s blocks (a cluster's offset lasts as long
/// as the view does): the rotation across the line of sight is measured,
/// the roll about it is left to the prior, and the reported covariance says
/// so — its widest axis lies along the view. Counting the nine frames of a
/// block as one error makes the frames' part of the covariance nine times
/// larger.
#[test]
fn a_narrow_cone_leaves_the_roll_about_the_view_uncertain() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    let cam = camera();
    let camera_from_rig = forward_rig_from_camera().inverse();
    let path = |t: f64| Vector3::new(30.0, 1.5 * (0.7 * t).cos(), 2.0 + 1.5 * (0.7 * t).sin());
    let offset = 0.05;
    let times: Vec<f64> = (0..300).map(|k| f64::from(k) / 30.0).collect();
    let px = |t_cam: f64| cam.project(&(camera_from_rig * nalgebra::Point3::from(path(t_cam + offset))).coords).unwrap();
    let mut bias = Vector2::zeros();
    let mut cues = vec![Vec::new(); times.len()];
    for k in 0..times.len() - 2 {
        if k % 9 == 0 {
            bias = Vector2::new(rng.r#gen::<f64>() - 0.5, rng.r#gen::<f64>() - 0.5) * 2.0;
        }
        let (t0, t1, t2) = (times[k], times[k + 1], times[k + 2]);
        cues[k].push(orb_cue([t0, t1, t2], [px(t0) + bias, px(t1) + bias, px(t2) + bias]));
    }
    let track = |t: f64| (-1.0..11.0).contains(&t).then(|| path(t));
    let run = |correlated_frames: f64, profile_delta_loss: f64| {
        let params = AlignParams { correlated_frames, profile_delta_loss, ..params() };
        align(&AlignProblem::new(&cam, camera_from_rig, &times, &cues, &track, params)).unwrap()
    };
    let a = run(9.0, 9.0);
    assert!(a.clock_determined && (a.camera_offset_s - offset).abs() < 0.02, "{a:?}");
    let view = (camera_from_rig * nalgebra::Point3::from(path(0.0))).coords.normalize();
    let eig = a.rotation_uncertainty.covariance_rad2.symmetric_eigen();
    let (widest, _) = eig.eigenvalues.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1)).unwrap();
    let axis = eig.eigenvectors.column(widest).into_owned();
    let cov = a.rotation_uncertainty.covariance_rad2;
    let about = (view.transpose() * cov * view)[(0, 0)].sqrt();
    let across = a.rotation_uncertainty.across_ray_sigma_rad(&view);
    assert!(axis.dot(&view).abs() > 0.98, "widest axis {axis:?}, view {view:?}");
    assert!(about > 5.0 * across, "about the view {:.4}°, across {:.4}°", about.to_degrees(), across.to_degrees());
    // The pixels near the drone hardly move with that roll.
    let j = cam.jacobian(&(view * 30.0)).unwrap();
    let px_sigma = a.rotation_uncertainty.pixel_covariance_px2(&j, &(view * 30.0)).symmetric_eigenvalues().max().sqrt();
    let isotropic_px = a.rotation_sigma_deg().to_radians() * 30.0 * j.singular_values().max();
    assert!(px_sigma < 0.5 * isotropic_px, "{px_sigma} px against {isotropic_px} px for one σ on every axis");
    // The axes the frames decide (the two smallest): nine frames to an
    // error, three times the local σ (the offset profile's spread left out).
    let measured = |a: Alignment| {
        let mut e: Vec<f64> = a.rotation_uncertainty.covariance_rad2.symmetric_eigenvalues().iter().map(|v| v.sqrt()).collect();
        e.sort_by(f64::total_cmp);
        [e[0], e[1]]
    };
    let (nine, one) = (measured(run(9.0, 1e-9)), measured(run(1.0, 1e-9)));
    for (n, o) in nine.iter().zip(&one) {
        assert!((n / o - 3.0).abs() < 0.3, "σ {nine:?} with nine frames to an error against {one:?} independent");
    }
}

/// A drone closing on the camera at night: its cues are its front lights,
/// 0.15 m ahead of its centre along the flight as far as they face the
/// camera (times the cosine between the flight and the way to the camera).
/// Algorithm 2 takes that lead for a clock offset (lead / speed, here tens
/// of ms); with the lights' σ the reported clock σ covers the error, and
/// the same cues marked dark (a silhouette's centroid) add nothing.
#[test]
fn bright_cues_ahead_of_the_centre_widen_the_clock_sigma_to_cover_the_lead() {
    let cam = camera();
    let camera_from_rig = forward_rig_from_camera().inverse();
    let path = |t: f64| Vector3::new(40.0 - 3.0 * t, -4.0 + 1.0 * t + 0.8 * (0.9 * t).sin(), 5.0 + 1.5 * (0.6 * t).cos());
    let velocity = |t: f64| (path(t + 1e-3) - path(t - 1e-3)) / 2e-3;
    let camera_in_rig = camera_from_rig.inverse().translation.vector;
    let offset = 0.1;
    let lead_m = 0.15;
    let times: Vec<f64> = (0..240).map(|k| f64::from(k) / 30.0).collect();
    let light = |t_cam: f64| {
        let t = t_cam + offset;
        let (v, to_camera) = (velocity(t).normalize(), (camera_in_rig - path(t)).normalize());
        let p = path(t) + v * (lead_m * v.dot(&to_camera));
        cam.project(&(camera_from_rig * nalgebra::Point3::from(p)).coords).unwrap()
    };
    let cues_marked = |bright: bool| -> Vec<Vec<ImageMotion>> {
        let mut cues = vec![Vec::new(); times.len()];
        for k in 0..times.len() - 2 {
            let (t0, t1, t2) = (times[k], times[k + 1], times[k + 2]);
            cues[k].push(ImageMotion { bright, ..orb_cue([t0, t1, t2], [light(t0), light(t1), light(t2)]) });
        }
        cues
    };
    let track = |t: f64| (-1.0..9.0).contains(&t).then(|| path(t));
    let run = |cues: &[Vec<ImageMotion>], light_offset_sigma_m: f64| {
        let params = AlignParams { light_offset_sigma_m, ..params() };
        align(&AlignProblem::new(&cam, camera_from_rig, &times, cues, &track, params)).unwrap()
    };
    let (bright, dark) = (cues_marked(true), cues_marked(false));
    let without = run(&bright, 0.0);
    let with = run(&bright, lead_m);
    let error_s = (with.camera_offset_s - offset).abs();
    eprintln!(
        "clock error {:.1} ms; σ {:.1} ms without the lights' term, {:.1} ms with it (light part {:.1} ms)",
        error_s * 1e3,
        without.offset_sigma_s * 1e3,
        with.offset_sigma_s * 1e3,
        with.offset_light_sigma_s * 1e3
    );
    assert_eq!(with.camera_offset_s, without.camera_offset_s, "the term changes the σ only");
    assert!(error_s > 0.02, "the lead moves the clock: {error_s} s");
    assert!(error_s > 2.0 * without.offset_sigma_s, "without the term the σ is overconfident");
    assert!(error_s <= 2.0 * with.offset_sigma_s, "with it the error is within 2σ");
    let as_dark = run(&dark, lead_m);
    assert_eq!(as_dark.offset_light_sigma_s, 0.0);
    assert_eq!(as_dark.offset_sigma_s, without.offset_sigma_s);
}
