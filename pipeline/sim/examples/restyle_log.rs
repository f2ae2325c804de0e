//! A log as another camera pipeline would have rendered it: every
//! `CompressedImage` on the camera topic decoded, given another tone curve,
//! colour balance, sharpness, sensor noise and JPEG quality, and re-encoded;
//! every other message decoded and written again unchanged (same topics,
//! stamps and log times). A stand-in for a renderer or camera the model was not trained on.
//!
//! ```sh
//! cargo run --release -p uavcast-sim --example restyle_log -- IN.mcap OUT.mcap \
//!     [gamma=0.8] [contrast=0.7] [gain=1.1,1.0,0.85] [blur=0.8] [noise=3] [quality=70] [seed=1] [topic=/cam0/image/compressed]
//! ```
//!
//! Per pixel and channel, on values in [0, 1]:
//! `out = clamp(mean + contrast · (gain · in^gamma − mean))` with `mean`
//! the frame's mean after gain and gamma, then a Gaussian blur of σ `blur`
//! px, then Gaussian noise of σ `noise` (8-bit levels), then JPEG.

use jpeg_encoder::{ColorType, Encoder};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use uavcast_log::{Encoding, LogReader, LogWriter, RosMessage};

struct Style {
    gamma: f32,
    contrast: f32,
    gain: [f32; 3],
    blur_px: f32,
    noise_levels: f32,
    quality: u8,
    seed: u64,
    topic: String,
}

fn parse(args: &[String]) -> Result<Style, String> {
    let mut s = Style {
        gamma: 1.0,
        contrast: 1.0,
        gain: [1.0; 3],
        blur_px: 0.0,
        noise_levels: 0.0,
        quality: 82,
        seed: 1,
        topic: "/cam0/image/compressed".into(),
    };
    for a in args {
        let (k, v) = a.split_once('=').ok_or_else(|| format!("expected KEY=VALUE, got `{a}`"))?;
        let num = |v: &str| v.parse::<f32>().map_err(|e| format!("{k}: {e}"));
        match k {
            "gamma" => s.gamma = num(v)?,
            "contrast" => s.contrast = num(v)?,
            "gain" => {
                let g: Vec<f32> = v.split(',').map(num).collect::<Result<_, _>>()?;
                s.gain = g.try_into().map_err(|_| "gain: expected R,G,B".to_string())?;
            }
            "blur" => s.blur_px = num(v)?,
            "noise" => s.noise_levels = num(v)?,
            "quality" => s.quality = v.parse().map_err(|e| format!("quality: {e}"))?,
            "seed" => s.seed = v.parse().map_err(|e| format!("seed: {e}"))?,
            "topic" => s.topic = v.to_string(),
            _ => return Err(format!("unknown key `{k}`")),
        }
    }
    Ok(s)
}

fn restyle(data: &[u8], style: &Style, rng: &mut rand_chacha::ChaCha8Rng) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let rgb = image::load_from_memory(data)?.to_rgb8();
    let (w, h) = rgb.dimensions();
    let mut v: Vec<f32> = rgb
        .as_raw()
        .iter()
        .enumerate()
        .map(|(i, &b)| style.gain[i % 3] * (b as f32 / 255.0).powf(style.gamma))
        .collect();
    let mean = v.iter().sum::<f32>() / v.len() as f32;
    for x in &mut v {
        *x = (mean + style.contrast * (*x - mean)).clamp(0.0, 1.0);
    }
    let mut img = image::Rgb32FImage::from_raw(w, h, v).ok_or("frame size")?;
    if style.blur_px > 0.0 {
        img = image::imageops::blur(&img, style.blur_px);
    }
    let noise = Normal::new(0.0f32, style.noise_levels.max(0.0)).map_err(|e| e.to_string())?;
    let bytes: Vec<u8> = img
        .as_raw()
        .iter()
        .map(|&x| (x * 255.0 + noise.sample(rng)).round().clamp(0.0, 255.0) as u8)
        .collect();
    let mut out = Vec::new();
    Encoder::new(&mut out, style.quality).encode(&bytes, w as u16, h as u16, ColorType::Rgb)?;
    Ok(out)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        return Err("usage: restyle_log IN.mcap OUT.mcap [KEY=VALUE ...]".into());
    }
    let style = parse(&args[2..])?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(style.seed);
    let input = std::io::BufReader::new(std::fs::File::open(&args[0])?);
    let mut writer: Option<LogWriter<std::io::BufWriter<std::fs::File>>> = None;
    let mut frames = 0usize;
    for m in LogReader::new(input) {
        let m = m?;
        let encoding = Encoding::from_message_encoding(&m.message_encoding).ok_or("unknown message encoding")?;
        let w = match &mut writer {
            Some(w) => w,
            None => writer.insert(LogWriter::new(std::io::BufWriter::new(std::fs::File::create(&args[1])?), encoding)?),
        };
        let mut message = m.decode()?;
        if m.topic.as_ref() == style.topic
            && let RosMessage::CompressedImage(img) = &mut message
        {
            img.data = restyle(&img.data, &style, &mut rng)?;
            img.format = "jpeg".into();
            frames += 1;
        }
        w.write(&m.topic, m.log_time_ns, &message)?;
    }
    writer.ok_or("no messages")?.finish()?;
    eprintln!("restyled {frames} frames on {}", style.topic);
    Ok(())
}
