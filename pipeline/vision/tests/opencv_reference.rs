//! Acceptance test: our ORB against OpenCV's on committed images.
//!
//! Reference figures and keypoints come from
//!
//! ```text
//! python3 pipeline/vision/tests/reference/opencv_orb_reference.py
//! ```
//!
//! run with OpenCV 5.1.0 (`pip install opencv-python-headless` 5.1.0, numpy
//! 2.4), which applies `cv2.ORB_create(nfeatures=500, scaleFactor=1.2,
//! nlevels=8)` to `textured_320x240.png` and to `textured_rot30_s090.png`
//! (the same image rotated 30 degrees about its centre and scaled by 0.9),
//! prints the figures quoted below and writes the keypoints and descriptors
//! to `opencv_orb_reference.json`. The script's output was:
//!
//! ```text
//! opencv_version: 5.1.0
//! base_keypoints: 459
//! warped_keypoints: 463
//! base_keypoints_per_octave: [109, 90, 75, 63, 52, 44, 24, 2]
//! cross_checked_matches: 226
//! correct_matches: 198
//! match_precision: 0.8761061946902655
//! correct_matches_per_base_keypoint: 0.43137254901960786
//! repeatable_inside: 455
//! repeated: 396
//! tolerance_px: 3.0
//! fast_corners: 661
//! ```

use std::path::PathBuf;

use serde_json::Value;
use uavcast_vision::GrayView;
use uavcast_vision::orb::{
    Descriptor, Features, MatchConfig, Orb, OrbConfig, fast_corners, match_descriptors,
};

const OPENCV_VERSION: &str = "5.1.0";
const OPENCV_BASE_KEYPOINTS: usize = 459;
const OPENCV_WARPED_KEYPOINTS: usize = 463;
const OPENCV_BASE_PER_OCTAVE: [usize; 8] = [109, 90, 75, 63, 52, 44, 24, 2];
const OPENCV_CROSS_CHECKED_MATCHES: usize = 226;
const OPENCV_CORRECT_MATCHES: usize = 198;
const OPENCV_REPEATABLE_INSIDE: usize = 455;
const OPENCV_REPEATED: usize = 396;
/// `cv2.FastFeatureDetector_create(20, True)` corners of the base image.
const OPENCV_FAST_CORNERS: usize = 661;
/// Correct-match and repeatability radius of the script, pixels.
const TOLERANCE_PX: f32 = 3.0;

/// One OpenCV keypoint row of the JSON.
#[derive(Debug, Clone)]
struct CvKeypoint {
    x: f32,
    y: f32,
    size: f32,
    angle: f32,
    octave: u8,
    descriptor: Descriptor,
}

struct Reference {
    doc: Value,
    base: Vec<CvKeypoint>,
    warped: Vec<CvKeypoint>,
    affine: [[f64; 3]; 2],
}

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/reference")
}

fn load_image(name: &str) -> image::GrayImage {
    image::open(dir().join(name))
        .expect("committed test image")
        .to_luma8()
}

fn parse_keypoints(v: &Value) -> Vec<CvKeypoint> {
    let rows = v.as_array().expect("keypoint rows");
    rows.iter()
        .map(|r| {
            let f = |i: usize| r[i].as_f64().expect("number") as f32;
            let hex = r[6].as_str().expect("descriptor hex");
            let mut bytes = [0u8; 32];
            for (i, b) in bytes.iter_mut().enumerate() {
                *b = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).expect("hex digit");
            }
            CvKeypoint {
                x: f(0),
                y: f(1),
                size: f(2),
                angle: f(3),
                octave: r[5].as_u64().expect("octave") as u8,
                descriptor: Descriptor::from_bytes(bytes),
            }
        })
        .collect()
}

fn reference() -> Reference {
    let text =
        std::fs::read_to_string(dir().join("opencv_orb_reference.json")).expect("committed JSON");
    let doc: Value = serde_json::from_str(&text).expect("valid JSON");
    let a = &doc["affine"];
    let affine =
        std::array::from_fn(|r| std::array::from_fn(|c| a[r][c].as_f64().expect("affine entry")));
    Reference {
        base: parse_keypoints(&doc["base"]),
        warped: parse_keypoints(&doc["warped"]),
        affine,
        doc,
    }
}

fn ours(img: &image::GrayImage) -> Features {
    let mut orb = Orb::new(OrbConfig::default()).expect("default config");
    orb.detect_and_compute(GrayView::from(img))
        .expect("valid image")
}

/// Per keypoint of ours, the nearest OpenCV keypoint of the same octave.
fn nearest_same_octave(ours: &Features, cv: &[CvKeypoint]) -> Vec<(f32, usize)> {
    ours.keypoints()
        .iter()
        .map(|k| {
            cv.iter()
                .enumerate()
                .filter(|(_, c)| c.octave == k.octave)
                .map(|(i, c)| ((c.x - k.x).hypot(c.y - k.y), i))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .unwrap_or((f32::INFINITY, usize::MAX))
        })
        .collect()
}

