//! `uavcast sim --out DIR [--seed N] [--seconds S] [--drone …] [--night] [--ros1]`
//! (and, beyond the contract, `--rig-layout standard|compact|fine`):
//! writes `DIR/log.mcap`, `DIR/rig.yaml`, `DIR/camchain.yaml` and, beyond the
//! contract, `DIR/truth.json` (the simulator's hidden truth: true camera
//! extrinsic, clock offsets, per-frame drone state) for tests and evaluation.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use uavcast_sim::{DroneType, RigLayout, SimConfig};

use crate::progress::Progress;

#[derive(clap::Args, Debug)]
pub struct SimArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Master seed: the same seed writes the same bytes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Log length, seconds.
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Airframe: mavic2, mavic3, phantom4 or m300.
    #[arg(long, default_value = "mavic2")]
    drone: String,
    /// Night: dark, noisy, low contrast; the drone's LEDs are the cue.
    #[arg(long)]
    night: bool,
    /// Write ROS 1 (`ros1`) messages instead of ROS 2 (`cdr`).
    #[arg(long)]
    ros1: bool,
    /// Beyond the contract: the rig, `standard` (a 1280×720 fisheye tilted
    /// 35° up; what the default model was trained on), `compact` (a
    /// 1024×768 fisheye of coarser pixels, other sensor poses) or `fine`
    /// (a 1920×1200 fisheye of finer pixels, other poses).
    #[arg(long, default_value = "standard")]
    rig_layout: String,
}

pub fn run(args: &SimArgs) -> anyhow::Result<()> {
    let drone: DroneType = args.drone.parse().map_err(|e| anyhow::anyhow!("--drone: {e}"))?;
    let rig_layout: RigLayout = args.rig_layout.parse().map_err(|e| anyhow::anyhow!("--rig-layout: {e}"))?;
    let config = SimConfig { rig_layout, ..SimConfig::cli(args.seed, args.seconds, drone, args.night, args.ros1) };
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let log_path = args.out.join("log.mcap");
    let file = File::create(&log_path).with_context(|| format!("creating {}", log_path.display()))?;
    let started = Instant::now();
    let mut progress = Progress::new("sim");
    let outputs = uavcast_sim::simulate_with_progress(&config, BufWriter::new(file), |f| progress.update(f, ""))
        .context("simulating")?;
    progress.finish();
    let write = |name: &str, text: &str| {
        let path = args.out.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
    };
    write("rig.yaml", &outputs.rig_yaml)?;
    write("camchain.yaml", &outputs.camchain_yaml)?;
    write("truth.json", &serde_json::to_string(&outputs.truth)?)?;
    let size_mb = std::fs::metadata(&log_path).map(|m| m.len() as f64 / 1e6).unwrap_or(f64::NAN);
    let wall_s = started.elapsed().as_secs_f64();
    eprintln!(
        "sim: wrote {} ({size_mb:.1} MB, {:.1} s of {} {}, seed {}, {} rig) in {wall_s:.1} s ({:.2} s per log-second)",
        log_path.display(),
        args.seconds,
        if args.night { "night" } else { "day" },
        drone,
        args.seed,
        rig_layout,
        wall_s / args.seconds.max(1e-9),
    );
    Ok(())
}
