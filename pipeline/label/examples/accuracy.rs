//! Per-seed accuracy figures of the labeller and its `--no-align` ablation
//! on simulated logs, as the Markdown table of `RESULTS.md`:
//!
//! ```text
//! cargo run --release -p uavcast-label --example accuracy -- [--seconds S] [--no-tknn] [--no-bearings] [--tracklets] [--bearing-gap] [--clock-extrapolate S] [--jerk-psd Q] [--steady-psd Q] [--mode-switch S] [--centroid-sigma F] [--max-clock-offset S] [--no-partial-view] [--tau M/S] [--skip-no-align] [--no-edges] [--sensors NAME,...] [CASE...]
//! ```
//!
//! A CASE is `SEED:DRONE:day|night:ros1|ros2[:standard|compact|fine]` (e.g.
//! `4:mavic2:day:ros2`; the last field is the simulated rig, `RigLayout`);
//! without cases a default set runs (every drone, day and night, ROS 1 and
//! ROS 2). Figures: 2-D error (median, p90, px) against the true projection
//! of the true position; 3-D position and velocity errors within 50 m;
//! coverage of the frames where the drone is visible within 50 m (and of
//! those some range sensor also returned from within ±0.3 s); labels on
//! frames where the drone is not visible; the camera rotation error (angle
//! of estimated · true⁻¹) and the camera clock error; the `--no-align`
//! median. `--no-bearings` labels without the image bearings in the tracks
//! (`LabelConfig::bearings`), the ablation of that step; `--tracklets` and
//! `--bearing-gap` turn on the session-15 experiment (image tracklets in
//! the bearings; labels only within 0.1 s of a bearing where the range
//! sensors alone are too coarse). `--clock-extrapolate S` sets
//! `LabelConfig::clock_extrapolate_s` (0: range-sensor clocks from the
//! reference tracks' spans alone). `--jerk-psd`, `--steady-psd` and
//! `--mode-switch` set the kinematics (`LabelConfig::jerk_psd_m2_per_s5`,
//! `steady_jerk_psd_m2_per_s5` — 0: one mode — and `mode_switch_s`);
//! `--centroid-sigma` the label σ floor (`centroid_sigma_fraction`);
//! `--max-clock-offset` the clock search's reach (`max_clock_offset_s`);
//! `--no-partial-view` leaves the tracks unrefitted with the partial-view
//! floor (`partial_view_floor`, session 19). The
//! stderr line of each case also gives the fraction of labels within 50 m
//! whose 3-D error is within twice their claimed σ. `--skip-no-align`
//! leaves the `--no-align` run out (its column reads NaN); `--no-edges`
//! aligns without the rotation from static structure (Algorithm 2 alone). `--sensors`
//! keeps only the named range sensors of the rig (e.g. `avia`): a rig with
//! fewer LiDARs or no radar. The truth
//! (`SimTruth`) is used here for scoring only.

#[path = "../tests/common/mod.rs"]
mod common;

use uavcast_label::LabelConfig;
use uavcast_sim::{DroneType, RigLayout};

struct Case {
    seed: u64,
    drone: DroneType,
    night: bool,
    ros1: bool,
    rig_layout: RigLayout,
}

fn parse_case(s: &str) -> Result<Case, String> {
    let (seed, drone, night, ros1, rig_layout) = common::parse_case(s)?;
    Ok(Case { seed, drone, night, ros1, rig_layout })
}

/// The number after a flag, or `usage` on stderr and exit code 2.
fn number(args: &mut impl Iterator<Item = String>, usage: &str) -> f64 {
    args.next().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
        eprintln!("{usage}");
        std::process::exit(2)
    })
}

