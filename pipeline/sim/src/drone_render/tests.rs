//! Rendering tests: the drone's pixel, blur, occlusion and night LEDs.

use std::sync::OnceLock;

use nalgebra::Vector3;

use super::*;
use crate::DroneType;
use crate::mounts::{Mounts, true_camera};
use crate::rng::{Stream, stream_rng};
use crate::scene::{BoxKind, BoxObject, Scene, Tree};
use crate::trajectory::Flight;
use crate::world::Lighting;
use crate::world::test_support::{day, world};

/// One building 40° to the right, one tree 25° to the left.
fn scene() -> Scene {
    let building = BoxObject {
        kind: BoxKind::Building,
        center: Vector2::new(30.0, -25.0),
        cos_yaw: 1.0,
        sin_yaw: 0.0,
        half: Vector2::new(6.0, 6.0),
        height_m: 25.0,
        albedo: [0.4; 3],
        nir_reflectivity: 0.3,
    };
    let tree = Tree {
        base: Vector2::new(25.0, 11.7),
        trunk_radius_m: 0.25,
        trunk_top_z: 3.0,
        crown_center: Vector3::new(25.0, 11.7, 4.5),
        crown_radii: Vector3::new(3.0, 3.0, 3.5),
        extinction_per_m: 1.2,
        foliage_albedo: [0.05, 0.1, 0.03],
    };
    Scene::with_objects(vec![building], vec![tree])
}

struct Setup {
    rays: CameraRays,
    day: Background,
    night: Background,
}

fn night() -> Lighting {
    Lighting {
        night: true,
        ..day()
    }
}

fn setup() -> &'static Setup {
    static SETUP: OnceLock<Setup> = OnceLock::new();
    SETUP.get_or_init(|| {
        let mounts = Mounts::new(&mut stream_rng(1, Stream::Extrinsics), crate::RigLayout::Standard).unwrap();
        let rays = CameraRays::new(true_camera().unwrap(), mounts.rig_from_camera);
        let still = Flight::straight(Vector3::new(0.0, 0.0, 500.0), Vector3::zeros());
        let bg = |l: Lighting| {
            Background::render(
                &world(scene(), still.clone(), DroneType::Mavic2, l),
                &Sky::new(l, 3),
                &rays,
            )
        };
        Setup {
            day: bg(day()),
            night: bg(night()),
            rays,
        }
    })
}

/// A point `range_m` from the camera at azimuth / elevation (degrees).
fn from_camera(rays: &CameraRays, az: f64, el: f64, range_m: f64) -> Vector3<f64> {
    let (az, el) = (az.to_radians(), el.to_radians());
    rays.origin() + Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * range_m
}

/// Pixel centres with their darkening.
type Weights = Vec<(Vector2<f64>, f64)>;

/// Darkening-weighted centroid of a patch, and the darkening sum.
fn centroid(bg: &Background, rays: &CameraRays, patch: &Patch) -> (Vector2<f64>, f64, Weights) {
    let mut weights = Vec::new();
    for v in 0..patch.height {
        for u in 0..patch.width {
            let b = bg.radiance[(patch.v0 + v) * rays.width + patch.u0 + u];
            let p = patch.radiance[v * patch.width + u];
            let dark = f64::from((b[0] + b[1] + b[2]) - (p[0] + p[1] + p[2])).max(0.0);
            weights.push((
                Vector2::new((patch.u0 + u) as f64, (patch.v0 + v) as f64),
                dark,
            ));
        }
    }
    let total: f64 = weights.iter().map(|w| w.1).sum();
    let c = weights
        .iter()
        .fold(Vector2::zeros(), |acc, (p, w)| acc + p * *w)
        / total;
    (c, total, weights)
}

fn render(w: &World, bg: &Background, t: f64, exposure_s: f64) -> DroneRender {
    let s = setup();
    render_drone(w, &Sky::new(w.lighting, 3), &s.rays, bg, t, exposure_s, 11)
}

