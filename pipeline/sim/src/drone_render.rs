//! The drone in one camera frame, by distribution ray tracing: each pixel
//! of the drone's screen-space box takes S samples, sample `i` at sub-frame
//! time `i` of the exposure (the drone posed there) and at a stratified
//! sub-pixel position. Tiny drones are therefore anti-aliased (a 1 px drone
//! darkens a pixel by its coverage), and moving ones blurred over the
//! exposure. Body and gear are opaque; spinning rotors cover `blade_fill` of
//! their disc; everything is shaded by the same sun and sky as the scene and
//! hidden by the scene where the scene is nearer (crowns by their
//! transmittance). The navigation LEDs are point sources spread by the
//! lens's point-spread function (Gaussian, σ = 0.75 px), blurred over the
//! exposure too, blinking, with a cosine-lobe emission pattern, and hidden by
//! the scene or by the airframe itself.

use nalgebra::Vector2;

use crate::camera_render::{Background, CameraRays};
use crate::drone::PartKind;
use crate::raycast::Ray;
use crate::rng::{hash3, unit};
use crate::sky::Sky;
use crate::trajectory::DroneState;
use crate::world::World;

const PSF_SIGMA_PX: f64 = 0.75;
const MAX_PATCH_PX: usize = 320;

/// A rectangle of re-rendered pixels.
#[derive(Clone, Debug)]
pub(crate) struct Patch {
    pub u0: usize,
    pub v0: usize,
    pub width: usize,
    pub height: usize,
    pub radiance: Vec<[f32; 3]>,
}

/// The drone's contribution to one frame.
#[derive(Clone, Debug, Default)]
pub(crate) struct DroneRender {
    pub patch: Option<Patch>,
    /// Silhouette area over the exposure, px (sum of coverage).
    pub coverage_px: f64,
    /// Fraction of that silhouette not hidden by the scene.
    pub unoccluded_fraction: Option<f64>,
}

/// Samples per pixel for a given blur length.
fn samples_for_blur(blur_px: f64) -> usize {
    (16.0 + 4.0 * blur_px).clamp(16.0, 64.0) as usize
}

