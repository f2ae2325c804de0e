//! Ray-casting tests: walls, ground, crowns, agreement with brute force.

use super::*;
use crate::scene::BoxKind;

fn one_building() -> Scene {
    let b = BoxObject {
        kind: BoxKind::Building,
        center: Vector2::new(50.0, 0.0),
        cos_yaw: 1.0,
        sin_yaw: 0.0,
        half: Vector2::new(5.0, 10.0),
        height_m: 12.0,
        albedo: [0.5; 3],
        nir_reflectivity: 0.3,
    };
    let t = Tree {
        base: Vector2::new(20.0, 20.0),
        trunk_radius_m: 0.2,
        trunk_top_z: 2.0,
        crown_center: Vector3::new(20.0, 20.0, 3.0),
        crown_radii: Vector3::new(2.0, 2.0, 2.5),
        extinction_per_m: 1.0,
        foliage_albedo: [0.05, 0.1, 0.03],
    };
    Scene::with_objects(vec![b], vec![t])
}

#[test]
fn grid_trace_finds_walls_ground_and_crowns() {
    let s = one_building();
    let wall = s
        .trace(&Ray::new(Vector3::zeros(), Vector3::x()), 500.0)
        .opaque
        .unwrap();
    assert!((wall.distance_m - 45.0).abs() < 1e-9 && wall.normal.x < -0.99);
    let ground = s
        .trace(
            &Ray::new(Vector3::zeros(), Vector3::new(1.0, 1.0, -0.5).normalize()),
            500.0,
        )
        .opaque
        .unwrap();
    assert_eq!(ground.surface, Surface::Ground);
    assert!((ground.point.z + crate::scene::RIG_HEIGHT_M).abs() < 1e-9);
    let to_crown = (Vector3::new(20.0, 20.0, 3.0) - Vector3::zeros()).normalize();
    let tr = s.trace(&Ray::new(Vector3::zeros(), to_crown), 500.0);
    assert_eq!(tr.crowns().len(), 1);
    let chord = tr.crowns()[0].t_out - tr.crowns()[0].t_in;
    assert!(chord > 3.9 && chord < 5.1, "{chord}");
    assert!((tr.transmittance_to(&s, 1e9) - (-chord).exp()).abs() < 1e-12);
    let sky = s.trace(
        &Ray::new(Vector3::zeros(), Vector3::new(0.3, 0.0, 1.0).normalize()),
        500.0,
    );
    assert!(sky.opaque.is_none() && sky.crowns().is_empty());
}

#[test]
fn grid_agrees_with_brute_force() {
    let mut rng = crate::rng::stream_rng(5, crate::rng::Stream::Scene);
    let s = Scene::generate(&mut rng, 1);
    let brute = Scene::with_objects(s.boxes.clone(), s.trees.clone());
    for i in 0..3000 {
        let az = f64::from(i) * 0.0021;
        let el = (f64::from(i % 97) / 97.0 - 0.3) * 0.6;
        let ray = Ray::new(
            Vector3::zeros(),
            Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()),
        );
        let a = s.trace(&ray, 400.0);
        let mut best = 400.0f64;
        if ray.dir.z < 0.0 {
            best = best.min((s.ground_z - ray.origin.z) / ray.dir.z);
        }
        for id in 0..brute.boxes.len() as u32 {
            if let Some(h) = brute.hit_box(id, &ray) {
                best = best.min(h.distance_m);
            }
        }
        let mut crowns = 0;
        for t in &brute.trees {
            if let Some((d, _)) = ray_z_cylinder(
                &ray,
                t.base.x,
                t.base.y,
                t.trunk_radius_m,
                s.ground_z,
                t.trunk_top_z,
            ) {
                best = best.min(d);
            }
        }
        for t in &brute.trees {
            if ray_ellipsoid(&ray, &t.crown_center, &t.crown_radii)
                .is_some_and(|(t_in, _)| t_in < best)
            {
                crowns += 1;
            }
        }
        let expected = (best < 400.0).then_some(best);
        match (expected, a.opaque.map(|h| h.distance_m)) {
            (Some(e), Some(g)) => assert!((e - g).abs() < 1e-6, "ray {i}: {e} vs {g}"),
            (None, None) => {}
            (e, g) => panic!("ray {i}: brute force {e:?}, grid {g:?}"),
        }
        assert_eq!(a.crowns().len(), crowns, "ray {i}");
    }
}
