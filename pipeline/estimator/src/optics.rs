//! Serving a model on a camera of another angular resolution than the one
//! it was trained on.
//!
//! The detector reads full-resolution `crop_px` windows, and what it learns
//! is in pixels: the box it draws about a 2-px drone, its floor and its
//! compression, are properties of the pixel grid. f3's size law turns the
//! box into an angle with the camera's radians per pixel and the angle into
//! a range. Served on a camera whose pixels are coarser (say 1.4×), the
//! same drone at the same range is 1.4× fewer pixels, the detector boxes it
//! as it boxed a drone that many pixels in training, and the size law,
//! which learned the pixel grid's bias at the training camera's
//! resolution, misreads it (measured, `RESULTS.md` session 21: on the
//! simulator's compact rig, ranges 0.45–0.78 of the truth for small
//! drones).
//!
//! So the estimator talks to the model in a **canonical camera**: the
//! served image scaled about its origin by `scale = served rad/px ÷
//! training rad/px` (the angular resolution at the principal point; as in
//! Metric3D's canonical camera space, which normalises the focal length
//! for monocular metric depth). Each window is cut `crop_px / scale`
//! native pixels across and resampled to `crop_px`, so the model sees the
//! drone at the training camera's pixels per radian; every pixel quantity
//! crossing the model boundary (crop origin, X2_ORB, the ray's reference
//! pixel and its per-pixel derivatives, X2 coming back) is converted. The
//! 3-D outputs are in metres and need nothing. With the training
//! resolution unknown (manifests before it) or within 0.1 % of the served
//! one, the scale is exactly 1 and nothing is resampled.

use uavcast_geometry::RigCamera;
use uavcast_model::ModelConfig;
use uavcast_model::arch::RAY_DIM;

/// Radians per pixel at the camera's principal point: the geometric mean of
/// the viewing ray's derivatives along u and v (how f3 turns a box into an
/// angle); `None` when the principal point has no ray.
pub fn centre_rad_per_px(camera: &RigCamera) -> Option<f64> {
    let c = &camera.camera;
    let ray = camera.pixel_ray(nalgebra::Vector2::new(c.pu, c.pv))?;
    let r = (ray.d_direction_du.norm() * ray.d_direction_dv.norm()).sqrt();
    (r.is_finite() && r > 0.0).then_some(r)
}

/// Closer than this to 1, the canonical camera is the served one.
const SAME_RESOLUTION: f64 = 1e-3;

/// The served camera against the model's canonical camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Optics {
    /// Canonical pixels per native pixel: served rad/px ÷ training rad/px,
    /// rounded so that a window of whole native pixels maps exactly onto
    /// the model's `crop_px`.
    pub scale: f64,
    /// Native pixels across a window the model sees as `crop_px`.
    pub window_px: usize,
}

impl Optics {
    /// The model's own camera: `crop_px` windows, nothing resampled.
    pub fn native(crop_px: usize) -> Self {
        Self { scale: 1.0, window_px: crop_px }
    }

    /// How `cfg`'s model is served on a camera of `served_rad_per_px`
    /// ([`centre_rad_per_px`], computed once per stream).
    pub fn new(cfg: &ModelConfig, served_rad_per_px: Option<f64>) -> Self {
        let native = Self::native(cfg.crop_px);
        let (Some(trained), Some(served)) = (cfg.training_rad_per_px, served_rad_per_px) else {
            return native;
        };
        let scale = served / trained;
        if !(scale.is_finite() && scale > 0.0) || (scale - 1.0).abs() < SAME_RESOLUTION {
            return native;
        }
        let window_px = ((cfg.crop_px as f64 / scale).round() as usize).max(4);
        if window_px == cfg.crop_px {
            return native;
        }
        Self { scale: cfg.crop_px as f64 / window_px as f64, window_px }
    }

    /// Whether windows are resampled.
    pub fn is_native(&self) -> bool {
        self.scale == 1.0
    }

    /// A native pixel coordinate (or pixel rate) in canonical pixels.
    pub fn to_canonical(&self, native: f32) -> f32 {
        if self.is_native() { native } else { (f64::from(native) * self.scale) as f32 }
    }

