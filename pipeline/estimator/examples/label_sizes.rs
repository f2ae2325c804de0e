//! Box-extent evidence of the labels of one simulated log against the
//! simulator's truth: per label, the projected LiDAR extent, the label σ and
//! the data set's box side, beside the true apparent size (`truth.json`
//! `size_px`). Quantiles printed; ground truth measures only.
//!
//! Run: `cargo run --release -p uavcast-estimator --example label_sizes -- SIM_DIR`

mod common;

use std::io::Cursor;
use std::path::PathBuf;

use uavcast_estimator::dataset::{DatasetConfig, box_side_px};
use uavcast_label::{LabelConfig, label_log};

fn q(v: Vec<f64>) -> String {
    common::quantiles(v, 1)
}

fn main() {
    let dir = PathBuf::from(std::env::args().nth(1).expect("SIM_DIR"));
    let sim = common::SimDir::load(&dir);
    let out = label_log(Cursor::new(&sim.log), &sim.rig, &sim.camera, &LabelConfig::default(), &mut |_| {}).expect("label");
    let cfg = DatasetConfig::default();
    let (mut proj, mut sigma, mut side, mut true_size, mut ratio, mut extent) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    for l in &out.rows {
        proj.push(l.projected_size_px);
        extent.push(l.extent_m);
        sigma.push(l.pixel_sigma_px);
        side.push(box_side_px(l, &cfg));
        if let Some(t) = sim.frames.get(&l.timestamp_ns) {
            let s = t.size_px.unwrap_or(f64::NAN);
            true_size.push(s);
            ratio.push(l.projected_size_px / s);
        }
    }
    println!("{}: {} labels", dir.display(), out.rows.len());
    println!("  LiDAR extent m:            {}", q(extent));
    println!("  projected LiDAR extent px: {}", q(proj));
    println!("  label σ px:                {}", q(sigma));
    println!("  data-set box side px:      {}", q(side));
    println!("  true apparent size px:     {}", q(true_size));
    println!("  projected / true:          {}", q(ratio));
}
