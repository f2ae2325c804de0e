//! ORB behaviour through the public API: crops, odd inputs, configuration
//! errors, matching and the ORB motion states on frames with known motion.

use std::path::PathBuf;

use uavcast_vision::orb::{
    Descriptor, Features, FlowConfig, MatchConfig, Orb, OrbConfig, OrbTracker, StampedFeatures,
    flow_vectors, motion_states,
};
use uavcast_vision::{GrayView, Rect, VisionError};

fn textured() -> image::GrayImage {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/reference/textured_320x240.png");
    image::open(path).expect("committed test image").to_luma8()
}

fn orb() -> Orb {
    Orb::new(OrbConfig::default()).expect("default config")
}

/// A packed copy of `roi` of `img`.
fn copy(img: &image::GrayImage, roi: Rect) -> Vec<u8> {
    GrayView::from(img).crop(roi).expect("inside").to_packed()
}

#[test]
fn roi_equals_orb_on_the_cropped_image_offset_into_image_coordinates() {
    let img = textured();
    let roi = Rect::new(41, 27, 210, 170);
    let on_roi = orb()
        .detect_and_compute_roi(GrayView::from(&img), roi)
        .unwrap();
    let pixels = copy(&img, roi);
    let on_copy = orb()
        .detect_and_compute(GrayView::from_packed(roi.width, roi.height, &pixels).unwrap())
        .unwrap();
    assert!(on_roi.len() > 100, "{}", on_roi.len());
    assert_eq!(on_roi.len(), on_copy.len());
    assert_eq!(on_roi.descriptors(), on_copy.descriptors());
    for (a, b) in on_roi.keypoints().iter().zip(on_copy.keypoints()) {
        assert_eq!((a.x, a.y), (b.x + 41.0, b.y + 27.0));
        assert_eq!(
            (a.angle_deg, a.octave, a.size),
            (b.angle_deg, b.octave, b.size)
        );
        assert!(roi.contains(a.x as usize, a.y as usize));
    }
}

#[test]
fn strided_views_give_the_same_features_as_packed_ones() {
    let img = textured();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let stride = w + 13;
    let mut padded = vec![0u8; stride * h];
    for (y, row) in img.as_raw().chunks_exact(w).enumerate() {
        padded[y * stride..y * stride + w].copy_from_slice(row);
    }
    let a = orb().detect_and_compute(GrayView::from(&img)).unwrap();
    let b = orb()
        .detect_and_compute(GrayView::new(w, h, stride, &padded).unwrap())
        .unwrap();
    assert_eq!(a, b);
}

#[test]
fn bad_inputs_are_errors_and_tiny_images_have_no_features() {
    let img = textured();
    let view = GrayView::from(&img);
    let mut o = orb();
    for roi in [
        Rect::new(300, 0, 30, 10),
        Rect::new(0, 0, 0, 10),
        Rect::new(0, 239, 10, 2),
    ] {
        assert!(matches!(
            o.detect_and_compute_roi(view, roi),
            Err(VisionError::RoiOutOfBounds { .. })
        ));
    }
    let empty = image::GrayImage::new(0, 0);
    assert!(matches!(
        o.detect_and_compute(GrayView::from(&empty)),
        Err(VisionError::EmptyImage { .. })
    ));
    // Too small to keep 31 pixels from every edge: no features, no error.
    for (w, h) in [(1, 1), (62, 200), (200, 62), (63, 63)] {
        let px = vec![128u8; w * h];
        let f = o
            .detect_and_compute(GrayView::from_packed(w, h, &px).unwrap())
            .unwrap();
        assert!(f.is_empty(), "{w}x{h}");
    }
    assert!(
        o.detect_and_compute_roi(view, Rect::new(10, 10, 40, 40))
            .unwrap()
            .is_empty()
    );
    // A flat image has no corners at all.
    let flat = vec![77u8; 320 * 240];
    assert!(
        o.detect_and_compute(GrayView::from_packed(320, 240, &flat).unwrap())
            .unwrap()
            .is_empty()
    );
    let bad = [
        OrbConfig {
            n_features: 0,
            ..OrbConfig::default()
        },
        OrbConfig {
            scale_factor: 1.0,
            ..OrbConfig::default()
        },
        OrbConfig {
            scale_factor: f32::NAN,
            ..OrbConfig::default()
        },
        OrbConfig {
            n_levels: 0,
            ..OrbConfig::default()
        },
        OrbConfig {
            edge_threshold: 18,
            ..OrbConfig::default()
        },
    ];
    for cfg in bad {
        assert!(matches!(
            Orb::new(cfg),
            Err(VisionError::InvalidParameter { .. })
        ));
    }
    assert!(matches!(
        Features::new(Vec::new(), vec![Descriptor::default()]),
        Err(VisionError::FeatureLengthMismatch { .. })
    ));
}

