//! Counters of one link session, and the receive-loss estimate that heartbeats carry.

use crate::frame::RejectCounts;
use crate::msg::LinkStats;

/// Everything a session counts (all saturating).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SessionStats {
    /// The summary that goes into this side's heartbeats.
    pub link: LinkStats,
    /// Rejected frames by reason (decode failures, replays, stale sessions, misaddressed, overflow).
    pub rejects: RejectCounts,
    /// Reliable messages handed to `send` and queued.
    pub reliable_queued: u32,
    /// Reliable messages acknowledged by the peer.
    pub reliable_acked: u32,
    /// Reliable messages delivered to this side's application (via `poll_event`).
    pub delivered: u32,
    /// Reliable frames received again after they were already received (suppressed).
    pub duplicates: u32,
    /// Retransmission timer expiries.
    pub timeouts: u32,
    /// Messages declared lost by the fast-retransmit rule (before their timer).
    pub fast_retransmits: u32,
    /// Reliable frames dropped because the receive window was full or ahead.
    pub out_of_window: u32,
    /// Reliable frames dropped before the peer's stream base was known.
    pub unsynced: u32,
    /// Rseqs the peer declared done that this side never received (peer restart races).
    pub skipped: u32,
    /// Out-of-order messages of an old peer incarnation discarded at its restart.
    pub discarded_on_restart: u32,
    pub peer_restarts: u32,
    /// Sessions established (completed handshakes, including the first).
    pub handshakes: u32,
    /// Handshake frames sent (initiations, responses, requests).
    pub handshake_frames_sent: u32,
    pub telemetry_sent: u32,
    /// Queued telemetry replaced by a newer value before it was sent.
    pub telemetry_superseded: u32,
    /// Queued telemetry dropped for being older than `telemetry_max_age_ms`.
    pub telemetry_expired: u32,
    pub telemetry_received: u32,
    /// Received telemetry older than one already received (reordered), dropped.
    pub telemetry_stale: u32,
    pub heartbeats_sent: u32,
    pub heartbeats_received: u32,
    /// Pure Ack frames sent.
    pub acks_sent: u32,
    /// Of those, echoes: a pure Ack with news sent again because nothing
    /// else carried it within the ack delay.
    pub ack_echoes: u32,
    pub bytes_sent: u64,
    pub bytes_received: u64,
    /// Events dropped because the control-event queue was full.
    pub events_dropped: u32,
}

/// Receive-loss estimate from gaps in the peer's frame sequence numbers,
/// smoothed over heartbeat intervals (EWMA, ¼ weight to the newest interval).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LossEstimator {
    interval_start: Option<u32>,
    highest: Option<u32>,
    received: u32,
    permille: u16,
}

impl LossEstimator {
    /// A fresh frame with sequence number `seq` was accepted.
    pub fn on_frame(&mut self, seq: u32) {
        let start = *self.interval_start.get_or_insert(seq);
        if seq >= start {
            self.received = self.received.saturating_add(1);
        }
        if self.highest.is_none_or(|h| seq > h) {
            self.highest = Some(seq);
        }
    }

    /// The peer started a new session: its sequence numbers restart.
    pub fn reset_sequence(&mut self) {
        self.interval_start = None;
        self.highest = None;
        self.received = 0;
    }

    /// Closes the current interval and returns the smoothed loss in per mille.
    /// An interval in which nothing new arrived leaves the estimate unchanged.
    pub fn close_interval(&mut self) -> u16 {
        if let (Some(start), Some(high)) = (self.interval_start, self.highest)
            && high >= start
        {
            let expected = u64::from(high - start) + 1;
            let got = u64::from(self.received).min(expected);
            let lost = ((expected - got) * 1000 / expected) as u16;
            self.permille = ((u32::from(self.permille) * 3 + u32::from(lost)) / 4) as u16;
            self.interval_start = Some(high.wrapping_add(1));
            self.received = 0;
        }
        self.permille
    }

    pub fn permille(&self) -> u16 {
        self.permille
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_estimate_follows_gaps() {
        let mut l = LossEstimator::default();
        let mut seq = 0u32;
        for _ in 0..20 {
            for _ in 0..100 {
                if !seq.is_multiple_of(4) {
                    l.on_frame(seq);
                }
                seq += 1;
            }
            l.close_interval();
        }
        assert!((230..=260).contains(&l.permille()), "{}", l.permille());
        for _ in 0..30 {
            for _ in 0..100 {
                l.on_frame(seq);
                seq += 1;
            }
            l.close_interval();
        }
        assert!(l.permille() < 5, "no gaps now: {}", l.permille());
    }

    #[test]
    fn a_peer_restart_starts_the_sequence_afresh() {
        let mut l = LossEstimator::default();
        (500..600)
            .filter(|s| s % 4 != 0)
            .for_each(|s| l.on_frame(s));
        let lossy = l.close_interval();
        assert!(lossy > 0);
        // The peer restarted: its seqs begin again at 0, all of them received.
        l.reset_sequence();
        (0..100).for_each(|s| l.on_frame(s));
        assert!(
            l.close_interval() < lossy,
            "a loss-free interval lowers the estimate"
        );
    }
}
