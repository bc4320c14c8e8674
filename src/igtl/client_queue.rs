//! The bounded send queue of one client: the producer never waits, a full queue drops its
//! oldest message (a stalled client misses old poses, not new ones).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};

/// One encoded message, shared by the queues of all clients.
pub type Frame = Arc<[u8]>;

#[derive(Default)]
struct Inner {
    frames: VecDeque<Frame>,
    closed: bool,
}

/// A bounded multi-producer, single-consumer queue of frames with drop-oldest overflow.
pub struct ClientQueue {
    inner: Mutex<Inner>,
    ready: Condvar,
    capacity: usize,
    dropped: AtomicU64,
    dead: AtomicBool,
}

impl ClientQueue {
    /// An empty queue holding at most `capacity` (≥ 1) frames.
    pub fn new(capacity: usize) -> Self {
        Self {
            inner: Mutex::new(Inner::default()),
            ready: Condvar::new(),
            capacity: capacity.max(1),
            dropped: AtomicU64::new(0),
            dead: AtomicBool::new(false),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        // A writer thread never panics while holding the lock; recover the data if one did.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Appends a frame, dropping the oldest when full. Never blocks on the consumer.
    pub fn push(&self, frame: Frame) {
        let mut inner = self.lock();
        if inner.closed {
            return;
        }
        if inner.frames.len() >= self.capacity {
            inner.frames.pop_front();
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        inner.frames.push_back(frame);
        drop(inner);
        self.ready.notify_one();
    }

    /// The next frame, waiting for one; `None` once the queue is closed and empty.
    pub fn pop(&self) -> Option<Frame> {
        let mut inner = self.lock();
        loop {
            if let Some(f) = inner.frames.pop_front() {
                return Some(f);
            }
            if inner.closed {
                return None;
            }
            inner = self.ready.wait(inner).unwrap_or_else(|e| e.into_inner());
        }
    }

    /// Closes the queue: no more pushes; [`Self::pop`] returns what is left, then `None`.
    pub fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_all();
    }

    /// Frames dropped because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Marks the consumer gone (its connection failed).
    pub fn mark_dead(&self) {
        self.dead.store(true, Ordering::Relaxed);
        self.close();
    }

    /// True once [`Self::mark_dead`] was called.
    pub fn is_dead(&self) -> bool {
        self.dead.load(Ordering::Relaxed)
    }

    /// Frames waiting.
    pub fn len(&self) -> usize {
        self.lock().frames.len()
    }

    /// True when no frame waits.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_queue_drops_the_oldest_frame() {
        let q = ClientQueue::new(3);
        for i in 0u8..5 {
            q.push(Arc::from(vec![i]));
        }
        assert_eq!(q.dropped(), 2);
        q.close();
        let got: Vec<u8> = std::iter::from_fn(|| q.pop()).map(|f| f[0]).collect();
        assert_eq!(got, vec![2, 3, 4]);
    }
}