#[test]
fn feature_budget_and_levels_follow_the_config() {
    let img = textured();
    let few = Orb::new(OrbConfig {
        n_features: 60,
        ..OrbConfig::default()
    })
    .unwrap();
    assert_eq!(few.level_quotas().iter().sum::<usize>(), 60);
    let mut few = few;
    let f = few.detect_and_compute(GrayView::from(&img)).unwrap();
    assert!(f.len() <= 60 && f.len() >= 50, "{}", f.len());
    let mut one = Orb::new(OrbConfig {
        n_levels: 1,
        ..OrbConfig::default()
    })
    .unwrap();
    let f = one.detect_and_compute(GrayView::from(&img)).unwrap();
    assert!(
        f.keypoints()
            .iter()
            .all(|k| k.octave == 0 && k.size == 31.0)
    );
    // One level gets the whole budget (8 levels give level 0 only 109).
    assert!(f.len() > 109 && f.len() <= 500, "{}", f.len());
    // Keypoints keep edge_threshold pixels from the image border on every level.
    let f = orb().detect_and_compute(GrayView::from(&img)).unwrap();
    for k in f.keypoints() {
        // Level coordinates are >= 31 from the level edge; level sizes are
        // rounded, which moves the far edge by up to half a level pixel.
        let margin = (31.0 - 0.5) * k.size / 31.0;
        assert!(
            k.x >= margin && k.y >= margin && k.x < 320.0 - margin && k.y < 240.0 - margin,
            "{k:?}"
        );
        assert!((0.0..360.0).contains(&k.angle_deg));
    }
}

/// Frames of a camera panning over the texture: frame `i` shows the image
/// window starting `shift[i]` columns to the left, so content moves right
/// by `shift[i]` pixels.
fn panned(img: &image::GrayImage, shift: usize) -> Vec<u8> {
    copy(img, Rect::new(60 - shift, 10, 240, 220))
}

fn median(mut v: Vec<f32>) -> f32 {
    v.sort_by(f32::total_cmp);
    v[v.len() / 2]
}

#[test]
fn motion_states_recover_pixel_velocity_and_acceleration() {
    let img = textured();
    let shifts = [0usize, 3, 8]; // +3 px then +5 px per 100 ms: a = 200 px/s^2
    let frames: Vec<Vec<u8>> = shifts.iter().map(|&s| panned(&img, s)).collect();
    let mut o = orb();
    let feats: Vec<Features> = frames
        .iter()
        .map(|f| {
            o.detect_and_compute(GrayView::from_packed(240, 220, f).unwrap())
                .unwrap()
        })
        .collect();
    let stamps = [1_000_000_000i64, 1_100_000_000, 1_200_000_000];
    let flow = FlowConfig {
        matching: MatchConfig::default(),
        max_displacement_px: Some(12.0),
    };
    let stamped = |i: usize| StampedFeatures {
        timestamp_ns: stamps[i],
        features: &feats[i],
    };
    let states = motion_states([stamped(0), stamped(1), stamped(2)], &flow).unwrap();
    assert!(states.len() > 150, "{} states", states.len());
    let wx = median(states.iter().map(|s| s.displacement_px[0]).collect());
    let wy = median(states.iter().map(|s| s.displacement_px[1]).collect());
    let vx = median(states.iter().map(|s| s.velocity_px_per_s[0]).collect());
    let ax = median(states.iter().map(|s| s.acceleration_px_per_s2[0]).collect());
    let ay = median(states.iter().map(|s| s.acceleration_px_per_s2[1]).collect());
    println!(
        "{} states: median w = ({wx}, {wy}) px, vx = {vx} px/s, a = ({ax}, {ay}) px/s^2",
        states.len()
    );
    assert!((wx - 3.0).abs() < 0.01 && wy.abs() < 0.01);
    assert!((vx - 30.0).abs() < 0.1);
    assert!((ax - 200.0).abs() < 0.5 && ay.abs() < 0.5);
    // Level-0 keypoints (a fifth of the budget) move by whole pixels and are
    // exact; coarser levels quantise positions to their pixel size.
    let exact = states
        .iter()
        .filter(|s| (s.displacement_px[0] - 3.0).abs() < 1e-3)
        .count();
    let close = states
        .iter()
        .filter(|s| (s.displacement_px[0] - 3.0).hypot(s.displacement_px[1]) <= 2.0)
        .count();
    assert!(exact * 5 > states.len(), "{exact} of {}", states.len());
    assert!(close * 10 > states.len() * 9, "{close} of {}", states.len());
    let s = &states[0];
    assert_eq!(
        s.paper_state(),
        [
            s.position_px[0],
            s.position_px[1],
            s.displacement_px[0],
            s.displacement_px[1],
            s.acceleration_px_per_s2[0],
            s.acceleration_px_per_s2[1]
        ]
    );
    assert_eq!(s.timestamps_ns, stamps);

    // The tracker gives the same states, one frame at a time.
    let mut tracker = OrbTracker::new(OrbConfig::default(), flow).unwrap();
    for (i, f) in frames.iter().enumerate() {
        let out = tracker
            .push(stamps[i], GrayView::from_packed(240, 220, f).unwrap(), None)
            .unwrap();
        if i < 2 {
            assert!(out.is_empty());
        } else {
            assert_eq!(out, states);
        }
    }
    let view = GrayView::from_packed(240, 220, &frames[0]).unwrap();
    assert!(matches!(
        tracker.push(stamps[2], view, None),
        Err(VisionError::NonIncreasingTimestamps { .. })
    ));
    assert!(matches!(
        motion_states([stamped(1), stamped(0), stamped(2)], &flow),
        Err(VisionError::NonIncreasingTimestamps { .. })
    ));
}

