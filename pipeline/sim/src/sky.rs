//! Sky, sun, clouds and illumination, in linear RGB radiance in units of the
//! daytime exposure (1.0 saturates the sensor at the day exposure; the night
//! exposure gathers 176× more signal, see `image_pipeline`).
//!
//! * Day: a zenith-to-horizon gradient with forward (Mie) brightening
//!   around the sun, a sun disc of 0.27° radius, and a cloud layer 1.5 km up
//!   (fractal value noise, coverage seeded) with sunlit tops and grey bases
//!   that fade into haze towards the horizon.
//! * Night: radiances 1e-4–1e-5 of day: a near-black zenith, an orange
//!   light-pollution glow at the horizon, clouds lit from below by the city,
//!   a few stars where the sky is clear.
//!
//! The same module gives the irradiance used to shade scene surfaces and
//! the drone, so every object is lit by the sky it is rendered against.

use nalgebra::Vector3;

use crate::rng::{fbm, hash3, unit};
use crate::world::Lighting;

const CLOUD_BASE_M: f64 = 1500.0;
const SUN_RADIUS_RAD: f64 = 0.0047;

/// Sky and illumination model for one lighting condition.
#[derive(Clone, Debug)]
pub(crate) struct Sky {
    pub lighting: Lighting,
    key: u64,
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl Sky {
    pub fn new(lighting: Lighting, key: u64) -> Self {
        Self { lighting, key }
    }

    /// Colour of the sky at the horizon (also the haze colour).
    pub fn horizon(&self) -> [f32; 3] {
        if self.lighting.night {
            [1.2e-4, 0.8e-4, 0.5e-4]
        } else {
            [0.62, 0.68, 0.78]
        }
    }

    /// Cloud opacity (0–1) and colour along a direction from near the
    /// ground, averaged over a pixel of `pixel_rad`.
    fn cloud(&self, d: &Vector3<f64>, pixel_rad: f64) -> (f32, [f32; 3]) {
        if d.z < 0.015 {
            return (0.0, [0.0; 3]);
        }
        let t = CLOUD_BASE_M / d.z;
        let (x, y) = (d.x * t, d.y * t);
        // The pixel's footprint on the cloud layer, stretched by obliquity.
        let footprint_m = t * pixel_rad / d.z;
        let n = fbm(self.key, x / 1300.0, y / 1300.0, 5, footprint_m / 1300.0);
        let cover = self.lighting.cloud_cover;
        let density = smoothstep(1.0 - cover - 0.12, 1.0 - cover + 0.18, n);
        let opacity = (density * (-t / 45_000.0).exp()) as f32;
        let color = if self.lighting.night {
            mix(
                [2.2e-4, 1.6e-4, 1.1e-4],
                [1.2e-4, 0.9e-4, 0.7e-4],
                density as f32,
            )
        } else {
            let toward_sun = d.dot(&self.lighting.sun_dir).max(0.0).powi(8) as f32;
            let lit = [
                0.92 + 0.3 * toward_sun,
                0.92 + 0.28 * toward_sun,
                0.95 + 0.22 * toward_sun,
            ];
            mix(lit, [0.50, 0.52, 0.57], (density * density) as f32 * 0.75)
        };
        (opacity, color)
    }

    /// Fraction of the sun's light reaching the ground through the clouds.
    pub fn sun_transmittance(&self) -> f32 {
        if self.lighting.night {
            0.0
        } else {
            1.0 - 0.85 * self.cloud(&self.lighting.sun_dir, 0.0).0
        }
    }

    /// Radiance of the sky along world direction `d` (unit), seen from the
    /// rig by a pixel of `pixel_rad` (0: a point sample). Directions below
    /// the horizon return the horizon colour.
    pub fn radiance(&self, d: &Vector3<f64>, pixel_rad: f64) -> [f32; 3] {
        let el = d.z.clamp(-1.0, 1.0).asin().max(0.0);
        let (clear, cloud_opacity, cloud_color);
        if self.lighting.night {
            let glow = (-el / 0.18).exp() as f32;
            clear = mix([2.2e-5, 2.6e-5, 4.0e-5], self.horizon(), glow);
            (cloud_opacity, cloud_color) = self.cloud(d, pixel_rad);
            let star = hash3(
                self.key ^ 0x57A2,
                (d.x * 2000.0).floor() as i64,
                (d.y * 2000.0 + d.z * 7000.0).floor() as i64,
            );
            let star_flux = if el > 0.15 && unit(star) < 3e-4 {
                4e-4 * unit(star.rotate_left(17)) as f32
            } else {
                0.0
            };
            let sky = mix(clear, cloud_color, cloud_opacity);
            return [
                sky[0] + star_flux * (1.0 - cloud_opacity),
                sky[1] + star_flux * (1.0 - cloud_opacity),
                sky[2] + star_flux * (1.0 - cloud_opacity),
            ];
        }
        let gradient = (-el / 0.28).exp() as f32;
        let base = mix([0.17, 0.33, 0.72], self.horizon(), gradient);
        let gamma = d.dot(&self.lighting.sun_dir).clamp(-1.0, 1.0).acos();
        let mie = (0.8 * (-gamma / 0.10).exp() + 0.22 * (-gamma / 0.6).exp()) as f32;
        clear = [base[0] + mie, base[1] + 0.95 * mie, base[2] + 0.85 * mie];
        (cloud_opacity, cloud_color) = self.cloud(d, pixel_rad);
        let mut sky = mix(clear, cloud_color, cloud_opacity);
        if gamma < SUN_RADIUS_RAD {
            let disc = 60.0 * (1.0 - cloud_opacity).powi(3);
            sky = [sky[0] + disc, sky[1] + disc * 0.97, sky[2] + disc * 0.9];
        }
        sky
    }

    /// Direct sun irradiance on a surface facing the sun (before shadows),
    /// scaled so a white sunlit surface at normal incidence is ~1.0.
    pub fn sun_irradiance(&self) -> [f32; 3] {
        if self.lighting.night {
            return [0.0; 3];
        }
        let k = 1.05 * self.sun_transmittance();
        [k, k * 0.96, k * 0.88]
    }

    /// Diffuse irradiance from sky and ground on a surface with normal `n`.
    pub fn ambient(&self, n: &Vector3<f64>) -> [f32; 3] {
        let up = (0.5 + 0.5 * n.z) as f32;
        if self.lighting.night {
            // City glow from below and from the horizon.
            let k = 6.0e-5 + 4.0e-5 * (1.0 - up);
            return [k * 1.3, k, k * 0.7];
        }
        let sky = [0.30, 0.36, 0.46];
        let ground = [0.07, 0.075, 0.06];
        mix(ground, sky, up)
    }

    /// Radiance of a Lambertian surface.
    pub fn shade(
        &self,
        albedo: [f32; 3],
        n: &Vector3<f64>,
        sun_visibility: f32,
        emission: [f32; 3],
    ) -> [f32; 3] {
        let cos = n.dot(&self.lighting.sun_dir).max(0.0) as f32 * sun_visibility;
        let (sun, amb) = (self.sun_irradiance(), self.ambient(n));
        let night = if self.lighting.night { 1.0 } else { 0.0 };
        [0, 1, 2].map(|c| albedo[c] * (sun[c] * cos + amb[c]) + emission[c] * night)
    }

    /// Aerial perspective: blend towards the horizon colour with distance.
    pub fn haze(&self, radiance: [f32; 3], distance_m: f64) -> [f32; 3] {
        let visibility = if self.lighting.night { 2500.0 } else { 6000.0 };
        let t = (1.0 - (-distance_m / visibility).exp()) as f32;
        mix(radiance, self.horizon(), t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lighting(night: bool, cloud_cover: f64) -> Lighting {
        Lighting {
            night,
            sun_dir: Vector3::new(0.5, 0.0, 0.866),
            cloud_cover,
        }
    }

    #[test]
    fn day_sky_is_brighter_at_the_horizon_and_around_the_sun() {
        let sky = Sky::new(lighting(false, 0.0), 4);
        let away = sky.radiance(&Vector3::new(-0.5, 0.0, 0.866), 0.0);
        let low = sky.radiance(&Vector3::new(-0.99, 0.0, 0.14).normalize(), 0.0);
        assert!(
            low[0] > 2.0 * away[0] && away[2] > away[0],
            "{low:?} vs {away:?}"
        );
        let near_sun = sky.radiance(&Vector3::new(0.55, 0.0, 0.835).normalize(), 0.0);
        assert!(near_sun[0] > away[0] + 0.3, "{near_sun:?}");
        let sun = sky.radiance(&sky.lighting.sun_dir, 0.0);
        assert!(sun[0] > 1.0, "the sun disc saturates: {sun:?}");
    }

    #[test]
    fn night_sky_is_three_to_five_orders_darker_than_day() {
        let (day, night) = (
            Sky::new(lighting(false, 0.3), 4),
            Sky::new(lighting(true, 0.3), 4),
        );
        let d = Vector3::new(0.6, 0.3, 0.5).normalize();
        let (a, b) = (day.radiance(&d, 0.0), night.radiance(&d, 0.0));
        assert!(b[1] < a[1] * 1e-3 && b[1] > a[1] * 1e-5, "{a:?} vs {b:?}");
        assert_eq!(night.sun_irradiance(), [0.0; 3]);
        // a sunlit white wall is near saturation by day
        let wall = day.shade([0.8; 3], &Vector3::new(0.5, 0.0, 0.866), 1.0, [0.0; 3]);
        assert!(wall[0] > 0.6 && wall[0] < 1.6, "{wall:?}");
    }
}
