//! Per-topic header-stamp order (`StampOrdered`): sensors on different
//! clocks with delivery jitter, too-shallow buffers, and damage.

mod common;

use common::{big_clouds, fix_at, write_log};
use uavcast_log::{Compression, Encoding, LogError, LogReader};

#[test]
fn stamp_ordered_sorts_each_topic_by_its_own_stamps() {
    // Two sensors on clocks 200 ms apart; each delivers with jitter, so log
    // order is not stamp order within a topic.
    let a = [0i64, 20, 10, 30, 50, 40, 60, 80, 70, 90];
    let b = [
        200_000_005i64,
        200_000_001,
        200_000_003,
        200_000_002,
        200_000_009,
        200_000_004,
    ];
    let mut messages = Vec::new();
    for i in 0..a.len().max(b.len()) {
        if let Some(&s) = a.get(i) {
            messages.push(("/a", messages.len() as u64, fix_at(s)));
        }
        if let Some(&s) = b.get(i) {
            messages.push(("/b", messages.len() as u64, fix_at(s)));
        }
    }
    let bytes = write_log(&messages, Encoding::Ros2Cdr, Compression::Zstd);
    let ordered: Vec<_> = LogReader::new(bytes.as_slice())
        .stamp_ordered(2)
        .map(Result::unwrap)
        .collect();
    let stamps = |topic: &str| -> Vec<i64> {
        ordered
            .iter()
            .filter(|m| &*m.topic == topic)
            .map(|m| m.message.stamp_ns())
            .collect()
    };
    let (mut sorted_a, mut sorted_b) = (a.to_vec(), b.to_vec());
    sorted_a.sort();
    sorted_b.sort();
    assert_eq!(stamps("/a"), sorted_a);
    assert_eq!(stamps("/b"), sorted_b);

    // Depth 0 cannot fix the disorder: late messages are reported, not hidden.
    let items: Vec<_> = LogReader::new(bytes.as_slice()).stamp_ordered(0).collect();
    assert_eq!(items.len(), messages.len());
    let late = items
        .iter()
        .filter(|i| matches!(i, Err(LogError::StampOutOfOrder { .. })))
        .count();
    // Nothing is held back, so every message below its topic's newest stamp
    // is late: /a: 10, 40, 70; /b: _001, _003, _002, _004 (all below _005).
    assert_eq!(late, 3 + 4);
}

#[test]
fn stamp_ordered_delivers_buffered_messages_before_a_fatal_error() {
    // Stamps decreasing in log order; the buffer (100) holds them all until
    // the damage, then they come out sorted, then the error.
    let messages = big_clouds(30, |i| 1_000_000 - i as i64);
    let bytes = write_log(&messages, Encoding::Ros1, Compression::None);
    let cut = &bytes[..bytes.len() / 2];
    let plain: Vec<_> = LogReader::new(cut).collect();
    let ordered: Vec<_> = LogReader::new(cut).stamp_ordered(100).collect();
    assert!(plain.len() > 5, "several chunks survive the cut");
    assert_eq!(plain.len(), ordered.len());
    assert!(ordered.last().unwrap().as_ref().unwrap_err().is_fatal());
    let good: Vec<_> = ordered.iter().filter_map(|i| i.as_ref().ok()).collect();
    assert_eq!(good.len(), plain.len() - 1);
    for topic in ["/lidar/a", "/lidar/b"] {
        let stamps: Vec<i64> = good
            .iter()
            .filter(|m| &*m.topic == topic)
            .map(|m| m.message.stamp_ns())
            .collect();
        assert!(
            stamps.len() > 2 && stamps.windows(2).all(|w| w[0] <= w[1]),
            "{topic}: {stamps:?}"
        );
    }
}
