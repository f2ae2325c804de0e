//! Surface materials, one function for every sensor: linear-RGB albedo for
//! the camera, 905 nm reflectivity for the LiDARs, emission for lit windows
//! at night. Ground: grass with paved patches (a large-scale noise map) and
//! fine grain; buildings: walls, roofs and a window grid (3.2 m floors,
//! some windows lit); trunks and foliage. Textures are band-limited to the
//! sample's footprint (a pixel's or a beam's), as the sensor averages them.

use nalgebra::Vector3;

use crate::rng::{fbm, hash3, unit};
use crate::scene::{BoxKind, BoxObject, Material, Scene, Surface, SurfaceHit};

impl Scene {
    /// Surface properties at a hit, averaged over a footprint of
    /// `footprint_m` (a pixel's or a beam's size on the surface).
    pub fn material(&self, hit: &SurfaceHit, footprint_m: f64) -> Material {
        let p = &hit.point;
        match hit.surface {
            Surface::Ground => {
                // Grass with paved patches; the patch map is shared by the
                // camera and the LiDAR.
                let patch = fbm(
                    self.texture_key,
                    p.x / 45.0,
                    p.y / 45.0,
                    3,
                    footprint_m / 45.0,
                );
                let grain = 0.8
                    + 0.4
                        * fbm(
                            self.texture_key ^ 0xA5,
                            p.x / 1.7,
                            p.y / 1.7,
                            3,
                            footprint_m / 1.7,
                        ) as f32;
                let (albedo, nir) = if patch > 0.62 {
                    ([0.17, 0.17, 0.16], 0.18)
                } else {
                    ([0.06, 0.10, 0.035], 0.42)
                };
                Material {
                    albedo: albedo.map(|c| c * grain),
                    nir_reflectivity: nir * f64::from(grain),
                    night_emission: [0.0; 3],
                }
            }
            Surface::Wall(i) | Surface::Roof(i) => {
                let b = &self.boxes[i as usize];
                let k = if matches!(hit.surface, Surface::Roof(_)) {
                    0.7
                } else {
                    1.0
                };
                Material {
                    albedo: b.albedo.map(|c| c * k),
                    nir_reflectivity: b.nir_reflectivity * f64::from(k),
                    night_emission: [0.0; 3],
                }
            }
            Surface::Window(i) => {
                // One lit/dark draw per window: floor index and column index
                // along the facade.
                let b = &self.boxes[i as usize];
                let (l, n) = (b.to_local(p), b.dir_to_local(&hit.normal));
                let along = if n.x.abs() > 0.5 { l.y } else { l.x };
                let face = if n.x.abs() > 0.5 {
                    n.x.signum() as i64
                } else {
                    2 * n.y.signum() as i64
                };
                let floor = ((l.z - self.ground_z) / 3.2).floor() as i64;
                let column = ((along + 100.0) / 2.8).floor() as i64;
                let lit = unit(hash3(
                    self.texture_key ^ u64::from(i) ^ ((face as u64) << 40),
                    floor,
                    column,
                ));
                let e = if lit < 0.3 {
                    [1.2e-3, 0.9e-3, 0.5e-3]
                } else {
                    [0.0; 3]
                };
                Material {
                    albedo: [0.03, 0.035, 0.045],
                    nir_reflectivity: 0.05,
                    night_emission: e,
                }
            }
            Surface::Trunk(_) => Material {
                albedo: [0.09, 0.06, 0.04],
                nir_reflectivity: 0.3,
                night_emission: [0.0; 3],
            },
            Surface::Foliage(i) => {
                let t = &self.trees[i as usize];
                let v = 0.75
                    + 0.5
                        * fbm(
                            self.texture_key ^ 0x7E,
                            p.x / 0.8,
                            p.z / 0.8 + p.y / 0.8,
                            2,
                            footprint_m / 0.8,
                        ) as f32;
                Material {
                    albedo: t.foliage_albedo.map(|c| c * v),
                    nir_reflectivity: 0.45,
                    night_emission: [0.0; 3],
                }
            }
        }
    }

    /// Whether a wall point of a building is a window (3.2 m floors,
    /// 1.5 m × 1.4 m windows every 2.8 m; ground floor solid).
    pub fn is_window(
        &self,
        b: &BoxObject,
        local: &Vector3<f64>,
        normal_local: &Vector3<f64>,
    ) -> bool {
        if b.kind != BoxKind::Building {
            return false;
        }
        let h = local.z - self.ground_z;
        let along = if normal_local.x.abs() > 0.5 {
            local.y
        } else {
            local.x
        };
        let fh = h.rem_euclid(3.2);
        let fa = (along + 100.0).rem_euclid(2.8);
        h > 3.2 && h < b.height_m - 0.8 && (0.9..2.3).contains(&fh) && (0.6..2.1).contains(&fa)
    }
}
