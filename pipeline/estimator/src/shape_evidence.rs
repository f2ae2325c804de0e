//! The size-class evidence a track gathers from the model's shape head
//! (models with one, [`uavcast_model::arch::shape`]): one crop says little,
//! a track's worth of crops says which airframe it is.

/// What the track has seen of the drone's shape (models with a shape head,
/// [`uavcast_model::arch::shape`]): the summed log-probabilities of the
/// shape head over the track's detections, and the crop of the last one,
/// which the next frame's call classifies.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct ShapeEvidence {
    /// Summed log-probabilities per size class, shifted so the largest is 0.
    pub(crate) log_evidence: Vec<f32>,
    /// Crops classified into `log_evidence`.
    pub(crate) crops: usize,
    /// The crop of the last accepted detection, not yet classified.
    pub(crate) pending: Option<Vec<f32>>,
}

impl ShapeEvidence {
    /// Summed evidence of a class may fall this far below the best class:
    /// a track that has moved to another object can still turn round.
    pub(crate) const FLOOR: f32 = -20.0;

    /// Adds one crop's logits.
    pub(crate) fn add(&mut self, logits: &[f32]) {
        let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let lse = max + logits.iter().map(|l| (l - max).exp()).sum::<f32>().ln();
        if !lse.is_finite() {
            return;
        }
        if self.log_evidence.len() != logits.len() {
            self.log_evidence = vec![0.0; logits.len()];
        }
        self.log_evidence.iter_mut().zip(logits).for_each(|(e, l)| *e += l - lse);
        let best = self.log_evidence.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        self.log_evidence.iter_mut().for_each(|e| *e = (*e - best).max(Self::FLOOR));
        self.crops += 1;
    }

    /// The size-class probabilities (`None` before any crop was
    /// classified), the evidence counting as at most `max_crops` crops'
    /// worth (0: all of it).
    pub(crate) fn prior(&self, max_crops: usize) -> Option<Vec<f32>> {
        (self.crops > 0).then(|| {
            let scale = if max_crops == 0 { 1.0 } else { (max_crops as f32 / self.crops as f32).min(1.0) };
            let z: f32 = self.log_evidence.iter().map(|e| (e * scale).exp()).sum();
            self.log_evidence.iter().map(|e| (e * scale).exp() / z).collect()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::ShapeEvidence;

    #[test]
    fn shape_evidence_sums_log_probabilities_and_can_turn_round() {
        let mut e = ShapeEvidence::default();
        assert_eq!(e.prior(0), None);
        e.add(&[1.0, 0.0]);
        let p = e.prior(0).unwrap();
        assert!((p[0] - 1.0 / (1.0 + (-1.0f32).exp())).abs() < 1e-6, "{p:?}");
        for _ in 0..9 {
            e.add(&[1.0, 0.0]);
        }
        // Ten crops of e:1 odds: e^10 : 1.
        let p = e.prior(0).unwrap();
        assert!((p[1] / p[0] - (-10.0f32).exp()).abs() < 1e-6, "{p:?}");
        // Evidence is floored, so contrary crops win back within a bounded count.
        for _ in 0..100 {
            e.add(&[5.0, 0.0]);
        }
        assert_eq!(e.log_evidence, vec![0.0, ShapeEvidence::FLOOR]);
        for _ in 0..5 {
            e.add(&[0.0, 5.0]);
        }
        assert!(e.prior(0).unwrap()[1] > 0.99, "{:?}", e.prior(0));
        e.add(&[f32::NAN, 0.0]);
        assert_eq!(e.crops, 115, "a NaN crop adds nothing");
    }

    #[test]
    fn capped_evidence_is_no_surer_than_that_many_crops() {
        let mut e = ShapeEvidence::default();
        for _ in 0..4 {
            e.add(&[1.0, 0.0]);
        }
        let p1 = |k: f32| (-k).exp() / (1.0 + (-k).exp());
        for (cap, k) in [(0, 4.0), (1, 1.0), (2, 2.0), (4, 4.0), (9, 4.0)] {
            let p = e.prior(cap).unwrap();
            assert!((p[1] - p1(k)).abs() < 1e-6, "cap {cap}: {p:?}");
        }
    }
}
