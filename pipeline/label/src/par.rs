//! Order-preserving parallel map over the machine's threads (at most
//! [`MAX_THREADS`]), with `std::thread::scope`: the result is the same as
//! the sequential map's, whatever the thread count, so labelling stays
//! deterministic.

/// The most threads a map uses (the labeller's grids are a few hundred
/// items; more threads than this only add start-up cost).
pub(crate) const MAX_THREADS: usize = 4;

/// `items.iter().map(f).collect()`, shared out in contiguous chunks over
/// up to [`MAX_THREADS`] threads. Runs on the caller's thread when there is
/// one hardware thread or fewer than `2 × threads` items. A panic in `f` is
/// re-raised on the caller's thread, as the sequential map would raise it.
pub(crate) fn map_ordered<T: Sync, U: Send>(items: &[T], f: impl Fn(&T) -> U + Sync) -> Vec<U> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, MAX_THREADS);
    if threads == 1 || items.len() < 2 * threads {
        return items.iter().map(f).collect();
    }
    let chunk = items.len().div_ceil(threads);
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> =
            items.chunks(chunk).map(|c| scope.spawn(move || c.iter().map(f).collect::<Vec<U>>())).collect();
        handles.into_iter().flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
    })
}

#[cfg(test)]
mod tests {
    use super::map_ordered;

    #[test]
    fn keeps_the_order_of_the_sequential_map() {
        let items: Vec<u64> = (0..1001).collect();
        let squares = map_ordered(&items, |x| x * x);
        assert_eq!(squares, items.iter().map(|x| x * x).collect::<Vec<_>>());
        assert_eq!(map_ordered(&items[..3], |x| x + 1), vec![1, 2, 3]);
        assert!(map_ordered(&[] as &[u64], |x| *x).is_empty());
    }

    #[test]
    #[should_panic(expected = "item 700")]
    fn a_panic_in_the_map_reaches_the_caller() {
        let items: Vec<u64> = (0..1000).collect();
        let _ = map_ordered(&items, |&x| if x == 700 { panic!("item {x}") } else { x });
    }
}