#[test]
fn unequal_intervals_use_the_non_uniform_second_difference() {
    let img = textured();
    // 3 px in 100 ms, then 6 px in 200 ms: constant 30 px/s, no acceleration.
    let frames: Vec<Vec<u8>> = [0usize, 3, 9].iter().map(|&s| panned(&img, s)).collect();
    let mut tracker = OrbTracker::new(OrbConfig::default(), FlowConfig::default()).unwrap();
    let stamps = [0i64, 100_000_000, 300_000_000];
    let mut states = Vec::new();
    for (f, t) in frames.iter().zip(stamps) {
        states = tracker
            .push(
                t,
                GrayView::from_packed(240, 220, f).unwrap(),
                Some(Rect::new(20, 20, 200, 180)),
            )
            .unwrap();
    }
    assert!(states.len() > 100);
    let ax = median(states.iter().map(|s| s.acceleration_px_per_s2[0]).collect());
    let vx = median(states.iter().map(|s| s.velocity_px_per_s[0]).collect());
    assert!(
        ax.abs() < 0.5 && (vx - 30.0).abs() < 0.1,
        "a = {ax}, v = {vx}"
    );
}

#[test]
fn flow_gating_and_filters() {
    let img = textured();
    let a = panned(&img, 0);
    let b = panned(&img, 4);
    let mut o = orb();
    let fa = o
        .detect_and_compute(GrayView::from_packed(240, 220, &a).unwrap())
        .unwrap();
    let fb = o
        .detect_and_compute(GrayView::from_packed(240, 220, &b).unwrap())
        .unwrap();
    let open = flow_vectors(&fa, &fb, &FlowConfig::default()).unwrap();
    let gated = FlowConfig {
        max_displacement_px: Some(2.0),
        ..FlowConfig::default()
    };
    let near = flow_vectors(&fa, &fb, &gated).unwrap();
    // The content moves by 4 px, so a 2 px gate removes most matches.
    assert!(
        open.len() > 150 && near.len() * 4 < open.len(),
        "{} vs {}",
        open.len(),
        near.len()
    );
    for v in &near {
        let d = v.displacement_px();
        assert!(d[0].hypot(d[1]) <= 2.0);
    }
    let bad = FlowConfig {
        max_displacement_px: Some(f32::NAN),
        ..FlowConfig::default()
    };
    assert!(flow_vectors(&fa, &fb, &bad).is_err());
    let ratio = FlowConfig {
        matching: MatchConfig {
            ratio: Some(0.8),
            ..MatchConfig::default()
        },
        ..FlowConfig::default()
    };
    let strict = flow_vectors(&fa, &fb, &ratio).unwrap();
    assert!(strict.len() <= open.len() && !strict.is_empty());
}

#[test]
fn arbitrary_sizes_strides_and_regions_never_panic() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
    let mut o = Orb::new(OrbConfig {
        edge_threshold: 19,
        ..OrbConfig::default()
    })
    .unwrap();
    let mut sim = uavcast_vision::events::EventSimulator::new(Default::default()).unwrap();
    for _ in 0..60 {
        let (w, h) = (rng.gen_range(1..140), rng.gen_range(1..140));
        let stride = w + rng.gen_range(0..5);
        let data: Vec<u8> = (0..stride * h).map(|_| rng.r#gen()).collect();
        let view = GrayView::new(w, h, stride, &data).unwrap();
        let f = o.detect_and_compute(view).unwrap();
        assert!(
            f.keypoints()
                .iter()
                .all(|k| k.x >= 0.0 && k.x < w as f32 && k.y >= 0.0 && k.y < h as f32)
        );
        let roi = Rect::new(
            rng.gen_range(0..w + 3),
            rng.gen_range(0..h + 3),
            rng.gen_range(0..w + 3),
            rng.gen_range(0..h + 3),
        );
        match o.detect_and_compute_roi(view, roi) {
            Ok(f) => assert!(
                roi.fits_in(w, h)
                    && f.keypoints()
                        .iter()
                        .all(|k| roi.contains(k.x as usize, k.y as usize))
            ),
            Err(e) => {
                assert!(matches!(e, VisionError::RoiOutOfBounds { .. }) && !roi.fits_in(w, h))
            }
        }
        // The simulator accepts the first size and rejects any other.
        match sim.step(view) {
            Ok(frame) => assert_eq!((frame.width(), frame.height()), (w, h)),
            Err(e) => assert!(matches!(e, VisionError::SizeMismatch { .. })),
        }
    }
}
