//! Per-frame costs of the vision cues: `cargo bench -p uavcast-vision`.
//!
//! Prints the minimum, median and 90th-percentile wall time of: an event frame from a
//! 1280x720 frame pair; the foreground model's step on a stream of the
//! same scene with fresh sensor noise, and the blobs of its output and of
//! an event frame (the cue tracker's link radii, 2 and 3); the saliency
//! map of one frame and its blobs; ORB (500 features) on a 1280x720 frame and on a
//! 256x256 crop of it; brute-force cross-checked Hamming matching of 500
//! against 500 descriptors. Single thread. On a shared machine the minimum
//! is the figure least disturbed by other processes. The frame is a deterministic
//! synthetic scene (shaded background, shapes, noise); set
//! `UAVCAST_BENCH_FRAME=path.pgm` to also write it, e.g. to time OpenCV on
//! the same pixels.

use std::hint::black_box;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavcast_vision::events::{BlobConfig, EventConfig, EventSimulator};
use uavcast_vision::foreground::{ForegroundConfig, ForegroundModel};
use uavcast_vision::saliency::{SaliencyConfig, SaliencyMap};
use uavcast_vision::orb::{MatchConfig, Orb, OrbConfig, match_descriptors};
use uavcast_vision::{GrayView, Rect};

const W: usize = 1280;
const H: usize = 720;

/// A textured scene; `shift` moves everything right by that many pixels.
fn scene(seed: u64, shift: usize) -> Vec<u8> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut img: Vec<f32> = (0..W * H)
        .map(|i| {
            let (x, y) = ((i % W) as f32, (i / W) as f32);
            100.0 + 50.0 * (x / 53.0).sin() * (y / 41.0).cos() + 0.05 * x
        })
        .collect();
    for _ in 0..400 {
        let (cx, cy) = (rng.gen_range(0..W) as f32, rng.gen_range(0..H) as f32);
        let (rx, ry) = (rng.gen_range(3.0..40.0f32), rng.gen_range(3.0..40.0f32));
        let value: f32 = rng.gen_range(0.0..255.0);
        let round = rng.gen_bool(0.5);
        let (x0, x1) = ((cx - rx).max(0.0) as usize, ((cx + rx) as usize).min(W - 1));
        let (y0, y1) = ((cy - ry).max(0.0) as usize, ((cy + ry) as usize).min(H - 1));
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = ((x as f32 - cx) / rx, (y as f32 - cy) / ry);
                if !round || dx * dx + dy * dy <= 1.0 {
                    img[y * W + x] = value;
                }
            }
        }
    }
    let mut out = vec![0u8; W * H];
    for y in 0..H {
        for x in 0..W {
            let src = img[y * W + x.saturating_sub(shift)];
            let noise: f32 = rng.gen_range(-4.0..4.0);
            out[y * W + x] = (src + noise).clamp(0.0, 255.0) as u8;
        }
    }
    out
}

/// `base` with fresh uniform noise of ±`amplitude` grey levels.
fn with_noise(base: &[u8], seed: u64, amplitude: f32) -> Vec<u8> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    base.iter().map(|&v| (f32::from(v) + rng.gen_range(-amplitude..amplitude)).clamp(0.0, 255.0) as u8).collect()
}

fn time<F: FnMut()>(name: &str, iterations: usize, mut f: F) {
    for _ in 0..3 {
        f();
    }
    let mut ms: Vec<f64> = (0..iterations)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    let p = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
    println!(
        "{name:<44} min {:7.3} ms   median {:7.3} ms   p90 {:7.3} ms   ({iterations} runs)",
        ms[0],
        p(0.5),
        p(0.9)
    );
}

