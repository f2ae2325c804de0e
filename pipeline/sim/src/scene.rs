//! The static world every sensor sees: a ground plane, buildings and
//! vehicles as yawed boxes, and trees as a trunk cylinder plus a porous
//! ellipsoidal crown (a leaf medium with an extinction coefficient: a LiDAR
//! pulse stops at an exponentially distributed depth, the camera composites
//! it with transmittance `exp(−σ·chord)`). Generated from the seed; the
//! world frame is the rig frame (x forward, y left, z up, origin at the rig's
//! mounting plate, `RIG_HEIGHT_M` above the ground).
//!
//! Materials (linear-RGB albedo for the camera, 905 nm reflectivity for the
//! LiDARs) come from one function of the hit, so both sensors agree.

use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::grid::Grid;

/// Height of the rig's mounting plate above the ground, m.
pub(crate) const RIG_HEIGHT_M: f64 = 1.6;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum BoxKind {
    Building,
    Vehicle,
}

/// A yawed box standing on the ground.
#[derive(Clone, Debug)]
pub(crate) struct BoxObject {
    pub kind: BoxKind,
    pub center: Vector2<f64>,
    pub cos_yaw: f64,
    pub sin_yaw: f64,
    pub half: Vector2<f64>,
    pub height_m: f64,
    pub albedo: [f32; 3],
    pub nir_reflectivity: f64,
}

/// A tree: trunk cylinder and leaf-medium crown.
#[derive(Clone, Debug)]
pub(crate) struct Tree {
    pub base: Vector2<f64>,
    pub trunk_radius_m: f64,
    pub trunk_top_z: f64,
    pub crown_center: Vector3<f64>,
    pub crown_radii: Vector3<f64>,
    /// Leaf extinction coefficient σ, 1/m.
    pub extinction_per_m: f64,
    pub foliage_albedo: [f32; 3],
}

/// Which surface a ray met.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Surface {
    Ground,
    Wall(u32),
    Window(u32),
    Roof(u32),
    Trunk(u32),
    Foliage(u32),
}

/// A surface hit in the world frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SurfaceHit {
    pub distance_m: f64,
    pub point: Vector3<f64>,
    pub normal: Vector3<f64>,
    pub surface: Surface,
}

/// Optical properties of a surface point.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Material {
    pub albedo: [f32; 3],
    pub nir_reflectivity: f64,
    /// Light emitted at night (lit windows), linear radiance.
    pub night_emission: [f32; 3],
}

/// The generated scene.
#[derive(Clone, Debug)]
pub(crate) struct Scene {
    pub ground_z: f64,
    pub boxes: Vec<BoxObject>,
    pub trees: Vec<Tree>,
    pub grid: Grid,
    /// Seed of the procedural textures (see `materials`).
    pub(crate) texture_key: u64,
}

impl BoxObject {
    /// World point → box frame (box centre on the ground, x along its yaw).
    pub fn to_local(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let (dx, dy) = (p.x - self.center.x, p.y - self.center.y);
        Vector3::new(
            self.cos_yaw * dx + self.sin_yaw * dy,
            -self.sin_yaw * dx + self.cos_yaw * dy,
            p.z,
        )
    }
    pub fn dir_to_local(&self, d: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.cos_yaw * d.x + self.sin_yaw * d.y,
            -self.sin_yaw * d.x + self.cos_yaw * d.y,
            d.z,
        )
    }
    pub fn dir_to_world(&self, d: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.cos_yaw * d.x - self.sin_yaw * d.y,
            self.sin_yaw * d.x + self.cos_yaw * d.y,
            d.z,
        )
    }
    pub fn footprint_radius(&self) -> f64 {
        self.half.norm()
    }
}

impl Tree {
    pub fn footprint_radius(&self) -> f64 {
        self.crown_radii.x.max(self.trunk_radius_m)
    }
}

fn paint(rng: &mut ChaCha8Rng, palette: &[[f32; 3]]) -> [f32; 3] {
    let c = palette[rng.gen_range(0..palette.len())];
    let k = rng.gen_range(0.85..1.15);
    [c[0] * k, c[1] * k, c[2] * k]
}

