//! The fisheye camera's view of the static world, computed once per log:
//! every pixel is lifted through the TRUE Mei model to its ray (cached, in
//! the rig frame), the ray is cast into the scene, and the pixel keeps its
//! radiance (sky, clouds, sun, shaded and shadowed surfaces, tree crowns
//! composited by transmittance, aerial haze), its depth (first thing on the
//! ray) for occluding the drone, and the camera-side light that lands on it
//! regardless of what is in front: vignetting and the sun's lens glare with
//! two ghost reflections. The radiance is blurred by the lens PSF
//! ([`crate::psf`]).
//!
//! Pixel convention: OpenCV/Kalibr, pixel `(u, v)` is centred on integer
//! coordinates; row-major buffers, index `v · width + u`.

use nalgebra::{Isometry3, Vector2, Vector3};
use uavcast_geometry::MeiCamera;

use crate::raycast::Ray;
use crate::sky::Sky;
use crate::world::World;

/// The camera's cached rays.
#[derive(Clone, Debug)]
pub(crate) struct CameraRays {
    pub camera: MeiCamera,
    pub rig_from_camera: Isometry3<f64>,
    pub width: usize,
    pub height: usize,
    /// Unit ray of each pixel centre, rig frame.
    rays: Vec<[f32; 3]>,
    /// Angle of each pixel's ray from the optical axis, rad.
    off_axis_rad: Vec<f32>,
}

impl CameraRays {
    /// Lifts every pixel centre once (rows split over a few threads; the
    /// result does not depend on how many).
    pub fn new(camera: MeiCamera, rig_from_camera: Isometry3<f64>) -> Self {
        let (width, height) = (camera.width_px as usize, camera.height_px as usize);
        let mut rays = vec![[0.0f32; 3]; width * height];
        let mut off_axis_rad = vec![0.0f32; width * height];
        let threads = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .clamp(1, 4);
        let rows_per = height.div_ceil(threads);
        std::thread::scope(|scope| {
            for (chunk, (ray_rows, angle_rows)) in rays
                .chunks_mut(rows_per * width)
                .zip(off_axis_rad.chunks_mut(rows_per * width))
                .enumerate()
            {
                scope.spawn(move || {
                    for (i, (ray_out, angle_out)) in
                        ray_rows.iter_mut().zip(angle_rows.iter_mut()).enumerate()
                    {
                        let (u, v) = (i % width, chunk * rows_per + i / width);
                        let ray = camera
                            .lift(&Vector2::new(u as f64, v as f64))
                            .map_or(Vector3::z(), |r| r.into_inner());
                        let world = rig_from_camera.rotation * ray;
                        *ray_out = [world.x as f32, world.y as f32, world.z as f32];
                        *angle_out = ray.z.clamp(-1.0, 1.0).acos() as f32;
                    }
                });
            }
        });
        Self {
            camera,
            rig_from_camera,
            width,
            height,
            rays,
            off_axis_rad,
        }
    }

    pub fn origin(&self) -> Vector3<f64> {
        self.rig_from_camera.translation.vector
    }

    /// The cached ray of pixel `(u, v)`.
    pub fn ray(&self, u: usize, v: usize) -> Vector3<f64> {
        let r = self.rays[v * self.width + u];
        Vector3::new(f64::from(r[0]), f64::from(r[1]), f64::from(r[2]))
    }

    /// The ray through a sub-pixel position, bilinear between cached rays.
    pub fn ray_at(&self, u: f64, v: f64) -> Vector3<f64> {
        let u = u.clamp(0.0, (self.width - 1) as f64);
        let v = v.clamp(0.0, (self.height - 1) as f64);
        let (u0, v0) = (
            (u.floor() as usize).min(self.width - 2),
            (v.floor() as usize).min(self.height - 2),
        );
        let (fu, fv) = (u - u0 as f64, v - v0 as f64);
        let r = self.ray(u0, v0) * ((1.0 - fu) * (1.0 - fv))
            + self.ray(u0 + 1, v0) * (fu * (1.0 - fv))
            + self.ray(u0, v0 + 1) * ((1.0 - fu) * fv)
            + self.ray(u0 + 1, v0 + 1) * (fu * fv);
        r.normalize()
    }

    /// A rig-frame point in the camera frame.
    pub fn to_camera(&self, point_in_rig: &Vector3<f64>) -> Vector3<f64> {
        self.rig_from_camera
            .inverse_transform_vector(&(point_in_rig - self.origin()))
    }

    /// Pixel of a rig-frame point (may lie outside the image); `None` where
    /// the model cannot project it (for ξ > 1 that includes the fold beyond
    /// `z/‖p‖ = −1/ξ`, here 143° off axis).
    pub fn project(&self, point_in_rig: &Vector3<f64>) -> Option<Vector2<f64>> {
        let p = self.to_camera(point_in_rig);
        self.camera.project_unbounded(&p)
    }
}

/// The static background, per pixel.
#[derive(Clone, Debug)]
pub(crate) struct Background {
    /// Scene radiance (what is in front of the lens), linear RGB.
    pub radiance: Vec<[f32; 3]>,
    /// Distance to the first crown or surface on the ray, m (∞ for sky).
    pub depth_m: Vec<f32>,
    /// Relative illumination of the lens (vignetting), 0–1.
    pub vignetting: Vec<f32>,
    /// Lens glare and ghosts from the sun, added radiance.
    pub glare: Vec<[f32; 3]>,
}

