//! Scans seeds for their flight geometry without rendering (see
//! `uavcast_sim::flight_preview`): per seed, the nearest and farthest range
//! of the drone while it is in the image, and the seconds it spends in the
//! image nearer than 15 m and within 50 m.
//! `cargo run --release -p uavcast-sim --example flight_scan -- FROM TO DRONE [SECONDS]`

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        return Err("usage: flight_scan FROM TO DRONE [SECONDS]".into());
    }
    let (from, to): (u64, u64) = (args[0].parse()?, args[1].parse()?);
    let drone: uavcast_sim::DroneType = args[2].parse()?;
    let seconds: f64 = args.get(3).map_or(Ok(30.0), |s| s.parse())?;
    let step_s = 1.0 / 30.0;
    let times: Vec<f64> = (0..(seconds / step_s) as usize)
        .map(|i| (i as f64 + 0.5) * step_s)
        .collect();
    println!("seed\tmin_range_m\tmax_range_m\ts_within_15m\ts_within_50m");
    for seed in from..=to {
        let config = uavcast_sim::SimConfig::cli(seed, seconds, drone, false, false);
        let seen: Vec<_> = uavcast_sim::flight_preview(&config, &times)?
            .into_iter()
            .filter(|p| p.in_image)
            .collect();
        let (lo, hi) = seen.iter().fold((f64::INFINITY, 0f64), |(lo, hi), p| {
            (lo.min(p.range_m), hi.max(p.range_m))
        });
        let within = |r: f64| seen.iter().filter(|p| p.range_m < r).count() as f64 * step_s;
        println!(
            "{seed}\t{lo:.1}\t{hi:.1}\t{:.1}\t{:.1}",
            within(15.0),
            within(50.0)
        );
    }
    Ok(())
}
