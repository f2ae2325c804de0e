//! Ray casting against the scene, accelerated by a uniform 2-D grid over
//! the ground (objects are vertical extrusions, so a ground-plane grid is the
//! natural structure): a ray walks the cells it crosses (Amanatides–Woo DDA),
//! tests only the objects listed there, stops at the first opaque hit closer
//! than the next cell, and stops early once it climbs above the tallest
//! object. The ground plane is analytic.

use nalgebra::{Vector2, Vector3};

use crate::raycast::{Ray, ellipsoid_normal, ray_box, ray_ellipsoid, ray_z_cylinder};
use crate::scene::{BoxObject, Scene, Surface, SurfaceHit, Tree};

const CELL_M: f64 = 6.0;

/// A uniform grid of object lists (boxes first, then trees, by index).
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    origin: Vector2<f64>,
    nx: usize,
    ny: usize,
    /// CSR layout: objects of cell `c` are `items[starts[c]..starts[c + 1]]`.
    starts: Vec<u32>,
    items: Vec<u32>,
    pub max_top_z: f64,
    n_boxes: u32,
}

/// A crossing of a tree crown: entry and exit distance.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct CrownSpan {
    pub t_in: f64,
    pub t_out: f64,
    pub tree: u32,
}

/// Everything a ray meets up to its first opaque surface.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SceneTrace {
    pub opaque: Option<SurfaceHit>,
    spans: [CrownSpan; 8],
    n_spans: usize,
}

impl SceneTrace {
    /// Crown crossings in front of the opaque hit, nearest first.
    pub fn crowns(&self) -> &[CrownSpan] {
        &self.spans[..self.n_spans]
    }

    /// Distance of the first thing on the ray (crown entry or surface).
    pub fn first_distance(&self) -> f64 {
        let c = self.crowns().first().map_or(f64::INFINITY, |s| s.t_in);
        c.min(self.opaque.map_or(f64::INFINITY, |h| h.distance_m))
    }

    /// Fraction of light passing the crowns between the origin and `t`.
    pub fn transmittance_to(&self, scene: &Scene, t: f64) -> f64 {
        let optical_depth: f64 = self
            .crowns()
            .iter()
            .map(|s| {
                (s.t_out.min(t) - s.t_in).max(0.0) * scene.trees[s.tree as usize].extinction_per_m
            })
            .sum();
        (-optical_depth).exp()
    }
}

impl Grid {
    pub fn build(boxes: &[BoxObject], trees: &[Tree], ground_z: f64) -> Self {
        let mut lo = Vector2::new(-10.0, -10.0);
        let mut hi = Vector2::new(10.0, 10.0);
        let mut footprints: Vec<(Vector2<f64>, f64)> = boxes
            .iter()
            .map(|b| (b.center, b.footprint_radius()))
            .collect();
        footprints.extend(trees.iter().map(|t| (t.base, t.footprint_radius())));
        for (c, r) in &footprints {
            lo = lo.inf(&(c - Vector2::repeat(*r)));
            hi = hi.sup(&(c + Vector2::repeat(*r)));
        }
        let nx = ((hi.x - lo.x) / CELL_M).ceil() as usize + 1;
        let ny = ((hi.y - lo.y) / CELL_M).ceil() as usize + 1;
        let mut cells: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
        for (i, (c, r)) in footprints.iter().enumerate() {
            let (x0, x1) = (
                ((c.x - r - lo.x) / CELL_M).floor() as usize,
                ((c.x + r - lo.x) / CELL_M).floor() as usize,
            );
            let (y0, y1) = (
                ((c.y - r - lo.y) / CELL_M).floor() as usize,
                ((c.y + r - lo.y) / CELL_M).floor() as usize,
            );
            for x in x0..=x1.min(nx - 1) {
                for y in y0..=y1.min(ny - 1) {
                    cells[y * nx + x].push(i as u32);
                }
            }
        }
        let mut starts = Vec::with_capacity(nx * ny + 1);
        let mut items = Vec::new();
        for c in &cells {
            starts.push(items.len() as u32);
            items.extend_from_slice(c);
        }
        starts.push(items.len() as u32);
        let top = boxes
            .iter()
            .map(|b| ground_z + b.height_m)
            .chain(trees.iter().map(|t| t.crown_center.z + t.crown_radii.z));
        Self {
            origin: lo,
            nx,
            ny,
            starts,
            items,
            max_top_z: top.fold(ground_z, f64::max),
            n_boxes: boxes.len() as u32,
        }
    }

    fn cell_items(&self, x: usize, y: usize) -> &[u32] {
        let c = y * self.nx + x;
        &self.items[self.starts[c] as usize..self.starts[c + 1] as usize]
    }
}

