//! Work on numbered items on as many threads as rayon's pool has, their results consumed in order
//! on the calling thread while the rest are still being computed (and, with
//! [`run_ordered_from`], produced): the streamed CSV commands (`emtsim forward`) read, parse,
//! compute and format chunks of rows on worker threads while the calling thread writes the
//! finished ones, so that reading, computing, writing and the disk's writeback overlap instead of
//! following one another.
//!
//! Written here rather than with rayon's `par_iter().map().collect()` (which returns only when
//! every item is done, and hands the halves of the range to different threads, so the first
//! items are not finished first) or `par_bridge` (unordered): the items are handed out in order
//! under a lock, each result goes through a bounded channel, and the consumer puts the few
//! that arrive early aside until their turn. Memory is bounded by the channel and by how far the
//! fastest thread runs ahead of the slowest (a few items), not by the number of items.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::sync_channel;

/// Results in flight per worker thread (the channel's capacity is this times the threads).
const IN_FLIGHT_PER_THREAD: usize = 2;

/// Runs `work(i)` for every `i < n_items` on [`rayon::current_num_threads`] scoped threads of
/// its own (items handed out in order) and `consume(i, result)` on the calling thread for
/// `i = 0, 1, …` in order, overlapping the two. The first error of `consume` stops the workers (items already started
/// finish; later ones are not started) and is returned. The workers are plain threads (two cost
/// some 20 µs to start), so the caller may be anywhere, on one of rayon's threads or not, and
/// `work` may use rayon itself.
pub fn run_ordered<T, E, W, C>(n_items: usize, work: W, consume: C) -> Result<(), E>
where
    T: Send,
    W: Fn(usize) -> T + Sync,
    C: FnMut(usize, T) -> Result<(), E>,
{
    run_ordered_from(0..n_items, |i, _| work(i), consume)
}

/// [`run_ordered`] over the items of `source`, which the workers take in turn (one at a time,
/// under a lock, so producing an item — reading the next block of a file — overlaps with the
/// other workers' work): `work(i, item)` for the `i`-th item, `consume(i, result)` in order.
pub fn run_ordered_from<S, I, T, E, W, C>(source: S, work: W, mut consume: C) -> Result<(), E>
where
    S: Iterator<Item = I> + Send,
    I: Send,
    T: Send,
    W: Fn(usize, I) -> T + Sync,
    C: FnMut(usize, T) -> Result<(), E>,
{
    let threads = rayon::current_num_threads().max(1);
    let source = Mutex::new(source.enumerate());
    let stop = AtomicBool::new(false);
    let (tx, rx) = sync_channel::<(usize, T)>(IN_FLIGHT_PER_THREAD * threads);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            let (tx, source, stop, work) = (tx.clone(), &source, &stop, &work);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let next = match source.lock() {
                        Ok(mut s) => s.next(),
                        Err(_) => None,
                    };
                    let Some((i, item)) = next else {
                        break;
                    };
                    if tx.send((i, work(i, item))).is_err() {
                        break;
                    }
                }
            });
        }
        // The workers hold the only senders: the loop below ends when the last one is done.
        drop(tx);
        let mut waiting = BTreeMap::new();
        let mut due = 0;
        let mut result = Ok(());
        for (i, value) in rx.iter() {
            waiting.insert(i, value);
            while let Some(value) = waiting.remove(&due) {
                if let Err(e) = consume(due, value) {
                    result = Err(e);
                    break;
                }
                due += 1;
            }
            if result.is_err() {
                stop.store(true, Ordering::Relaxed);
                break;
            }
        }
        // Dropping the receiver (on error) lets a worker blocked on `send` see the error.
        drop(rx);
        result
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicUsize;

    /// Every item is consumed once, in order, whatever order the threads finish in (items of
    /// uneven cost), at 1, 2 and 7 threads.
    #[test]
    fn ordered_pipeline_consumes_every_item_in_order() {
        for threads in [1, 2, 7] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let n = 500;
            let mut seen = Vec::new();
            let work = |i: usize| {
                // Uneven work, so that later items often finish first.
                let spin = (i * 7919) % 13 * 2000;
                let mut x = i as u64;
                for _ in 0..spin {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                }
                (i * i, x)
            };
            let consume = |i: usize, (sq, _): (usize, u64)| -> Result<(), ()> {
                seen.push((i, sq));
                Ok(())
            };
            let r = pool.install(|| {
                assert_eq!(rayon::current_num_threads(), threads);
                run_ordered(n, work, consume)
            });
            assert_eq!(r, Ok(()));
            assert_eq!(seen.len(), n, "{threads} threads");
            for (k, &(i, sq)) in seen.iter().enumerate() {
                assert_eq!((i, sq), (k, k * k), "{threads} threads");
            }
        }
    }

    /// The consumer's first error is returned, nothing after it is consumed, and the workers
    /// stop: far fewer items are computed than there are.
    #[test]
    fn ordered_pipeline_stops_at_the_consumers_first_error() {
        let computed = AtomicUsize::new(0);
        let mut consumed = Vec::new();
        let n = 100_000;
        let r = run_ordered(
            n,
            |i| {
                computed.fetch_add(1, Ordering::Relaxed);
                i
            },
            |i, v| {
                if i == 10 {
                    return Err(format!("item {v}"));
                }
                consumed.push(i);
                Ok(())
            },
        );
        assert_eq!(r, Err("item 10".to_string()));
        assert_eq!(consumed, (0..10).collect::<Vec<_>>());
        let c = computed.load(Ordering::Relaxed);
        assert!(c < n / 10, "{c} of {n} items computed after the error");
    }
}
