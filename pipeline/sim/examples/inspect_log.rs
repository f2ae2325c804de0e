//! Bytes per topic of a log, and a few camera frames saved as PNG:
//! `cargo run --release -p uavcast-sim --example inspect_log -- LOG [FRAME ...]`.

use uavcast_log::{LogReader, RosMessage};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = std::path::PathBuf::from(&args[0]);
    let wanted: Vec<usize> = args[1..].iter().filter_map(|s| s.parse().ok()).collect();
    // crop=U,V,R also saves an 8× enlarged (2R+1)² crop around (U, V).
    let crop: Option<Vec<u32>> = args
        .iter()
        .find_map(|a| a.strip_prefix("crop="))
        .map(|c| c.split(',').filter_map(|x| x.parse().ok()).collect());
    let file = std::io::BufReader::new(std::fs::File::open(&path)?);
    let mut bytes = std::collections::BTreeMap::<String, (u64, u64)>::new();
    let mut frame = 0;
    for m in LogReader::new(file) {
        let m = m?;
        let e = bytes.entry(m.topic.to_string()).or_default();
        e.0 += 1;
        e.1 += m.data.len() as u64;
        if m.topic.as_ref() == "/cam0/image/compressed" {
            if wanted.contains(&frame)
                && let RosMessage::CompressedImage(img) = m.decode()?
            {
                let out = path.with_file_name(format!("frame{frame:04}.png"));
                let decoded = image::load_from_memory(&img.data)?;
                decoded.save(&out)?;
                println!("saved {}", out.display());
                if let Some(c) = &crop {
                    let (u, v, r) = (c[0], c[1], c[2]);
                    let sub = decoded.crop_imm(
                        u.saturating_sub(r),
                        v.saturating_sub(r),
                        2 * r + 1,
                        2 * r + 1,
                    );
                    let big = sub.resize_exact(
                        (2 * r + 1) * 8,
                        (2 * r + 1) * 8,
                        image::imageops::FilterType::Nearest,
                    );
                    big.save(path.with_file_name(format!("crop{frame:04}.png")))?;
                }
            }
            frame += 1;
        }
    }
    for (topic, (n, b)) in bytes {
        println!(
            "{topic:28} {n:6} msgs {:10.2} MB  {:8.1} KB/msg",
            b as f64 / 1e6,
            b as f64 / 1e3 / n as f64
        );
    }
    Ok(())
}
