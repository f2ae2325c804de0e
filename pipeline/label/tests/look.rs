//! Exploration (ignored): saves crops of camera frames and event frames
//! around the true drone position, to look at.
mod common;

use uavcast_log::{LogReader, RosMessage};
use uavcast_sim::DroneType;
use uavcast_vision::events::{EventConfig, EventSimulator};
use uavcast_vision::GrayView;

#[test]
#[ignore]
fn look() {
    let seed: u64 = std::env::var("SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(2);
    let secs: f64 = std::env::var("SECS").ok().and_then(|s| s.parse().ok()).unwrap_or(12.0);
    let at: f64 = std::env::var("AT").ok().and_then(|s| s.parse().ok()).unwrap_or(3.5);
    let night = std::env::var("NIGHT").is_ok();
    let log = common::sim_cached(std::path::Path::new("/tmp/uavcast_label_explore"), seed, secs, DroneType::Mavic2, night, false);
    let mut sim = EventSimulator::new(EventConfig::default()).unwrap();
    let out = std::path::Path::new("/tmp/uavcast_look");
    std::fs::create_dir_all(out).unwrap();
    for m in LogReader::new(log.bytes.as_slice()).with_topics([log.rig.camera.topic.clone()]) {
        let m = m.unwrap().decode().unwrap();
        let RosMessage::CompressedImage(img) = &m else { continue };
        let t = (img.header.stamp_ns - log.truth.log_start_ns) as f64 * 1e-9;
        if t < at - 0.2 || t > at + 0.1 {
            continue;
        }
        let gray = img.to_dynamic_image().unwrap().to_luma8();
        if std::env::var("FULL").is_ok() {
            image::imageops::resize(&gray, 640, 360, image::imageops::FilterType::Triangle).save(out.join(format!("full_{t:.3}.png"))).unwrap();
        }
        let ev = sim.step(GrayView::try_from_image(&gray).unwrap()).unwrap();
        let truth = log.truth.frames.iter().find(|f| f.timestamp_ns == img.header.stamp_ns).unwrap();
        let Some([u, v]) = truth.pixel else { continue };
        let (x0, y0) = ((u as i64 - 32).max(0) as u32, (v as i64 - 32).max(0) as u32);
        let crop = image::imageops::crop_imm(&gray, x0, y0, 64, 64).to_image();
        let crop = image::imageops::resize(&crop, 256, 256, image::imageops::FilterType::Nearest);
        crop.save(out.join(format!("f_{t:.3}.png"))).unwrap();
        let mut e = image::GrayImage::from_pixel(64, 64, image::Luma([128]));
        for y in 0..64 {
            for x in 0..64 {
                if let Some(c) = ev.get((x0 + x) as usize, (y0 + y) as usize) {
                    e.put_pixel(x, y, image::Luma([(128 + 40 * i32::from(c)).clamp(0, 255) as u8]));
                }
            }
        }
        let e = image::imageops::resize(&e, 256, 256, image::imageops::FilterType::Nearest);
        e.save(out.join(format!("e_{t:.3}.png"))).unwrap();
        eprintln!("t {t:.3} truth px {u:.1},{v:.1} size {:?} events in crop {}", truth.size_px, ev.crop(uavcast_vision::Rect::new(x0 as usize, y0 as usize, 64, 64)).unwrap().total_events());
    }
}