/// Renders the drone over the exposure `[t_mid − e/2, t_mid + e/2]`.
pub(crate) fn render_drone(world: &World, sky: &Sky, rays: &CameraRays, bg: &Background, t_mid_s: f64, exposure_s: f64, frame_key: u64) -> DroneRender {
    let origin = rays.origin();
    let (t0, t1) = (t_mid_s - exposure_s / 2.0, t_mid_s + exposure_s / 2.0);
    let blur = match (rays.project(&world.drone_state(t0).position_m), rays.project(&world.drone_state(t1).position_m)) {
        (Some(a), Some(b)) => (a - b).norm(),
        _ => 0.0,
    };
    let s = samples_for_blur(blur);
    let states: Vec<DroneState> = (0..s).map(|i| world.drone_state(t0 + exposure_s * (i as f64 + 0.5) / s as f64)).collect();
    // Screen box of the airframe over the exposure, with room for the PSF.
    let (mut lo, mut hi) = (Vector2::repeat(f64::INFINITY), Vector2::repeat(f64::NEG_INFINITY));
    for st in states.iter().step_by((s / 8).max(1)).chain(states.last()) {
        if (st.position_m - origin).norm() < 0.5 {
            return DroneRender::default();
        }
        for p in &world.drone.outline_points {
            let Some(px) = rays.project(&(st.position_m + st.world_from_body * p)) else { return DroneRender::default() };
            lo = lo.inf(&px);
            hi = hi.sup(&px);
        }
    }
    let margin = 4.0;
    let (w, h) = (rays.width as f64, rays.height as f64);
    let (u0, v0) = ((lo.x - margin).floor().max(0.0), (lo.y - margin).floor().max(0.0));
    let (u1, v1) = ((hi.x + margin).ceil().min(w - 1.0), (hi.y + margin).ceil().min(h - 1.0));
    if u0 > u1 || v0 > v1 || hi.x - lo.x > MAX_PATCH_PX as f64 || hi.y - lo.y > MAX_PATCH_PX as f64 {
        return DroneRender::default();
    }
    let (u0, v0, u1, v1) = (u0 as usize, v0 as usize, u1 as usize, v1 as usize);
    let (pw, ph) = (u1 - u0 + 1, v1 - v0 + 1);
    let mut patch = Patch { u0, v0, width: pw, height: ph, radiance: Vec::with_capacity(pw * ph) };
    let mid_state = world.drone_state(t_mid_s);
    let sun_vis = if world.lighting.night {
        0.0
    } else {
        let t = world.scene.trace(&Ray::new(mid_state.position_m, world.lighting.sun_dir), 3000.0);
        if t.opaque.is_some() { 0.0 } else { t.transmittance_to(&world.scene, f64::INFINITY) as f32 }
    };
    let model = &world.drone;
    let (mut coverage, mut visible_coverage) = (0.0f64, 0.0f64);
    for v in v0..=v1 {
        for u in u0..=u1 {
            let bg_l = bg.radiance[v * rays.width + u];
            // Nearest scene depth around the pixel: if the drone is nearer,
            // nothing in the scene can hide it.
            let near_depth = (v.saturating_sub(1)..=(v + 1).min(rays.height - 1))
                .flat_map(|y| (u.saturating_sub(1)..=(u + 1).min(rays.width - 1)).map(move |x| (x, y)))
                .map(|(x, y)| bg.depth_m[y * rays.width + x])
                .fold(f32::INFINITY, f32::min);
            let rot = hash3(frame_key, u as i64, v as i64);
            let (ru, rv) = (unit(rot), unit(rot.rotate_left(32)));
            let mut delta = [0.0f64; 3];
            for (i, st) in states.iter().enumerate() {
                let du = (ru + 0.754_877_666_2 * i as f64).fract() - 0.5;
                let dv = (rv + 0.569_840_291_0 * i as f64).fract() - 0.5;
                let dir = rays.ray_at(u as f64 + du, v as f64 + dv);
                let ray = Ray::new(origin, dir);
                let trace = world.drone_trace(&ray, st);
                let first = trace.rotors.first().filter(|_| trace.rotor_count > 0).map(|r| r.0).or(trace.opaque.map(|o| o.0));
                let Some(first_t) = first else { continue };
                // Layers front to back: rotors (partial), then the opaque part.
                let mut layers: [([f32; 3], f64); 5] = [([0.0; 3], 0.0); 5];
                let mut n_layers = 0;
                let mut through = 1.0;
                for &(t, n) in &trace.rotors[..trace.rotor_count] {
                    let c = sky.haze(sky.shade(model.rotor_albedo, &n, sun_vis, [0.0; 3]), t);
                    layers[n_layers] = (c, through * model.blade_fill);
                    n_layers += 1;
                    through *= 1.0 - model.blade_fill;
                }
                if let Some((t, n, kind)) = trace.opaque {
                    let albedo = if kind == PartKind::Gimbal { [0.02; 3] } else { model.body_albedo };
                    layers[n_layers] = (sky.haze(sky.shade(albedo, &n, sun_vis, [0.0; 3]), t), through);
                    n_layers += 1;
                    through = 0.0;
                }
                let alpha = 1.0 - through;
                let (vis, hidden) = if f64::from(near_depth) > first_t + 0.5 {
                    (1.0, bg_l)
                } else {
                    let sc = world.scene.trace(&ray, first_t);
                    if sc.opaque.is_some() { (0.0, bg_l) } else { (sc.transmittance_to(&world.scene, first_t), if sc.crowns().is_empty() { bg_l } else { sky.radiance(&dir, 0.003) }) }
                };
                coverage += alpha;
                visible_coverage += alpha * vis;
                for (c, a) in &layers[..n_layers] {
                    for ch in 0..3 {
                        delta[ch] += a * vis * f64::from(c[ch] - hidden[ch]);
                    }
                }
            }
            let inv = 1.0 / s as f64;
            patch.radiance.push([0, 1, 2].map(|c| (f64::from(bg_l[c]) + delta[c] * inv).max(0.0) as f32));
        }
    }
    splat_leds(world, rays, &states, t0, exposure_s, &mut patch);
    let coverage_px = coverage / s as f64;
    DroneRender {
        patch: Some(patch),
        coverage_px,
        unoccluded_fraction: (coverage > 0.0).then(|| visible_coverage / coverage),
    }
}

