mod common;
use std::time::{Duration, Instant};
use rand::{Rng, SeedableRng};
use uavcast_log::*;
#[test]
fn scratch() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let msgs = common::every_kind(0);
    let mut slow: Vec<(Duration, String)> = vec![];
    for m in &msgs {
        for enc in [Encoding::Ros1, Encoding::Ros2Cdr] {
            let b = encode(enc, m).unwrap();
            for _ in 0..200 {
                let mut d = b.clone();
                for _ in 0..3 { let at = rng.gen_range(0..d.len()); d[at] = rng.r#gen(); }
                for k in MessageKind::ALL { for e2 in [Encoding::Ros1, Encoding::Ros2Cdr] {
                    let t = Instant::now();
                    let r = decode_kind(e2, k, &d);
                    let td = t.elapsed();
                    slow.push((td, format!("{:?} as {k:?} {e2:?}: {:?}", m.kind(), r.map(|_| ()).map_err(|e| e.to_string()))));
                }}
            }
        }
    }
    slow.sort(); for s in slow.iter().rev().take(8) { eprintln!("{:?} {}", s.0, s.1); }
    eprintln!("total {:?}", slow.iter().map(|s| s.0).sum::<Duration>());
}
