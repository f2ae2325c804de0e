//! Writes a simulated log to a directory and reports timing and sizes:
//! `cargo run --release -p uavcast-sim --example sim_to_dir -- DIR [SEED] [SECONDS] [DRONE] [night] [ros1]`.
//! The `uavcast sim` CLI is the supported front end; this is for measuring.

use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = std::path::PathBuf::from(args.first().map_or("sim-out", String::as_str));
    let seed = args.get(1).map_or(Ok(0), |s| s.parse())?;
    let seconds = args.get(2).map_or(Ok(20.0), |s| s.parse())?;
    let drone = args
        .get(3)
        .map_or(Ok(uavcast_sim::DroneType::Mavic2), |s| s.parse())?;
    let night = args.iter().any(|a| a == "night");
    let ros1 = args.iter().any(|a| a == "ros1");
    std::fs::create_dir_all(&dir)?;
    let config = uavcast_sim::SimConfig::cli(seed, seconds, drone, night, ros1);
    let start = Instant::now();
    let file = std::io::BufWriter::new(std::fs::File::create(dir.join("log.mcap"))?);
    let out = uavcast_sim::simulate(&config, file)?;
    let wall = start.elapsed().as_secs_f64();
    std::fs::write(dir.join("rig.yaml"), &out.rig_yaml)?;
    std::fs::write(dir.join("camchain.yaml"), &out.camchain_yaml)?;
    std::fs::write(dir.join("truth.json"), out.truth.to_json()?)?;
    println!(
        "{seconds} s log in {wall:.2} s wall ({:.3} s per log-second), {:.1} MB",
        wall / seconds,
        out.stats.log_bytes as f64 / 1e6
    );
    println!("{:#?}", out.stats);
    Ok(())
}