/// Adds the LEDs' light, spread by the PSF and averaged over up to eight
/// sub-frame poses.
fn splat_leds(world: &World, rays: &CameraRays, states: &[DroneState], t0: f64, exposure_s: f64, patch: &mut Patch) {
    let origin = rays.origin();
    let step = (states.len() / 8).max(1);
    let poses: Vec<(usize, &DroneState)> = states.iter().enumerate().step_by(step).collect();
    let weight = 1.0 / poses.len() as f64;
    for (i, st) in poses {
        let t = t0 + exposure_s * (i as f64 + 0.5) / states.len() as f64;
        for led in &world.drone.leds {
            if let Some((period, on)) = led.blink {
                if (t / period).rem_euclid(1.0) >= on {
                    continue;
                }
            }
            let p = st.position_m + st.world_from_body * led.position_in_body;
            let to_cam = origin - p;
            let r = to_cam.norm();
            let lobe = (0.25 + 0.75 * (st.world_from_body * led.axis_in_body).dot(&(to_cam / r))).max(0.0);
            if lobe <= 0.0 {
                continue;
            }
            let ray = Ray::new(origin, -to_cam / r);
            // Hidden by the airframe in front of it?
            let own = world.drone_trace(&ray, st);
            if own.opaque.is_some_and(|(d, _, _)| d < r - 0.015) {
                continue;
            }
            let sc = world.scene.trace(&ray, r);
            if sc.opaque.is_some() {
                continue;
            }
            let vis = sc.transmittance_to(&world.scene, r);
            let Some(px) = rays.project(&p) else { continue };
            let flux = lobe * vis * weight / (r * r);
            splat(patch, px, led.intensity_rgb.map(|c| (f64::from(c) * flux) as f32));
        }
    }
}

/// Adds a point source of total `flux` at sub-pixel `px`.
fn splat(patch: &mut Patch, px: Vector2<f64>, flux: [f32; 3]) {
    let norm = 1.0 / (2.0 * std::f64::consts::PI * PSF_SIGMA_PX * PSF_SIGMA_PX);
    let (cu, cv) = (px.x.round() as i64, px.y.round() as i64);
    for dv in -3..=3 {
        for du in -3..=3 {
            let (u, v) = (cu + du, cv + dv);
            let (lu, lv) = (u - patch.u0 as i64, v - patch.v0 as i64);
            if lu < 0 || lv < 0 || lu >= patch.width as i64 || lv >= patch.height as i64 {
                continue;
            }
            let d2 = (u as f64 - px.x).powi(2) + (v as f64 - px.y).powi(2);
            let g = (norm * (-d2 / (2.0 * PSF_SIGMA_PX * PSF_SIGMA_PX)).exp()) as f32;
            let cell = &mut patch.radiance[lv as usize * patch.width + lu as usize];
            for c in 0..3 {
                cell[c] += g * flux[c];
            }
        }
    }
}

/// Pixel of the drone's body centre and its screen box at one instant.
pub(crate) fn drone_outline_px(world: &World, rays: &CameraRays, st: &DroneState) -> Option<(Vector2<f64>, [f64; 4])> {
    let center = rays.project(&st.position_m)?;
    let (mut lo, mut hi) = (center, center);
    for p in &world.drone.outline_points {
        let px = rays.project(&(st.position_m + st.world_from_body * p))?;
        lo = lo.inf(&px);
        hi = hi.sup(&px);
    }
    Some((center, [lo.x, lo.y, hi.x, hi.y]))
}

