//! Radar tests: detection against range, RCS and walls; clutter.

use super::*;
use crate::DroneType;
use crate::rng::{Stream, stream_rng};
use crate::scene::{BoxKind, BoxObject, Scene};
use crate::trajectory::Flight;
use crate::world::test_support::{day, world};
use nalgebra::{Translation3, UnitQuaternion, Vector2};

fn radar() -> Radar {
    let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -10f64.to_radians());
    Radar::new(
        Isometry3::from_parts(Translation3::new(0.18, 0.0, -0.12), pitch),
        SensorClock::REFERENCE,
        stream_rng(4, Stream::Radar),
    )
}

/// Share of frames with a detection on the drone, and the mean position
/// error of those detections, for a drone hovering at `p`.
fn detect(scene: Scene, drone: DroneType, p: Vector3<f64>) -> (f64, f64) {
    let mut r = radar();
    let w = world(scene, Flight::straight(p, Vector3::zeros()), drone, day());
    let (mut hit, mut err, mut n) = (0usize, 0.0, 0usize);
    for k in 0..150 {
        let f = r.frame(&w, crate::clocks::LOG_START_NS + k * RADAR_PERIOD_NS);
        let on: Vec<&RadarPoint> = f.points.iter().filter(|q| q.from_drone).collect();
        hit += usize::from(!on.is_empty());
        for q in on {
            let rig = r.rig_from_sensor
                * nalgebra::Point3::new(
                    f64::from(q.point_in_sensor[0]),
                    f64::from(q.point_in_sensor[1]),
                    f64::from(q.point_in_sensor[2]),
                );
            err += (rig.coords - p).norm();
            n += 1;
        }
    }
    (
        hit as f64 / 150.0,
        if n > 0 { err / n as f64 } else { f64::NAN },
    )
}

#[test]
fn detection_falls_with_range_and_rcs_and_stops_behind_walls() {
    let p = |r: f64| Vector3::new(r * 0.98, r * 0.1, r * 0.17);
    let (near, near_err) = detect(Scene::empty(), DroneType::Mavic2, p(20.0));
    let (far, _) = detect(Scene::empty(), DroneType::Mavic2, p(100.0));
    let (far_big, _) = detect(Scene::empty(), DroneType::M300, p(100.0));
    assert!(near > 0.9, "{near}");
    assert!(
        far < 0.25 && far_big > far + 0.3,
        "mavic {far}, m300 {far_big}"
    );
    // Angular noise (1.2° az, 3° el) dominates the position error: about
    // a metre at 20 m.
    assert!(near_err > 0.2 && near_err < 2.0, "{near_err}");
    let wall = BoxObject {
        kind: BoxKind::Building,
        center: Vector2::new(12.0, 1.0),
        cos_yaw: 1.0,
        sin_yaw: 0.0,
        half: Vector2::new(1.0, 10.0),
        height_m: 20.0,
        albedo: [0.5; 3],
        nir_reflectivity: 0.3,
    };
    let (hidden, _) = detect(
        Scene::with_objects(vec![wall], vec![]),
        DroneType::M300,
        p(20.0),
    );
    assert_eq!(hidden, 0.0);
}

#[test]
fn clutter_comes_from_the_scene_and_a_few_false_alarms() {
    let mut r = radar();
    let sky = world(
        Scene::empty(),
        Flight::straight(Vector3::new(-50.0, 0.0, 20.0), Vector3::zeros()),
        DroneType::Mavic2,
        day(),
    );
    let n_open: usize = (0..100)
        .map(|k| {
            r.frame(&sky, crate::clocks::LOG_START_NS + k * RADAR_PERIOD_NS)
                .points
                .len()
        })
        .sum();
    let mut rng = stream_rng(2, Stream::Scene);
    let city = world(
        Scene::generate(&mut rng, 2),
        Flight::straight(Vector3::new(-50.0, 0.0, 20.0), Vector3::zeros()),
        DroneType::Mavic2,
        day(),
    );
    let n_city: usize = (0..100)
        .map(|k| {
            r.frame(&city, crate::clocks::LOG_START_NS + k * RADAR_PERIOD_NS)
                .points
                .len()
        })
        .sum();
    // Open field: ground clutter near the radar and ~1.5 false alarms.
    assert!(n_open > 100 && n_open < 800, "{n_open}");
    assert!(n_city > n_open, "{n_city} vs {n_open}");
}
