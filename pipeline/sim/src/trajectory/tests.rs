//! Flight planning tests: boundary conditions, limits, envelope, hovers and turns, robustness.

use super::*;
use crate::DroneType;
use crate::drone::DroneModel;
use crate::rng::{Stream, stream_rng};
use crate::scene::Scene;

#[test]
fn quintic_meets_its_boundary_conditions() {
    let (p0, v0, a0) = (
        Vector3::new(1.0, 2.0, 3.0),
        Vector3::new(1.0, 0.0, -1.0),
        Vector3::new(0.0, 0.5, 0.0),
    );
    let (p1, v1, a1) = (
        Vector3::new(10.0, -4.0, 8.0),
        Vector3::new(0.0, 2.0, 0.0),
        Vector3::new(0.3, 0.0, 0.1),
    );
    let seg = Segment {
        t0_s: 0.0,
        duration_s: 3.0,
        c: quintic(p0, v0, a0, p1, v1, a1, 3.0),
        yaw0: 0.0,
        yaw1: 0.0,
    };
    let [p, v, a] = seg.eval(3.0);
    assert!((p - p1).norm() < 1e-12 && (v - v1).norm() < 1e-12 && (a - a1).norm() < 1e-12);
}

#[test]
fn flights_respect_envelope_limits_and_are_continuous() {
    for (seed, drone) in [
        (1, DroneType::Mavic2),
        (2, DroneType::M300),
        (3, DroneType::Phantom4),
        (4, DroneType::Mavic3),
    ] {
        let scene = Scene::generate(&mut stream_rng(seed, Stream::Scene), seed);
        let model = DroneModel::new(drone);
        let flight =
            Flight::plan(&model, &scene, 30.0, &mut stream_rng(seed, Stream::Flight)).unwrap();
        let (mut vmax, mut amax) = (0.0f64, 0.0f64);
        let mut prev = flight.state(0.0);
        for i in 1..=3000 {
            let t = f64::from(i) * 0.01;
            let s = flight.state(t);
            // continuity of position and velocity at 10 ms
            assert!(
                (s.position_m - prev.position_m).norm() < 0.2,
                "{drone} jump at {t}"
            );
            assert!(
                (s.velocity_mps - prev.velocity_mps).norm() < 0.1,
                "{drone} velocity jump at {t}"
            );
            assert!(
                !scene.is_near_obstacle(&s.position_m, 1.0),
                "{drone} too close to an obstacle at {t}"
            );
            let alt = s.position_m.z - scene.ground_z;
            assert!(
                (2.0..45.0).contains(&alt) && s.position_m.norm() > 5.5,
                "{drone} outside envelope at {t}"
            );
            vmax = vmax.max(s.velocity_mps.xy().norm());
            amax = amax.max(s.acceleration_mps2.norm());
            assert!(
                s.velocity_mps.z < model.dims.max_ascent_mps
                    && -s.velocity_mps.z < model.dims.max_descent_mps
            );
            // thrust axis along a + g
            let up = s.world_from_body * Vector3::z();
            assert!(
                (up - (s.acceleration_mps2 + Vector3::z() * GRAVITY_MPS2).normalize()).norm()
                    < 1e-9
            );
            prev = s;
        }
        assert!(
            vmax <= model.dims.max_speed_mps.min(15.0) + 1e-6 && vmax > 3.0,
            "{drone} vmax {vmax}"
        );
        assert!(
            amax <= model.dims.max_accel_mps2 + 1e-6 && amax > 1.0,
            "{drone} amax {amax}"
        );
    }
}

#[test]
fn flights_hover_turn_sharply_and_vary_their_speed() {
    let (mut hover, mut total, mut sharp, mut fast) = (0usize, 0usize, 0usize, 0usize);
    for seed in 0..6 {
        let scene = Scene::generate(&mut stream_rng(seed, Stream::Scene), seed);
        let model = DroneModel::new(DroneType::Mavic2);
        let flight =
            Flight::plan(&model, &scene, 60.0, &mut stream_rng(seed, Stream::Flight)).unwrap();
        for i in 0..600 {
            let t = f64::from(i) * 0.1;
            let a = flight.state(t);
            let speed = a.velocity_mps.norm();
            total += 1;
            hover += usize::from(speed < 0.5);
            fast += usize::from(speed > 8.0);
            // turning faster than 45°/s while moving at over 2 m/s
            if speed > 2.0
                && a.velocity_mps.cross(&a.acceleration_mps2).norm() / (speed * speed)
                    > 45f64.to_radians()
            {
                sharp += 1;
            }
        }
    }
    let hover_share = hover as f64 / total as f64;
    assert!((0.03..0.5).contains(&hover_share), "hovering {hover_share}");
    assert!(fast > total / 20, "fast {fast} of {total}");
    assert!(sharp > total / 100, "sharp turns {sharp} of {total}");
}

#[test]
fn planning_succeeds_across_seeds_and_airframes() {
    for seed in 0..400 {
        let scene = Scene::generate(&mut stream_rng(seed, Stream::Scene), seed);
        for drone in DroneType::ALL {
            let model = DroneModel::new(drone);
            let plan = Flight::plan(&model, &scene, 30.0, &mut stream_rng(seed, Stream::Flight));
            assert!(plan.is_ok(), "seed {seed} {drone}: {:?}", plan.err());
        }
    }
}