impl Scene {
    /// Generates a scene: 4–9 buildings 35–200 m away, 3–8 vehicles, 8–24
    /// trees 14–140 m away, all clear of the rig's immediate surroundings.
    pub fn generate(rng: &mut ChaCha8Rng, texture_key: u64) -> Self {
        let ground_z = -RIG_HEIGHT_M;
        let mut boxes: Vec<BoxObject> = Vec::new();
        let mut trees: Vec<Tree> = Vec::new();
        let clear = |boxes: &[BoxObject], trees: &[Tree], c: Vector2<f64>, r: f64, gap: f64| {
            boxes
                .iter()
                .all(|b| (b.center - c).norm() > b.footprint_radius() + r + gap)
                && trees
                    .iter()
                    .all(|t| (t.base - c).norm() > t.footprint_radius() + r + gap)
        };
        let polar = |rng: &mut ChaCha8Rng, r0: f64, r1: f64, front_share: f64| {
            let az = if rng.gen_bool(front_share) {
                rng.gen_range(-1.2..1.2)
            } else {
                rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI)
            };
            let r: f64 = rng.gen_range(r0..r1);
            Vector2::new(r * f64::cos(az), r * f64::sin(az))
        };
        let walls = [
            [0.45, 0.43, 0.40],
            [0.55, 0.50, 0.42],
            [0.40, 0.22, 0.16],
            [0.35, 0.36, 0.38],
            [0.60, 0.58, 0.55],
        ];
        let paints = [
            [0.02, 0.02, 0.02],
            [0.6, 0.6, 0.6],
            [0.35, 0.03, 0.03],
            [0.05, 0.1, 0.3],
            [0.3, 0.3, 0.32],
        ];
        let n_buildings = rng.gen_range(4..=9);
        let n_vehicles = rng.gen_range(3..=8);
        for _ in 0..(n_buildings + n_vehicles) * 20 {
            let building =
                boxes.iter().filter(|b| b.kind == BoxKind::Building).count() < n_buildings;
            if !building && boxes.len() >= n_buildings + n_vehicles {
                break;
            }
            let (kind, center, half, height, albedo, nir) = if building {
                let half = Vector2::new(rng.gen_range(4.0..18.0), rng.gen_range(4.0..18.0));
                let min_r = 30.0 + half.norm();
                (
                    BoxKind::Building,
                    polar(rng, min_r, 200.0, 0.35),
                    half,
                    rng.gen_range(6.0..30.0),
                    paint(rng, &walls),
                    rng.gen_range(0.25..0.45),
                )
            } else {
                let bus = rng.gen_bool(0.2);
                let (l, w, h) = if bus {
                    (11.0, 2.5, 3.2)
                } else {
                    (rng.gen_range(4.2..5.0), 1.8, rng.gen_range(1.4..1.9))
                };
                (
                    BoxKind::Vehicle,
                    polar(rng, 12.0, 80.0, 0.5),
                    Vector2::new(l / 2.0, w / 2.0),
                    h,
                    paint(rng, &paints),
                    rng.gen_range(0.1..0.6),
                )
            };
            let yaw: f64 = rng.gen_range(0.0..std::f64::consts::PI);
            let gap = if building { 6.0 } else { 2.0 };
            if clear(&boxes, &trees, center, half.norm(), gap) {
                boxes.push(BoxObject {
                    kind,
                    center,
                    cos_yaw: yaw.cos(),
                    sin_yaw: yaw.sin(),
                    half,
                    height_m: height,
                    albedo,
                    nir_reflectivity: nir,
                });
            }
        }
        let n_trees = rng.gen_range(8..=24);
        for _ in 0..n_trees * 20 {
            if trees.len() >= n_trees {
                break;
            }
            let base = polar(rng, 14.0, 140.0, 0.4);
            let crown_r = rng.gen_range(1.5..4.5);
            if !clear(&boxes, &trees, base, crown_r, 0.5) {
                continue;
            }
            let trunk_top = ground_z + rng.gen_range(1.8..4.0);
            let crown_rz = crown_r * rng.gen_range(1.0..1.4);
            let g = rng.gen_range(0.8..1.2);
            trees.push(Tree {
                base,
                trunk_radius_m: rng.gen_range(0.12..0.3),
                trunk_top_z: trunk_top + crown_rz * 0.8,
                crown_center: Vector3::new(base.x, base.y, trunk_top + crown_rz * 0.9),
                crown_radii: Vector3::new(crown_r, crown_r, crown_rz),
                extinction_per_m: rng.gen_range(0.8..2.0),
                foliage_albedo: [0.045 * g, 0.09 * g, 0.03 * g],
            });
        }
        let grid = Grid::build(&boxes, &trees, ground_z);
        Self {
            ground_z,
            boxes,
            trees,
            grid,
            texture_key,
        }
    }

    /// An empty scene (ground only), for tests that need a clear sky.
    #[cfg(test)]
    pub fn empty() -> Self {
        let grid = Grid::build(&[], &[], -RIG_HEIGHT_M);
        Self {
            ground_z: -RIG_HEIGHT_M,
            boxes: Vec::new(),
            trees: Vec::new(),
            grid,
            texture_key: 0,
        }
    }

    /// Scene with given objects (tests).
    #[cfg(test)]
    pub fn with_objects(boxes: Vec<BoxObject>, trees: Vec<Tree>) -> Self {
        let grid = Grid::build(&boxes, &trees, -RIG_HEIGHT_M);
        Self {
            ground_z: -RIG_HEIGHT_M,
            boxes,
            trees,
            grid,
            texture_key: 0,
        }
    }

    /// True when `p` is within `margin_m` of any object or of the ground.
    pub fn is_near_obstacle(&self, p: &Vector3<f64>, margin_m: f64) -> bool {
        if p.z < self.ground_z + margin_m {
            return true;
        }
        self.boxes.iter().any(|b| {
            let l = b.to_local(p);
            l.x.abs() < b.half.x + margin_m
                && l.y.abs() < b.half.y + margin_m
                && l.z < self.ground_z + b.height_m + margin_m
        }) || self.trees.iter().any(|t| {
            let q = (p - t.crown_center).component_div(&t.crown_radii.add_scalar(margin_m));
            let trunk = (Vector2::new(p.x, p.y) - t.base).norm() < t.trunk_radius_m + margin_m
                && p.z < t.trunk_top_z + margin_m;
            q.norm_squared() < 1.0 || trunk
        })
    }
}
