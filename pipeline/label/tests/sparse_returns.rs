//! A drone that one LiDAR returns from in a few of its scans only: seed
//! 30's mavic3 (day, ROS 2) at 36–61 m, which the Avia alone sees, in 1–6
//! of every five scans from 3.5 s on. Algorithm 1's pair of consecutive
//! frames after Δt seldom holds it twice, so no track forms and nothing is
//! labelled; pairing the Avia's frames through the scans that miss it
//! (`LabelConfig::tknn_skip_s`, a fallback for a sensor with no track of
//! its own) tracks it.

mod common;

use uavcast_label::LabelConfig;
use uavcast_sim::DroneType;

#[test]
fn a_drone_seen_in_a_few_scans_is_tracked_through_the_scans_that_miss_it() {
    let log = common::sim(30, 14.0, DroneType::Mavic3, false, false);
    let sparse = common::label(&log, &LabelConfig::default());
    let paper = common::label(&log, &LabelConfig { tknn_skip_s: 0.0, ..LabelConfig::default() });
    let (f, g) = (common::figures(&log, &sparse), common::figures(&log, &paper));
    eprintln!("sparse pairing   : {}", f.line());
    eprintln!("the paper's pairs: {}", g.line());

    assert_eq!(g.labels, 0, "with consecutive frames only, no track (the case this test is for)");
    assert!(paper.summary.sensor_clocks.iter().all(|c| !c.sparse_pairing));
    let reference = sparse.summary.sensor_clocks.iter().find(|c| c.reference).expect("a reference sensor");
    assert!(reference.sparse_pairing, "the reference ({}) is the sensor tracked through its misses", reference.name);

    // Measured (release): 321 labels, median 0.28 px, p90 0.71 px, 3-D
    // median 0.083 m, every observable frame labelled, rotation 0.046° off.
    assert!(f.labels >= 250, "{} labels", f.labels);
    assert!(f.median_px <= 3.0 && f.p90_px <= 8.0, "median {:.2} px, p90 {:.2} px", f.median_px, f.p90_px);
    assert!(f.median_pos_m <= 0.3, "3-D median {:.3} m", f.median_pos_m);
    assert!(f.observable_coverage >= 0.9, "observable coverage {:.2} of {}", f.observable_coverage, f.observable_frames);
    assert!(f.rotation_error_deg <= 0.2, "rotation {:.3}° off", f.rotation_error_deg);
    assert_eq!(f.labels_not_visible, 0);
}
