//! Ground truth as a time-ordered track, linearly interpolated between
//! samples no further apart than a maximum gap.

use nalgebra::Vector3;

use crate::EvalError;

/// Ground-truth positions (rig frame) over time.
#[derive(Clone, Debug)]
pub struct TruthTrack {
    stamps_ns: Vec<i64>,
    positions_m: Vec<Vector3<f64>>,
    max_gap_ns: i64,
}

impl TruthTrack {
    /// Builds a track; samples must be strictly increasing in time. Positions
    /// are interpolated only across gaps up to `max_gap_ns`.
    pub fn new(samples: Vec<(i64, Vector3<f64>)>, max_gap_ns: i64) -> Result<Self, EvalError> {
        if samples.len() < 2 {
            return Err(EvalError::TooLittleTruth(samples.len()));
        }
        for (i, w) in samples.windows(2).enumerate() {
            if w[1].0 <= w[0].0 {
                return Err(EvalError::UnorderedTruth { index: i + 1, previous_ns: w[0].0, timestamp_ns: w[1].0 });
            }
        }
        if let Some(i) = samples.iter().position(|(_, p)| !p.iter().all(|c| c.is_finite())) {
            return Err(EvalError::NonFiniteTruth(i));
        }
        let (stamps_ns, positions_m) = samples.into_iter().unzip();
        Ok(Self { stamps_ns, positions_m, max_gap_ns })
    }

    /// Sorts and de-duplicates raw samples (keeping the first of equal stamps)
    /// before building the track.
    pub fn from_unsorted(mut samples: Vec<(i64, Vector3<f64>)>, max_gap_ns: i64) -> Result<Self, EvalError> {
        samples.sort_by_key(|(t, _)| *t);
        samples.dedup_by_key(|(t, _)| *t);
        Self::new(samples, max_gap_ns)
    }

    pub fn start_ns(&self) -> i64 {
        self.stamps_ns[0]
    }

    pub fn end_ns(&self) -> i64 {
        self.stamps_ns[self.stamps_ns.len() - 1]
    }

    /// The interpolated position at `timestamp_ns`, or `None` outside the
    /// track or inside a gap longer than the maximum.
    pub fn position_at(&self, timestamp_ns: i64) -> Option<Vector3<f64>> {
        let i = self.stamps_ns.partition_point(|t| *t <= timestamp_ns);
        if i == 0 {
            return None;
        }
        if self.stamps_ns[i - 1] == timestamp_ns {
            return Some(self.positions_m[i - 1]);
        }
        if i == self.stamps_ns.len() {
            return None;
        }
        let (t0, t1) = (self.stamps_ns[i - 1], self.stamps_ns[i]);
        if t1 - t0 > self.max_gap_ns {
            return None;
        }
        let w = (timestamp_ns - t0) as f64 / (t1 - t0) as f64;
        Some(self.positions_m[i - 1] * (1.0 - w) + self.positions_m[i] * w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_inside_and_refuses_outside_and_gaps() {
        let t = TruthTrack::new(
            vec![(0, Vector3::zeros()), (100, Vector3::new(1.0, 2.0, 3.0)), (1_000, Vector3::zeros())],
            500,
        )
        .unwrap();
        assert_eq!(t.position_at(50), Some(Vector3::new(0.5, 1.0, 1.5)));
        assert_eq!(t.position_at(100), Some(Vector3::new(1.0, 2.0, 3.0)));
        assert_eq!(t.position_at(1_000), Some(Vector3::zeros()));
        assert_eq!(t.position_at(-1), None);
        assert_eq!(t.position_at(1_001), None);
        assert_eq!(t.position_at(300), None, "inside a 900 ns gap");
        assert!(TruthTrack::new(vec![(0, Vector3::zeros()), (0, Vector3::zeros())], 1).is_err());
        assert!(TruthTrack::new(vec![(0, Vector3::zeros())], 1).is_err());
    }
}
