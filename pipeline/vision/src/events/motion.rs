//! Image motion from event blobs: pairing the blobs of consecutive event
//! frames by their centroids.

use crate::events::blobs::EventBlob;

/// A blob seen in two consecutive frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlobMatch {
    /// Index into the earlier frame's blobs.
    pub previous: usize,
    /// Index into the later frame's blobs.
    pub current: usize,
    /// `current.centroid - previous.centroid`, in pixels.
    pub displacement_px: [f32; 2],
}

/// Pairs blobs of consecutive frames whose centroids are mutual nearest
/// neighbours no more than `max_distance_px` apart; the displacement of a
/// pair is the blob's image motion over the interval.
pub fn match_blobs(
    previous: &[EventBlob],
    current: &[EventBlob],
    max_distance_px: f32,
) -> Vec<BlobMatch> {
    let d2 = |a: &EventBlob, b: &EventBlob| {
        let dx = b.centroid[0] - a.centroid[0];
        let dy = b.centroid[1] - a.centroid[1];
        dx * dx + dy * dy
    };
    let nearest = |from: &EventBlob, among: &[EventBlob]| -> Option<(usize, f32)> {
        among
            .iter()
            .enumerate()
            .map(|(i, b)| (i, d2(from, b)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    };
    let mut out = Vec::new();
    // A negative or NaN limit matches nothing.
    if max_distance_px.is_nan() || max_distance_px < 0.0 {
        return out;
    }
    let limit = max_distance_px * max_distance_px;
    for (i, p) in previous.iter().enumerate() {
        let Some((j, dist)) = nearest(p, current) else {
            break;
        };
        if dist > limit || nearest(&current[j], previous).map(|(k, _)| k) != Some(i) {
            continue;
        }
        let c = &current[j];
        out.push(BlobMatch {
            previous: i,
            current: j,
            displacement_px: [c.centroid[0] - p.centroid[0], c.centroid[1] - p.centroid[1]],
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::{BlobConfig, EventFrame};

    fn frame(w: usize, h: usize, cells: &[(usize, usize, i8)]) -> EventFrame {
        let mut c = vec![0i8; w * h];
        for &(x, y, v) in cells {
            c[y * w + x] = v;
        }
        EventFrame::from_counts(w, h, c).unwrap()
    }

    #[test]
    fn blob_matching_measures_motion() {
        let a = frame(40, 20, &[(5, 5, 1), (6, 5, 1), (30, 10, -1)]);
        let b = frame(40, 20, &[(8, 6, 1), (9, 6, 1), (31, 12, -1)]);
        let pa = a.blobs(&BlobConfig::default()).unwrap();
        let pb = b.blobs(&BlobConfig::default()).unwrap();
        let m = match_blobs(&pa, &pb, 5.0);
        assert_eq!(m.len(), 2);
        let first = m.iter().find(|m| pa[m.previous].bbox.x == 5).unwrap();
        assert_eq!(first.displacement_px, [3.0, 1.0]);
        assert!(match_blobs(&pa, &pb, 2.0).len() < 2);
        assert!(match_blobs(&pa, &[], 5.0).is_empty());
        assert!(match_blobs(&pa, &pb, -5.0).is_empty());
        assert!(match_blobs(&pa, &pb, f32::NAN).is_empty());
    }
}