fn main() {
    let a = scene(1, 0);
    let b = scene(1, 2);
    if let Some(path) = std::env::var_os("UAVCAST_BENCH_FRAME") {
        let mut pgm = format!("P5\n{W} {H}\n255\n").into_bytes();
        pgm.extend_from_slice(&a);
        std::fs::write(&path, pgm).expect("writable UAVCAST_BENCH_FRAME path");
    }
    let va = GrayView::from_packed(W, H, &a).expect("frame");
    let vb = GrayView::from_packed(W, H, &b).expect("frame");

    let mut sim = EventSimulator::new(EventConfig::default()).expect("config");
    sim.step(va).expect("frame");
    let mut flip = false;
    time("event frame 1280x720", 200, || {
        flip = !flip;
        black_box(sim.step(if flip { vb } else { va }).expect("frame"));
    });
    let mut frame = sim.step(va).expect("frame");
    time("event frame 1280x720, reused buffer", 200, || {
        flip = !flip;
        sim.step_into(if flip { vb } else { va }, &mut frame)
            .expect("frame");
        black_box(&frame);
    });
    let noisy = EventConfig {
        threshold_mismatch_sigma: 0.03,
        shot_noise_probability: 1e-4,
        ..EventConfig::default()
    };
    let mut sim = EventSimulator::new(noisy).expect("config");
    sim.step(va).expect("frame");
    time("event frame 1280x720, mismatch + shot noise", 200, || {
        flip = !flip;
        black_box(sim.step(if flip { vb } else { va }).expect("frame"));
    });

    sim.step(va).expect("frame");
    let events = sim.step(vb).expect("frame");
    println!("event frame: {} active pixels", events.active_pixels());
    for r in [1, 3] {
        let cfg = BlobConfig { link_radius: r, min_pixels: 2 };
        println!("event blobs, link radius {r}: {}", events.blobs(&cfg).expect("cfg").len());
        time(&format!("event blobs 1280x720, link radius {r}"), 100, || {
            black_box(events.blobs(&cfg).expect("cfg"));
        });
    }

    // The foreground model, its background learnt from the scene with fresh
    // noise every frame (σ ≈ 3.5 grey levels), then on the scene moved by
    // 2 px: the moved edges are foreground (and stay so for many frames,
    // as foreground pixels update the background slowly).
    let noisy = |base: &[u8], seeds: std::ops::Range<u64>| -> Vec<Vec<u8>> { seeds.map(|k| with_noise(base, k, 6.0)).collect() };
    let (still, moved) = (noisy(&a, 100..104), noisy(&b, 200..204));
    fn view(f: &[u8]) -> GrayView<'_> {
        GrayView::from_packed(W, H, f).expect("frame")
    }
    let mut fg = ForegroundModel::new(ForegroundConfig::default()).expect("config");
    let mut scores = fg.step(view(&still[0])).expect("frame");
    for k in 0..40 {
        fg.step_into(view(&still[k % still.len()]), &mut scores).expect("frame");
    }
    fg.step_into(view(&moved[0]), &mut scores).expect("frame");
    println!("foreground pixels on the first moved frame: {}", scores.active_pixels());
    let cfg = BlobConfig { link_radius: 2, min_pixels: 2 };
    time("foreground blobs 1280x720, link radius 2", 100, || {
        black_box(scores.blobs(&cfg).expect("cfg"));
    });
    let mut k = 0;
    time("foreground model 1280x720, reused buffer", 200, || {
        k += 1;
        fg.step_into(view(&moved[k % moved.len()]), &mut scores).expect("frame");
        black_box(&scores);
    });
    println!("foreground pixels after 200 moved frames: {}", scores.active_pixels());

    // The saliency map of one noisy frame of the scene, and its blobs.
    let mut saliency = SaliencyMap::new(SaliencyConfig::default()).expect("config");
    let mut salient = saliency.compute(view(&still[0])).expect("frame");
    println!("salient pixels of the scene: {}", salient.active_pixels());
    time("saliency map 1280x720, box 49x49, reused buffer", 100, || {
        saliency.compute_into(view(&still[0]), &mut salient).expect("frame");
        black_box(&salient);
    });
    time("salient blobs 1280x720, link radius 2", 100, || {
        black_box(salient.blobs(&BlobConfig { link_radius: 2, min_pixels: 3 }).expect("cfg"));
    });

    let mut orb = Orb::new(OrbConfig::default()).expect("config");
    let fa = orb.detect_and_compute(va).expect("frame");
    let fb = orb.detect_and_compute(vb).expect("frame");
    println!("ORB keypoints on the 1280x720 frame: {}", fa.len());
    time("ORB 1280x720, 500 features", 50, || {
        black_box(orb.detect_and_compute(va).expect("frame"));
    });
    let roi = Rect::new(512, 232, 256, 256);
    println!(
        "ORB keypoints on the 256x256 crop: {}",
        orb.detect_and_compute_roi(va, roi).expect("roi").len()
    );
    time("ORB 256x256 crop, 500 features", 200, || {
        black_box(orb.detect_and_compute_roi(va, roi).expect("roi"));
    });

    let (qa, qb) = (
        &fa.descriptors()[..500.min(fa.len())],
        &fb.descriptors()[..500.min(fb.len())],
    );
    let cfg = MatchConfig {
        cross_check: true,
        max_distance: None,
        ratio: None,
    };
    println!(
        "matches {}x{}: {}",
        qa.len(),
        qb.len(),
        match_descriptors(qa, qb, &cfg).expect("cfg").len()
    );
    time("Hamming match 500x500, cross-check", 100, || {
        black_box(match_descriptors(qa, qb, &cfg).expect("cfg"));
    });
}
