//! Data exchange between the stabilizer task (1 kHz, high priority) and the NMPC's app task.
//!
//! A sequence lock over 32-bit atomic words, one writer per lock: the stabilizer publishes the
//! state and reference, the app task publishes the solution. A reader never blocks: if the
//! writer is in the middle of an update, `try_read` says so and the reader keeps what it had.
//! This matters for the stabilizer, which must not wait on the lower-priority app task (a mutex
//! would need priority inheritance and a bounded wait in the 1 kHz loop); the app task simply
//! retries, since the stabilizer always finishes its write before the app task runs again.
//! Every access is atomic, so there is no data race in the Rust sense.

use core::sync::atomic::{AtomicU32, Ordering, fence};

/// A single-writer, non-blocking-reader snapshot of `W` words.
#[derive(Debug)]
pub struct SeqLock<const W: usize> {
    seq: AtomicU32,
    words: [AtomicU32; W],
}

impl<const W: usize> SeqLock<W> {
    /// All zero, sequence 0 (nothing published yet).
    pub const fn new() -> Self {
        Self {
            seq: AtomicU32::new(0),
            words: [const { AtomicU32::new(0) }; W],
        }
    }

    /// Publishes `v` (one writer only).
    pub fn write(&self, v: &[u32; W]) {
        let s = self.seq.load(Ordering::Relaxed);
        self.seq.store(s.wrapping_add(1), Ordering::Relaxed);
        fence(Ordering::Release);
        for (w, x) in self.words.iter().zip(v) {
            w.store(*x, Ordering::Relaxed);
        }
        self.seq.store(s.wrapping_add(2), Ordering::Release);
    }

    /// The latest complete snapshot with its sequence number, or `None` while a write is in
    /// progress (or happened during the read).
    pub fn try_read(&self) -> Option<(u32, [u32; W])> {
        let s1 = self.seq.load(Ordering::Acquire);
        if s1 & 1 == 1 {
            return None;
        }
        let mut v = [0u32; W];
        for (x, w) in v.iter_mut().zip(&self.words) {
            *x = w.load(Ordering::Relaxed);
        }
        fence(Ordering::Acquire);
        let s2 = self.seq.load(Ordering::Relaxed);
        (s1 == s2).then_some((s1, v))
    }

    /// [`Self::try_read`] up to `tries` times.
    pub fn read(&self, tries: usize) -> Option<(u32, [u32; W])> {
        (0..tries).find_map(|_| self.try_read())
    }
}

impl<const W: usize> Default for SeqLock<W> {
    fn default() -> Self {
        Self::new()
    }
}

/// Packs `f32`s and `u32`s into words and back, in order.
#[derive(Debug)]
pub struct Words<'a> {
    w: &'a mut [u32],
    i: usize,
}

impl<'a> Words<'a> {
    /// A cursor at the start of `w`.
    pub fn new(w: &'a mut [u32]) -> Self {
        Self { w, i: 0 }
    }

    /// Appends a `u32` (ignored past the end).
    pub fn put(&mut self, v: u32) -> &mut Self {
        if let Some(x) = self.w.get_mut(self.i) {
            *x = v;
        }
        self.i += 1;
        self
    }

    /// Appends an `f32`.
    pub fn putf(&mut self, v: f32) -> &mut Self {
        self.put(v.to_bits())
    }
}

/// Reads words in order.
#[derive(Debug)]
pub struct Reader<'a> {
    w: &'a [u32],
    i: usize,
}

impl<'a> Reader<'a> {
    /// A cursor at the start of `w`.
    pub fn new(w: &'a [u32]) -> Self {
        Self { w, i: 0 }
    }

    /// The next `u32` (0 past the end).
    pub fn get(&mut self) -> u32 {
        let v = self.w.get(self.i).copied().unwrap_or(0);
        self.i += 1;
        v
    }

    /// The next `f32`.
    pub fn getf(&mut self) -> f32 {
        f32::from_bits(self.get())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_then_read() {
        let l = SeqLock::<3>::new();
        assert_eq!(l.try_read(), Some((0, [0, 0, 0])));
        l.write(&[1, 2, 3]);
        assert_eq!(l.try_read(), Some((2, [1, 2, 3])));
        l.write(&[4, 5, 6]);
        assert_eq!(l.read(3), Some((4, [4, 5, 6])));
    }

    #[test]
    fn a_read_during_a_write_is_refused() {
        let l = SeqLock::<2>::new();
        // Simulate a writer preempted half-way: sequence odd.
        l.seq.store(1, Ordering::Relaxed);
        assert_eq!(l.try_read(), None);
        assert_eq!(l.read(5), None);
        l.seq.store(2, Ordering::Relaxed);
        assert!(l.try_read().is_some());
    }

    #[test]
    fn concurrent_writer_never_yields_a_torn_snapshot() {
        extern crate std;
        use core::sync::atomic::AtomicBool;
        use std::sync::Arc;
        let l = Arc::new(SeqLock::<8>::new());
        let stop = Arc::new(AtomicBool::new(false));
        let (w, st) = (Arc::clone(&l), Arc::clone(&stop));
        let writer = std::thread::spawn(move || {
            let mut k = 1u32;
            // Bounded: at most 50 million writes even if the reader never stops it.
            while !st.load(Ordering::Relaxed) && k < 50_000_000 {
                w.write(&[k; 8]);
                k += 1;
            }
            k - 1
        });
        let mut seen = 0;
        let t0 = std::time::Instant::now();
        while seen < 2_000 && t0.elapsed() < std::time::Duration::from_secs(20) {
            if let Some((_, v)) = l.try_read() {
                assert!(v.iter().all(|&x| x == v[0]), "torn read {v:?}");
                seen += 1;
            }
        }
        stop.store(true, Ordering::Relaxed);
        let last = writer.join().unwrap();
        assert!(seen > 0);
        assert_eq!(l.try_read().unwrap().1, [last; 8]);
    }

    #[test]
    fn words_round_trip() {
        let mut buf = [0u32; 3];
        Words::new(&mut buf).put(7).putf(-1.5).putf(2.0).put(9);
        let mut r = Reader::new(&buf);
        assert_eq!((r.get(), r.getf(), r.getf(), r.get()), (7, -1.5, 2.0, 0));
    }
}
