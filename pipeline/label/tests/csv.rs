//! `labels.csv`: the contract's header exactly, one parseable row per label,
//! and the progress callback's stages.

mod common;

use uavcast_label::{CSV_HEADER, LabelConfig, Stage, label_log_bytes, write_labels_csv};
use uavcast_sim::DroneType;

#[test]
fn csv_has_the_contract_header_and_one_row_per_label() {
    let log = common::sim(4, 6.0, DroneType::Mavic2, false, false);
    let mut stages = Vec::new();
    let out = label_log_bytes(&log.bytes, &log.rig, &log.camera, &LabelConfig::default(), &mut |p| {
        assert!(p.done <= p.total, "{p:?}");
        if stages.last() != Some(&p.stage) {
            stages.push(p.stage);
        }
    })
    .unwrap();
    assert_eq!(
        stages,
        [Stage::ReadingRangeSensors, Stage::Tracking, Stage::ReadingCamera, Stage::Aligning, Stage::Labelling]
    );
    assert!(!out.rows.is_empty());
    let mut buf = Vec::new();
    write_labels_csv(&out.rows, &mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("timestamp_ns,u,v,x,y,z,vx,vy,vz,ax,ay,az,score"));
    assert_eq!(CSV_HEADER, "timestamp_ns,u,v,x,y,z,vx,vy,vz,ax,ay,az,score");
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), out.rows.len());
    let stamps: Vec<i64> = log.truth.frames.iter().map(|f| f.timestamp_ns).collect();
    for (line, row) in rows.iter().zip(&out.rows) {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), 13, "{line}");
        assert_eq!(fields[0].parse::<i64>().unwrap(), row.timestamp_ns);
        assert!(stamps.contains(&row.timestamp_ns), "a label at a camera frame's stamp");
        let values: Vec<f64> = fields[1..].iter().map(|f| f.parse().unwrap()).collect();
        assert!((values[0] - row.pixel[0]).abs() < 1e-3 && (values[1] - row.pixel[1]).abs() < 1e-3);
        assert!((values[2] - row.position_in_rig_m[0]).abs() < 1e-4);
        let score = values[11];
        assert!(score > 0.0 && score <= 1.0, "{line}");
    }
    // Rows are in stamp order, one per frame.
    assert!(out.rows.windows(2).all(|w| w[0].timestamp_ns < w[1].timestamp_ns));
}