fn main() {
    let mut seconds = 14.0;
    let mut no_tknn = false;
    let mut config = LabelConfig::default();
    let mut sensors: Option<Vec<String>> = None;
    let mut skip_no_align = false;
    let mut cases = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seconds" => match args.next().and_then(|s| s.parse().ok()) {
                Some(s) => seconds = s,
                None => {
                    eprintln!("--seconds needs a number");
                    std::process::exit(2);
                }
            },
            "--no-tknn" => no_tknn = true,
            "--skip-no-align" => skip_no_align = true,
            "--no-edges" => config.edge_alignment = false,
            "--sensors" => match args.next() {
                Some(s) => sensors = Some(s.split(',').map(str::to_string).collect()),
                None => {
                    eprintln!("--sensors needs a comma-separated list of range sensor names");
                    std::process::exit(2);
                }
            },
            "--no-bearings" => config.bearings = false,
            // The session-15 experiment (off by default): image tracklets
            // in the bearings, and labels only near a bearing where the
            // range sensors alone are too coarse.
            "--tracklets" => config.bearing_tracklet_min_points = 8,
            "--bearing-gap" => config.bearing_max_gap_s = 0.1,
            // Session 16: range-sensor clocks timed against extrapolated
            // reference tracks; 0 gives the earlier within-span estimate.
            "--clock-extrapolate" => config.clock_extrapolate_s = number(&mut args, "--clock-extrapolate needs a number of seconds"),
            "--jerk-psd" => config.jerk_psd_m2_per_s5 = number(&mut args, "--jerk-psd needs m²/s⁵"),
            "--steady-psd" => config.steady_jerk_psd_m2_per_s5 = number(&mut args, "--steady-psd needs m²/s⁵ (0: one mode)"),
            "--centroid-sigma" => config.centroid_sigma_fraction = number(&mut args, "--centroid-sigma needs a fraction of the drone's size"),
            "--mode-switch" => config.mode_switch_s = number(&mut args, "--mode-switch needs seconds"),
            "--max-clock-offset" => config.max_clock_offset_s = number(&mut args, "--max-clock-offset needs seconds"),
            "--no-partial-view" => config.partial_view_floor = false,
            "--tau" => config.tknn_tau_mps = number(&mut args, "--tau needs m/s"),
            other => match parse_case(other) {
                Ok(c) => cases.push(c),
                Err(e) => {
                    eprintln!("{e}");
                    std::process::exit(2);
                }
            },
        }
    }
    if cases.is_empty() {
        let default = [
            "4:mavic2:day:ros2",
            "6:mavic3:day:ros1",
            "8:phantom4:night:ros2",
            "11:m300:night:ros1",
            "5:mavic2:day:ros2",
            "3:mavic3:night:ros2",
            "7:phantom4:day:ros1",
            "9:m300:day:ros2",
            "12:mavic2:night:ros1",
        ];
        cases = default.iter().map(|s| parse_case(s).expect("default case")).collect();
    }
    let mut flag = if config.bearings { String::new() } else { " --no-bearings".to_string() };
    if !config.edge_alignment {
        flag += " --no-edges";
    }
    if let Some(keep) = &sensors {
        flag += &format!(" --sensors {}", keep.join(","));
    }
    println!("{seconds} s logs, `cargo run --release -p uavcast-label --example accuracy -- --seconds {seconds}{flag} CASES`");
    println!();
    println!(
        "| seed | drone | light | ros | labels | median px | p90 px | 3-D median m | vel median m/s | coverage % (observable %) | not-visible labels | rotation err ° | camera clock err ms | no-align median px | label s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for case in &cases {
        let mut log = common::sim_on(case.rig_layout, case.seed, seconds, case.drone, case.night, case.ros1);
        if let Some(keep) = &sensors {
            common::keep_range_sensors(&mut log, keep);
            if log.rig.range_sensors().count() != keep.len() {
                eprintln!("--sensors {}: the rig's range sensors are {:?}", keep.join(","), log.truth.sensors.iter().map(|s| &s.name).collect::<Vec<_>>());
                std::process::exit(2);
            }
        }
        let t = std::time::Instant::now();
        let out = common::label(&log, &config);
        let wall = t.elapsed().as_secs_f64();
        let f = common::figures(&log, &out);
        let edge_error_deg = out.summary.edge_candidate.as_ref().map(|r| common::rotation_error_deg(&log, r));
        let naive = if skip_no_align {
            common::Figures { median_px: f64::NAN, ..common::Figures::default() }
        } else {
            common::figures(&log, &common::label(&log, &LabelConfig { align: false, ..config.clone() }))
        };
        eprintln!(
            "seed {} {} full: {} | clock σ {:.1} ms (profile depth {:.0}, determined {}), rotation σ {:.3}° | spread {:.0}° | edge {:?} (candidate err {:?}°, jackknife σ {:.3}°, points {}, gain {:.2}, sharpness {:.3}) | align matched {}/{} loss {:.2}→{:.2} | rejected {:?}",
            case.seed,
            case.drone.name(),
            f.line(),
            out.summary.camera_offset_sigma_ns * 1e-6,
            out.summary.align_profile_depth,
            out.summary.camera_clock_determined,
            out.summary.rotation_correction.as_ref().map_or(f64::NAN, |r| r.sigma_deg),
            out.summary.align_observed_spread_deg,
            out.summary.edge_rotation.as_ref().map(|r| r.angle_deg),
            edge_error_deg,
            out.summary.edge_jackknife_sigma_deg,
            out.summary.edge_points,
            out.summary.edge_score_gain,
            out.summary.edge_sharpness,
            out.summary.align_frames_matched,
            out.summary.align_frames_considered,
            out.summary.align_loss_initial,
            out.summary.align_loss_final,
            out.summary.rejected,
        );
        if !skip_no_align {
            eprintln!("seed {} {} no-align: {}", case.seed, case.drone.name(), naive.line());
        }
        if no_tknn {
            let plain = common::figures(&log, &common::label(&log, &LabelConfig { temporal_knn: false, ..config.clone() }));
            eprintln!("seed {} {} no-tknn: {}", case.seed, case.drone.name(), plain.line());
        }
        println!(
            "| {}{} | {} | {} | {} | {} | {:.2} | {:.2} | {:.3} | {:.3} | {:.1} ({:.1}) | {} | {:.3} | {:.1} | {:.2} | {wall:.1} |",
            case.seed,
            if case.rig_layout == RigLayout::Standard { String::new() } else { format!(" ({} rig)", case.rig_layout) },
            case.drone.name(),
            if case.night { "night" } else { "day" },
            if case.ros1 { "ros1" } else { "ros2" },
            f.labels,
            f.median_px,
            f.p90_px,
            f.median_pos_m,
            f.median_vel_mps,
            100.0 * f.coverage,
            100.0 * f.observable_coverage,
            f.labels_not_visible,
            f.rotation_error_deg,
            f.camera_offset_error_ms,
            naive.median_px,
        );
    }
}