#[cfg(test)]
mod tests {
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
        Lighting { night: true, ..day() }
    }

    fn setup() -> &'static Setup {
        static SETUP: OnceLock<Setup> = OnceLock::new();
        SETUP.get_or_init(|| {
            let mounts = Mounts::new(&mut stream_rng(1, Stream::Extrinsics)).unwrap();
            let rays = CameraRays::new(true_camera().unwrap(), mounts.rig_from_camera);
            let still = Flight::straight(Vector3::new(0.0, 0.0, 500.0), Vector3::zeros());
            let bg = |l: Lighting| Background::render(&world(scene(), still.clone(), DroneType::Mavic2, l), &Sky::new(l, 3), &rays);
            Setup { day: bg(day()), night: bg(night()), rays }
        })
    }

    /// A point `range_m` from the camera at azimuth / elevation (degrees).
    fn from_camera(rays: &CameraRays, az: f64, el: f64, range_m: f64) -> Vector3<f64> {
        let (az, el) = (az.to_radians(), el.to_radians());
        rays.origin() + Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * range_m
    }

    /// Darkening-weighted centroid of a patch, and the darkening sum.
    fn centroid(bg: &Background, rays: &CameraRays, patch: &Patch) -> (Vector2<f64>, f64, Vec<(Vector2<f64>, f64)>) {
        let mut weights = Vec::new();
        for v in 0..patch.height {
            for u in 0..patch.width {
                let b = bg.radiance[(patch.v0 + v) * rays.width + patch.u0 + u];
                let p = patch.radiance[v * patch.width + u];
                let dark = f64::from((b[0] + b[1] + b[2]) - (p[0] + p[1] + p[2])).max(0.0);
                weights.push((Vector2::new((patch.u0 + u) as f64, (patch.v0 + v) as f64), dark));
            }
        }
        let total: f64 = weights.iter().map(|w| w.1).sum();
        let c = weights.iter().fold(Vector2::zeros(), |acc, (p, w)| acc + p * *w) / total;
        (c, total, weights)
    }

    fn render(w: &World, bg: &Background, t: f64, exposure_s: f64) -> DroneRender {
        let s = setup();
        render_drone(w, &Sky::new(w.lighting, 3), &s.rays, bg, t, exposure_s, 11)
    }

    #[test]
    fn rendered_drone_sits_on_its_true_projection() {
        let s = setup();
        for (drone, az, el, range, tol_px) in [(DroneType::Mavic2, 15.0, 40.0, 12.0, 0.5), (DroneType::M300, -20.0, 55.0, 30.0, 0.5), (DroneType::Mavic2, 5.0, 20.0, 60.0, 0.3)] {
            let p = from_camera(&s.rays, az, el, range);
            let w = world(scene(), Flight::straight(p, Vector3::zeros()), drone, day());
            let r = render(&w, &s.day, 1.0, 0.003);
            let (c, total, _) = centroid(&s.day, &s.rays, r.patch.as_ref().unwrap());
            let truth = s.rays.project(&p).unwrap();
            assert!((c - truth).norm() < tol_px, "{drone} at {range} m: rendered {c} vs true {truth}");
            assert!(total > 0.0 && r.unoccluded_fraction == Some(1.0));
            // The silhouette area is about the projected size squared times
            // the airframe's fill.
            let rec = crate::simulate::frame_record(&w, &s.rays, 1.0, &r);
            let size = rec.size_px.unwrap();
            assert!(r.coverage_px > 0.05 * size * size && r.coverage_px < 0.6 * size * size, "{drone}: coverage {} for size {size}", r.coverage_px);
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
            let w = world(scene(), Flight::straight(p, v * speed), DroneType::Mavic2, day());
            let r = render(&w, &s.day, 0.0, exposure_s);
            let (c, _, weights) = centroid(&s.day, &s.rays, r.patch.as_ref().unwrap());
            let total: f64 = weights.iter().map(|w| w.1).sum();
            let cov = weights.iter().fold(nalgebra::Matrix2::zeros(), |m, (q, wt)| m + (q - c) * (q - c).transpose() * (*wt / total));
            (c, cov)
        };
        let (_, still) = moments(1e-6, exposure);
        let (c, blurred) = moments(1.0, exposure);
        let (a, b) = (s.rays.project(&(p - v * exposure / 2.0)).unwrap(), s.rays.project(&(p + v * exposure / 2.0)).unwrap());
        let mid = (a + b) / 2.0;
        assert!((c - mid).norm() < 0.6, "centroid {:?} vs {:?}", c.as_slice(), mid.as_slice());
        let along = (b - a).normalize();
        let across = Vector2::new(-along.y, along.x);
        let l = (b - a).norm();
        assert!(l > 8.0, "blur {l} px");
        let grow_along = along.dot(&(blurred * along)) - along.dot(&(still * along));
        let grow_across = across.dot(&(blurred * across)) - across.dot(&(still * across));
        assert!((grow_along / (l * l / 12.0) - 1.0).abs() < 0.15, "along: +{grow_along} vs {}", l * l / 12.0);
        assert!(grow_across.abs() < 0.15 * across.dot(&(still * across)) + 0.1, "across: {grow_across}");
    }

    #[test]
    fn the_scene_hides_the_drone_and_the_truth_says_so() {
        let s = setup();
        let b = Vector3::new(30.0, -25.0, 8.0);
        let toward_building = (b - s.rays.origin()).normalize();
        // Behind the building: not drawn at all.
        let behind = s.rays.origin() + toward_building * 60.0;
        let w = world(scene(), Flight::straight(behind, Vector3::zeros()), DroneType::Mavic2, day());
        let r = render(&w, &s.day, 0.5, 0.003);
        assert!(r.unoccluded_fraction.unwrap() < 1e-9);
        let p = r.patch.as_ref().unwrap();
        let diff = (0..p.width * p.height).map(|i| (p.radiance[i][1] - s.day.radiance[(p.v0 + i / p.width) * s.rays.width + p.u0 + i % p.width][1]).abs()).fold(0.0, f32::max);
        assert!(diff < 1e-6, "{diff}");
        let rec = crate::simulate::frame_record(&w, &s.rays, 0.5, &r);
        assert!(rec.in_image && !rec.visible);
        // In front of it: fully seen.
        let front = s.rays.origin() + toward_building * 20.0;
        let w = world(scene(), Flight::straight(front, Vector3::zeros()), DroneType::Mavic2, day());
        assert_eq!(render(&w, &s.day, 0.5, 0.003).unoccluded_fraction, Some(1.0));
        // Behind the crown's edge: partly seen through the leaves, about as
        // much as the crown's transmittance towards the drone's centre.
        let sc = scene();
        let behind = |off: f64| {
            let edge = Vector3::new(25.0, 11.7 - off, 4.5);
            let p = s.rays.origin() + (edge - s.rays.origin()).normalize() * 40.0;
            let t = sc.trace(&crate::raycast::Ray::new(s.rays.origin(), (p - s.rays.origin()).normalize()), 40.0).transmittance_to(&sc, 40.0);
            (p, t)
        };
        // Bisect for the offset from the crown's axis where half the light
        // gets through.
        let (mut lo, mut hi) = (0.0, 4.0);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if behind(mid).1 < 0.5 { lo = mid } else { hi = mid }
        }
        let (behind_leaves, t_center) = behind(lo);
        let w = world(scene(), Flight::straight(behind_leaves, Vector3::zeros()), DroneType::Mavic2, day());
        let f = render(&w, &s.day, 0.5, 0.003).unoccluded_fraction.unwrap();
        assert!((f - t_center).abs() < 0.2 && f > 0.05 && f < 0.95, "{f} vs {t_center}");
        // Behind the camera: not in the image, nothing rendered.
        let w = world(scene(), Flight::straight(Vector3::new(-20.0, 0.0, 3.0), Vector3::zeros()), DroneType::Mavic2, day());
        let r = render(&w, &s.day, 0.5, 0.003);
        let rec = crate::simulate::frame_record(&w, &s.rays, 0.5, &r);
        assert!(r.patch.is_none() && !rec.in_image && !rec.visible && rec.unoccluded_fraction.is_none());
    }

    #[test]
    fn at_night_the_body_is_dark_and_the_leds_shine_and_blink() {
        let s = setup();
        let p = from_camera(&s.rays, 10.0, 30.0, 40.0);
        let to_cam = (s.rays.origin() - p).normalize();
        let sky_px = s.rays.project(&p).map(|q| q.y.round() as usize * s.rays.width + q.x.round() as usize).unwrap();
        let sky = s.night.radiance[sky_px];
        // Largest excess over the background per channel, per frame.
        let excess = |heading: Vector3<f64>, t: f64| {
            let w = world(scene(), Flight::straight(p, heading * 0.001), DroneType::Mavic2, night());
            let patch = render(&w, &s.night, t, 0.033).patch.unwrap();
            let mut max_excess = [0.0f32; 3];
            let mut min_ratio = f32::INFINITY;
            for (i, l) in patch.radiance.iter().enumerate() {
                let b = s.night.radiance[(patch.v0 + i / patch.width) * s.rays.width + patch.u0 + i % patch.width];
                for c in 0..3 {
                    max_excess[c] = max_excess[c].max(l[c] - b[c]);
                }
                min_ratio = min_ratio.min(l[2] / b[2]);
            }
            (max_excess, min_ratio)
        };
        // Nose towards the camera: the steady red arm LEDs face it.
        let (front, darkest) = excess(to_cam, 0.3);
        assert!(front[0] > 20.0 * sky[0] && front[0] > 5.0 * front[1], "red {front:?} vs sky {sky:?}");
        // The unlit body is a silhouette darker than the glowing sky.
        assert!(darkest < 0.9, "{darkest}");
        // Tail towards the camera: the green status LED blinks at 1 Hz.
        let green: Vec<bool> = (0..20).map(|k| excess(-to_cam, f64::from(k) * 0.1).0[1] > 5.0 * sky[1]).collect();
        let on = green.iter().filter(|g| **g).count();
        assert!(on > 5 && on < 15, "{green:?}");
    }
}
