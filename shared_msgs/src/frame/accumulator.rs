//! Splits a received byte stream into COBS frames at 0x00 delimiters.
//!
//! Bytes of a frame are collected until the next 0x00; garbage simply becomes
//! a frame that [`super::decode`] rejects, so the stream resynchronises at the
//! next delimiter. A run longer than the buffer is discarded up to the next
//! 0x00 and counted as an overflow.

use crate::limits::MAX_WIRE_FRAME;

/// Accumulator sized for the link's largest frame.
pub type LinkAccumulator = FrameAccumulator<MAX_WIRE_FRAME>;

/// Byte stream → frames (each without its delimiter), no allocation.
#[derive(Clone, Debug)]
pub struct FrameAccumulator<const N: usize> {
    buf: [u8; N],
    len: usize,
    /// Inside an over-long run: drop bytes until the next 0x00.
    discarding: bool,
    overflows: u32,
}

impl<const N: usize> Default for FrameAccumulator<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> FrameAccumulator<N> {
    pub const fn new() -> Self {
        FrameAccumulator {
            buf: [0; N],
            len: 0,
            discarding: false,
            overflows: 0,
        }
    }

    /// Takes one byte; on a delimiter that ends a non-empty frame, returns the
    /// frame's bytes (valid until the next call). Empty frames (0x00 0x00) and
    /// overflowed runs yield nothing.
    pub fn push(&mut self, byte: u8) -> Option<&[u8]> {
        if byte == 0 {
            let len = core::mem::take(&mut self.len);
            if core::mem::take(&mut self.discarding) || len == 0 {
                return None;
            }
            return self.buf.get(..len);
        }
        if self.discarding {
            return None;
        }
        match self.buf.get_mut(self.len) {
            Some(slot) => {
                *slot = byte;
                self.len += 1;
            }
            None => {
                self.len = 0;
                self.discarding = true;
                self.overflows = self.overflows.saturating_add(1);
            }
        }
        None
    }

    /// Feeds a chunk of bytes, calling `on_frame` for every complete frame.
    pub fn feed(&mut self, bytes: &[u8], mut on_frame: impl FnMut(&[u8])) {
        for &b in bytes {
            if let Some(frame) = self.push(b) {
                on_frame(frame);
            }
        }
    }

    /// Over-long runs discarded so far.
    pub fn overflows(&self) -> u32 {
        self.overflows
    }

    /// Bytes of the partial frame held now.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Drops any partial frame (e.g. after a link reset).
    pub fn clear(&mut self) {
        self.len = 0;
        self.discarding = false;
    }
}