/// Radiance along a ray that meets no drone: scene surfaces and crowns in
/// front of the sky, textures averaged over a pixel of `pixel_rad`.
pub(crate) fn scene_radiance(
    world: &World,
    sky: &Sky,
    ray: &Ray,
    pixel_rad: f64,
) -> ([f32; 3], f32) {
    let scene = &world.scene;
    let trace = scene.trace(ray, 20_000.0);
    let shadow = |p: &Vector3<f64>, n: &Vector3<f64>| -> f32 {
        if world.lighting.night || n.dot(&world.lighting.sun_dir) <= 0.0 {
            return 0.0;
        }
        let t = scene.trace(&Ray::new(p + n * 0.02, world.lighting.sun_dir), 2000.0);
        if t.opaque.is_some() {
            0.0
        } else {
            t.transmittance_to(scene, f64::INFINITY) as f32
        }
    };
    let mut behind = match trace.opaque {
        Some(hit) => {
            let footprint = hit.distance_m * pixel_rad / hit.normal.dot(&-ray.dir).abs().max(0.05);
            let m = scene.material(&hit, footprint);
            let lit = sky.shade(
                m.albedo,
                &hit.normal,
                shadow(&hit.point, &hit.normal),
                m.night_emission,
            );
            sky.haze(lit, hit.distance_m)
        }
        None => sky.radiance(&ray.dir, pixel_rad),
    };
    // Crowns, back to front: each is a uniform leaf medium.
    for span in trace.crowns().iter().rev() {
        let tree = &scene.trees[span.tree as usize];
        let opacity = 1.0 - (-(span.t_out - span.t_in) * tree.extinction_per_m).exp() as f32;
        let entry = scene.foliage_hit(ray, span.tree, span.t_in);
        let m = scene.material(&entry, span.t_in * pixel_rad);
        let n =
            crate::raycast::ellipsoid_normal(&entry.point, &tree.crown_center, &tree.crown_radii);
        let leaf = sky.haze(
            sky.shade(
                m.albedo,
                &n,
                0.35 + 0.65 * shadow(&entry.point, &n),
                [0.0; 3],
            ),
            span.t_in,
        );
        behind = [0, 1, 2].map(|c| behind[c] * (1.0 - opacity) + leaf[c] * opacity);
    }
    (behind, trace.first_distance() as f32)
}

impl Background {
    /// Renders the static background.
    pub fn render(world: &World, sky: &Sky, rays: &CameraRays) -> Self {
        let origin = rays.origin();
        let n = rays.width * rays.height;
        let mut radiance = Vec::with_capacity(n);
        let mut depth_m = Vec::with_capacity(n);
        for v in 0..rays.height {
            for u in 0..rays.width {
                let dir = rays.ray(u, v);
                let pixel_rad = dir
                    .dot(&rays.ray(if u + 1 < rays.width { u + 1 } else { u - 1 }, v))
                    .clamp(-1.0, 1.0)
                    .acos();
                let (l, d) = scene_radiance(world, sky, &Ray::new(origin, dir), pixel_rad);
                radiance.push(l);
                depth_m.push(d);
            }
        }
        // The optics blur what is in front of the lens (not its depth).
        crate::psf::blur(&mut radiance, rays.width, rays.height);
        let vignetting = rays
            .off_axis_rad
            .iter()
            .map(|&theta| 1.0 - 0.35 * (theta / 1.95).powi(2))
            .collect();
        let glare = Self::glare(world, sky, rays);
        Self {
            radiance,
            depth_m,
            vignetting,
            glare,
        }
    }

    /// Veiling glare around the sun (three exponential lobes in the angle
    /// from the sun) and two ghosts mirrored through the image centre, when
    /// the sun is in front of the lens and not hidden by the scene.
    fn glare(world: &World, sky: &Sky, rays: &CameraRays) -> Vec<[f32; 3]> {
        let n = rays.width * rays.height;
        let sun = world.lighting.sun_dir;
        let axis = rays.rig_from_camera.rotation * Vector3::z();
        let facing = ((sun.dot(&axis) + 0.25) / 0.35).clamp(0.0, 1.0) as f32;
        let blocked = world.scene.trace(&Ray::new(rays.origin(), sun), 5000.0);
        let through = if blocked.opaque.is_some() {
            0.0
        } else {
            blocked.transmittance_to(&world.scene, f64::INFINITY) as f32
        };
        let strength = facing * through * sky.sun_transmittance();
        if world.lighting.night || strength <= 1e-4 {
            return vec![[0.0; 3]; n];
        }
        let sun_px = rays.project(&(rays.origin() + sun * 1e4));
        let center = Vector2::new(rays.camera.pu, rays.camera.pv);
        let ghosts: Vec<(Vector2<f64>, f64, [f32; 3])> = sun_px
            .map(|s| {
                vec![
                    (center + (center - s) * 0.55, 22.0, [0.010, 0.030, 0.018]),
                    (center + (center - s) * 1.1, 48.0, [0.020, 0.008, 0.026]),
                ]
            })
            .unwrap_or_default();
        let mut out = Vec::with_capacity(n);
        for v in 0..rays.height {
            for u in 0..rays.width {
                let gamma = rays.ray(u, v).dot(&sun).clamp(-1.0, 1.0).acos();
                let veil = (1.5 * (-gamma / 0.012).exp()
                    + 0.35 * (-gamma / 0.09).exp()
                    + 0.06 * (-gamma / 0.6).exp()) as f32;
                let mut g = [veil, veil * 0.97, veil * 0.92];
                for (c, r, tint) in &ghosts {
                    let d = (Vector2::new(u as f64, v as f64) - c).norm();
                    let k = (1.0 - ((d - r * 0.8) / (r * 0.2)).clamp(0.0, 1.0)) as f32;
                    for ch in 0..3 {
                        g[ch] += k * tint[ch];
                    }
                }
                out.push(g.map(|x| x * strength));
            }
        }
        out
    }
}
