//! Event cues on a rendered scene: a small dark drone crossing a bright,
//! noisy sky. The events must locate it (blob box and centroid), give its
//! image motion (blob matching, polarity dipole) and place a detection
//! window that contains it.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavcast_vision::events::{
    BlobConfig, Event, EventConfig, EventFrame, EventSimulator, Polarity, match_blobs,
};
use uavcast_vision::{GrayView, Rect};

const W: usize = 320;
const H: usize = 180;
const RADIUS: f32 = 4.0;

/// Sky gradient with +-2 grey levels of sensor noise and a dark disc at
/// `(cx, cy)` (anti-aliased by 4x4 supersampling).
fn render(cx: f32, cy: f32, rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut img = vec![0u8; W * H];
    for y in 0..H {
        for x in 0..W {
            let sky = 200.0 - 40.0 * y as f32 / H as f32;
            let mut cover = 0.0;
            for sy in 0..4 {
                for sx in 0..4 {
                    let (px, py) = (
                        x as f32 + (sx as f32 + 0.5) / 4.0 - 0.5,
                        y as f32 + (sy as f32 + 0.5) / 4.0 - 0.5,
                    );
                    if (px - cx).hypot(py - cy) <= RADIUS {
                        cover += 1.0 / 16.0;
                    }
                }
            }
            let v = sky * (1.0 - cover) + 40.0 * cover + rng.gen_range(-2.0..2.0f32);
            img[y * W + x] = v.clamp(0.0, 255.0) as u8;
        }
    }
    img
}

#[test]
fn events_find_and_follow_a_small_moving_target() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut sim = EventSimulator::new(EventConfig::default()).unwrap();
    let (vx, vy) = (3.0f32, 1.0f32); // px per frame
    let start = (60.0f32, 70.0f32);
    let mut previous_blobs = Vec::new();
    let mut motions = Vec::new();
    for i in 0..12 {
        let (cx, cy) = (start.0 + vx * i as f32, start.1 + vy * i as f32);
        let frame = render(cx, cy, &mut rng);
        let events = sim
            .step(GrayView::from_packed(W, H, &frame).unwrap())
            .unwrap();
        if i == 0 {
            assert_eq!(events.total_events(), 0);
            continue;
        }
        // The sky's +-2 levels at ~180 are 0.02 log units, far below the
        // 0.25 threshold: events come from the target only, mostly in one
        // blob; partly covered edge pixels may fire a frame late, behind it.
        let blobs = events
            .blobs(&BlobConfig {
                link_radius: 2,
                min_pixels: 1,
            })
            .unwrap();
        let b = &blobs[0];
        for other in &blobs[1..] {
            assert!(other.pixels <= 6, "frame {i}: {blobs:?}");
            let on_trail = (0..=i).any(|j| {
                let (tx, ty) = (start.0 + vx * j as f32, start.1 + vy * j as f32);
                (other.centroid[0] - tx).hypot(other.centroid[1] - ty) <= RADIUS + 1.0
            });
            assert!(on_trail, "frame {i}: stray events {other:?}");
        }
        // The blob spans the disc's old and new positions.
        let (px, py) = (cx - vx, cy - vy);
        let reach = RADIUS + 1.5;
        assert!(
            b.bbox.x as f32 <= px - RADIUS + 1.0 && b.bbox.right() as f32 >= cx + RADIUS - 1.0,
            "{b:?}"
        );
        assert!((b.bbox.width as f32) < 2.0 * reach + vx + 2.0);
        let mid = ((px + cx) / 2.0, (py + cy) / 2.0);
        assert!(
            (b.centroid[0] - mid.0).hypot(b.centroid[1] - mid.1) < 3.0,
            "{b:?} vs {mid:?}"
        );
        // Dark target moving right: the leading edge darkens (OFF), the
        // trailing edge brightens (ON).
        let (on, off) = (b.positive_centroid.unwrap(), b.negative_centroid.unwrap());
        assert!(off[0] - on[0] > 2.0, "dipole {on:?} -> {off:?}");
        // A 32x32 detection window on the blob holds the whole target.
        let win = Rect::centered_window(b.centroid[0], b.centroid[1], 32, 32, W, H).unwrap();
        let target = Rect::new((cx - RADIUS) as usize, (cy - RADIUS) as usize, 9, 9);
        assert_eq!(
            win.intersection(&target),
            Some(target),
            "{win} misses {target}"
        );
        // The main blobs of consecutive frames pair up; their displacement
        // is the target's image motion.
        let main = vec![b.clone()];
        if let [m] = match_blobs(&previous_blobs, &main, 10.0)[..] {
            motions.push(m.displacement_px);
        }
        previous_blobs = main;
    }
    assert_eq!(motions.len(), 10);
    let mean = |k: usize| motions.iter().map(|m| m[k]).sum::<f32>() / motions.len() as f32;
    println!("mean blob motion ({}, {}) px/frame", mean(0), mean(1));
    assert!((mean(0) - vx).abs() < 0.3 && (mean(1) - vy).abs() < 0.3);
}

#[test]
fn real_event_streams_use_the_same_frame_type() {
    // A real camera reporting the same kind of edge: OFF ahead, ON behind.
    let mut events = Vec::new();
    for y in 10..14 {
        events.push(Event {
            x: 20,
            y,
            polarity: Polarity::Negative,
        });
        events.push(Event {
            x: 14,
            y,
            polarity: Polarity::Positive,
        });
        events.push(Event {
            x: 14,
            y,
            polarity: Polarity::Positive,
        });
    }
    let frame = EventFrame::from_events(64, 32, events).unwrap();
    assert_eq!((frame.positive_events(), frame.negative_events()), (8, 4));
    let blobs = frame
        .blobs(&BlobConfig {
            link_radius: 6,
            min_pixels: 1,
        })
        .unwrap();
    assert_eq!(blobs.len(), 1);
    assert_eq!(blobs[0].bbox, Rect::new(14, 10, 7, 4));
    let counts = frame.clone().into_counts();
    assert_eq!(EventFrame::from_counts(64, 32, counts).unwrap(), frame);
    assert!(
        EventFrame::from_events(
            64,
            32,
            [Event {
                x: 64,
                y: 0,
                polarity: Polarity::Positive
            }]
        )
        .is_err()
    );
}
