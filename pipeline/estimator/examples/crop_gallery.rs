//! A picture of what the detector is asked to tell apart: for each SIM_DIR,
//! up to 8 frames where the drone (visible within 50 m) has a true apparent
//! size in [MIN_PX, MAX_PX), a 24×24 RGB crop about its true pixel, scaled
//! ×6, one row per log, written to OUT.png. Ground truth places the crops.
//!
//! Run: `cargo run --release -p uavcast-estimator --example crop_gallery -- OUT.png MIN_PX MAX_PX SIM_DIR…`

mod common;

use std::path::PathBuf;

use uavcast_estimator::frame::CameraStream;

fn main() {
    const SIDE: u32 = 24;
    const SCALE: u32 = 6;
    const PER_ROW: u32 = 8;
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().expect("OUT.png MIN_PX MAX_PX SIM_DIR…"));
    let lo: f64 = args.next().and_then(|s| s.parse().ok()).expect("MIN_PX");
    let hi: f64 = args.next().and_then(|s| s.parse().ok()).expect("MAX_PX");
    let dirs: Vec<PathBuf> = args.map(PathBuf::from).collect();
    let cell = SIDE * SCALE + 4;
    let mut canvas = image::RgbImage::from_pixel(
        cell * PER_ROW,
        cell * dirs.len() as u32,
        image::Rgb([255, 0, 255]),
    );
    for (row, dir) in dirs.iter().enumerate() {
        let sim = common::SimDir::load(dir);
        let mut picked = Vec::new();
        for f in CameraStream::new(sim.log.as_slice(), &sim.rig.camera.topic, None, None) {
            let f = f.expect("frame");
            let view = f.as_ref().expect("frame");
            let Some((t, p)) = sim.eligible(view.timestamp_ns) else {
                continue;
            };
            let Some(size) = t.size_px.filter(|s| (lo..hi).contains(s)) else {
                continue;
            };
            let (x0, y0) = (
                p[0].round() as i64 - i64::from(SIDE / 2),
                p[1].round() as i64 - i64::from(SIDE / 2),
            );
            if x0 < 0
                || y0 < 0
                || x0 + i64::from(SIDE) > view.width as i64
                || y0 + i64::from(SIDE) > view.height as i64
            {
                continue;
            }
            let crop = image::RgbImage::from_fn(SIDE, SIDE, |x, y| {
                let i = ((y0 as usize + y as usize) * view.width + x0 as usize + x as usize) * 3;
                image::Rgb([view.rgb[i], view.rgb[i + 1], view.rgb[i + 2]])
            });
            picked.push((size, t.range_m, crop));
        }
        let step = (picked.len() / PER_ROW as usize).max(1);
        print!("{}:", dir.display());
        for (k, (size, range, crop)) in picked
            .iter()
            .step_by(step)
            .take(PER_ROW as usize)
            .enumerate()
        {
            print!(" {size:.1}px@{range:.0}m");
            let big = image::imageops::resize(
                crop,
                SIDE * SCALE,
                SIDE * SCALE,
                image::imageops::FilterType::Nearest,
            );
            image::imageops::replace(
                &mut canvas,
                &big,
                i64::from(k as u32 * cell),
                i64::from(row as u32 * cell),
            );
        }
        println!();
    }
    canvas.save(&out).expect("png");
}