fn median(v: &mut [u32]) -> u32 {
    v.sort_unstable();
    v[v.len() / 2]
}

fn map(a: &[[f64; 3]; 2], x: f32, y: f32) -> (f32, f32) {
    let (x, y) = (f64::from(x), f64::from(y));
    (
        (a[0][0] * x + a[0][1] * y + a[0][2]) as f32,
        (a[1][0] * x + a[1][1] * y + a[1][2]) as f32,
    )
}

#[test]
fn reference_figures_are_the_quoted_ones() {
    let r = reference();
    let f = &r.doc["figures"];
    assert_eq!(f["opencv_version"], OPENCV_VERSION);
    assert_eq!(f["base_keypoints"], OPENCV_BASE_KEYPOINTS);
    assert_eq!(f["warped_keypoints"], OPENCV_WARPED_KEYPOINTS);
    assert_eq!(f["cross_checked_matches"], OPENCV_CROSS_CHECKED_MATCHES);
    assert_eq!(f["correct_matches"], OPENCV_CORRECT_MATCHES);
    assert_eq!(f["repeatable_inside"], OPENCV_REPEATABLE_INSIDE);
    assert_eq!(f["repeated"], OPENCV_REPEATED);
    assert_eq!(f["fast_corners"], OPENCV_FAST_CORNERS);
    assert_eq!(
        r.doc["fast"].as_array().map(Vec::len),
        Some(OPENCV_FAST_CORNERS)
    );
    assert_eq!(r.base.len(), OPENCV_BASE_KEYPOINTS);
    assert_eq!(r.warped.len(), OPENCV_WARPED_KEYPOINTS);
    let mut per_octave = [0usize; 8];
    r.base
        .iter()
        .for_each(|k| per_octave[usize::from(k.octave)] += 1);
    assert_eq!(per_octave, OPENCV_BASE_PER_OCTAVE);
}

#[test]
fn fast_corners_are_opencv_s() {
    let r = reference();
    let img = load_image("textured_320x240.png");
    let ours: Vec<[u64; 3]> = fast_corners(GrayView::from(&img), 20)
        .unwrap()
        .iter()
        .map(|c| [u64::from(c.x), u64::from(c.y), u64::from(c.score)])
        .collect();
    let mut ours_sorted = ours.clone();
    ours_sorted.sort_unstable();
    let cv: Vec<[u64; 3]> = r.doc["fast"]
        .as_array()
        .expect("fast rows")
        .iter()
        .map(|row| std::array::from_fn(|i| row[i].as_u64().expect("integer")))
        .collect();
    println!(
        "FAST-9 threshold 20: ours {} corners, OpenCV {}",
        ours.len(),
        cv.len()
    );
    // Same corners, same scores: the segment test, score and suppression
    // are integer arithmetic, so nothing less than equality is right.
    assert_eq!(ours_sorted, cv);
}

