//! The drone in one camera frame, by distribution ray tracing: each pixel
//! of the drone's screen-space box takes S samples, sample `i` at sub-frame
//! time `i` of the exposure (the drone posed there) and at a stratified
//! sub-pixel position. Tiny drones are therefore anti-aliased (a 1 px drone
//! darkens a pixel by its coverage), and moving ones blurred over the
//! exposure. Body and gear are opaque; spinning rotors cover `blade_fill` of
//! their disc; everything is shaded by the same sun and sky as the scene and
//! hidden by the scene where the scene is nearer (crowns by their
//! transmittance), and the result is blurred by the lens PSF like the
//! background. The navigation LEDs are point sources spread by the same PSF
//! (Gaussian, σ = 0.75 px), blurred over the exposure too, blinking, with a
//! cosine-lobe emission pattern, and hidden by the scene or by the airframe
//! itself.

use nalgebra::Vector2;

use crate::camera_render::{Background, CameraRays};
use crate::drone::PartKind;
use crate::psf::{self, PSF_SIGMA_PX};
use crate::raycast::Ray;
use crate::rng::{hash3, unit};
use crate::sky::Sky;
use crate::trajectory::DroneState;
use crate::world::World;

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
pub(crate) fn render_drone(
    world: &World,
    sky: &Sky,
    rays: &CameraRays,
    bg: &Background,
    t_mid_s: f64,
    exposure_s: f64,
    frame_key: u64,
) -> DroneRender {
    let origin = rays.origin();
    let (t0, t1) = (t_mid_s - exposure_s / 2.0, t_mid_s + exposure_s / 2.0);
    let blur = match (
        rays.project(&world.drone_state(t0).position_m),
        rays.project(&world.drone_state(t1).position_m),
    ) {
        (Some(a), Some(b)) => (a - b).norm(),
        _ => 0.0,
    };
    let s = samples_for_blur(blur);
    let states: Vec<DroneState> = (0..s)
        .map(|i| world.drone_state(t0 + exposure_s * (i as f64 + 0.5) / s as f64))
        .collect();
    // Screen box of the airframe over the exposure, with room for the PSF.
    let (mut lo, mut hi) = (
        Vector2::repeat(f64::INFINITY),
        Vector2::repeat(f64::NEG_INFINITY),
    );
    for st in states.iter().step_by((s / 8).max(1)).chain(states.last()) {
        if (st.position_m - origin).norm() < 0.5 {
            return DroneRender::default();
        }
        for p in &world.drone.outline_points {
            let Some(px) = rays.project(&(st.position_m + st.world_from_body * p)) else {
                return DroneRender::default();
            };
            lo = lo.inf(&px);
            hi = hi.sup(&px);
        }
    }
    let margin = 4.0;
    let (w, h) = (rays.width as f64, rays.height as f64);
    let (u0, v0) = (
        (lo.x - margin).floor().max(0.0),
        (lo.y - margin).floor().max(0.0),
    );
    let (u1, v1) = (
        (hi.x + margin).ceil().min(w - 1.0),
        (hi.y + margin).ceil().min(h - 1.0),
    );
    if u0 > u1 || v0 > v1 || hi.x - lo.x > MAX_PATCH_PX as f64 || hi.y - lo.y > MAX_PATCH_PX as f64
    {
        return DroneRender::default();
    }
    let (u0, v0, u1, v1) = (u0 as usize, v0 as usize, u1 as usize, v1 as usize);
    let (pw, ph) = (u1 - u0 + 1, v1 - v0 + 1);
    let mut patch = Patch {
        u0,
        v0,
        width: pw,
        height: ph,
        radiance: Vec::with_capacity(pw * ph),
    };
    let mid_state = world.drone_state(t_mid_s);
    let sun_vis = if world.lighting.night {
        0.0
    } else {
        let t = world.scene.trace(
            &Ray::new(mid_state.position_m, world.lighting.sun_dir),
            3000.0,
        );
        if t.opaque.is_some() {
            0.0
        } else {
            t.transmittance_to(&world.scene, f64::INFINITY) as f32
        }
    };
    let model = &world.drone;
    let (mut coverage, mut visible_coverage) = (0.0f64, 0.0f64);
    for v in v0..=v1 {
        for u in u0..=u1 {
            let bg_l = bg.radiance[v * rays.width + u];
            // Nearest scene depth around the pixel: if the drone is nearer,
            // nothing in the scene can hide it.
            let near_depth = (v.saturating_sub(1)..=(v + 1).min(rays.height - 1))
                .flat_map(|y| {
                    (u.saturating_sub(1)..=(u + 1).min(rays.width - 1)).map(move |x| (x, y))
                })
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
                let first = trace
                    .rotors
                    .first()
                    .filter(|_| trace.rotor_count > 0)
                    .map(|r| r.0)
                    .or(trace.opaque.map(|o| o.0));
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
                    let albedo = if kind == PartKind::Gimbal {
                        [0.02; 3]
                    } else {
                        model.body_albedo
                    };
                    layers[n_layers] = (
                        sky.haze(sky.shade(albedo, &n, sun_vis, [0.0; 3]), t),
                        through,
                    );
                    n_layers += 1;
                    through = 0.0;
                }
                let alpha = 1.0 - through;
                let (vis, hidden) = if f64::from(near_depth) > first_t + 0.5 {
                    (1.0, bg_l)
                } else {
                    let sc = world.scene.trace(&ray, first_t);
                    if sc.opaque.is_some() {
                        (0.0, bg_l)
                    } else {
                        (
                            sc.transmittance_to(&world.scene, first_t),
                            if sc.crowns().is_empty() {
                                bg_l
                            } else {
                                sky.radiance(&dir, 0.003)
                            },
                        )
                    }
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
            patch
                .radiance
                .push([0, 1, 2].map(|c| (f64::from(bg_l[c]) + delta[c] * inv).max(0.0) as f32));
        }
    }
    // The lens blurs the drone's image as it blurs the background.
    let mut delta: Vec<[f32; 3]> = patch
        .radiance
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let b = bg.radiance[(v0 + i / pw) * rays.width + u0 + i % pw];
            [l[0] - b[0], l[1] - b[1], l[2] - b[2]]
        })
        .collect();
    psf::blur(&mut delta, pw, ph);
    for (i, (l, d)) in patch.radiance.iter_mut().zip(&delta).enumerate() {
        let b = bg.radiance[(v0 + i / pw) * rays.width + u0 + i % pw];
        *l = [0, 1, 2].map(|c| (b[c] + d[c]).max(0.0));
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
fn splat_leds(
    world: &World,
    rays: &CameraRays,
    states: &[DroneState],
    t0: f64,
    exposure_s: f64,
    patch: &mut Patch,
) {
    let origin = rays.origin();
    let step = (states.len() / 8).max(1);
    let poses: Vec<(usize, &DroneState)> = states.iter().enumerate().step_by(step).collect();
    let weight = 1.0 / poses.len() as f64;
    for (i, st) in poses {
        let t = t0 + exposure_s * (i as f64 + 0.5) / states.len() as f64;
        for led in &world.drone.leds {
            if let Some((period, on)) = led.blink
                && (t / period).rem_euclid(1.0) >= on
            {
                continue;
            }
            let p = st.position_m + st.world_from_body * led.position_in_body;
            let to_cam = origin - p;
            let r = to_cam.norm();
            let lobe =
                (0.25 + 0.75 * (st.world_from_body * led.axis_in_body).dot(&(to_cam / r))).max(0.0);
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
            splat(
                patch,
                px,
                led.intensity_rgb.map(|c| (f64::from(c) * flux) as f32),
            );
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
pub(crate) fn drone_outline_px(
    world: &World,
    rays: &CameraRays,
    st: &DroneState,
) -> Option<(Vector2<f64>, [f64; 4])> {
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
mod tests;
