//! Brute-force Hamming matching of ORB descriptors, with OpenCV's
//! `BFMatcher(NORM_HAMMING, crossCheck)` semantics plus the usual filters.
//!
//! Every query descriptor is compared with every train descriptor (4 XORs
//! and popcounts per pair, train set stored as four word columns so the
//! inner loop vectorises). A match is the nearest train descriptor (lowest
//! index on ties, as OpenCV). Options: cross-check (the query must also be
//! the train descriptor's nearest), a maximum distance, Lowe's ratio test
//! (nearest < ratio * second nearest), and an admissibility predicate for
//! spatial gating.

use crate::error::VisionError;
use crate::orb::brief::Descriptor;

/// Which nearest-neighbour matches to keep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchConfig {
    /// Keep a match only when each side is the other's nearest neighbour.
    pub cross_check: bool,
    /// Drop matches farther than this many bits (`None`: no limit).
    pub max_distance: Option<u32>,
    /// Lowe's ratio test: keep a match when `best < ratio * second_best`
    /// (`None`: off). Must lie in `(0, 1]`.
    pub ratio: Option<f32>,
}

impl Default for MatchConfig {
    /// Cross-checked matches of at most 64 bits (a quarter of the
    /// descriptor; unrelated ORB descriptors differ by about 128).
    fn default() -> Self {
        Self {
            cross_check: true,
            max_distance: Some(64),
            ratio: None,
        }
    }
}

impl MatchConfig {
    fn validate(&self) -> Result<(), VisionError> {
        if let Some(r) = self.ratio
            && !(r > 0.0 && r <= 1.0)
        {
            let reason = format!("must lie in (0, 1], found {r}");
            return Err(VisionError::invalid("ratio", reason));
        }
        Ok(())
    }
}

/// One match: `query[query]` is nearest to `train[train]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Match {
    /// Index into the query descriptors.
    pub query: usize,
    /// Index into the train descriptors.
    pub train: usize,
    /// Hamming distance in bits.
    pub distance: u32,
}

/// Matches every query descriptor against all train descriptors; matches
/// are in query order.
pub fn match_descriptors(
    query: &[Descriptor],
    train: &[Descriptor],
    config: &MatchConfig,
) -> Result<Vec<Match>, VisionError> {
    match_descriptors_where(query, train, config, |_, _| true)
}

/// As [`match_descriptors`], considering only the pairs `(q, t)` for which
/// `admissible(q, t)` holds (for example keypoints within a search radius);
/// the cross-check is evaluated over admissible pairs too.
pub fn match_descriptors_where<F>(
    query: &[Descriptor],
    train: &[Descriptor],
    config: &MatchConfig,
    admissible: F,
) -> Result<Vec<Match>, VisionError>
where
    F: Fn(usize, usize) -> bool,
{
    config.validate()?;
    if query.is_empty() || train.is_empty() {
        return Ok(Vec::new());
    }
    let columns: [Vec<u64>; 4] =
        std::array::from_fn(|w| train.iter().map(|d| d.words()[w]).collect());
    let mut row = vec![0u32; train.len()];
    // Per train descriptor: nearest query (distance, index), first on ties.
    let mut col_best = vec![(u32::MAX, usize::MAX); train.len()];
    // Per query: (best distance, best index, second best distance).
    let mut row_best = Vec::with_capacity(query.len());
    for (qi, q) in query.iter().enumerate() {
        distances(q, &columns, &mut row);
        let (mut best, mut best_i, mut second) = (u32::MAX, usize::MAX, u32::MAX);
        for (ti, &d) in row.iter().enumerate() {
            if !admissible(qi, ti) {
                continue;
            }
            if d < best {
                second = best;
                best = d;
                best_i = ti;
            } else if d < second {
                second = d;
            }
            let cb = &mut col_best[ti];
            if d < cb.0 {
                *cb = (d, qi);
            }
        }
        row_best.push((best, best_i, second));
    }
    let mut out = Vec::new();
    for (qi, &(best, ti, second)) in row_best.iter().enumerate() {
        if ti == usize::MAX {
            continue;
        }
        if config.cross_check && col_best[ti].1 != qi {
            continue;
        }
        if config.max_distance.is_some_and(|m| best > m) {
            continue;
        }
        if let Some(r) = config.ratio
            && second != u32::MAX
            && best as f32 >= r * second as f32
        {
            continue;
        }
        out.push(Match {
            query: qi,
            train: ti,
            distance: best,
        });
    }
    Ok(out)
}

