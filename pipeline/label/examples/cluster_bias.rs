//! Where a drone's range-sensor clusters sit about its true centre: for
//! every cluster within 1.5 m of the truth (after static removal, at the
//! cluster's true time), its offset split along the sensor's ray (positive:
//! beyond the centre, away from the sensor) and across it, per sensor, with
//! the cluster's extent. A LiDAR sees the airframe's near surface only, so
//! its centroid may sit short of the centre along the ray.
//!
//! ```text
//! cargo run --release -p uavcast-label --example cluster_bias -- [--seconds S] CASE...
//! ```
//!
//! A CASE is `SEED:DRONE:day|night:ros1|ros2[:standard|compact|fine]`, as in the
//! `accuracy` example.
//! The truth is used here for the report only.

#[path = "../tests/common/mod.rs"]
mod common;

use nalgebra::Vector3;
use uavcast_label::LabelConfig;

fn main() {
    let (seconds, cases) = common::seconds_and_cases();
    println!("| seed | drone | sensor | clusters | points p50 | extent p50 m | along-ray p50 m | along / extent p50 | across p50 m | |offset| p50 m |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (seed, drone, night, ros1, layout) in cases {
        let log = common::sim_on(layout, seed, seconds, drone, night, ros1);
        let data = uavcast_label::ingest::read_range_data(
            std::io::Cursor::new(&log.bytes[..]),
            log.bytes.len() as u64,
            &log.rig,
            &LabelConfig::default(),
            &mut |_| {},
        )
        .expect("the simulated log reads");
        let sensors: Vec<_> = log.rig.range_sensors().collect();
        let truth_at = |t_ns: i64| {
            let f = &log.truth.frames;
            let i = f.partition_point(|x| x.timestamp_ns < t_ns).clamp(1, f.len() - 1);
            let (a, b) = (&f[i - 1], &f[i]);
            let w = ((t_ns - a.timestamp_ns) as f64 / (b.timestamp_ns - a.timestamp_ns).max(1) as f64).clamp(0.0, 1.0);
            Vector3::from(a.position_m) * (1.0 - w) + Vector3::from(b.position_m) * w
        };
        for (s, sensor) in sensors.iter().enumerate() {
            let Some(clock) = log.truth.sensors.iter().find(|t| t.name == sensor.name).map(|t| t.clock) else { continue };
            let origin = sensor.rig_from_sensor.translation.vector;
            let (mut along, mut across, mut ratio, mut extent, mut norm, mut points) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for c in data.clusters.iter().filter(|c| c.sensor_index == s) {
                let t_cam_ns = data.epoch_ns + (c.sensor_time_s * 1e9) as i64 - clock.offset_ns;
                let truth = truth_at(t_cam_ns);
                let d = c.centroid_in_rig - truth;
                if d.norm() > 1.5 {
                    continue;
                }
                let ray = (truth - origin).normalize();
                let a = d.dot(&ray);
                along.push(a);
                across.push((d - ray * a).norm());
                ratio.push(if c.extent_m > 0.0 { a / c.extent_m } else { f64::NAN });
                extent.push(c.extent_m);
                norm.push(d.norm());
                points.push(c.points.len() as f64);
            }
            let n = along.len();
            if n == 0 {
                continue;
            }
            ratio.retain(|r| r.is_finite());
            println!(
                "| {seed} | {} | {} | {n} | {:.0} | {:.2} | {:.3} | {:.2} | {:.3} | {:.3} |",
                drone.name(),
                sensor.name,
                common::median(&mut points),
                common::median(&mut extent),
                common::median(&mut along),
                common::median(&mut ratio),
                common::median(&mut across),
                common::median(&mut norm)
            );
        }
    }
}
