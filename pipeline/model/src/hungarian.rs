//! Bipartite matching of decoder queries to target boxes (DETR): the cost of
//! assigning query q to target t is
//! `−w_cls · p_q(class_t) + λ1 · ‖b_q − b_t‖₁ − λ2 · GIoU(b_q, b_t)`,
//! minimised exactly with the Kuhn–Munkres algorithm
//! (`pathfinding::kuhn_munkres_min`, on costs quantised to 1e−6).

use pathfinding::prelude::{Matrix, kuhn_munkres_min};

use crate::error::{ModelError, Result};
use crate::samples::BoxTarget;

/// Weights of the matching cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchWeights {
    /// Weight of the class-probability term.
    pub class: f32,
    /// λ1: weight of the L1 box distance.
    pub l1: f32,
    /// λ2: weight of the (negative) GIoU.
    pub giou: f32,
}

/// `(cx, cy, w, h)` → `(x0, y0, x1, y1)`.
pub fn cxcywh_to_xyxy(b: [f32; 4]) -> [f32; 4] {
    [b[0] - 0.5 * b[2], b[1] - 0.5 * b[3], b[0] + 0.5 * b[2], b[1] + 0.5 * b[3]]
}

/// Generalised IoU of two `(cx, cy, w, h)` boxes, in `[−1, 1]`.
pub fn giou(a: [f32; 4], b: [f32; 4]) -> f32 {
    let (a, b) = (cxcywh_to_xyxy(a), cxcywh_to_xyxy(b));
    let area = |x: [f32; 4]| (x[2] - x[0]).max(0.0) * (x[3] - x[1]).max(0.0);
    let iw = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let ih = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = iw * ih;
    let union = area(a) + area(b) - inter;
    let cw = a[2].max(b[2]) - a[0].min(b[0]);
    let ch = a[3].max(b[3]) - a[1].min(b[1]);
    let enclosing = (cw * ch).max(f32::MIN_POSITIVE);
    let iou = if union > 0.0 { inter / union } else { 0.0 };
    iou - (enclosing - union.max(0.0)) / enclosing
}

/// Optimal assignment `(target index, query index)` for one image.
/// `class_prob` is `M × (C + 1)` row-major, `boxes` the M predicted boxes.
pub fn match_queries(
    class_prob: &[f32],
    boxes: &[[f32; 4]],
    targets: &[BoxTarget],
    w: MatchWeights,
) -> Result<Vec<(usize, usize)>> {
    let m = boxes.len();
    if targets.is_empty() {
        return Ok(Vec::new());
    }
    if targets.len() > m || m == 0 || !class_prob.len().is_multiple_of(m) {
        return Err(ModelError::InvalidConfig(format!(
            "cannot match {} targets to {m} queries ({} class probabilities)",
            targets.len(),
            class_prob.len()
        )));
    }
    let c1 = class_prob.len() / m;
    let mut rows = Vec::with_capacity(targets.len());
    for t in targets {
        let row: Vec<i64> = (0..m)
            .map(|q| {
                let p = class_prob[q * c1 + t.class.min(c1 - 1)];
                let l1: f32 = (0..4).map(|i| (boxes[q][i] - t.cxcywh[i]).abs()).sum();
                let cost = -w.class * p + w.l1 * l1 - w.giou * giou(boxes[q], t.cxcywh);
                // Quantise: Kuhn–Munkres needs a totally ordered weight type.
                (f64::from(cost) * 1e6).round() as i64
            })
            .collect();
        rows.push(row);
    }
    let matrix = Matrix::from_rows(rows).map_err(|e| ModelError::InvalidConfig(format!("cost matrix: {e:?}")))?;
    let (_, assignment) = kuhn_munkres_min(&matrix);
    Ok(assignment.into_iter().enumerate().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn giou_known_values() {
        // Identical boxes: 1. Disjoint unit boxes 1 apart: IoU 0, enclosing 3×1,
        // union 2 → −1/3.
        assert!((giou([0.5, 0.5, 1.0, 1.0], [0.5, 0.5, 1.0, 1.0]) - 1.0).abs() < 1e-6);
        assert!((giou([0.5, 0.5, 1.0, 1.0], [2.5, 0.5, 1.0, 1.0]) + 1.0 / 3.0).abs() < 1e-6);
        // Half overlap: inter 0.5, union 1.5 → 1/3, enclosing = union.
        assert!((giou([0.5, 0.5, 1.0, 1.0], [1.0, 0.5, 1.0, 1.0]) - 1.0 / 3.0).abs() < 1e-6);
    }

    #[test]
    fn matching_beats_every_permutation() {
        let boxes = [[0.2, 0.2, 0.1, 0.1], [0.8, 0.8, 0.1, 0.1], [0.5, 0.5, 0.3, 0.3]];
        let probs = [0.5, 0.5, 0.9, 0.1, 0.2, 0.8];
        let targets = [
            BoxTarget { cxcywh: [0.78, 0.8, 0.1, 0.12], class: 0 },
            BoxTarget { cxcywh: [0.21, 0.19, 0.1, 0.1], class: 0 },
        ];
        let w = MatchWeights { class: 1.0, l1: 5.0, giou: 2.0 };
        let got = match_queries(&probs, &boxes, &targets, w).unwrap();
        assert_eq!(got, vec![(0, 1), (1, 0)]);
        let cost = |t: usize, q: usize| {
            let l1: f32 = (0..4).map(|i| (boxes[q][i] - targets[t].cxcywh[i]).abs()).sum();
            -probs[q * 2] + 5.0 * l1 - 2.0 * giou(boxes[q], targets[t].cxcywh)
        };
        let best = cost(0, 1) + cost(1, 0);
        for a in 0..3 {
            for b in 0..3 {
                if a != b {
                    assert!(cost(0, a) + cost(1, b) >= best - 1e-5);
                }
            }
        }
    }
}
