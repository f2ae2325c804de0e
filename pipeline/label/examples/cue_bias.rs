//! Where the image cues sit about the drone's true projection, along its
//! image motion: for every frame where the drone is in the image and moves
//! faster than 20 px/s, each cue source's cue nearest the true pixel
//! (within 3 px plus half the drone's size; events against the
//! mid-interval pixel they observe), its offset along the motion and that
//! offset over the image speed — the clock error Algorithm 2 would take
//! for it if it held all log — next to the camera clock error the labeller
//! made. The last columns fit the along-motion offset by least squares on
//! the image speed (a clock offset, ms) and on the image speed over the 3-D
//! speed (a point a fixed distance ahead along the flight, m; a light on
//! the airframe), with the correlation of the two regressors: near 1 the
//! flight cannot tell them apart.
//!
//! ```text
//! cargo run --release -p uavcast-label --example cue_bias -- [--seconds S] CASE...
//! ```
//!
//! A CASE is `SEED:DRONE:day|night:ros1|ros2[:standard|compact|fine]`, as in the
//! `accuracy` example. The truth is used here for the report only.

#[path = "../tests/common/mod.rs"]
mod common;

use nalgebra::Vector2;
use uavcast_label::LabelConfig;
use uavcast_label::cues::CueSource;

fn main() {
    let (seconds, cases) = common::seconds_and_cases();
    println!("| seed | drone | light | camera clock error ms | source | cues | along-motion offset p50 px | across p50 px | along / image speed p50 ms | fit: clock ms | fit: lead m | corr | closing: cues, along p50 px | receding: cues, along p50 px |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (seed, drone, night, ros1, layout) in cases {
        let log = common::sim_on(layout, seed, seconds, drone, night, ros1);
        let out = common::label(&log, &LabelConfig { diagnostics: true, ..LabelConfig::default() });
        let Some(d) = out.diagnostics.as_ref() else { continue };
        let reference = out.summary.sensor_clocks.iter().find(|c| c.reference);
        let true_ms = reference.and_then(|c| log.truth.sensors.iter().find(|t| t.topic == c.topic)).map(|t| t.clock.offset_ns as f64 * 1e-6);
        let err_ms = true_ms.map_or(f64::NAN, |t| out.summary.camera_to_reference_ns as f64 * 1e-6 - t);
        let frames = &log.truth.frames;
        let camera_in_rig = log.rig.camera.rig_from_camera.translation.vector;
        for source in [CueSource::Orb, CueSource::Event, CueSource::Blob] {
            let (mut along, mut across, mut ms) = (Vec::new(), Vec::new(), Vec::new());
            // Along-motion offsets while the drone closes on the camera and while it recedes.
            let (mut closing, mut receding) = (Vec::new(), Vec::new());
            // Least squares of the along-motion offset on the image speed
            // (a clock offset) and on the image speed over the 3-D speed
            // (a point a fixed distance ahead along the flight).
            let (mut sxx, mut sxy, mut syy, mut sxr, mut syr) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for k in 1..frames.len().saturating_sub(1) {
                let (Some(p0), Some(p1), Some(p2)) = (frames[k - 1].pixel, frames[k].pixel, frames[k + 1].pixel) else { continue };
                if !frames[k].in_image {
                    continue;
                }
                let (p0, p1, p2) = (Vector2::from(p0), Vector2::from(p1), Vector2::from(p2));
                let dt = (frames[k + 1].timestamp_ns - frames[k - 1].timestamp_ns) as f64 * 1e-9;
                let v = (p2 - p0) / dt;
                if v.norm() < 20.0 {
                    continue;
                }
                let (truth, v) = match source {
                    CueSource::Event => ((p0 + p1) * 0.5, (p1 - p0) / ((frames[k].timestamp_ns - frames[k - 1].timestamp_ns) as f64 * 1e-9)),
                    _ => (p1, v),
                };
                let gate = 3.0 + 0.5 * frames[k].size_px.unwrap_or(0.0);
                let Some(c) = d.cues.get(k).into_iter().flatten().filter(|c| c.source == source).min_by(|a, b| {
                    (a.position_px - truth).norm().total_cmp(&(b.position_px - truth).norm())
                }) else {
                    continue;
                };
                let off = c.position_px - truth;
                if off.norm() > gate || v.norm() < 20.0 {
                    continue;
                }
                let dir = v.normalize();
                let a = off.dot(&dir);
                along.push(a);
                let velocity = nalgebra::Vector3::from(frames[k].velocity_mps);
                let to_camera = camera_in_rig - nalgebra::Vector3::from(frames[k].position_m);
                let radial = velocity.dot(&to_camera.normalize());
                if radial > 0.5 {
                    closing.push(a);
                } else if radial < -0.5 {
                    receding.push(a);
                }
                across.push(off.x * -dir.y + off.y * dir.x);
                ms.push(a / v.norm() * 1e3);
                let speed = velocity.norm().max(0.5);
                let (x, y) = (v.norm(), v.norm() / speed);
                sxx += x * x;
                sxy += x * y;
                syy += y * y;
                sxr += x * a;
                syr += y * a;
            }
            let n = along.len();
            let det = sxx * syy - sxy * sxy;
            let (clock_ms, lead_m) = if det.abs() > 1e-9 * sxx * syy { ((syy * sxr - sxy * syr) / det * 1e3, (sxx * syr - sxy * sxr) / det) } else { (f64::NAN, f64::NAN) };
            let corr = sxy / (sxx * syy).sqrt();
            println!(
                "| {seed} | {} | {} | {err_ms:.1} | {source:?} | {n} | {:.2} | {:.2} | {:.1} | {clock_ms:.1} | {lead_m:.3} | {corr:.3} | {} {:.2} | {} {:.2} |",
                drone.name(),
                if night { "night" } else { "day" },
                common::median(&mut along),
                common::median(&mut across),
                common::median(&mut ms),
                closing.len(),
                common::median(&mut closing),
                receding.len(),
                common::median(&mut receding)
            );
        }
    }
}
