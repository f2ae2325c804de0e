//! Exploration run (ignored): prints what the labeller sees on one log.
mod common;

use uavcast_label::LabelConfig;
use uavcast_sim::DroneType;

#[test]
#[ignore]
fn explore() {
    let seed: u64 = std::env::var("SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let secs: f64 = std::env::var("SECS").ok().and_then(|s| s.parse().ok()).unwrap_or(6.0);
    let night = std::env::var("NIGHT").is_ok();
    let t0 = std::time::Instant::now();
    let log = common::sim_cached(std::path::Path::new("/tmp/uavcast_label_explore"), seed, secs, DroneType::Mavic2, night, false);
    eprintln!("sim {:?}, {} bytes", t0.elapsed(), log.bytes.len());
    let t0 = std::time::Instant::now();
    let out = common::label(&log, &LabelConfig::default());
    eprintln!("label {:?}", t0.elapsed());
    eprintln!("{:#?}", out.summary);
    let f = common::figures(&log, &out);
    eprintln!("{f:#?}");
    let naive = common::label(&log, &LabelConfig { align: false, ..LabelConfig::default() });
    eprintln!("no-align {:#?}", common::figures(&log, &naive));
}
