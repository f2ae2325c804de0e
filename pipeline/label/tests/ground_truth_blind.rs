//! The labeller never reads the ground-truth topic: removing it from the
//! log, or replacing its positions with wrong ones, leaves every label and
//! every estimate unchanged. Also: a rig.yaml that names the ground-truth
//! topic as a sensor topic is refused.

mod common;

use uavcast_label::{LabelConfig, LabelError, LabelOutput, StageSeconds, label_log_bytes};
use uavcast_log::{Encoding, LogReader, LogWriter, RosMessage};
use uavcast_sim::DroneType;

/// Re-writes a log message by message, dropping or altering the
/// ground-truth topic.
fn rewrite(bytes: &[u8], encoding: Encoding, gt_topic: &str, drop_gt: bool) -> (Vec<u8>, usize) {
    let mut writer = LogWriter::new(std::io::Cursor::new(Vec::new()), encoding).unwrap();
    let mut gt_seen = 0;
    for m in LogReader::new(bytes) {
        let m = m.unwrap();
        let mut message = m.decode().unwrap();
        if &*m.topic == gt_topic {
            gt_seen += 1;
            if drop_gt {
                continue;
            }
            if let RosMessage::PointStamped(p) = &mut message {
                p.point.x += 50.0;
                p.point.z -= 7.0;
            }
        }
        writer.write(&m.topic, m.log_time_ns, &message).unwrap();
    }
    (writer.finish().unwrap().into_inner(), gt_seen)
}

fn without_timings(mut out: LabelOutput) -> LabelOutput {
    out.summary.seconds = StageSeconds::default();
    out.summary.orb_seconds = 0.0;
    out
}

#[test]
fn labels_are_identical_without_or_with_wrong_ground_truth() {
    let log = common::sim(21, 8.0, DroneType::Mavic3, false, true);
    let gt = log.rig.ground_truth_topic.clone().expect("the simulator names its ground-truth topic");
    let config = LabelConfig::default();
    let label = |bytes: &[u8]| without_timings(label_log_bytes(bytes, &log.rig, &log.camera, &config, &mut |_| {}).unwrap());
    let original = label(&log.bytes);
    assert!(!original.rows.is_empty(), "the log must give labels for the comparison to mean something");

    let (stripped, gt_messages) = rewrite(&log.bytes, Encoding::Ros1, &gt, true);
    assert!(gt_messages > 50, "the simulated log carries ground truth ({gt_messages} messages)");
    let (_, left) = rewrite(&stripped, Encoding::Ros1, &gt, true);
    assert_eq!(left, 0, "the stripped log has no ground truth");
    assert_eq!(label(&stripped), original, "labels change when the ground-truth topic is removed");

    let (corrupted, _) = rewrite(&log.bytes, Encoding::Ros1, &gt, false);
    assert_eq!(label(&corrupted), original, "labels change when the ground-truth positions change");
}

#[test]
fn a_rig_that_names_the_ground_truth_topic_as_a_sensor_is_refused() {
    let log = common::sim(22, 1.0, DroneType::Mavic2, false, false);
    let mut rig = log.rig.clone();
    rig.radars[0].topic = rig.ground_truth_topic.clone().unwrap();
    let err = label_log_bytes(&log.bytes, &rig, &log.camera, &LabelConfig::default(), &mut |_| {}).unwrap_err();
    assert!(matches!(err, LabelError::Topic { .. }), "{err}");
    assert!(err.to_string().contains("ground-truth"), "{err}");
}
