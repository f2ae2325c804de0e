//! Rotation of the camera from static structure: LiDAR occluding edges
//! against image edges (targetless LiDAR–camera calibration in the manner
//! of Levinson & Thrun, 2012). It needs no drone and no clock, so it
//! separates what the drone alone cannot: along a straight flight a camera
//! clock offset and a rotation shift the projection alike.
//!
//! * LiDAR side: each LiDAR's static points go into a range image over
//!   (azimuth, elevation) bins of its own frame, nearest return per bin,
//!   accumulated over the log (the structure does not move). A bin whose
//!   neighbour is empty (sky: above the rig's horizon and inside the part of
//!   the field of view that returned anything) or much farther (background)
//!   holds an occluding edge: a silhouette the camera sees as an intensity
//!   edge.
//! * Image side: the mean of the decoded frames (the static camera's
//!   background; a moving drone averages away), its Sobel gradient
//!   magnitude, normalised and blurred at a few scales.
//! * Search: the summed edge strength at the projected edge points, over
//!   rotation corrections in a coarse-to-fine grid (3-D), blur shrinking
//!   with the step. The result is trusted when it beats the uncorrected
//!   rotation clearly and the peak is sharp.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector2, Vector3};
use uavcast_geometry::MeiCamera;

use crate::static_map::VoxelMap;

/// Nearest static return per angular bin of one LiDAR.
#[derive(Clone, Debug, Default)]
pub struct RangeImage {
    origin_in_rig: Vector3<f64>,
    sensor_from_rig: nalgebra::UnitQuaternion<f64>,
    bin_rad: f64,
    bins: VoxelMap<([f32; 3], f32)>,
    /// Bin index bounds (azimuth, elevation) of every return seen, static or
    /// moving: the part of the sensor's field of view known to be scanned.
    support: Option<[i64; 4]>,
}

fn bin_key(az: i64, el: i64) -> u64 {
    (((az + (1 << 20)) as u64) << 32) | ((el + (1 << 20)) as u64)
}

impl RangeImage {
    pub fn new(rig_from_sensor: &Isometry3<f64>, bin_rad: f64) -> Self {
        Self {
            origin_in_rig: rig_from_sensor.translation.vector,
            sensor_from_rig: rig_from_sensor.rotation.inverse(),
            bin_rad,
            bins: VoxelMap::default(),
            support: None,
        }
    }

