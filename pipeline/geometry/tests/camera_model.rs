//! Properties of the Mei camera model over random calibrations and the whole
//! field of view: analytic J against finite differences, lift∘project = id,
//! project∘lift = id, and X2 against finite differences along a trajectory.

use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavcast_geometry::{MeiCamera, MotionState};

/// A random plausible 1280×720 fisheye calibration with all of ξ, k1, k2,
/// p1, p2 non-zero (ξ in 0.8–1.6 as the acceptance criterion asks).
fn random_camera(rng: &mut ChaCha8Rng) -> MeiCamera {
    let xi = rng.gen_range(0.8..1.6);
    let f = rng.gen_range(250.0..450.0) * (1.0 + xi) / 2.0;
    let nz = |rng: &mut ChaCha8Rng, lo: f64, hi: f64| {
        let v: f64 = rng.gen_range(lo..hi);
        if v.abs() < 1e-5 { 1e-5 } else { v }
    };
    MeiCamera::new(
        xi,
        [f, f * rng.gen_range(0.98..1.02), rng.gen_range(620.0..660.0), rng.gen_range(340.0..380.0)],
        [nz(rng, -0.25, 0.05), nz(rng, -0.02, 0.05), nz(rng, -2e-3, 2e-3), nz(rng, -2e-3, 2e-3)],
        [1280, 720],
    )
    .expect("valid calibration")
}

/// A random direction within `max_angle_deg` of the optical axis, at a
/// random range.
fn random_point(rng: &mut ChaCha8Rng, max_angle_deg: f64) -> Vector3<f64> {
    let theta = rng.gen_range(0.0..max_angle_deg.to_radians());
    let phi = rng.gen_range(0.0..std::f64::consts::TAU);
    let range = rng.gen_range(0.5..100.0);
    range * Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos())
}

#[test]
fn analytic_jacobian_matches_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    for _ in 0..50 {
        let cam = random_camera(&mut rng);
        for _ in 0..200 {
            let p = random_point(&mut rng, 105.0);
            let Some(j) = cam.jacobian(&p) else { continue };
            let h = 1e-6 * p.norm();
            let mut fd = nalgebra::Matrix2x3::zeros();
            let mut ok = true;
            for k in 0..3 {
                let mut dp = Vector3::zeros();
                dp[k] = h;
                match (cam.project_unbounded(&(p + dp)), cam.project_unbounded(&(p - dp))) {
                    (Some(a), Some(b)) => fd.set_column(k, &((a - b) / (2.0 * h))),
                    _ => ok = false,
                }
            }
            if !ok {
                continue;
            }
            let rel = (j - fd).norm() / j.norm();
            worst = worst.max(rel);
            checked += 1;
        }
    }
    assert!(checked > 5000, "only {checked} points checked");
    assert!(worst < 1e-6, "worst relative Jacobian error {worst:e}");
    println!("Jacobian vs central differences: {checked} points, worst relative error {worst:.2e}");
}

#[test]
fn lift_then_project_is_identity_over_the_whole_image() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..20 {
        let cam = random_camera(&mut rng);
        let mut worst_px: f64 = 0.0;
        let mut lifted = 0;
        for v in (0..720).step_by(8) {
            for u in (0..1280).step_by(8) {
                let px = Vector2::new(f64::from(u) + 0.25, f64::from(v) + 0.75);
                let Some(ray) = cam.lift(&px) else { continue };
                assert!((ray.norm() - 1.0).abs() < 1e-12);
                let back = cam.project_unbounded(&ray.into_inner()).expect("a lifted ray projects");
                worst_px = worst_px.max((back - px).norm());
                lifted += 1;
            }
        }
        // Pixels outside the image circle have no ray; the circle of these
        // calibrations covers a third or more of the sensor.
        assert!(lifted > 3_000, "only {lifted} of 14400 pixels lifted");
        assert!(worst_px < 1e-7, "worst reprojection {worst_px:e} px");
    }
}

