//! Per-seed accuracy figures of the labeller and its ablations on simulated
//! logs, as a table for reports:
//!
//! ```text
//! cargo run --release -p uavcast-label --example accuracy -- [SECONDS] [SEED...]
//! ```
//!
//! Every seed runs day and night, ROS 2 and ROS 1 alternately, cycling
//! through the four drone types. Figures: 2-D error (median, p90, px) against
//! the true projection of the true position; 3-D position and velocity
//! errors within 50 m; coverage of the frames where the drone is visible
//! within 50 m, and of those that some range sensor also saw; camera
//! rotation and clock errors; the same for `--no-align` and `--no-tknn`.

#[path = "../tests/common/mod.rs"]
mod common;

use uavcast_label::LabelConfig;
use uavcast_sim::DroneType;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seconds: f64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(20.0);
    let seeds: Vec<u64> = if args.len() > 1 { args[1..].iter().filter_map(|s| s.parse().ok()).collect() } else { (1..=8).collect() };
    println!("{seconds} s logs; seeds {seeds:?}");
    for (i, &seed) in seeds.iter().enumerate() {
        let drone = DroneType::ALL[i % 4];
        for night in [false, true] {
            let ros1 = (i + usize::from(night)) % 2 == 1;
            let log = common::sim(seed, seconds, drone, night, ros1);
            let name = format!(
                "seed {seed:3} {:8} {:5} {}",
                drone.name(),
                if night { "night" } else { "day" },
                if ros1 { "ros1" } else { "ros2" }
            );
            let t = std::time::Instant::now();
            let out = common::label(&log, &LabelConfig::default());
            let wall = t.elapsed().as_secs_f64();
            let f = common::figures(&log, &out);
            println!("{name} full      {} | spread {:.0}° | {wall:.1} s", f.line(), out.summary.align_observed_spread_deg);
            let naive = common::figures(&log, &common::label(&log, &LabelConfig { align: false, ..LabelConfig::default() }));
            println!("{name} no-align  {}", naive.line());
            let plain = common::figures(&log, &common::label(&log, &LabelConfig { temporal_knn: false, ..LabelConfig::default() }));
            println!("{name} no-tknn   {}", plain.line());
        }
    }
}