    fn bin_of(&self, p: &[f32; 3]) -> (i64, i64, f32) {
        let d = self.sensor_from_rig * (Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) - self.origin_in_rig);
        let r = d.norm();
        let az = d.y.atan2(d.x);
        let el = (d.z / r.max(1e-9)).asin();
        ((az / self.bin_rad).floor() as i64, (el / self.bin_rad).floor() as i64, r as f32)
    }

    /// Widens the scanned support by returns that are not structure (the
    /// drone's, in the sky).
    pub fn extend_support(&mut self, points: &[[f32; 3]]) {
        for p in points {
            let (a, e, _) = self.bin_of(p);
            self.widen(a, e);
        }
    }

    fn widen(&mut self, a: i64, e: i64) {
        let s = self.support.get_or_insert([a, a, e, e]);
        *s = [s[0].min(a), s[1].max(a), s[2].min(e), s[3].max(e)];
    }

    /// Whether bin (a, e) lies inside the scanned support.
    fn scanned(&self, a: i64, e: i64) -> bool {
        self.support.is_some_and(|[a0, a1, e0, e1]| a >= a0 && a <= a1 && e >= e0 && e <= e1)
    }

    /// Adds static points (rig frame).
    pub fn add(&mut self, points: &[[f32; 3]]) {
        for p in points {
            let (a, e, r) = self.bin_of(p);
            self.widen(a, e);
            let entry = self.bins.entry(bin_key(a, e)).or_insert((*p, r));
            if r < entry.1 {
                *entry = (*p, r);
            }
        }
    }

    /// Occluding-edge points: bins that border, along an axis, either
    /// background at least `jump` times (and 2 m) farther, or — above the
    /// horizon only — three empty bins in a row (sky; below the horizon
    /// emptiness is just ground beyond the sensor's range or sparse
    /// sampling, which the camera does not see as an edge). The horizon is
    /// the rig's (z up, as ROS's REP 103 has it), not the sensor's equator:
    /// a LiDAR pitched up 30° sees the sky above tree tops below its own
    /// equator. The empty bins must lie inside the angular bounds of every
    /// return the sensor gave (structure and drone): beyond its field of
    /// view a bin is empty too, and that border is no silhouette. The
    /// silhouette lies between the last return and the first miss, so each
    /// edge point is moved onto its bin's boundary on the side it borders
    /// (at its own range), not left inside the object.
    pub fn edge_points(&self, jump: f32) -> Vec<Vector3<f64>> {
        let rig_from_sensor = self.sensor_from_rig.inverse();
        let mut out = Vec::new();
        for (&key, &(p, r)) in &self.bins {
            let (a, e) = ((key >> 32) as i64 - (1 << 20), (key & 0xffff_ffff) as i64 - (1 << 20));
            let d = self.sensor_from_rig * (Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) - self.origin_in_rig);
            let range = d.norm();
            let el0 = (d.z / range.max(1e-9)).asin();
            let above_horizon = f64::from(p[2]) > self.origin_in_rig.z;
            let mut towards = (0.0f64, 0.0f64);
            for (da, de) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let bin = |k: i64| self.bins.get(&bin_key(a + da * k, e + de * k));
                let background = bin(1).is_some_and(|&(_, rn)| rn > r * jump && rn - r > 2.0);
                let sky = above_horizon
                    && (1..=3).all(|k| bin(k).is_none() && self.scanned(a + da * k, e + de * k));
                if background || sky {
                    towards.0 += da as f64;
                    towards.1 += de as f64;
                }
            }
            if towards == (0.0, 0.0) {
                continue;
            }
            // Onto the boundary of the bin on the side it borders.
            let boundary = |index: i64, side: f64, angle: f64| {
                if side > 0.0 {
                    (index + 1) as f64 * self.bin_rad
                } else if side < 0.0 {
                    index as f64 * self.bin_rad
                } else {
                    angle
                }
            };
            let az = boundary(a, towards.0, d.y.atan2(d.x));
            let el = boundary(e, towards.1, el0);
            let moved = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * range;
            out.push(self.origin_in_rig + rig_from_sensor * moved);
        }
        out
    }
}

/// Edge strength of an image at one blur scale, values in [0, 1].
pub struct EdgeMap {
    width: usize,
    height: usize,
    values: Vec<f32>,
}

fn box_blur(src: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    if r == 0 {
        return src.to_vec();
    }
    let mut tmp = vec![0.0f32; w * h];
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        let mut acc: f32 = row[..r.min(w)].iter().sum();
        for x in 0..w {
            if x + r < w {
                acc += row[x + r];
            }
            if x > r {
                acc -= row[x - r - 1];
            }
            let n = (x + r).min(w - 1) - x.saturating_sub(r) + 1;
            tmp[y * w + x] = acc / n as f32;
        }
    }
    for x in 0..w {
        let mut acc: f32 = (0..r.min(h)).map(|y| tmp[y * w + x]).sum();
        for y in 0..h {
            if y + r < h {
                acc += tmp[(y + r) * w + x];
            }
            if y > r {
                acc -= tmp[(y - r - 1) * w + x];
            }
            let n = (y + r).min(h - 1) - y.saturating_sub(r) + 1;
            out[y * w + x] = acc / n as f32;
        }
    }
    out
}

