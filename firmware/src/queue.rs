//! The fixed-capacity queue between the sampler (producer, e.g. a timer interrupt) and
//! the filter (consumer, the main loop): a heapless 0.9 single-producer single-consumer
//! ring. Pushing never blocks: when the filter falls behind, the newest set is dropped
//! and counted as an overrun.

use core::sync::atomic::{AtomicU32, Ordering};
use heapless::spsc::{Consumer, Producer, Queue};

/// The queue storage; holds up to `Q - 1` items (heapless' ring keeps one slot free).
pub struct SampleQueue<T, const Q: usize> {
    queue: Queue<T, Q>,
    overruns: AtomicU32,
}

impl<T, const Q: usize> SampleQueue<T, Q> {
    /// An empty queue (const, so it can live in a `static`).
    pub const fn new() -> Self {
        SampleQueue {
            queue: Queue::new(),
            overruns: AtomicU32::new(0),
        }
    }

    /// Splits into the producer and consumer halves.
    pub fn split(&mut self) -> (SampleProducer<'_, T>, SampleConsumer<'_, T>) {
        let (p, c) = self.queue.split();
        (
            SampleProducer {
                inner: p,
                overruns: &self.overruns,
            },
            SampleConsumer {
                inner: c,
                overruns: &self.overruns,
            },
        )
    }

    /// Items dropped because the queue was full.
    pub fn overruns(&self) -> u32 {
        self.overruns.load(Ordering::Relaxed)
    }
}

impl<T, const Q: usize> Default for SampleQueue<T, Q> {
    fn default() -> Self {
        Self::new()
    }
}

/// The sampler's half.
pub struct SampleProducer<'a, T> {
    inner: Producer<'a, T>,
    overruns: &'a AtomicU32,
}

impl<T> SampleProducer<'_, T> {
    /// Enqueues `item`; if the queue is full, drops it, counts an overrun and returns
    /// `false`. Never blocks.
    pub fn push(&mut self, item: T) -> bool {
        match self.inner.enqueue(item) {
            Ok(()) => true,
            Err(_) => {
                self.overruns.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Items dropped so far.
    pub fn overruns(&self) -> u32 {
        self.overruns.load(Ordering::Relaxed)
    }
}

/// The filter's half.
pub struct SampleConsumer<'a, T> {
    inner: Consumer<'a, T>,
    overruns: &'a AtomicU32,
}

impl<T> SampleConsumer<'_, T> {
    /// Takes the oldest item.
    pub fn pop(&mut self) -> Option<T> {
        self.inner.dequeue()
    }

    /// Items waiting.
    pub fn len(&self) -> usize {
        self.inner.len()
    }

    /// Whether nothing is waiting.
    pub fn is_empty(&self) -> bool {
        self.inner.len() == 0
    }

    /// Items the producer dropped so far.
    pub fn overruns(&self) -> u32 {
        self.overruns.load(Ordering::Relaxed)
    }
}
