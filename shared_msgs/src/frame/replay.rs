//! The 64-frame sliding replay window over a sender's u32 sequence numbers
//! (RFC 4303 §3.4.3 style): accepts each seq at most once, refuses anything
//! older than 64 behind the highest seq seen.
//!
//! Call [`ReplayWindow::check`] before spending effort on a frame and
//! [`ReplayWindow::accept`] only after it authenticated; [`ReplayWindow::reset`]
//! when the peer starts a new (higher) session.

/// Width of the window in frames.
pub const REPLAY_WINDOW: u32 = 64;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReplayWindow {
    /// Highest seq accepted (valid when `bitmap != 0`).
    top: u32,
    /// Bit i set = seq `top - i` accepted. Zero = nothing accepted yet.
    bitmap: u64,
}

impl ReplayWindow {
    pub const fn new() -> Self {
        ReplayWindow { top: 0, bitmap: 0 }
    }

    /// Whether `seq` would be fresh (not yet accepted and not too old).
    pub fn check(&self, seq: u32) -> bool {
        if self.bitmap == 0 || seq > self.top {
            return true;
        }
        let behind = self.top - seq;
        behind < REPLAY_WINDOW && self.bitmap & (1u64 << behind) == 0
    }

    /// Marks `seq` as received, sliding the window forward if it is the newest.
    /// A seq that fails [`Self::check`] leaves the window unchanged.
    pub fn accept(&mut self, seq: u32) {
        if self.bitmap == 0 {
            self.top = seq;
            self.bitmap = 1;
        } else if seq > self.top {
            let ahead = seq - self.top;
            self.bitmap = if ahead >= REPLAY_WINDOW {
                0
            } else {
                self.bitmap << ahead
            } | 1;
            self.top = seq;
        } else {
            let behind = self.top - seq;
            if behind < REPLAY_WINDOW {
                self.bitmap |= 1u64 << behind;
            }
        }
    }

    /// Checks and accepts in one step; `false` = replay, drop the frame.
    pub fn check_and_accept(&mut self, seq: u32) -> bool {
        let fresh = self.check(seq);
        if fresh {
            self.accept(seq);
        }
        fresh
    }

    /// Forgets everything (new peer session).
    pub fn reset(&mut self) {
        *self = ReplayWindow::new();
    }

    /// Highest seq accepted, if any.
    pub fn highest(&self) -> Option<u32> {
        (self.bitmap != 0).then_some(self.top)
    }
}