#[test]
fn keypoints_and_descriptors_match_opencv() {
    let r = reference();
    for (name, cv, expected_len) in [
        ("textured_320x240.png", &r.base, OPENCV_BASE_KEYPOINTS),
        (
            "textured_rot30_s090.png",
            &r.warped,
            OPENCV_WARPED_KEYPOINTS,
        ),
    ] {
        let img = load_image(name);
        let f = ours(&img);
        let nearest = nearest_same_octave(&f, cv);
        let within = |d: f32| nearest.iter().filter(|n| n.0 <= d).count() as f64 / f.len() as f64;
        let (exact, one, two) = (within(1e-3), within(1.0), within(2.0));
        let mut dist: Vec<u32> = Vec::new();
        let mut angle_err = 0f32;
        let mut size_err = 0f32;
        for ((k, desc), &(d, i)) in f.keypoints().iter().zip(f.descriptors()).zip(&nearest) {
            if d <= 1e-3 {
                dist.push(desc.distance(&cv[i].descriptor));
                let da = (k.angle_deg - cv[i].angle + 540.0).rem_euclid(360.0) - 180.0;
                angle_err = angle_err.max(da.abs());
                size_err = size_err.max((k.size - cv[i].size).abs());
            }
        }
        let identical = dist.iter().filter(|&&d| d == 0).count() as f64 / dist.len() as f64;
        let max_dist = dist.iter().copied().max().unwrap_or(0);
        let med = median(&mut dist);
        let mut level0_ours: Vec<(i64, i64)> = f
            .keypoints()
            .iter()
            .filter(|k| k.octave == 0)
            .map(|k| (k.x.round() as i64, k.y.round() as i64))
            .collect();
        let mut level0_cv: Vec<(i64, i64)> = cv
            .iter()
            .filter(|k| k.octave == 0)
            .map(|k| (k.x.round() as i64, k.y.round() as i64))
            .collect();
        level0_ours.sort_unstable();
        level0_cv.sort_unstable();
        println!(
            "{name}: ours {} / OpenCV {expected_len} keypoints; co-located exactly {:.1} %, within 1 px {:.1} %, \
             within 2 px {:.1} %; level 0 identical: {}; descriptor distance at co-located keypoints: median {med}, \
             max {max_dist}, identical {:.1} %; max angle difference {angle_err:.4} deg, max size difference {size_err}",
            f.len(),
            100.0 * exact,
            100.0 * one,
            100.0 * two,
            level0_ours == level0_cv,
            100.0 * identical,
        );
        // Tolerances. The pipeline reproduces OpenCV's arithmetic, and on
        // these images every keypoint and 98-99 % of the descriptors agree
        // exactly; the few differing bits (at most 2 per descriptor) come
        // from OpenCV's approximate atan (`fastAtan2`, up to 0.009 deg off our
        // exact angle), which moves a rotated sample point across a pixel
        // boundary. The bounds leave room for that, and for a near-tie in
        // the corner ranking, but not for any systematic difference (a wrong
        // pattern pair, blur or pyramid flips bits in most descriptors).
        assert!(
            f.len().abs_diff(expected_len) <= 1,
            "{} vs {expected_len}",
            f.len()
        );
        assert!(
            exact >= 0.99,
            "only {:.1} % of keypoints co-located",
            100.0 * exact
        );
        assert!(two >= 0.995);
        assert_eq!(level0_ours, level0_cv, "level-0 keypoint positions differ");
        assert!(med == 0, "median descriptor distance {med} bits");
        assert!(
            identical >= 0.95,
            "only {:.1} % identical descriptors",
            100.0 * identical
        );
        assert!(
            max_dist <= 4,
            "a co-located descriptor differs by {max_dist} bits"
        );
        assert!(angle_err < 0.02, "angle differs by {angle_err} deg");
        assert!(size_err < 1e-3);
    }
}

#[test]
fn rotation_and_scale_matching_is_as_good_as_opencv() {
    let r = reference();
    let base = ours(&load_image("textured_320x240.png"));
    let warped = ours(&load_image("textured_rot30_s090.png"));
    let plain = MatchConfig {
        cross_check: true,
        max_distance: None,
        ratio: None,
    };
    let matches = match_descriptors(base.descriptors(), warped.descriptors(), &plain).unwrap();
    let correct = matches
        .iter()
        .filter(|m| {
            let (k, q) = (&base.keypoints()[m.query], &warped.keypoints()[m.train]);
            let (x, y) = map(&r.affine, k.x, k.y);
            (x - q.x).hypot(y - q.y) <= TOLERANCE_PX
        })
        .count();
    let (mut inside, mut repeated) = (0, 0);
    for k in base.keypoints() {
        let (x, y) = map(&r.affine, k.x, k.y);
        if (31.0..320.0 - 31.0).contains(&x) && (31.0..240.0 - 31.0).contains(&y) {
            inside += 1;
            if warped
                .keypoints()
                .iter()
                .any(|q| (q.x - x).hypot(q.y - y) <= TOLERANCE_PX)
            {
                repeated += 1;
            }
        }
    }
    let precision = correct as f64 / matches.len() as f64;
    let cv_precision = OPENCV_CORRECT_MATCHES as f64 / OPENCV_CROSS_CHECKED_MATCHES as f64;
    println!(
        "rotation 30 deg, scale 0.9: ours {correct} correct of {} cross-checked matches ({:.1} %), \
         OpenCV {OPENCV_CORRECT_MATCHES} of {OPENCV_CROSS_CHECKED_MATCHES} ({:.1} %); repeatability ours \
         {repeated}/{inside}, OpenCV {OPENCV_REPEATED}/{OPENCV_REPEATABLE_INSIDE}",
        matches.len(),
        100.0 * precision,
        100.0 * cv_precision,
    );
    // Same keypoints and descriptors give the same matches; allow 3 % slack.
    assert!(
        correct as f64 >= 0.97 * OPENCV_CORRECT_MATCHES as f64,
        "{correct} correct matches"
    );
    assert!(precision >= cv_precision - 0.03, "precision {precision}");
    assert!(
        repeated as f64 >= 0.97 * OPENCV_REPEATED as f64,
        "repeated {repeated}"
    );
    // And far better than chance: unrelated descriptors would almost never
    // land within 3 px.
    assert!(correct as f64 / base.len() as f64 > 0.35);
}
