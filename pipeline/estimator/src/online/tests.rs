//! Unit tests of the online estimator's choices: ranking, cue support, the
//! unsupported run and forecast blending.

use super::{EstimatorConfig, UnsupportedRun, blended_displacement, cue_supported, query_rank};
use uavcast_vision::Rect;
use uavcast_vision::events::EventBlob;

#[test]
fn a_track_holds_by_its_gate_only_where_the_cue_supports_it() {
    let cfg = EstimatorConfig::default();
    let rank = |p, g, s| query_rank(&cfg, p, g, s);
    // The s207 case: the track sits on a static light (0.96, no
    // foreground there); on a frame where the moving drone, the largest
    // foreground blob, scores 0.97 it takes over (with the gate bonus
    // the light's 1.11 held it off for the whole log).
    assert!(rank(0.97, false, true) > rank(0.96, true, false), "the drone takes over");
    assert!(0.97 < 0.96 + cfg.gate_preference);
    // A track on the drone (supported) keeps it against a slightly surer detection elsewhere.
    assert!(rank(0.85, true, true) > rank(0.95, false, true));
    // Otherwise the more confident query wins.
    assert!(rank(0.96, true, false) > rank(0.95, false, false));
    let both = EstimatorConfig { support_preference: 0.2, ..cfg.clone() };
    assert!(query_rank(&both, 0.6, false, true) > query_rank(&both, 0.75, false, false));
}

#[test]
fn a_detection_unsupported_for_too_long_is_not_reported_until_support_returns() {
    let mut r = UnsupportedRun::default();
    // Off (0): everything is reported.
    assert!((0..100).all(|_| r.detection(false, 0)));
    let mut r = UnsupportedRun::default();
    assert!(r.detection(true, 3));
    assert!((0..3).all(|_| r.detection(false, 3)), "three unsupported in a row are still reported");
    assert!(!r.detection(false, 3) && !r.detection(false, 3), "the fourth and later are not");
    assert!(r.detection(true, 3), "a supported detection is reported again");
    assert!(r.detection(false, 3));
    // A miss ends the run.
    let mut r = UnsupportedRun::default();
    for _ in 0..5 {
        r.detection(false, 3);
    }
    r.miss();
    assert!(r.detection(false, 3));
}

#[test]
fn support_is_a_blob_centroid_within_the_radius() {
    let blob = |x: f32, y: f32| EventBlob {
        centroid: [x, y],
        bbox: Rect { x: x as usize, y: y as usize, width: 3, height: 3 },
        pixels: 9,
        events: 9,
        positive_events: 5,
        negative_events: 4,
        positive_centroid: None,
        negative_centroid: None,
    };
    let blobs = [blob(100.0, 50.0), blob(300.0, 200.0)];
    assert!(cue_supported(&blobs, [106.0, 50.0], 8.0));
    assert!(cue_supported(&blobs, [300.0, 207.5], 8.0));
    assert!(!cue_supported(&blobs, [109.0, 50.0], 8.0));
    assert!(!cue_supported(&[], [100.0, 50.0], 8.0));
}

#[test]
fn forecasts_weigh_the_head_against_constant_velocity_and_are_capped_at_the_fastest_airframe() {
    // The head moves the target (3, 4, 0): 5 m; constant velocity (1, 0, 0).
    let (head, cv) = ([3.0, 4.0, 0.0], [1.0, 0.0, 0.0]);
    assert_eq!(blended_displacement(head, cv, 1.0, 25.0), head, "the head alone");
    assert_eq!(blended_displacement(head, cv, 0.0, 25.0), cv, "constant velocity alone");
    assert_eq!(blended_displacement(head, cv, 0.5, 25.0), [2.0, 2.0, 0.0]);
    let d = blended_displacement(head, cv, 1.0, 2.5);
    assert!((d[0] - 1.5).abs() < 1e-12 && (d[1] - 2.0).abs() < 1e-12 && d[2] == 0.0, "halved to 2.5 m along it: {d:?}");
}

/// A stand-in for the serving graph that finds the brightest pixel of each
/// crop and reports a 4-px box there, X2 at that pixel (crop origin + box
/// centre, as f2 reads them) and X3 20 m out along the crop's ray; it keeps
/// every input it was given.
struct BrightestPixel {
    cfg: uavcast_model::ModelConfig,
    seen: Vec<uavcast_model::serving::ServingInput>,
}

