//! Synthetic fixtures: a dark drone-like blob on a sky gradient, its event
//! crop, and kinematic samples for the later stages. Seeded, generated in the test.

#![allow(dead_code)]

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavcast_model::ModelConfig;
use uavcast_model::samples::{
    BoxTarget, DetectionSample, FutureTarget, MotionSample, Stage2Sample, Stage3Sample, events_to_input,
    rgb_to_input,
};

/// The ONNX Runtime library: `ORT_DYLIB_PATH` (set by `.cargo/config.toml`) or the setup script's location.
pub fn ort_library() -> PathBuf {
    let p = std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../third_party/ort/libonnxruntime.so.1.31.1")
    });
    assert!(p.is_file(), "ONNX Runtime library not found at {} — run scripts/setup.sh", p.display());
    p
}

fn intensity(x: f32, y: f32, s: f32, blob: (f32, f32, f32)) -> f32 {
    let sky = 210.0 - 60.0 * y / s + 10.0 * x / s;
    let d2 = (x - blob.0).powi(2) + (y - blob.1).powi(2);
    let cover = (1.0 - (d2.sqrt() - blob.2).clamp(0.0, 1.0)).clamp(0.0, 1.0);
    sky * (1.0 - cover) + 40.0 * cover
}

/// One crop with a blob of radius 1–3 px (or none), moving by a random step between frames.
pub fn blob_sample(cfg: &ModelConfig, rng: &mut ChaCha8Rng, with_drone: bool) -> DetectionSample {
    let s = cfg.crop_px as f32;
    let r = rng.gen_range(1.0..3.0f32);
    let (cx, cy) = (rng.gen_range(r + 1.0..s - r - 1.0), rng.gen_range(r + 1.0..s - r - 1.0));
    let (dx, dy) = (rng.gen_range(-1.5..1.5f32), rng.gen_range(-1.5..1.5f32));
    let far = (-100.0, -100.0, 0.0);
    let (now, before) = if with_drone { ((cx, cy, r), (cx - dx, cy - dy, r)) } else { (far, far) };
    let n = cfg.crop_px * cfg.crop_px;
    let mut rgb = Vec::with_capacity(3 * n);
    let mut counts = Vec::with_capacity(n);
    for py in 0..cfg.crop_px {
        for px in 0..cfg.crop_px {
            let (x, y) = (px as f32 + 0.5, py as f32 + 0.5);
            let i1 = intensity(x, y, s, now) + rng.gen_range(-4.0..4.0f32);
            let i0 = intensity(x, y, s, before);
            for c in 0..3 {
                rgb.push((i1 - 8.0 * c as f32).clamp(0.0, 255.0) as u8);
            }
            let dl = (i1.max(1.0) / i0.max(1.0)).ln();
            counts.push((dl / 0.2).round().clamp(-127.0, 127.0) as i8);
        }
    }
    let boxes = if with_drone {
        vec![BoxTarget { cxcywh: [cx / s, cy / s, 2.0 * r / s, 2.0 * r / s], class: 0 }]
    } else {
        Vec::new()
    };
    DetectionSample {
        rgb: rgb_to_input(cfg, &rgb).expect("rgb size"),
        event: events_to_input(cfg, &counts).expect("event size"),
        boxes,
    }
}

/// `n` detection samples, one in eight without a drone.
pub fn detection_set(cfg: &ModelConfig, n: usize, seed: u64) -> Vec<DetectionSample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|i| blob_sample(cfg, &mut rng, i % 8 != 7)).collect()
}

/// Constant-acceleration 3-D motion seen by a pinhole camera (f = 500 px, c = 640, 360).
pub struct Kinematic {
    pub p: [f32; 3],
    pub v: [f32; 3],
    pub a: [f32; 3],
}

impl Kinematic {
    pub fn random(rng: &mut ChaCha8Rng) -> Self {
        Self {
            p: [rng.gen_range(-10.0..10.0), rng.gen_range(-5.0..5.0), rng.gen_range(15.0..40.0)],
            v: [rng.gen_range(-4.0..4.0), rng.gen_range(-2.0..2.0), rng.gen_range(-3.0..3.0)],
            a: [rng.gen_range(-0.5..0.5), rng.gen_range(-0.5..0.5), rng.gen_range(-0.5..0.5)],
        }
    }

    pub fn at(&self, t: f32) -> [f32; 3] {
        std::array::from_fn(|i| self.p[i] + self.v[i] * t + 0.5 * self.a[i] * t * t)
    }

    /// (u, v, u̇, v̇, ü, v̈) by finite differences of the projection.
    pub fn x2(&self) -> [f32; 6] {
        let proj = |p: [f32; 3]| [500.0 * p[0] / p[2] + 640.0, 500.0 * p[1] / p[2] + 360.0];
        let h = 1e-2;
        let (m, c, p) = (proj(self.at(-h)), proj(self.at(0.0)), proj(self.at(h)));
        [
            c[0],
            c[1],
            (p[0] - m[0]) / (2.0 * h),
            (p[1] - m[1]) / (2.0 * h),
            (p[0] - 2.0 * c[0] + m[0]) / (h * h),
            (p[1] - 2.0 * c[1] + m[1]) / (h * h),
        ]
    }