    /// A canonical pixel coordinate (or rate) in native pixels.
    pub fn to_native(&self, canonical: f32) -> f32 {
        if self.is_native() { canonical } else { (f64::from(canonical) / self.scale) as f32 }
    }

    /// A `pixel_ray` row (`[u, v, origin, direction, ∂/∂u, ∂/∂v]`) in
    /// canonical pixels: the reference pixel scaled up, the derivatives down.
    pub fn ray_row(&self, mut row: [f32; RAY_DIM]) -> [f32; RAY_DIM] {
        if self.is_native() {
            return row;
        }
        for v in &mut row[0..2] {
            *v = self.to_canonical(*v);
        }
        for v in &mut row[8..14] {
            *v = self.to_native(*v);
        }
        row
    }
}

/// An interleaved RGB `from × from` crop resampled to `to × to`: bilinear
/// when enlarging (pixel centres aligned, edges repeated), the area average
/// of each output pixel's footprint when shrinking (so a one-pixel drone
/// dims instead of falling between samples).
pub fn resample_rgb(crop: &[u8], from: usize, to: usize) -> Vec<u8> {
    if from == to {
        return crop.to_vec();
    }
    if from > to {
        return area_average(crop, from, to);
    }
    let mut out = Vec::with_capacity(3 * to * to);
    let f = from as f64 / to as f64;
    let at = |x: usize, y: usize, c: usize| f64::from(crop[3 * (y * from + x) + c]);
    for j in 0..to {
        let y = ((j as f64 + 0.5) * f - 0.5).clamp(0.0, (from - 1) as f64);
        let (y0, wy) = (y.floor() as usize, y - y.floor());
        let y1 = (y0 + 1).min(from - 1);
        for i in 0..to {
            let x = ((i as f64 + 0.5) * f - 0.5).clamp(0.0, (from - 1) as f64);
            let (x0, wx) = (x.floor() as usize, x - x.floor());
            let x1 = (x0 + 1).min(from - 1);
            for c in 0..3 {
                let top = at(x0, y0, c) * (1.0 - wx) + at(x1, y0, c) * wx;
                let bottom = at(x0, y1, c) * (1.0 - wx) + at(x1, y1, c) * wx;
                out.push((top * (1.0 - wy) + bottom * wy).round().clamp(0.0, 255.0) as u8);
            }
        }
    }
    out
}

/// For each output pixel of a shrink `from → to`, the input pixels its
/// footprint `[i·f, (i+1)·f)` overlaps and by how much (f = from / to).
fn footprints(from: usize, to: usize) -> Vec<Vec<(usize, f64)>> {
    let f = from as f64 / to as f64;
    (0..to)
        .map(|i| {
            let (a, b) = (i as f64 * f, (i as f64 + 1.0) * f);
            (a.floor() as usize..(b.ceil() as usize).min(from))
                .map(|x| (x, (b.min(x as f64 + 1.0) - a.max(x as f64)).max(0.0) / f))
                .filter(|&(_, w)| w > 0.0)
                .collect()
        })
        .collect()
}

fn area_average(crop: &[u8], from: usize, to: usize) -> Vec<u8> {
    let cells = footprints(from, to);
    let mut out = Vec::with_capacity(3 * to * to);
    for ys in &cells {
        for xs in &cells {
            for c in 0..3 {
                let mut v = 0.0;
                for &(y, wy) in ys {
                    for &(x, wx) in xs {
                        v += wx * wy * f64::from(crop[3 * (y * from + x) + c]);
                    }
                }
                out.push(v.round().clamp(0.0, 255.0) as u8);
            }
        }
    }
    out
}