impl Scene {
    /// Casts a ray up to `t_max_m`.
    pub fn trace(&self, ray: &Ray, t_max_m: f64) -> SceneTrace {
        let mut out = SceneTrace {
            opaque: None,
            spans: [CrownSpan::default(); 8],
            n_spans: 0,
        };
        let mut best = t_max_m;
        if ray.dir.z < -1e-12 {
            let t = (self.ground_z - ray.origin.z) / ray.dir.z;
            if t > 0.0 && t < best {
                best = t;
                out.opaque = Some(SurfaceHit {
                    distance_m: t,
                    point: ray.at(t),
                    normal: Vector3::z(),
                    surface: Surface::Ground,
                });
            }
        }
        let g = &self.grid;
        let size = Vector2::new(g.nx as f64, g.ny as f64) * CELL_M;
        // 2-D slab test against the grid rectangle.
        let (mut t0, mut t1) = (0.0f64, best);
        for i in 0..2 {
            let (o, d) = (ray.origin[i] - g.origin[i], ray.dir[i]);
            if d.abs() < 1e-12 {
                if o < 0.0 || o >= size[i] {
                    return out;
                }
            } else {
                let (a, b) = ((0.0 - o) / d, (size[i] - o) / d);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
        }
        if t0 > t1 {
            return out;
        }
        let p = ray.at(t0 + 1e-9);
        let mut cell = [
            (((p.x - g.origin.x) / CELL_M).floor() as i64).clamp(0, g.nx as i64 - 1),
            (((p.y - g.origin.y) / CELL_M).floor() as i64).clamp(0, g.ny as i64 - 1),
        ];
        let mut step = [0i64; 2];
        let mut t_next = [f64::INFINITY; 2];
        let mut t_delta = [f64::INFINITY; 2];
        for i in 0..2 {
            let d = ray.dir[i];
            if d.abs() >= 1e-12 {
                step[i] = if d > 0.0 { 1 } else { -1 };
                let boundary = g.origin[i] + (cell[i] + i64::from(d > 0.0)) as f64 * CELL_M;
                t_next[i] = (boundary - ray.origin[i]) / d;
                t_delta[i] = CELL_M / d.abs();
            }
        }
        let mut tested = [u32::MAX; 48];
        let mut n_tested = 0usize;
        let mut t_enter = t0;
        loop {
            if ray.dir.z > 0.0 && ray.origin.z + ray.dir.z * t_enter > g.max_top_z {
                break;
            }
            for &id in g.cell_items(cell[0] as usize, cell[1] as usize) {
                if tested[..n_tested].contains(&id) {
                    continue;
                }
                if n_tested < tested.len() {
                    tested[n_tested] = id;
                    n_tested += 1;
                }
                if id < g.n_boxes {
                    if let Some(hit) = self.hit_box(id, ray)
                        && hit.distance_m < best
                    {
                        best = hit.distance_m;
                        out.opaque = Some(hit);
                    }
                } else {
                    self.hit_tree(id - g.n_boxes, ray, &mut best, &mut out);
                }
            }
            let axis = if t_next[0] < t_next[1] { 0 } else { 1 };
            let t_exit = t_next[axis];
            if best <= t_exit || t_exit > t1 {
                break;
            }
            cell[axis] += step[axis];
            if cell[axis] < 0 || cell[axis] >= [g.nx as i64, g.ny as i64][axis] {
                break;
            }
            t_enter = t_exit;
            t_next[axis] += t_delta[axis];
        }
        // Keep crowns in front of the surface, nearest first.
        let mut kept = 0;
        for i in 0..out.n_spans {
            if out.spans[i].t_in < best {
                out.spans[kept] = out.spans[i];
                out.spans[kept].t_out = out.spans[kept].t_out.min(best);
                kept += 1;
            }
        }
        out.n_spans = kept;
        out.spans[..kept].sort_by(|a, b| a.t_in.total_cmp(&b.t_in));
        out
    }

    fn hit_box(&self, id: u32, ray: &Ray) -> Option<SurfaceHit> {
        let b = &self.boxes[id as usize];
        let o = b.to_local(&ray.origin);
        let d = b.dir_to_local(&ray.dir);
        let min = Vector3::new(-b.half.x, -b.half.y, self.ground_z);
        let max = Vector3::new(b.half.x, b.half.y, self.ground_z + b.height_m);
        let (t, _, n_local) = ray_box(&o, &d, &min, &max)?;
        if t <= 0.0 {
            return None;
        }
        let local = o + d * t;
        let surface = if n_local.z > 0.5 {
            Surface::Roof(id)
        } else if self.is_window(b, &local, &n_local) {
            Surface::Window(id)
        } else {
            Surface::Wall(id)
        };
        Some(SurfaceHit {
            distance_m: t,
            point: ray.at(t),
            normal: b.dir_to_world(&n_local),
            surface,
        })
    }

    fn hit_tree(&self, index: u32, ray: &Ray, best: &mut f64, out: &mut SceneTrace) {
        let tree = &self.trees[index as usize];
        if let Some((t, n)) = ray_z_cylinder(
            ray,
            tree.base.x,
            tree.base.y,
            tree.trunk_radius_m,
            self.ground_z,
            tree.trunk_top_z,
        ) && t > 0.0
            && t < *best
        {
            *best = t;
            out.opaque = Some(SurfaceHit {
                distance_m: t,
                point: ray.at(t),
                normal: n,
                surface: Surface::Trunk(index),
            });
        }
        if let Some((t_in, t_out)) = ray_ellipsoid(ray, &tree.crown_center, &tree.crown_radii)
            && out.n_spans < out.spans.len()
            && !out.spans[..out.n_spans].iter().any(|s| s.tree == index)
        {
            out.spans[out.n_spans] = CrownSpan {
                t_in,
                t_out,
                tree: index,
            };
            out.n_spans += 1;
        }
    }

    /// A foliage hit at distance `t` inside the crown of `tree`.
    pub fn foliage_hit(&self, ray: &Ray, tree: u32, t: f64) -> SurfaceHit {
        let tr = &self.trees[tree as usize];
        let point = ray.at(t);
        // Leaves are oriented at random: use the crown's outward normal
        // tilted towards the ray, the mean for a spherical leaf-angle
        // distribution.
        let n = (ellipsoid_normal(&point, &tr.crown_center, &tr.crown_radii) - ray.dir).normalize();
        SurfaceHit {
            distance_m: t,
            point,
            normal: n,
            surface: Surface::Foliage(tree),
        }
    }
}

#[cfg(test)]
mod tests;
