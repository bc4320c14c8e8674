//! A per-channel scratch buffer that lives on the stack for the usual layouts (up to
//! [`INLINE_CHANNELS`] transmitter coils) and on the heap beyond, so the solver's hot path does not
//! allocate (`benches/core.rs`, `solve`: a `Vec` per buffer and start cost about 8 % of a sweep).

use std::ops::{Deref, DerefMut};

/// Channels held inline; larger layouts fall back to a `Vec`.
pub const INLINE_CHANNELS: usize = 16;

/// `n` values of `T`, initialised to `T::default()`, usable as a slice.
#[derive(Clone, Debug)]
pub enum ChannelBuf<T: Copy + Default> {
    /// Up to [`INLINE_CHANNELS`] values on the stack; the `usize` is the length.
    Inline([T; INLINE_CHANNELS], usize),
    /// More values, on the heap.
    Heap(Vec<T>),
}

impl<T: Copy + Default> ChannelBuf<T> {
    /// `n` default values.
    #[inline]
    pub fn new(n: usize) -> Self {
        if n <= INLINE_CHANNELS {
            Self::Inline([T::default(); INLINE_CHANNELS], n)
        } else {
            Self::Heap(vec![T::default(); n])
        }
    }
}

impl<T: Copy + Default> Deref for ChannelBuf<T> {
    type Target = [T];
    #[inline]
    fn deref(&self) -> &[T] {
        match self {
            Self::Inline(a, n) => &a[..*n],
            Self::Heap(v) => v,
        }
    }
}

impl<T: Copy + Default> DerefMut for ChannelBuf<T> {
    #[inline]
    fn deref_mut(&mut self) -> &mut [T] {
        match self {
            Self::Inline(a, n) => &mut a[..*n],
            Self::Heap(v) => v,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_and_heap_buffers_hold_n_default_values_and_keep_writes() {
        for n in [0, 5, INLINE_CHANNELS, INLINE_CHANNELS + 1, 40] {
            let mut b: ChannelBuf<f64> = ChannelBuf::new(n);
            assert_eq!(b.len(), n);
            assert!(b.iter().all(|&v| v == 0.0));
            for (i, v) in b.iter_mut().enumerate() {
                *v = i as f64;
            }
            assert_eq!(b.iter().sum::<f64>(), (0..n).map(|i| i as f64).sum::<f64>());
            assert_eq!(matches!(b, ChannelBuf::Heap(_)), n > INLINE_CHANNELS);
        }
    }
}
