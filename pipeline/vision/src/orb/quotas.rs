//! How many keypoints each pyramid level keeps, and the cut to the best N
//! that keeps ties at the boundary (OpenCV's `KeyPointsFilter::retainBest`).
//!
//! Quotas fall with the level's area ratio: level `l` gets
//! `round(N (1 - f) / (1 - f^L) f^l)` with `f = 1 / scale_factor` and the
//! last level the remainder, computed in f32 as OpenCV does so both
//! libraries spread `N` identically.

/// Per-level keypoint quotas summing to `n_features` (or less when rounding
/// overshoots before the last level).
pub(crate) fn level_quotas(n_features: usize, scale_factor: f32, n_levels: usize) -> Vec<usize> {
    let factor = (1.0 / f64::from(scale_factor)) as f32;
    let denominator = 1.0 - f64::from(factor).powf(n_levels as f64) as f32;
    let mut desired = n_features as f32 * (1.0 - factor) / denominator;
    let mut quotas = Vec::with_capacity(n_levels);
    let mut sum = 0usize;
    for _ in 0..n_levels.saturating_sub(1) {
        let q = desired.round_ties_even().max(0.0) as usize;
        quotas.push(q);
        sum += q;
        desired *= factor;
    }
    quotas.push(n_features.saturating_sub(sum));
    quotas
}

/// Keeps the `n` items with the largest `key`, plus every further item tied
/// with the `n`-th (so the result may hold more than `n`); order is not kept.
pub(crate) fn retain_best<T, F>(items: &mut Vec<T>, n: usize, key: F)
where
    F: Fn(&T) -> f32,
{
    if items.len() <= n {
        return;
    }
    if n == 0 {
        items.clear();
        return;
    }
    items.select_nth_unstable_by(n - 1, |a, b| key(b).total_cmp(&key(a)));
    let boundary = key(&items[n - 1]);
    let mut end = n;
    for i in n..items.len() {
        if key(&items[i]) >= boundary {
            items.swap(i, end);
            end += 1;
        }
    }
    items.truncate(end);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opencv_default_quotas() {
        // nfeatures 500, scale 1.2, 8 levels: OpenCV's per-level counts.
        let q = level_quotas(500, 1.2, 8);
        assert_eq!(q, vec![109, 90, 75, 63, 52, 44, 36, 31]);
        assert_eq!(q.iter().sum::<usize>(), 500);
        assert_eq!(level_quotas(500, 1.2, 1), vec![500]);
    }

    #[test]
    fn retain_best_keeps_ties() {
        let mut v = vec![5.0, 1.0, 3.0, 3.0, 4.0, 3.0, 0.5];
        retain_best(&mut v, 3, |x| *x);
        v.sort_by(|a, b| b.total_cmp(a));
        assert_eq!(v, vec![5.0, 4.0, 3.0, 3.0, 3.0]);
        let mut v = vec![2.0, 1.0];
        retain_best(&mut v, 0, |x| *x);
        assert!(v.is_empty());
        let mut v = vec![2.0, 1.0];
        retain_best(&mut v, 5, |x| *x);
        assert_eq!(v.len(), 2);
    }
}