    pub fn x3(&self) -> [f32; 9] {
        let mut x = [0.0; 9];
        x[..3].copy_from_slice(&self.p);
        x[3..6].copy_from_slice(&self.v);
        x[6..].copy_from_slice(&self.a);
        x
    }
}

/// The `pixel_ray` row of pixel (u, v) for that pinhole camera at the
/// origin (camera frame = rig frame), derivatives by central differences.
pub fn pinhole_ray(u: f32, v: f32) -> [f32; 14] {
    let dir = |u: f32, v: f32| {
        let (x, y) = ((u - 640.0) / 500.0, (v - 360.0) / 500.0);
        let n = (x * x + y * y + 1.0).sqrt();
        [x / n, y / n, 1.0 / n]
    };
    let (c, h) = (dir(u, v), 0.5);
    let (up, um, vp, vm) = (dir(u + h, v), dir(u - h, v), dir(u, v + h), dir(u, v - h));
    let mut row = [0.0; 14];
    row[0] = u;
    row[1] = v;
    for k in 0..3 {
        row[5 + k] = c[k];
        row[8 + k] = (up[k] - um[k]) / (2.0 * h);
        row[11 + k] = (vp[k] - vm[k]) / (2.0 * h);
    }
    row
}

/// Stage-2 samples: the detected centre is displaced radially from the
/// projection (a distortion-like, position-dependent offset of up to ~8 px)
/// plus 0.3 px noise; ORB sees 90 % of the true image motion plus noise.
pub fn stage2_set(n: usize, seed: u64) -> Vec<Stage2Sample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let k = Kinematic::random(&mut rng);
            let x2 = k.x2();
            let mut orb = x2;
            for v in &mut orb[2..] {
                *v = 0.9 * *v + rng.gen_range(-0.2..0.2);
            }
            let centre = [
                x2[0] + 0.025 * (x2[0] - 640.0) + rng.gen_range(-0.3..0.3),
                x2[1] + 0.025 * (x2[1] - 360.0) + rng.gen_range(-0.3..0.3),
            ];
            orb[0] = centre[0];
            orb[1] = centre[1];
            Stage2Sample { centre_px: centre, x2_orb: orb, x2_target: x2 }
        })
        .collect()
}

/// Stage-3 samples: box size ∝ 1 / depth for a 0.35 m drone.
/// `stage3_set` with `num_classes` classes (class 0 likely, the rest of the
/// mass on "no object").
pub fn stage3_set_for(cfg: &ModelConfig, n: usize, seed: u64) -> Vec<Stage3Sample> {
    let mut set = stage3_set(n, seed);
    for s in &mut set {
        s.class_prob = vec![0.0; cfg.num_classes + 1];
        s.class_prob[0] = 0.9;
        s.class_prob[cfg.num_classes] = 0.1;
    }
    set
}

/// Shape-head samples: class 1 a thin cross, class 0 a compact blob, in
/// crops of the model's shape head (noise added; weights 1).
pub fn shape_set(cfg: &ModelConfig, n: usize, seed: u64) -> Vec<uavcast_model::samples::ShapeSample> {
    let head = cfg.shape_head.as_ref().expect("a shape head");
    let p = head.crop_px;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let class = i % 2;
            let c = (p / 2) as i64;
            let crop = (0..p * p)
                .map(|j| {
                    let (x, y) = ((j % p) as i64 - c, (j / p) as i64 - c);
                    let on = if class == 1 { x == 0 || y == 0 } else { x.abs() <= 1 && y.abs() <= 1 };
                    (if on { -2.0 } else { 0.0 }) + rng.gen_range(-0.3..0.3)
                })
                .collect();
            uavcast_model::samples::ShapeSample { crop, size_class: class, box_side_px: 8.0, weight: 1.0 }
        })
        .collect()
}

pub fn stage3_set(n: usize, seed: u64) -> Vec<Stage3Sample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let k = Kinematic::random(&mut rng);
            let w = 500.0 * 0.35 / k.p[2];
            let x2 = k.x2();
            Stage3Sample { x2, box_size_px: [w, w], class_prob: vec![0.9, 0.1], pixel_ray: pinhole_ray(x2[0], x2[1]), x3_target: k.x3() }
        })
        .collect()
}

/// Motion samples with futures at 1..5 s plus isotropic noise of `noise_m`.
pub fn motion_set(n: usize, seed: u64, noise_m: f32) -> Vec<MotionSample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let k = Kinematic::random(&mut rng);
            let futures = (1..=5)
                .map(|h| {
                    let p = k.at(h as f32);
                    let gauss = |rng: &mut ChaCha8Rng| {
                        let (u1, u2): (f32, f32) = (1.0 - rng.r#gen::<f32>(), rng.r#gen());
                        (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
                    };
                    FutureTarget {
                        horizon_s: h as f32,
                        position_m: [p[0] + noise_m * gauss(&mut rng), p[1] + noise_m * gauss(&mut rng), p[2] + noise_m * gauss(&mut rng)],
                    }
                })
                .collect();
            MotionSample { x3: k.x3(), x2: k.x2(), x2_orb: k.x2(), track_time_s: rng.gen_range(0.0..20.0), futures }
        })
        .collect()
}