#[test]
fn rendered_drone_sits_on_its_true_projection() {
    let s = setup();
    for (drone, az, el, range, tol_px) in [
        (DroneType::Mavic2, 15.0, 40.0, 12.0, 0.5),
        (DroneType::M300, -20.0, 55.0, 30.0, 0.5),
        (DroneType::Mavic2, 5.0, 20.0, 60.0, 0.3),
    ] {
        let p = from_camera(&s.rays, az, el, range);
        let w = world(scene(), Flight::straight(p, Vector3::zeros()), drone, day());
        let r = render(&w, &s.day, 1.0, 0.003);
        let (c, total, _) = centroid(&s.day, &s.rays, r.patch.as_ref().unwrap());
        let truth = s.rays.project(&p).unwrap();
        assert!(
            (c - truth).norm() < tol_px,
            "{drone} at {range} m: rendered {c} vs true {truth}"
        );
        assert!(total > 0.0 && r.unoccluded_fraction == Some(1.0));
        // The silhouette area is about the projected size squared times
        // the airframe's fill.
        let rec = crate::simulate::frame_record(&w, &s.rays, 1.0, &r);
        let size = rec.size_px.unwrap();
        assert!(
            r.coverage_px > 0.05 * size * size && r.coverage_px < 0.6 * size * size,
            "{drone}: coverage {} for size {size}",
            r.coverage_px
        );
        assert!(rec.in_image && rec.visible);
    }
}

#[test]
fn motion_blur_smears_the_drone_along_its_image_motion() {
    // Blurring convolves the silhouette with the image path, a segment
    // of length L: the darkening's covariance grows by L²/12 along the
    // motion and not across it.
    let s = setup();
    let p = from_camera(&s.rays, 0.0, 45.0, 15.0);
    let v = Vector3::new(0.0, 15.0, 0.0);
    let exposure = 0.033;
    let moments = |speed: f64, exposure_s: f64| {
        let w = world(
            scene(),
            Flight::straight(p, v * speed),
            DroneType::Mavic2,
            day(),
        );
        let r = render(&w, &s.day, 0.0, exposure_s);
        let (c, _, weights) = centroid(&s.day, &s.rays, r.patch.as_ref().unwrap());
        let total: f64 = weights.iter().map(|w| w.1).sum();
        let cov = weights
            .iter()
            .fold(nalgebra::Matrix2::zeros(), |m, (q, wt)| {
                m + (q - c) * (q - c).transpose() * (*wt / total)
            });
        (c, cov)
    };
    let (_, still) = moments(1e-6, exposure);
    let (c, blurred) = moments(1.0, exposure);
    let (a, b) = (
        s.rays.project(&(p - v * exposure / 2.0)).unwrap(),
        s.rays.project(&(p + v * exposure / 2.0)).unwrap(),
    );
    let mid = (a + b) / 2.0;
    assert!(
        (c - mid).norm() < 0.6,
        "centroid {:?} vs {:?}",
        c.as_slice(),
        mid.as_slice()
    );
    let along = (b - a).normalize();
    let across = Vector2::new(-along.y, along.x);
    let l = (b - a).norm();
    assert!(l > 8.0, "blur {l} px");
    let grow_along = along.dot(&(blurred * along)) - along.dot(&(still * along));
    let grow_across = across.dot(&(blurred * across)) - across.dot(&(still * across));
    assert!(
        (grow_along / (l * l / 12.0) - 1.0).abs() < 0.15,
        "along: +{grow_along} vs {}",
        l * l / 12.0
    );
    assert!(
        grow_across.abs() < 0.15 * across.dot(&(still * across)) + 0.1,
        "across: {grow_across}"
    );
}