/// A `from × from` event-count crop resampled to `to × to`: nearest
/// neighbour when enlarging (a count stays a count), the sum of the counts
/// each output pixel's footprint holds most of when shrinking (no event is
/// lost; clamped to the i8 range).
pub fn resample_events(counts: &[i8], from: usize, to: usize) -> Vec<i8> {
    if from == to {
        return counts.to_vec();
    }
    let f = from as f64 / to as f64;
    if from > to {
        let cell = |x: usize| (((x as f64 + 0.5) / f) as usize).min(to - 1);
        let mut sum = vec![0i32; to * to];
        for y in 0..from {
            for x in 0..from {
                sum[cell(y) * to + cell(x)] += i32::from(counts[y * from + x]);
            }
        }
        return sum.into_iter().map(|v| v.clamp(i32::from(i8::MIN), i32::from(i8::MAX)) as i8).collect();
    }
    let index = |i: usize| (((i as f64 + 0.5) * f) as usize).min(from - 1);
    (0..to).flat_map(|j| (0..to).map(move |i| counts[index(j) * from + index(i)])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Isometry3;
    use uavcast_geometry::MeiCamera;

    fn camera(xi: f64, f: f64, size: [u32; 2]) -> RigCamera {
        let c = MeiCamera::new(xi, [f, f, f64::from(size[0]) / 2.0, f64::from(size[1]) / 2.0], [0.0; 4], size).unwrap();
        RigCamera { camera: c, rig_from_camera: Isometry3::identity() }
    }

    #[test]
    fn the_centre_resolution_is_one_plus_xi_over_f() {
        let r = centre_rad_per_px(&camera(1.25, 725.0, [1280, 720])).unwrap();
        assert!((r - 2.25 / 725.0).abs() < 1e-6 * r, "{r}");
    }

    #[test]
    fn a_model_without_a_training_resolution_or_on_its_own_camera_is_served_natively() {
        let served = camera(0.95, 440.0, [1024, 768]);
        let mut cfg = ModelConfig::default();
        let native = Optics::native(cfg.crop_px);
        assert_eq!(Optics::new(&cfg, centre_rad_per_px(&served)), native);
        cfg.training_rad_per_px = centre_rad_per_px(&served);
        assert_eq!(Optics::new(&cfg, centre_rad_per_px(&served)), native);
        assert_eq!(native.window_px, cfg.crop_px);
        let row: [f32; RAY_DIM] = std::array::from_fn(|i| i as f32 + 0.25);
        assert_eq!(native.ray_row(row), row);
        assert_eq!(native.to_canonical(12.3), 12.3);
    }

    #[test]
    fn a_coarser_camera_gets_smaller_windows_and_canonical_pixels() {
        let trained = camera(1.25, 725.0, [1280, 720]);
        let served = camera(0.95, 440.0, [1024, 768]);
        let cfg = ModelConfig { training_rad_per_px: centre_rad_per_px(&trained), ..ModelConfig::default() };
        let o = Optics::new(&cfg, centre_rad_per_px(&served));
        let raw = (1.95 / 440.0) / (2.25 / 725.0);
        let crop = cfg.crop_px as f64;
        assert_eq!(o.window_px, (crop / raw).round() as usize);
        assert!(o.window_px < cfg.crop_px);
        // The scale the resampling applies exactly, within half a pixel of the optics'.
        assert_eq!(o.scale, crop / o.window_px as f64);
        assert!((o.scale - raw).abs() < 0.5 * raw / o.window_px as f64, "{} {raw}", o.scale);
        // A ray derivative per canonical pixel times a canonical offset is the
        // same angle as per native pixel times the native offset.
        let mut row = [0.0f32; RAY_DIM];
        row[0] = 100.0;
        row[8] = 0.004;
        let c = o.ray_row(row);
        assert!((c[0] - 100.0 * o.scale as f32).abs() < 1e-3);
        assert!((c[8] * o.to_canonical(10.0) - 0.004 * 10.0).abs() < 1e-7);
        assert!((o.to_native(o.to_canonical(37.5)) - 37.5).abs() < 1e-4);
    }

    #[test]
    fn resampling_keeps_flat_crops_flat_and_moves_a_dot_to_the_same_place() {
        let flat = vec![77u8; 3 * 34 * 34];
        assert!(resample_rgb(&flat, 34, 48).iter().all(|&v| v == 77));
        let mut dot = vec![0u8; 3 * 34 * 34];
        for c in 0..3 {
            dot[3 * (10 * 34 + 20) + c] = 255;
        }
        let up = resample_rgb(&dot, 34, 48);
        let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
        for j in 0..48 {
            for i in 0..48 {
                let w = f64::from(up[3 * (j * 48 + i)]);
                sx += w * (i as f64 + 0.5);
                sy += w * (j as f64 + 0.5);
                sw += w;
            }
        }
        let k = 48.0 / 34.0;
        assert!((sx / sw - 20.5 * k).abs() < 0.3 && (sy / sw - 10.5 * k).abs() < 0.3, "{} {}", sx / sw, sy / sw);
        let mut events = vec![0i8; 34 * 34];
        events[10 * 34 + 20] = -3;
        let up = resample_events(&events, 34, 48);
        assert_eq!(up.len(), 48 * 48);
        assert!(up.iter().all(|&c| c == 0 || c == -3) && up.contains(&-3));
        assert_eq!(resample_events(&events, 34, 34), events);
    }

    #[test]
    fn shrinking_averages_areas_so_a_one_pixel_dot_dims_instead_of_vanishing() {
        let (from, to) = (130, 48);
        let flat = vec![90u8; 3 * from * from];
        assert!(resample_rgb(&flat, from, to).iter().all(|&v| v == 90));
        // A dot at every position of a 3-px period: never lost.
        for x in 60..63 {
            let mut dot = vec![0u8; 3 * from * from];
            dot[3 * (64 * from + x)] = 255;
            let small = resample_rgb(&dot, from, to);
            let energy: f64 = small.chunks_exact(3).map(|p| f64::from(p[0])).sum();
            let expected = 255.0 * (to as f64 / from as f64).powi(2);
            assert!((energy - expected).abs() <= 3.0, "dot at {x}: {energy} against {expected}");
        }
        // Each output pixel's footprint weights sum to one.
        for cell in footprints(from, to) {
            assert!((cell.iter().map(|c| c.1).sum::<f64>() - 1.0).abs() < 1e-12);
        }
        let mut events = vec![0i8; from * from];
        events[64 * from + 61] = 2;
        events[64 * from + 62] = 3;
        events[10 * from + 10] = -100;
        events[10 * from + 9] = -100;
        let small = resample_events(&events, from, to);
        assert_eq!(small.iter().map(|&c| i32::from(c)).filter(|&c| c > 0).sum::<i32>(), 5, "no event lost");
        assert!(small.contains(&i8::MIN), "sums clamp to the i8 range");
    }

    #[test]
    fn the_shipped_model_records_the_resolution_of_the_camera_it_was_trained_on() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/default/manifest.json");
        let manifest = uavcast_model::export::Manifest::from_json(&std::fs::read_to_string(path).unwrap()).unwrap();
        // Its 52 training logs were written by the simulator's standard rig.
        let sim = uavcast_sim::simulate(
            &uavcast_sim::SimConfig { duration_s: 0.05, ..uavcast_sim::SimConfig::default() },
            &mut std::io::Cursor::new(Vec::new()),
        )
        .unwrap();
        let camera = uavcast_geometry::camchain::parse(&sim.camchain_yaml).unwrap().camera;
        let standard = RigCamera { camera, rig_from_camera: Isometry3::identity() };
        let recorded = manifest.config.training_rad_per_px.unwrap();
        let measured = centre_rad_per_px(&standard).unwrap();
        assert!((recorded - measured).abs() < 1e-9 * recorded, "{recorded} {measured}");
        assert!(Optics::new(&manifest.config, centre_rad_per_px(&standard)).is_native());
        // Its checkpoint (what `uavcast train` fine-tunes from) records the same.
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/default/checkpoint.safetensors");
        let (checkpoint, _) = uavcast_model::checkpoint::load(&std::fs::read(path).unwrap()).unwrap();
        assert_eq!(checkpoint.training_rad_per_px, Some(recorded));
        assert_eq!(checkpoint, manifest.config);
    }
}