/// Hamming distances from `q` to every train descriptor.
#[inline(never)]
fn distances(q: &Descriptor, columns: &[Vec<u64>; 4], out: &mut [u32]) {
    let [q0, q1, q2, q3] = q.words();
    let [c0, c1, c2, c3] = columns;
    for ((((o, &a), &b), &c), &d) in out.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
        *o = (a ^ q0).count_ones()
            + (b ^ q1).count_ones()
            + (c ^ q2).count_ones()
            + (d ^ q3).count_ones();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(rng: &mut ChaCha8Rng) -> Descriptor {
        Descriptor::from_words(std::array::from_fn(|_| rng.r#gen()))
    }

    fn flip(d: &Descriptor, bits: &[usize]) -> Descriptor {
        let mut w = d.words();
        for &b in bits {
            w[b / 64] ^= 1 << (b % 64);
        }
        Descriptor::from_words(w)
    }

    #[test]
    fn finds_perturbed_copies_and_agrees_with_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let train: Vec<Descriptor> = (0..200).map(|_| random(&mut rng)).collect();
        let query: Vec<Descriptor> = train
            .iter()
            .rev()
            .map(|d| {
                flip(
                    d,
                    &[
                        rng.gen_range(0..256),
                        rng.gen_range(0..256),
                        rng.gen_range(0..256),
                    ],
                )
            })
            .collect();
        let cfg = MatchConfig {
            cross_check: false,
            max_distance: None,
            ratio: None,
        };
        let m = match_descriptors(&query, &train, &cfg).unwrap();
        assert_eq!(m.len(), 200);
        for mm in &m {
            assert_eq!(mm.train, 199 - mm.query);
            assert!(mm.distance <= 3);
            let brute = train
                .iter()
                .map(|t| t.distance(&query[mm.query]))
                .min()
                .unwrap();
            assert_eq!(mm.distance, brute);
        }
        assert_eq!(
            match_descriptors(&query, &train, &MatchConfig::default())
                .unwrap()
                .len(),
            200
        );
    }

    #[test]
    fn cross_check_ratio_and_distance_filters() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let a = random(&mut rng);
        let train = vec![a, flip(&a, &[1]), random(&mut rng)];
        // Query 0 equals train 0; query 1 is 2 bits from train 0 and 3 from
        // train 1, so it loses train 0 to query 0 under cross-check.
        let query = vec![a, flip(&a, &[7, 9])];
        let plain = MatchConfig {
            cross_check: false,
            max_distance: None,
            ratio: None,
        };
        let m = match_descriptors(&query, &train, &plain).unwrap();
        assert_eq!(
            m.iter().map(|m| (m.query, m.train)).collect::<Vec<_>>(),
            vec![(0, 0), (1, 0)]
        );
        let cc = MatchConfig {
            cross_check: true,
            ..plain
        };
        assert_eq!(match_descriptors(&query, &train, &cc).unwrap().len(), 1);
        // Ratio: query 0 has best 0 and second 1 -> kept; query 1 has 2 vs 3 -> dropped at 0.6.
        let ratio = MatchConfig {
            ratio: Some(0.6),
            ..plain
        };
        let m = match_descriptors(&query, &train, &ratio).unwrap();
        assert_eq!(m.iter().map(|m| m.query).collect::<Vec<_>>(), vec![0]);
        let near = MatchConfig {
            max_distance: Some(1),
            ..plain
        };
        assert_eq!(match_descriptors(&query, &train, &near).unwrap().len(), 1);
        assert!(
            match_descriptors(
                &query,
                &train,
                &MatchConfig {
                    ratio: Some(1.5),
                    ..plain
                }
            )
            .is_err()
        );
        assert!(match_descriptors(&[], &train, &plain).unwrap().is_empty());
        // Gating: forbid train 0 for everybody.
        let m = match_descriptors_where(&query, &train, &plain, |_, t| t != 0).unwrap();
        assert!(m.iter().all(|m| m.train == 1));
    }

    #[test]
    fn ties_pick_the_lowest_index() {
        let d = Descriptor::from_words([5, 6, 7, 8]);
        let m = match_descriptors(&[d], &[d, d, d], &MatchConfig::default()).unwrap();
        assert_eq!(
            m,
            vec![Match {
                query: 0,
                train: 0,
                distance: 0
            }]
        );
    }
}
