//! Box-extent evidence of the labels of one simulated log against the
//! simulator's truth: per label, the projected LiDAR extent, the label σ and
//! the data set's box side, beside the true apparent size (`truth.json`
//! `size_px`). Quantiles printed; ground truth measures only.
//!
//! Run: `cargo run --release -p uavcast-estimator --example label_sizes -- SIM_DIR`

use std::io::Cursor;
use std::path::PathBuf;

use uavcast_estimator::dataset::{DatasetConfig, box_side_px};
use uavcast_label::{LabelConfig, label_log};

fn q(mut v: Vec<f64>) -> String {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return "—".into();
    }
    let at = |p: f64| v[((v.len() - 1) as f64 * p) as usize];
    format!("p10 {:.1} p50 {:.1} p90 {:.1}", at(0.1), at(0.5), at(0.9))
}

fn main() {
    let dir = PathBuf::from(std::env::args().nth(1).expect("SIM_DIR"));
    let rig = uavcast_geometry::Rig::from_yaml(&std::fs::read_to_string(dir.join("rig.yaml")).expect("rig")).expect("rig");
    let camera = uavcast_geometry::camchain::parse(&std::fs::read_to_string(dir.join(&rig.camera.camchain)).expect("camchain")).expect("camchain").camera;
    let truth: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("truth.json")).expect("truth")).expect("json");
    let by_stamp: std::collections::HashMap<i64, &serde_json::Value> =
        truth["frames"].as_array().expect("frames").iter().map(|f| (f["timestamp_ns"].as_i64().unwrap_or(0), f)).collect();
    let log = std::fs::read(dir.join("log.mcap")).expect("log");
    let out = label_log(Cursor::new(&log), &rig, &camera, &LabelConfig::default(), &mut |_| {}).expect("label");
    let cfg = DatasetConfig::default();
    let (mut proj, mut sigma, mut side, mut true_size, mut ratio) = (vec![], vec![], vec![], vec![], vec![]);
    for l in &out.rows {
        proj.push(l.projected_size_px);
        sigma.push(l.pixel_sigma_px);
        side.push(box_side_px(l, &cfg));
        if let Some(t) = by_stamp.get(&l.timestamp_ns) {
            let s = t["size_px"].as_f64().unwrap_or(f64::NAN);
            true_size.push(s);
            ratio.push(l.projected_size_px / s);
        }
    }
    println!("{}: {} labels", dir.display(), out.rows.len());
    println!("  projected LiDAR extent px: {}", q(proj));
    println!("  label σ px:                {}", q(sigma));
    println!("  data-set box side px:      {}", q(side));
    println!("  true apparent size px:     {}", q(true_size));
    println!("  projected / true:          {}", q(ratio));
}
