//! LiDAR tests: drone returns against range, per-shot timing, range noise.

use super::*;
use crate::DroneType;
use crate::rng::{Stream, stream_rng};
use crate::scene::Scene;
use crate::trajectory::Flight;
use crate::world::test_support::{day, world};
use nalgebra::{Point3, Translation3, UnitQuaternion};

fn avia() -> Lidar {
    let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -30f64.to_radians());
    let clock = SensorClock {
        offset_ns: 87_000_000,
        drift_ppm: 20.0,
    };
    Lidar::new(
        "avia",
        ScanPattern::Avia,
        Isometry3::from_parts(Translation3::new(0.15, 0.0, 0.05), pitch),
        clock,
        stream_rng(9, Stream::Avia),
    )
}

/// Drone returns per scan counted geometrically: published points (in
/// the rig frame) within the airframe's bounding sphere, grown by the
/// range noise, of where the drone was at that point's own time.
fn drone_points(lidar: &Lidar, w: &World, scan: &LidarScan) -> usize {
    let margin = w.drone.bounding_radius_m + 0.08;
    scan.points
        .iter()
        .filter(|p| {
            let t =
                scan.start_s + f64::from(p.offset_ns) * 1e-9 * lidar.clock.reference_per_sensor_s();
            let q = lidar.rig_from_sensor
                * Point3::new(
                    f64::from(p.point_in_sensor[0]),
                    f64::from(p.point_in_sensor[1]),
                    f64::from(p.point_in_sensor[2]),
                );
            (q.coords - w.drone_state(t).position_m).norm() < margin
        })
        .count()
}

#[test]
fn drone_returns_fall_with_range_tens_at_10_m_about_none_at_80_m() {
    let mut means = Vec::new();
    for range in [10.0, 20.0, 40.0, 80.0] {
        let mut lidar = avia();
        // 4° left of and 3° below the Avia's boresight.
        let (az, el) = (4f64.to_radians(), 27f64.to_radians());
        let p = lidar.rig_from_sensor.translation.vector
            + Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * range;
        let w = world(
            Scene::empty(),
            Flight::straight(p, Vector3::zeros()),
            DroneType::Mavic2,
            day(),
        );
        let (mut total, mut labelled) = (0, 0);
        for k in 0..12 {
            let scan = lidar.scan(
                &w,
                crate::clocks::LOG_START_NS + 1_000_000_000 + k * LIDAR_PERIOD_NS,
            );
            total += drone_points(&lidar, &w, &scan);
            labelled += scan.points.iter().filter(|p| p.from_drone).count();
        }
        assert!(
            (labelled as f64 - total as f64).abs() <= 2.0 + 0.05 * total as f64,
            "labels {labelled} vs geometry {total} at {range} m"
        );
        means.push(total as f64 / 12.0);
    }
    eprintln!("Avia drone returns per scan at 10, 20, 40, 80 m: {means:?}");
    assert!(means.windows(2).all(|m| m[0] > m[1]), "{means:?}");
    assert!((10.0..100.0).contains(&means[0]), "at 10 m: {means:?}");
    assert!(means[3] < 1.5, "at 80 m: {means:?}");
}

#[test]
fn each_point_sees_the_drone_where_it_is_at_that_points_time() {
    let mut lidar = avia();
    // 15 m/s across the boresight at 12 m: 1.5 m per scan.
    let p = lidar.rig_from_sensor * Point3::new(12.0, -0.75, 0.0);
    let v = lidar.rig_from_sensor.rotation * Vector3::new(0.0, 15.0, 0.0);
    let w = world(
        Scene::empty(),
        Flight::straight(p.coords, v),
        DroneType::M300,
        day(),
    );
    let mut on_drone = Vec::new();
    for k in 0..4 {
        let scan = lidar.scan(&w, crate::clocks::LOG_START_NS + k * LIDAR_PERIOD_NS);
        for pt in scan.points.iter().filter(|p| p.from_drone) {
            let t = scan.start_s
                + f64::from(pt.offset_ns) * 1e-9 * lidar.clock.reference_per_sensor_s();
            let q = lidar.rig_from_sensor
                * Point3::new(
                    f64::from(pt.point_in_sensor[0]),
                    f64::from(pt.point_in_sensor[1]),
                    f64::from(pt.point_in_sensor[2]),
                );
            on_drone.push((
                (q.coords - w.drone_state(t).position_m).norm(),
                (q.coords - w.drone_state(scan.start_s).position_m).norm(),
            ));
        }
    }
    assert!(on_drone.len() > 40, "{}", on_drone.len());
    let r = w.drone.bounding_radius_m + 0.1;
    assert!(
        on_drone.iter().all(|(at_own_time, _)| *at_own_time < r),
        "a point is off the drone at its own time"
    );
    let far_from_start = on_drone
        .iter()
        .filter(|(_, at_start)| *at_start > r)
        .count();
    assert!(
        far_from_start > on_drone.len() / 4,
        "the drone did not move during the scans ({far_from_start})"
    );
}

#[test]
fn ground_returns_have_two_centimetre_range_noise_and_sky_returns_nothing() {
    let mut lidar = avia();
    let w = world(
        Scene::empty(),
        Flight::straight(Vector3::new(0.0, 0.0, 200.0), Vector3::zeros()),
        DroneType::Mavic2,
        day(),
    );
    let scan = lidar.scan(&w, crate::clocks::LOG_START_NS);
    assert!(scan.shots > 15_000);
    let origin = lidar.rig_from_sensor.translation.vector;
    // Range error along each beam: measured range minus the distance to
    // the ground plane along the same beam.
    let mut errors = Vec::new();
    for p in &scan.points {
        let q = Vector3::new(
            f64::from(p.point_in_sensor[0]),
            f64::from(p.point_in_sensor[1]),
            f64::from(p.point_in_sensor[2]),
        );
        let dir = lidar.rig_from_sensor.rotation * q.normalize();
        if dir.z < 0.0 {
            errors.push(q.norm() - (w.scene.ground_z - origin.z) / dir.z);
        }
    }
    let ground: Vec<f64> = errors.iter().copied().filter(|e| e.abs() < 0.2).collect();
    // Everything else is sunlight noise: a handful per scan.
    assert!(
        scan.points.len() - ground.len() < 10 && ground.len() > 500,
        "{} of {}",
        ground.len(),
        scan.points.len()
    );
    let mean = ground.iter().sum::<f64>() / ground.len() as f64;
    let sd = (ground.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / ground.len() as f64).sqrt();
    assert!(
        mean.abs() < 0.004 && (sd - RANGE_SIGMA_M).abs() < 0.003,
        "mean {mean} sd {sd}"
    );
}
