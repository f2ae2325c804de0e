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
