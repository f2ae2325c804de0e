//! The training run's per-log work on several threads, results in log
//! order. Each worker owns what its items need besides themselves (nothing
//! when labelling; a copy of the model when running it), and an item's
//! result depends on the item alone, so a run gives the same results
//! whatever the number of workers. candle runs one kernel thread
//! (`cli/src/training_env.rs`), so two workers use two cores where one
//! batched forward could not. Measured (RESULTS, sessions 29–30): the σ
//! calibration gains (81 → 47 s); the stage-2 probes lost in a full run
//! (77 → 125 s) while glibc handed each forward's memory back to the
//! kernel, and gain (53 s) with the allocator settings of
//! `cli/src/training_env.rs` and the model's inference graph.

use std::sync::{Mutex, PoisonError, mpsc};

use super::TrainProgress;
use crate::error::{EstimatorError, Result};

/// What a worker thread reports.
enum Message<T> {
    Progress(TrainProgress),
    /// Boxed: a log's samples against many small progress messages.
    Done(usize, Box<Result<T>>),
}

/// `work(worker, i, item, progress)` for every item, on one thread per
/// worker (no more threads than items; items handed out in order, progress
/// forwarded from the calling thread). With one worker, or one item, it
/// all runs on the calling thread.
pub(super) fn ordered<W, I, T, F>(workers: &mut [W], items: Vec<I>, progress: &mut dyn FnMut(TrainProgress), work: F) -> Vec<Result<T>>
where
    W: Send,
    I: Send,
    T: Send,
    F: Fn(&mut W, usize, I, &mut dyn FnMut(TrainProgress)) -> Result<T> + Sync,
{
    let n = items.len();
    let threads = workers.len().min(n);
    if threads <= 1 {
        return match workers.first_mut() {
            Some(w) => items.into_iter().enumerate().map(|(i, item)| work(w, i, item, progress)).collect(),
            None => (0..n).map(|i| Err(EstimatorError::config("training", format!("no worker for item {i}")))).collect(),
        };
    }
    let queue = Mutex::new(items.into_iter().enumerate());
    let mut results: Vec<Option<Result<T>>> = (0..n).map(|_| None).collect();
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel();
        for worker in workers.iter_mut().take(threads) {
            let (tx, queue, work) = (tx.clone(), &queue, &work);
            scope.spawn(move || {
                loop {
                    // The lock is released at the end of this statement, not held while working.
                    let next = queue.lock().unwrap_or_else(PoisonError::into_inner).next();
                    let Some((i, item)) = next else { break };
                    // The receiver lives until every sender is gone.
                    let r = work(worker, i, item, &mut |p| {
                        let _ = tx.send(Message::Progress(p));
                    });
                    let _ = tx.send(Message::Done(i, Box::new(r)));
                }
            });
        }
        drop(tx);
        for message in rx {
            match message {
                Message::Progress(p) => progress(p),
                Message::Done(i, r) => results[i] = Some(*r),
            }
        }
    });
    // A thread that panicked re-panics when the scope ends, so every item has its result.
    results
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.unwrap_or_else(|| Err(EstimatorError::config("training", format!("item {i} was not processed")))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::ordered;

    /// Results come back in item order, each from its own item, whatever
    /// the number of workers; every item is worked once.
    #[test]
    fn results_are_in_item_order_whatever_the_workers() {
        let items: Vec<u64> = (0..40).collect();
        let run = |workers: usize| {
            let mut used = vec![0usize; workers];
            let mut seen = 0;
            let out: Vec<u64> = ordered(&mut used, items.clone(), &mut |_| seen += 1, |used, _, x, p| {
                *used += 1;
                p(super::TrainProgress::Frames { log: x as usize, frames: 1 });
                // Uneven work, so the threads finish out of order.
                std::thread::sleep(std::time::Duration::from_micros(50 * (x % 7)));
                Ok(x * x)
            })
            .into_iter()
            .collect::<crate::error::Result<_>>()
            .unwrap();
            assert_eq!(seen, 40);
            (out, used)
        };
        let (one, _) = run(1);
        assert_eq!(one, items.iter().map(|x| x * x).collect::<Vec<_>>());
        let (three, used) = run(3);
        assert_eq!(three, one);
        assert_eq!(used.iter().sum::<usize>(), 40);
        let none: Vec<crate::error::Result<u64>> = ordered(&mut Vec::<()>::new(), vec![1u64], &mut |_| {}, |_, _, x, _| Ok(x));
        assert!(none[0].is_err());
    }
}
