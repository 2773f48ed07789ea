//! The log's way out of the loop: a bounded, allocation-free single-producer single-consumer
//! ring (`heapless::spsc`), whose producer never blocks. A full ring drops the record and
//! counts it; a non-real-time thread drains the consumer to disk as the run goes.
//!
//! ```
//! use armloop_rt::ring::LogRing;
//! let mut ring = LogRing::<u64, 4>::new();
//! let (mut tx, mut rx) = ring.split();
//! for k in 0..5 {
//!     tx.push(k); // capacity 3: the last two are dropped
//! }
//! assert_eq!(tx.dropped(), 2);
//! assert_eq!(rx.pop(), Some(0));
//! ```
use heapless::spsc::{Consumer, Producer, Queue};

/// A ring of `CAP − 1` records (heapless keeps one slot free).
pub struct LogRing<T, const CAP: usize> {
    queue: Queue<T, CAP>,
}

impl<T, const CAP: usize> Default for LogRing<T, CAP> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T, const CAP: usize> LogRing<T, CAP> {
    /// An empty ring (it lives where it is put: on the stack of the thread that owns the loop,
    /// or in a static; a large ring belongs on the main thread's 8 MiB stack).
    pub const fn new() -> Self {
        Self {
            queue: Queue::new(),
        }
    }

    /// The loop's end and the writer's end.
    pub fn split(&mut self) -> (LogProducer<'_, T>, LogConsumer<'_, T>) {
        let (p, c) = self.queue.split();
        (
            LogProducer {
                inner: p,
                pushed: 0,
                dropped: 0,
            },
            LogConsumer { inner: c },
        )
    }
}

/// The loop's end: [`LogProducer::push`] is constant-time and never blocks.
pub struct LogProducer<'a, T> {
    inner: Producer<'a, T>,
    pushed: u64,
    dropped: u64,
}

impl<T> LogProducer<'_, T> {
    /// Enqueues `item`, or drops and counts it when the ring is full. Returns whether it went in.
    #[inline]
    pub fn push(&mut self, item: T) -> bool {
        match self.inner.enqueue(item) {
            Ok(()) => {
                self.pushed += 1;
                true
            }
            Err(_) => {
                self.dropped += 1;
                false
            }
        }
    }

    /// Records dropped because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Records enqueued.
    pub fn pushed(&self) -> u64 {
        self.pushed
    }
}

/// The writer's end.
pub struct LogConsumer<'a, T> {
    inner: Consumer<'a, T>,
}

impl<T> LogConsumer<'_, T> {
    /// The oldest record, if any.
    #[inline]
    pub fn pop(&mut self) -> Option<T> {
        self.inner.dequeue()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicBool, Ordering};

    /// A writer slower than the loop: the producer never waits for it (with the writer
    /// stalled, every push still returns, and exactly the ring's capacity goes in), drops are
    /// counted, pushed + dropped = offered, and what went in comes out in order.
    #[test]
    fn a_slow_writer_drops_and_counts_and_never_blocks_the_producer() {
        let mut ring = LogRing::<u64, 64>::new();
        let (mut tx, mut rx) = ring.split();
        let stalled_until_pushed = AtomicBool::new(true);
        let done = AtomicBool::new(false);
        let offered = 20_000u64;
        let (got, stalled_pushed, pushed, dropped) = std::thread::scope(|s| {
            let writer = s.spawn(|| {
                // A stalled disk: nothing is taken until the producer has offered 1 000.
                while stalled_until_pushed.load(Ordering::Acquire) {
                    std::thread::yield_now();
                }
                let mut got = Vec::new();
                loop {
                    match rx.pop() {
                        Some(v) => {
                            got.push(v);
                            // Then a slow one: 20 µs a record.
                            std::thread::sleep(std::time::Duration::from_micros(20));
                        }
                        None if done.load(Ordering::Acquire) => break,
                        None => std::thread::yield_now(),
                    }
                }
                got
            });
            for k in 0..1000 {
                tx.push(k);
            }
            let stalled_pushed = tx.pushed();
            stalled_until_pushed.store(false, Ordering::Release);
            for k in 1000..offered {
                tx.push(k);
            }
            done.store(true, Ordering::Release);
            (
                writer.join().unwrap(),
                stalled_pushed,
                tx.pushed(),
                tx.dropped(),
            )
        });
        assert_eq!(
            stalled_pushed, 63,
            "a stalled writer: the ring's capacity went in"
        );
        assert_eq!(pushed + dropped, offered);
        assert!(dropped >= 1000 - 63);
        assert_eq!(got.len() as u64, pushed);
        assert!(got.windows(2).all(|w| w[0] < w[1]), "out of order");
    }
}
