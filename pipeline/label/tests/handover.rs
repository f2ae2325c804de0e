//! Clocks chained through handovers, on a log where the range sensors see
//! the drone one after the other: seed 13's radar at 0–6.5 s, Mid-360 at
//! 4.5–9 s and Avia at 8.5–13.8 s (the Avia, the reference, never sees it
//! while the radar does). Without handovers only the Avia is timed and
//! only the hover it sees is labelled.

mod common;

use uavcast_label::LabelConfig;
use uavcast_sim::DroneType;

#[test]
fn sensors_that_see_the_drone_one_after_another_are_timed_through_each_other() {
    let log = common::sim(13, 14.0, DroneType::M300, true, true);
    let chained = common::label(&log, &LabelConfig::default());
    let alone = common::label(&log, &LabelConfig { clock_handover: false, ..LabelConfig::default() });
    let (f, g) = (common::figures(&log, &chained), common::figures(&log, &alone));
    eprintln!("handovers   : {}", f.line());
    eprintln!("no handovers: {}", g.line());

    let clocks = &chained.summary.sensor_clocks;
    let reference = clocks.iter().find(|c| c.reference).expect("a reference sensor");
    let true_offset_ns = |topic: &str| log.truth.sensors.iter().find(|t| t.topic == topic).expect("truth of every sensor").clock.offset_ns;
    // t_camera = t_sensor + offset_to_camera and sensor = true + offset:
    // relative to the reference, the error of a sensor's clock is
    // (offset_to_camera + true offset) − the reference's.
    let error_ns = |c: &uavcast_label::SensorClockEstimate| {
        (c.offset_to_camera_ns + true_offset_ns(&c.topic)) - (reference.offset_to_camera_ns + true_offset_ns(&reference.topic))
    };
    for c in clocks {
        eprintln!("clock {}: estimated {} handover σ {:?} ms, error {:.1} ms", c.name, c.estimated, c.handover_sigma_ms, error_ns(c) as f64 * 1e-6);
        assert!(c.estimated, "{} has no clock", c.name);
        if c.reference {
            continue;
        }
        let sigma_ms = c.handover_sigma_ms.unwrap_or_else(|| panic!("{} was not timed by a handover", c.name));
        assert!(sigma_ms > 0.0 && sigma_ms <= 50.0, "{}: σ {sigma_ms} ms", c.name);
        let err_ms = error_ns(c).abs() as f64 * 1e-6;
        assert!(err_ms <= 3.0 * sigma_ms, "{}: clock {err_ms:.1} ms off, beyond 3 × σ {sigma_ms:.1} ms", c.name);
    }
    let alone_timed = alone.summary.sensor_clocks.iter().filter(|c| c.estimated).count();
    assert_eq!(alone_timed, 1, "without handovers only the reference is timed");
    // The approach is labelled too, and the labels are better for it.
    assert!(f.coverage >= g.coverage + 0.3, "coverage {:.2} with handovers against {:.2} without", f.coverage, g.coverage);
    assert!(f.median_px < g.median_px, "median {:.2} px with handovers against {:.2} without", f.median_px, g.median_px);
    assert_eq!(f.labels_not_visible, 0);

    // The labels resting on handed-over sensors say how uncertain they are:
    // before 8.5 s the Avia has not seen the drone, so those labels come
    // from the radar and the Mid-360 alone. Measured: 144 labels, 100 %
    // within 2σ (3-D error / σ 1.21 on average); without the clock σ on the
    // clusters 194 labels, also 100 % (1.29): on this log the radar's
    // angles and the Mid-360's partial views already cover the clock error.
    let t0 = log.truth.frames.first().expect("frames").timestamp_ns;
    let early: Vec<bool> = chained
        .rows
        .iter()
        .filter(|r| r.timestamp_ns < t0 + 8_500_000_000)
        .filter_map(|r| {
            let truth = log.truth.frames.iter().find(|t| t.timestamp_ns == r.timestamp_ns)?;
            let error_m = (nalgebra::Vector3::from(r.position_in_rig_m) - nalgebra::Vector3::from(truth.position_m)).norm();
            Some(error_m <= 2.0 * r.position_sigma_m)
        })
        .collect();
    let within = early.iter().filter(|w| **w).count() as f64 / early.len().max(1) as f64;
    eprintln!("labels before the Avia sees the drone: {}, within 2σ {within:.2}", early.len());
    assert!(early.len() >= 60, "{} labels before 8.5 s", early.len());
    assert!(within >= 0.9, "labels before 8.5 s: {within:.2} within 2σ");
}