impl crate::backend::CropModel for BrightestPixel {
    fn config(&self) -> &uavcast_model::ModelConfig {
        &self.cfg
    }
    fn run(&mut self, input: &uavcast_model::serving::ServingInput) -> crate::Result<uavcast_model::serving::ServingOutput> {
        let (s, m, k, c1) = (self.cfg.crop_px, self.cfg.num_queries, self.cfg.horizons_s.len(), self.cfg.num_classes + 1);
        let b = input.crop_origin_px.len();
        let mut out = uavcast_model::serving::ServingOutput {
            batch: b,
            queries: m,
            horizons_s: self.cfg.horizons_s.clone(),
            class_logits: vec![0.0; b * m * c1],
            boxes: vec![0.5; b * m * 4],
            object_prob: vec![0.0; b * m],
            x2: vec![0.0; b * m * 6],
            x3: vec![0.0; b * m * 9],
            future_position_m: vec![0.0; b * m * k * 3],
            future_sigma_m: vec![1.0; b * m * k],
            shape_logits: Vec::new(),
        };
        for i in 0..b {
            let red = &input.rgb[i * 3 * s * s..i * 3 * s * s + s * s];
            let (best, &v) = red.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap();
            if v < -0.5 {
                continue;
            }
            let (cx, cy) = (((best % s) as f32 + 0.5) / s as f32, ((best / s) as f32 + 0.5) / s as f32);
            let q = i * m;
            out.boxes[q * 4..q * 4 + 4].copy_from_slice(&[cx, cy, 4.0 / s as f32, 4.0 / s as f32]);
            out.object_prob[q] = 0.99;
            let o = input.crop_origin_px[i];
            out.x2[q * 6] = o[0] + cx * s as f32;
            out.x2[q * 6 + 1] = o[1] + cy * s as f32;
            let ray = input.pixel_ray[i];
            for a in 0..3 {
                out.x3[q * 9 + a] = ray[2 + a] + 20.0 * ray[5 + a];
                for h in 0..k {
                    out.future_position_m[(q * k + h) * 3 + a] = out.x3[q * 9 + a];
                }
            }
        }
        self.seen.push(input.clone());
        Ok(out)
    }
}

#[test]
fn a_coarser_camera_is_served_in_the_training_cameras_pixels_and_answered_in_its_own() {
    use nalgebra::{Isometry3, Vector2};
    use uavcast_geometry::{MeiCamera, RigCamera};
    let rig_camera = |xi: f64, f: f64, w: u32, h: u32| RigCamera {
        camera: MeiCamera::new(xi, [f, f, f64::from(w) / 2.0, f64::from(h) / 2.0], [0.0; 4], [w, h]).unwrap(),
        rig_from_camera: Isometry3::identity(),
    };
    let trained = rig_camera(1.25, 725.0, 1280, 720);
    let served = rig_camera(0.95, 440.0, 1024, 768);
    let mut model_cfg = uavcast_model::ModelConfig::tiny(uavcast_model::EncoderKind::Mamba);
    model_cfg.training_rad_per_px = crate::optics::centre_rad_per_px(&trained);
    let optics = crate::optics::Optics::new(&model_cfg, crate::optics::centre_rad_per_px(&served));
    assert!(optics.scale > 1.3 && optics.window_px < model_cfg.crop_px, "{optics:?}");
    // One bright pixel on a dark frame, windows tiling the frame.
    let (w, h) = (1024usize, 768usize);
    let dot = (600usize, 300usize);
    let mut rgb = vec![10u8; 3 * w * h];
    rgb[3 * (dot.1 * w + dot.0)..3 * (dot.1 * w + dot.0) + 3].copy_from_slice(&[255, 255, 255]);
    let gray: Vec<u8> = rgb.chunks_exact(3).map(|p| p[0]).collect();
    for canonical in [true, false] {
        let cfg = EstimatorConfig { acquisition_cue: None, sweep_windows: 7000, smoothing: false, canonical_camera: canonical, ..EstimatorConfig::default() };
        let mut model = BrightestPixel { cfg: model_cfg.clone(), seen: Vec::new() };
        let mut state = super::StreamState::new(cfg, served.clone()).unwrap();
        let frame = crate::FrameRef::new(1_000_000, w, h, &gray, &rgb).unwrap();
        let e = state.step(&mut model, frame, None).unwrap();
        let window_px = if canonical { optics.window_px } else { model_cfg.crop_px };
        let scale = if canonical { optics.scale } else { 1.0 };
        assert!(e.detected, "canonical {canonical}: {e:?} windows {} crop {}", model.seen.len(), model_cfg.crop_px);
        // Answered in the served camera's pixels: the dot's centre (±1 canonical px).
        let b = e.pixel_box.unwrap();
        assert!((b.cx - (dot.0 as f64 + 0.5)).abs() <= 1.0 / scale && (b.cy - (dot.1 as f64 + 0.5)).abs() <= 1.0 / scale, "{b:?}");
        assert!((b.w - 4.0 / model_cfg.crop_px as f64 * window_px as f64).abs() < 1e-6, "{b:?}");
        // On the exact ray of that pixel, 20 m out.
        let p = nalgebra::Vector3::from(e.position_m.unwrap());
        let ray = served.pixel_ray(Vector2::new(b.cx, b.cy)).unwrap();
        assert!((p - ray.origin_m).norm() > 19.9 && (p - ray.origin_m).normalize().angle(&ray.direction) < 2e-3, "{p}");
        // The model was fed crop_px crops in canonical pixels.
        let input = &model.seen[0];
        let s = model_cfg.crop_px;
        assert_eq!(input.rgb.len(), input.crop_origin_px.len() * 3 * s * s);
        for (origin, row) in input.crop_origin_px.iter().zip(&input.pixel_ray) {
            let native = [origin[0] as f64 / scale, origin[1] as f64 / scale];
            assert!(native.iter().all(|c| (c - c.round()).abs() < 1e-3), "{origin:?} at scale {scale}");
            let centre = Vector2::new(native[0].round() + (window_px / 2) as f64, native[1].round() + (window_px / 2) as f64);
            assert!((f64::from(row[0]) - centre.x * scale).abs() < 1e-2, "{row:?}");
            let exact = served.pixel_ray(centre).unwrap();
            assert!((f64::from(row[8]) - exact.d_direction_du.x / scale).abs() < 1e-7);
            assert!((f64::from(row[13]) - exact.d_direction_dv.z / scale).abs() < 1e-7);
        }
    }
}

