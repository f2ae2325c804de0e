//! The camera clock offset's σ from a block bootstrap of Algorithm 2's
//! offset profile.
//!
//! The profile's confidence region (offsets within `profile_delta_loss` of
//! the best) says how sharply the whole log's loss picks an offset. It does
//! not say how much that pick depends on which frames happened to match: a
//! profile can rise in steps as whole runs of frames leave the matched set,
//! and its minimum then sits on one such step (measured, seed 47: minimum
//! 88.6 at −160 ms, 102.8 at the true −195 ms, the region ±10 ms). The
//! bootstrap asks that directly. The frames are cut into blocks of
//! `block_s` of camera time (frames within a block share their range
//! returns, their cluster's offset from the airframe's centre and their
//! image cues, so they are not independent); each replicate draws as many
//! blocks, with replacement, sums their per-frame costs at every offset of
//! the grid (each offset's rotation as the whole log solved it) and takes
//! the arg-min. The σ is the replicates' spread.
//!
//! Deterministic: the draws come from a fixed-seed SplitMix64, so a log
//! labels the same every time.

/// Replicates drawn.
const REPLICATES: usize = 256;

/// The per-frame robust costs of the grid stage, per offset.
pub(super) struct FrameCosts<'a> {
    /// The grid's offsets, s.
    pub deltas_s: &'a [f64],
    /// `costs[i][f]`: frame `f`'s cost at `deltas_s[i]`.
    pub costs: &'a [Vec<f64>],
    /// The prior's cost at each offset's rotation (0 without one).
    pub prior: &'a [f64],
    /// Each frame's camera time, s.
    pub frame_times_s: &'a [f64],
}

/// σ of the arg-min offset over block-bootstrap replicates, s; 0 with
/// fewer than two blocks (nothing to resample) or `block_s` ≤ 0.
pub(super) fn offset_sigma_s(costs: &FrameCosts<'_>, block_s: f64) -> f64 {
    let n_frames = costs.frame_times_s.len();
    if !(block_s > 0.0) || n_frames == 0 || costs.deltas_s.is_empty() {
        return 0.0;
    }
    let t0 = costs.frame_times_s.iter().copied().fold(f64::INFINITY, f64::min);
    // Blocks that hold frames, in time order.
    let mut block_of: Vec<usize> = costs.frame_times_s.iter().map(|t| ((t - t0) / block_s).floor().max(0.0) as usize).collect();
    let mut ids: Vec<usize> = block_of.clone();
    ids.sort_unstable();
    ids.dedup();
    for b in &mut block_of {
        *b = ids.binary_search(b).unwrap_or(0);
    }
    let n_blocks = ids.len();
    if n_blocks < 2 {
        return 0.0;
    }
    // Per offset, the summed cost of each block.
    let block_costs: Vec<Vec<f64>> = costs
        .costs
        .iter()
        .map(|frame_costs| {
            let mut sums = vec![0.0; n_blocks];
            for (f, c) in frame_costs.iter().enumerate().take(n_frames) {
                sums[block_of[f]] += c;
            }
            sums
        })
        .collect();
    let mut rng = SplitMix64(0x9e37_79b9_7f4a_7c15);
    let mut counts = vec![0.0f64; n_blocks];
    let mut picks = Vec::with_capacity(REPLICATES);
    for _ in 0..REPLICATES {
        counts.iter_mut().for_each(|c| *c = 0.0);
        for _ in 0..n_blocks {
            counts[rng.below(n_blocks)] += 1.0;
        }
        let best = block_costs
            .iter()
            .zip(costs.prior)
            .map(|(sums, prior)| prior + sums.iter().zip(&counts).map(|(s, c)| s * c).sum::<f64>())
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| costs.deltas_s[i]);
        if let Some(d) = best {
            picks.push(d);
        }
    }
    if picks.len() < 2 {
        return 0.0;
    }
    let mean = picks.iter().sum::<f64>() / picks.len() as f64;
    (picks.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (picks.len() - 1) as f64).sqrt()
}

/// SplitMix64 (Steele, Lea and Flood 2014): a small, fixed-seed generator.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (n ≥ 1; the modulo bias is below 2⁻⁵⁰ for the block counts here).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two halves of a log that prefer offsets 40 ms apart, each frame's
    /// cost a narrow well (the region between them costs both halves):
    /// the arg-min flips between the two from replicate to replicate, so σ
    /// is about half the distance. Every block agreeing gives 0.
    #[test]
    fn blocks_that_disagree_spread_the_offset_and_agreeing_ones_do_not() {
        let deltas: Vec<f64> = (-10..=10).map(|i| f64::from(i) * 0.01).collect();
        let times: Vec<f64> = (0..240).map(|k| f64::from(k) / 30.0).collect();
        // Frame f prefers offset `want(f)`: a parabola about it.
        let costs_for = |want: &dyn Fn(usize) -> f64| -> Vec<Vec<f64>> {
            deltas.iter().map(|d| (0..times.len()).map(|f| ((d - want(f)) / 0.01).powi(2).min(4.0)).collect()).collect()
        };
        let prior = vec![0.0; deltas.len()];
        let split = costs_for(&|f| if times[f] < 4.0 { -0.02 } else { 0.02 });
        let sigma = offset_sigma_s(&FrameCosts { deltas_s: &deltas, costs: &split, prior: &prior, frame_times_s: &times }, 1.0);
        assert!(sigma > 0.01 && sigma < 0.03, "σ {sigma}");
        let agree = costs_for(&|_| 0.03);
        let sigma = offset_sigma_s(&FrameCosts { deltas_s: &deltas, costs: &agree, prior: &prior, frame_times_s: &times }, 1.0);
        assert!(sigma < 1e-12, "σ {sigma}");
        // One block only (or the bootstrap off): nothing to resample.
        assert_eq!(offset_sigma_s(&FrameCosts { deltas_s: &deltas, costs: &split, prior: &prior, frame_times_s: &times }, 10.0), 0.0);
        assert_eq!(offset_sigma_s(&FrameCosts { deltas_s: &deltas, costs: &split, prior: &prior, frame_times_s: &times }, 0.0), 0.0);
    }
}