#[test]
fn the_scene_hides_the_drone_and_the_truth_says_so() {
    let s = setup();
    let b = Vector3::new(30.0, -25.0, 8.0);
    let toward_building = (b - s.rays.origin()).normalize();
    // Behind the building: not drawn at all.
    let behind = s.rays.origin() + toward_building * 60.0;
    let w = world(
        scene(),
        Flight::straight(behind, Vector3::zeros()),
        DroneType::Mavic2,
        day(),
    );
    let r = render(&w, &s.day, 0.5, 0.003);
    assert!(r.unoccluded_fraction.unwrap() < 1e-9);
    let p = r.patch.as_ref().unwrap();
    let diff = (0..p.width * p.height)
        .map(|i| {
            (p.radiance[i][1]
                - s.day.radiance[(p.v0 + i / p.width) * s.rays.width + p.u0 + i % p.width][1])
                .abs()
        })
        .fold(0.0, f32::max);
    assert!(diff < 1e-6, "{diff}");
    let rec = crate::simulate::frame_record(&w, &s.rays, 0.5, &r);
    assert!(rec.in_image && !rec.visible);
    // In front of it: fully seen.
    let front = s.rays.origin() + toward_building * 20.0;
    let w = world(
        scene(),
        Flight::straight(front, Vector3::zeros()),
        DroneType::Mavic2,
        day(),
    );
    assert_eq!(
        render(&w, &s.day, 0.5, 0.003).unoccluded_fraction,
        Some(1.0)
    );
    // Behind the crown's edge: partly seen through the leaves, about as
    // much as the crown's transmittance towards the drone's centre.
    let sc = scene();
    let behind = |off: f64| {
        let edge = Vector3::new(25.0, 11.7 - off, 4.5);
        let p = s.rays.origin() + (edge - s.rays.origin()).normalize() * 40.0;
        let t = sc
            .trace(
                &crate::raycast::Ray::new(s.rays.origin(), (p - s.rays.origin()).normalize()),
                40.0,
            )
            .transmittance_to(&sc, 40.0);
        (p, t)
    };
    // Bisect for the offset from the crown's axis where half the light
    // gets through.
    let (mut lo, mut hi) = (0.0, 4.0);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if behind(mid).1 < 0.5 {
            lo = mid
        } else {
            hi = mid
        }
    }
    let (behind_leaves, t_center) = behind(lo);
    let w = world(
        scene(),
        Flight::straight(behind_leaves, Vector3::zeros()),
        DroneType::Mavic2,
        day(),
    );
    let f = render(&w, &s.day, 0.5, 0.003).unoccluded_fraction.unwrap();
    assert!(
        (f - t_center).abs() < 0.2 && f > 0.05 && f < 0.95,
        "{f} vs {t_center}"
    );
    // Behind the camera: not in the image, nothing rendered.
    let w = world(
        scene(),
        Flight::straight(Vector3::new(-20.0, 0.0, 3.0), Vector3::zeros()),
        DroneType::Mavic2,
        day(),
    );
    let r = render(&w, &s.day, 0.5, 0.003);
    let rec = crate::simulate::frame_record(&w, &s.rays, 0.5, &r);
    assert!(
        r.patch.is_none() && !rec.in_image && !rec.visible && rec.unoccluded_fraction.is_none()
    );
    // Straight behind the lens (past the ξ > 1 fold, where the Mei model
    // would map it near the image centre): not in the image either.
    let axis = s.rays.rig_from_camera.rotation * Vector3::z();
    let w = world(
        scene(),
        Flight::straight(s.rays.origin() - axis * 3.0, Vector3::zeros()),
        DroneType::Mavic2,
        day(),
    );
    let r = render(&w, &s.day, 0.5, 0.003);
    let rec = crate::simulate::frame_record(&w, &s.rays, 0.5, &r);
    assert!(r.patch.is_none() && !rec.in_image && rec.pixel.is_none());
}

#[test]
fn at_night_the_body_is_dark_and_the_leds_shine_and_blink() {
    let s = setup();
    let p = from_camera(&s.rays, 10.0, 30.0, 40.0);
    let to_cam = (s.rays.origin() - p).normalize();
    let sky_px = s
        .rays
        .project(&p)
        .map(|q| q.y.round() as usize * s.rays.width + q.x.round() as usize)
        .unwrap();
    let sky = s.night.radiance[sky_px];
    // Largest excess over the background per channel, per frame.
    let excess = |heading: Vector3<f64>, t: f64| {
        let w = world(
            scene(),
            Flight::straight(p, heading * 0.001),
            DroneType::Mavic2,
            night(),
        );
        let patch = render(&w, &s.night, t, 0.033).patch.unwrap();
        let mut max_excess = [0.0f32; 3];
        let mut min_ratio = f32::INFINITY;
        for (i, l) in patch.radiance.iter().enumerate() {
            let b = s.night.radiance
                [(patch.v0 + i / patch.width) * s.rays.width + patch.u0 + i % patch.width];
            for c in 0..3 {
                max_excess[c] = max_excess[c].max(l[c] - b[c]);
            }
            min_ratio = min_ratio.min(l[2] / b[2]);
        }
        (max_excess, min_ratio)
    };
    // Nose towards the camera: the steady red arm LEDs face it.
    let (front, _) = excess(to_cam, 0.3);
    assert!(
        front[0] > 20.0 * sky[0] && front[0] > 5.0 * front[1],
        "red {front:?} vs sky {sky:?}"
    );
    // Tail towards the camera: the green status LED blinks at 1 Hz.
    let green: Vec<bool> = (0..20)
        .map(|k| excess(-to_cam, f64::from(k) * 0.1).0[1] > 5.0 * sky[1])
        .collect();
    let on = green.iter().filter(|g| **g).count();
    assert!(on > 5 && on < 15, "{green:?}");
    // With every LED dark or turned away, the unlit body is a silhouette
    // against the glowing sky.
    let off = green.iter().position(|g| !g).unwrap();
    let (_, darkest) = excess(-to_cam, off as f64 * 0.1);
    assert!(darkest < 0.9, "{darkest}");
}