/// Frames of a 640×360 camera: dark sky, a bright 3×3 dot at each of `dots`
/// (the same every frame: nothing moves from the first frame on), each
/// frame's estimate.
fn still_scene(cfg: EstimatorConfig, dots: &[(usize, usize)], frames: usize) -> (Vec<super::Estimate>, usize) {
    use nalgebra::Isometry3;
    use uavcast_geometry::{MeiCamera, RigCamera};
    let (w, h) = (640usize, 360usize);
    let camera = RigCamera {
        camera: MeiCamera::new(1.25, [362.0, 362.0, 320.0, 180.0], [0.0; 4], [w as u32, h as u32]).unwrap(),
        rig_from_camera: Isometry3::identity(),
    };
    let mut model_cfg = uavcast_model::ModelConfig::tiny(uavcast_model::EncoderKind::Mamba);
    model_cfg.training_rad_per_px = crate::optics::centre_rad_per_px(&camera);
    let mut model = BrightestPixel { cfg: model_cfg, seen: Vec::new() };
    let mut rgb = vec![12u8; 3 * w * h];
    for &(x, y) in dots {
        for (dx, dy) in (0..9).map(|k| (k % 3, k / 3)) {
            let i = 3 * ((y + dy) * w + x + dx);
            rgb[i..i + 3].copy_from_slice(&[230, 230, 230]);
        }
    }
    let gray: Vec<u8> = rgb.chunks_exact(3).map(|p| p[0]).collect();
    let mut state = super::StreamState::new(cfg, camera).unwrap();
    let estimates = (0..frames)
        .map(|k| {
            let frame = crate::FrameRef::new(1_000_000 + k as i64 * 33_333_333, w, h, &gray, &rgb).unwrap();
            state.step(&mut model, frame, None).unwrap()
        })
        .collect();
    (estimates, model.seen.len())
}

#[test]
fn a_drone_still_since_the_first_frame_is_found_by_the_still_windows_only() {
    let dot = [(400, 100)];
    // The foreground cue alone: the dot is background from the first frame on.
    let (e, calls) = still_scene(EstimatorConfig { still_acquisition_s: 0.0, ..EstimatorConfig::default() }, &dot, 20);
    assert!(e.iter().all(|e| !e.detected) && calls == 0, "{calls} model calls");
    // With still windows: detected from the first frame, where the dot is.
    let cfg = EstimatorConfig { still_acquisition_s: 3.0, ..EstimatorConfig::default() };
    let (e, _) = still_scene(cfg.clone(), &dot, 20);
    assert!(e.iter().all(|e| e.detected), "{:?}", e.iter().map(|e| e.detected).collect::<Vec<_>>());
    assert_eq!(e[0].source, Some(super::WindowSource::Still));
    assert_eq!(e[1].source, Some(super::WindowSource::Track), "the track holds it after");
    let b = e[0].pixel_box.unwrap();
    assert!((b.cx - 401.5).abs() <= 1.0 && (b.cy - 101.5).abs() <= 1.0, "{b:?}");
    // A query there must reach still_threshold.
    let (e, calls) = still_scene(EstimatorConfig { still_threshold: 1.0, ..cfg.clone() }, &dot, 5);
    assert!(e.iter().all(|e| !e.detected) && calls == 5, "{calls} model calls");
}

#[test]
fn a_frame_with_more_salient_blobs_than_still_candidates_places_no_still_window() {
    let cfg = EstimatorConfig { still_acquisition_s: 3.0, ..EstimatorConfig::default() };
    // A night sky of lamps: one more than the candidates.
    let lamps: Vec<(usize, usize)> = (0..=cfg.still_candidates).map(|k| (60 + 100 * k, 200)).collect();
    let (e, calls) = still_scene(cfg.clone(), &lamps, 10);
    assert!(e.iter().all(|e| !e.detected) && calls == 0, "{calls} model calls");
    let (e, _) = still_scene(cfg, &lamps[1..], 10);
    assert!(e.iter().all(|e| e.detected));
}

#[test]
fn still_windows_stop_after_still_acquisition_s() {
    // 2 s of frames: the dot is only ever proposed in the first second.
    let cfg = EstimatorConfig { still_acquisition_s: 1.0, still_threshold: 1.0, ..EstimatorConfig::default() };
    let (_, calls) = still_scene(cfg, &[(400, 100)], 60);
    // Frames 0…30 lie within the first second (frame 30 at 0.99999999 s).
    assert_eq!(calls, 31, "a model call on each frame of the first second");
}