impl EdgeMap {
    /// Sobel magnitude of `image` (row-major grey values), blurred by two
    /// box passes of radius `blur_px`, normalised by its 99th percentile.
    pub fn new(image: &[f32], width: usize, height: usize, blur_px: usize) -> Self {
        let mut g = vec![0.0f32; width * height];
        for y in 1..height.saturating_sub(1) {
            for x in 1..width.saturating_sub(1) {
                let at = |dx: i64, dy: i64| image[(y as i64 + dy) as usize * width + (x as i64 + dx) as usize];
                let gx = at(1, -1) + 2.0 * at(1, 0) + at(1, 1) - at(-1, -1) - 2.0 * at(-1, 0) - at(-1, 1);
                let gy = at(-1, 1) + 2.0 * at(0, 1) + at(1, 1) - at(-1, -1) - 2.0 * at(0, -1) - at(1, -1);
                g[y * width + x] = (gx * gx + gy * gy).sqrt();
            }
        }
        let blurred = box_blur(&box_blur(&g, width, height, blur_px), width, height, blur_px);
        let mut sorted: Vec<f32> = blurred.iter().copied().step_by(17).collect();
        let k = (sorted.len() as f64 * 0.99) as usize;
        let scale = if sorted.is_empty() {
            1.0
        } else {
            let k = k.min(sorted.len() - 1);
            *sorted.select_nth_unstable_by(k, f32::total_cmp).1
        };
        let inv = if scale > 0.0 { 1.0 / scale } else { 0.0 };
        Self { width, height, values: blurred.into_iter().map(|v| (v * inv).min(1.0)).collect() }
    }

    /// Bilinear value at a pixel (0 outside).
    pub fn at(&self, p: &Vector2<f64>) -> f64 {
        if !(p.x >= 0.0 && p.y >= 0.0) || p.x >= (self.width - 1) as f64 || p.y >= (self.height - 1) as f64 {
            return 0.0;
        }
        let (x0, y0) = (p.x.floor() as usize, p.y.floor() as usize);
        let (fx, fy) = (p.x - x0 as f64, p.y - y0 as f64);
        let v = |x: usize, y: usize| f64::from(self.values[y * self.width + x]);
        v(x0, y0) * (1.0 - fx) * (1.0 - fy) + v(x0 + 1, y0) * fx * (1.0 - fy) + v(x0, y0 + 1) * (1.0 - fx) * fy + v(x0 + 1, y0 + 1) * fx * fy
    }
}

/// A rotation from the edges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeRotation {
    /// `camera_from_rig(true) = correction · camera_from_rig(rig.yaml)`.
    pub correction: UnitQuaternion<f64>,
    /// Mean edge strength at the projected points, at the estimate and
    /// without correction (finest scale).
    pub score: f64,
    pub score_uncorrected: f64,
    /// Edge points that project into the image.
    pub points: usize,
}

/// Coarse-to-fine search of the rotation correction maximising the mean
/// edge strength of the projected edge points. `maps` go from coarse to
/// fine, one per level of `(step_rad, half_steps)`.
pub fn align_edges(
    points_in_rig: &[Vector3<f64>],
    camera: &MeiCamera,
    camera_from_rig: &Isometry3<f64>,
    maps: &[EdgeMap],
    levels: &[(f64, i64)],
) -> Option<EdgeRotation> {
    let in_camera: Vec<Vector3<f64>> = points_in_rig.iter().map(|p| (camera_from_rig * Point3::from(*p)).coords).collect();
    let score = |w: &Vector3<f64>, map: &EdgeMap| -> (f64, usize) {
        let r = UnitQuaternion::from_scaled_axis(*w);
        let (mut sum, mut n) = (0.0, 0usize);
        for p in &in_camera {
            if let Some(px) = camera.project(&(r * p)) {
                sum += map.at(&px);
                n += 1;
            }
        }
        (if n > 0 { sum / n as f64 } else { 0.0 }, n)
    };
    let mut best = Vector3::zeros();
    for (map, &(step, half)) in maps.iter().zip(levels) {
        let centre = best;
        let grid: Vec<Vector3<f64>> = (-half..=half)
            .flat_map(|i| (-half..=half).flat_map(move |j| (-half..=half).map(move |k| Vector3::new(i as f64, j as f64, k as f64))))
            .map(|ijk| centre + ijk * step)
            .collect();
        // The grid's scores on the machine's threads, then the first best in
        // grid order, as a sequential search would pick it.
        let scores = crate::par::map_ordered(&grid, |w| score(w, map));
        let mut top = (f64::NEG_INFINITY, best);
        for (w, &(s, n)) in grid.iter().zip(&scores) {
            if n * 2 >= in_camera.len().min(n.max(1)) && s > top.0 {
                top = (s, *w);
            }
        }
        best = top.1;
    }
    let fine = maps.last()?;
    // Sub-step refinement: a parabola through the finest level's neighbours,
    // axis by axis.
    if let Some(&(step, _)) = levels.last() {
        for _ in 0..2 {
            for axis in 0..3 {
                let mut e = Vector3::zeros();
                e[axis] = step;
                let (s0, s1, s2) = (score(&(best - e), fine).0, score(&best, fine).0, score(&(best + e), fine).0);
                let curvature = s0 - 2.0 * s1 + s2;
                if curvature < 0.0 {
                    best[axis] += (0.5 * (s0 - s2) / curvature * step).clamp(-step, step);
                }
            }
        }
    }
    let (s, n) = score(&best, fine);
    let (s0, _) = score(&Vector3::zeros(), fine);
    Some(EdgeRotation { correction: UnitQuaternion::from_scaled_axis(best), score: s, score_uncorrected: s0, points: n })
}