#[test]
fn project_then_lift_recovers_the_ray_up_to_105_degrees() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut worst_rad: f64 = 0.0;
    let mut n = 0;
    for _ in 0..30 {
        let cam = random_camera(&mut rng);
        for _ in 0..500 {
            let p = random_point(&mut rng, 105.0);
            let Some(px) = cam.project_unbounded(&p) else { continue };
            let Some(ray) = cam.lift(&px) else {
                let md = Vector2::new((px.x - cam.pu) / cam.fu, (px.y - cam.pv) / cam.fv);
                panic!("{cam:?} p {p:?} angle {} px {px:?} md {md:?} und {:?} rmax {}", p.angle(&Vector3::z()).to_degrees(), cam.undistort(&md), cam.monotone_radius());
            };
            worst_rad = worst_rad.max(ray.angle(&p));
            n += 1;
        }
    }
    assert!(n > 10_000);
    // Near a calibration's fold radius the lens is ill-conditioned; 1e-7 rad
    // is 8 µm at 80 m.
    assert!(worst_rad < 1e-7, "worst ray angle {worst_rad:e} rad");
}

#[test]
fn projection_validity_follows_the_unified_model() {
    let cam = MeiCamera::new(1.2, [300.0, 300.0, 640.0, 360.0], [-0.1, 0.01, 1e-4, 1e-4], [1280, 720]).unwrap();
    // z + ξ‖p‖ ≤ 0: directly behind the camera is never projectable.
    assert!(cam.project_unbounded(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    assert!(cam.jacobian(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    // 100° off axis is fine for ξ = 1.2 (limit acos(−1/ξ) ≈ 146°).
    let a = 100f64.to_radians();
    assert!(cam.project_unbounded(&Vector3::new(a.sin(), 0.0, a.cos())).is_some());
    // The origin and non-finite points are rejected, not NaN.
    assert!(cam.project(&Vector3::zeros()).is_none());
    assert!(cam.project(&Vector3::new(f64::NAN, 0.0, 1.0)).is_none());
    // In front but outside the image: unbounded gives a pixel, project does not.
    let cam = MeiCamera::new(1.2, [900.0, 900.0, 640.0, 360.0], [-0.1, 0.01, 1e-4, 1e-4], [1280, 720]).unwrap();
    let far = Vector3::new(10.0, 0.0, 0.3);
    let px = cam.project_unbounded(&far).unwrap();
    assert!(px.x > 1280.0);
    assert!(cam.project(&far).is_none());
    // The optical axis lands on the principal point.
    let c = cam.project(&Vector3::new(0.0, 0.0, 5.0)).unwrap();
    assert!((c - Vector2::new(640.0, 360.0)).norm() < 1e-12);
}

#[test]
fn image_state_matches_finite_differences_along_a_trajectory() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut worst_vel: f64 = 0.0;
    let mut worst_acc: f64 = 0.0;
    for _ in 0..20 {
        let cam = random_camera(&mut rng);
        for _ in 0..100 {
            let p = random_point(&mut rng, 95.0);
            if p.norm() < 2.0 {
                continue;
            }
            let v = Vector3::new(rng.gen_range(-15.0..15.0), rng.gen_range(-15.0..15.0), rng.gen_range(-15.0..15.0));
            let a = Vector3::new(rng.gen_range(-5.0..5.0), rng.gen_range(-5.0..5.0), rng.gen_range(-5.0..5.0));
            let at = |t: f64| cam.project_unbounded(&(p + v * t + a * (t * t / 2.0)));
            let (h, hv) = (1e-3, 1e-5);
            let (Some(m), Some(c), Some(pl)) = (at(-h), at(0.0), at(h)) else { continue };
            let (Some(mv), Some(pv)) = (at(-hv), at(hv)) else { continue };
            let x3 = MotionState { position_m: p, velocity_mps: v, acceleration_mps2: a };
            let Some(x2) = cam.image_state(&x3) else { continue };
            assert!((x2.pixel - c).norm() < 1e-12);
            let fd_vel = (pv - mv) / (2.0 * hv);
            let fd_acc = (pl - 2.0 * c + m) / (h * h);
            // J·V must equal the analytic Jacobian times V exactly.
            let jv = cam.jacobian(&p).unwrap() * v;
            assert!((jv - x2.pixel_velocity).norm() <= 1e-9 * jv.norm().max(1.0));
            worst_vel = worst_vel.max((fd_vel - x2.pixel_velocity).norm() / x2.pixel_velocity.norm().max(1.0));
            worst_acc = worst_acc.max((fd_acc - x2.pixel_acceleration).norm() / x2.pixel_acceleration.norm().max(1.0));
        }
    }
    assert!(worst_vel < 1e-5, "velocity {worst_vel:e}");
    assert!(worst_acc < 1e-3, "acceleration {worst_acc:e}");
}