/// Which image coordinate cuts the jackknife's strips.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StripAxis {
    /// Strips of columns: a tree, a wall's corner.
    Columns,
    /// Strips of rows: a roof line, the horizon of the ground.
    Rows,
}

/// Spatial jackknife of an edge rotation: the points split into `blocks`
/// groups by their image column or row (contiguous strips: whole
/// structures fall into one), the search repeated from `estimate` with each
/// strip left out, and the spread of those solutions scaled as a
/// jackknife's, `√((B−1)/B · Σ‖θᵢ − θ̄‖² / 3)`: the rotation σ per axis, rad.
/// It measures what one structure's bias does to the result (an image edge
/// not where the LiDAR silhouette is), which the score's sharpness does not.
/// `None` with fewer than two usable strips.
#[allow(clippy::too_many_arguments)]
pub fn jackknife_sigma_rad(
    points_in_rig: &[Vector3<f64>],
    camera: &MeiCamera,
    camera_from_rig: &Isometry3<f64>,
    estimate: &UnitQuaternion<f64>,
    maps: &[EdgeMap],
    levels: &[(f64, i64)],
    blocks: usize,
    axis: StripAxis,
) -> Option<f64> {
    let corrected = Isometry3::from_parts(nalgebra::Translation3::identity(), *estimate) * camera_from_rig;
    let mut columns: Vec<(f64, usize)> = points_in_rig
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let px = camera.project(&(corrected * Point3::from(*p)).coords)?;
            Some((if axis == StripAxis::Columns { px.x } else { px.y }, i))
        })
        .collect();
    if blocks < 2 || columns.len() < blocks * 50 {
        return None;
    }
    columns.sort_by(|a, b| a.0.total_cmp(&b.0));
    let per = columns.len().div_ceil(blocks);
    let mut thetas: Vec<Vector3<f64>> = Vec::with_capacity(blocks);
    for b in 0..blocks {
        let kept: Vec<Vector3<f64>> = columns
            .iter()
            .enumerate()
            .filter(|(k, _)| k / per != b)
            .map(|(_, &(_, i))| points_in_rig[i])
            .collect();
        let r = align_edges(&kept, camera, &corrected, maps, levels)?;
        thetas.push(r.correction.scaled_axis());
    }
    let n = thetas.len() as f64;
    let mean = thetas.iter().fold(Vector3::zeros(), |a, t| a + t) / n;
    let ss: f64 = thetas.iter().map(|t| (t - mean).norm_squared()).sum();
    Some(((n - 1.0) / n * ss / 3.0).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Nearest hit of a ray on upright boxes (centre x, centre y, width, height).
    fn cast(o: &Vector3<f64>, dir: &Vector3<f64>, boxes: &[(f64, f64, f64, f64)]) -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        for (i, &(cx, cy, w, h)) in boxes.iter().enumerate() {
            if dir.x <= 1e-9 {
                continue;
            }
            let s = (cx - o.x) / dir.x;
            let q = o + dir * s;
            if s > 0.0 && (q.y - cy).abs() <= w / 2.0 && q.z >= 0.0 && q.z <= h && best.is_none_or(|b| s < b.0) {
                best = Some((s, i));
            }
        }
        best
    }

    /// Boxes seen by a LiDAR (ray cast, range image, occluding edges) and by
    /// the true camera (rendered); rig.yaml's camera rotation is 1.5° off.
    #[test]
    fn finds_the_rotation_that_puts_lidar_edges_on_image_edges() {
        let camera = MeiCamera::new(1.2, [500.0, 500.0, 320.0, 240.0], [0.0; 4], [640, 480]).unwrap();
        let level = nalgebra::Matrix3::from_columns(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
        let rig_from_camera = Isometry3::from_parts(
            nalgebra::Translation3::new(0.1, 0.0, 0.2),
            UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(level)),
        );
        let error = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.8, 0.5).normalize() * 1.5f64.to_radians());
        let truth = rig_from_camera.inverse();
        // rig.yaml says rig_from_camera · error, so camera_from_rig(reported) = error⁻¹ · truth.
        let reported = Isometry3::from_parts(nalgebra::Translation3::identity(), error.inverse()) * truth;
        let boxes: Vec<(f64, f64, f64, f64)> = (0..9)
            .map(|i| {
                let f = f64::from(i);
                (12.0 + 3.0 * f, -12.0 + 3.1 * f, 1.5 + (f * 1.7) % 4.0, 2.0 + (f * 2.3) % 7.0)
            })
            .collect();
        // The LiDAR at the rig origin scans a 0.1° grid.
        let lidar = Isometry3::identity();
        let mut range = RangeImage::new(&lidar, 0.2f64.to_radians());
        let mut hits = Vec::new();
        for a in -450..450 {
            for e in -50..300 {
                let (az, el) = (f64::from(a) * 0.1f64.to_radians(), f64::from(e) * 0.1f64.to_radians());
                let dir = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
                if let Some((s, _)) = cast(&Vector3::zeros(), &dir, &boxes) {
                    let p = dir * s;
                    hits.push([p.x as f32, p.y as f32, p.z as f32]);
                }
            }
        }
        range.add(&hits);
        let points = range.edge_points(1.3);
        assert!(points.len() > 500, "{} edge points", points.len());
        // The image: boxes darker with distance... on a bright sky, by the true camera.
        let (wd, ht) = (640usize, 480usize);
        let origin = rig_from_camera.translation.vector;
        // The image of `scene`; `skew`: its last three boxes are drawn that
        // much rotated (None: as they are).
        let render = |scene: &[(f64, f64, f64, f64)], skew: Option<UnitQuaternion<f64>>| -> Vec<EdgeMap> {
            let mut img = vec![200.0f32; wd * ht];
            for (v, row) in img.chunks_mut(wd).enumerate() {
                for (u, px) in row.iter_mut().enumerate() {
                    let Some(ray) = camera.lift(&Vector2::new(u as f64, v as f64)) else { continue };
                    let dir = rig_from_camera.rotation * ray.into_inner();
                    let hit = match skew {
                        None => cast(&origin, &dir, scene),
                        Some(q) => {
                            let near = cast(&origin, &dir, &scene[..6]);
                            let far = cast(&origin, &(q * dir), &scene[6..]).map(|(s, i)| (s, i + 6));
                            [near, far].into_iter().flatten().min_by(|a, b| a.0.total_cmp(&b.0))
                        }
                    };
                    if let Some((_, i)) = hit {
                        *px = 40.0 + 9.0 * i as f32;
                    }
                }
            }
            [6usize, 3, 1].iter().map(|&b| EdgeMap::new(&img, wd, ht, b)).collect()
        };
        let maps = render(&boxes, None);
        let levels = [(0.5f64.to_radians(), 6), (0.15f64.to_radians(), 4), (0.05f64.to_radians(), 3)];
        let est = align_edges(&points, &camera, &reported, &maps, &levels).unwrap();
        let residual = (est.correction * error.inverse()).angle().to_degrees();
        assert!(residual < 0.15, "rotation off by {residual}° ({est:?})");
        assert!(est.score > est.score_uncorrected * 1.3, "{est:?}");

        // The jackknife σ (per axis) covers the error, which a fixed σ of
        // 0.1° does not once one structure disagrees.
        let jk = |maps: &[EdgeMap], est: &EdgeRotation| {
            jackknife_sigma_rad(&points, &camera, &reported, &est.correction, &maps[1..], &levels[1..], 4, StripAxis::Columns)
                .unwrap()
                .to_degrees()
        };
        let consistent = jk(&maps, &est);
        // The last three boxes (one side of the image) appear 0.8° from
        // where the LiDAR has them: image edges that are not the silhouettes
        // the LiDAR sees.
        let biased_maps = render(&boxes, Some(UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.8f64.to_radians())));
        let biased_est = align_edges(&points, &camera, &reported, &biased_maps, &levels).unwrap();
        let disagreeing = jk(&biased_maps, &biased_est);
        let biased_residual = (biased_est.correction * error.inverse()).angle().to_degrees();
        // Measured: consistent 0.175° (error 0.073°), one strip off 0.225°
        // (error 0.335°, beyond 3 × 0.1°).
        assert!(residual < 3.0 * consistent, "error {residual}°, jackknife σ {consistent}°");
        assert!(biased_residual > 0.3 && biased_residual < 3.0 * disagreeing, "error {biased_residual}°, jackknife σ {disagreeing}°");
        assert!(disagreeing > consistent, "one strip off: {disagreeing}°, consistent {consistent}°");

        // The roof lines of the tallest boxes (scattered over the columns)
        // drawn 0.4 m higher than the LiDAR has them, the rest where it is:
        // a bias in the top rows, shared by every column strip.
        let taller: Vec<(f64, f64, f64, f64)> =
            boxes.iter().map(|&(x, y, w, h)| (x, y, w, if h >= 6.0 { h + 0.4 } else { h })).collect();
        let tall_maps = render(&taller, None);
        let tall_est = align_edges(&points, &camera, &reported, &tall_maps, &levels).unwrap();
        let tall_residual = (tall_est.correction * error.inverse()).angle().to_degrees();
        let strips = |axis| {
            jackknife_sigma_rad(&points, &camera, &reported, &tall_est.correction, &tall_maps[1..], &levels[1..], 4, axis)
                .unwrap()
                .to_degrees()
        };
        let (by_columns, by_rows) = (strips(StripAxis::Columns), strips(StripAxis::Rows));
        // Measured: error 0.457°, column strips 0.408°, row strips 0.464°
        // (the pipeline takes the larger).
        assert!(by_rows > by_columns, "rows {by_rows}°, columns {by_columns}°");
        assert!(tall_residual < 3.0 * by_rows.max(by_columns), "error {tall_residual}°, rows {by_rows}°, columns {by_columns}°");
    }

    /// A LiDAR pitched up 30° (as an Avia looking for drones) scans a wall
    /// 20 m ahead, 6 m tall (its top 16° above the rig's horizon, 14° below
    /// the sensor's own equator), over a field of view of ±20° azimuth and
    /// ±25° elevation. The wall's top against the sky is an edge; the
    /// border of the field of view, where the wall is cut off, is not.
    #[test]
    fn sky_is_above_the_rig_horizon_and_inside_the_field_of_view() {
        let pitch_up = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -30f64.to_radians());
        let lidar = Isometry3::from_parts(nalgebra::Translation3::identity(), pitch_up);
        let mut range = RangeImage::new(&lidar, 0.2f64.to_radians());
        let mut hits = Vec::new();
        for a in -200..200 {
            for e in -250..250 {
                // Mid-bin samples: a grid exactly on the bins' borders would
                // leave rows of lone bins by rounding.
                let (az, el) = ((f64::from(a) + 0.5) * 0.1f64.to_radians(), (f64::from(e) + 0.5) * 0.1f64.to_radians());
                let dir = lidar.rotation * Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
                let s = 20.0 / dir.x;
                if dir.x > 0.0 && (dir * s).z <= 6.0 {
                    let p = dir * s;
                    hits.push([p.x as f32, p.y as f32, p.z as f32]);
                }
            }
        }
        range.add(&hits);
        let points = range.edge_points(1.3);
        let top = points.iter().filter(|p| (p.z - 6.0).abs() < 0.2).count();
        assert!(top > 100, "{top} of {} edge points on the wall's top", points.len());
        // Nothing along the field of view's left and right borders below the top.
        let sides = points.iter().filter(|p| p.z < 5.5).count();
        assert_eq!(sides, 0, "{} edge points, {sides} on the field of view's border", points.len());
    }
}
