//! Selective repeat for the reliable class: the send window and the receive
//! reorder buffer, both `W` fixed slots of encoded payload.
//!
//! Messages are kept as their postcard body ([`Payload`], ≤ [`MAX_PAYLOAD`] bytes)
//! rather than as [`crate::Message`] (~0.9 KiB each), which is what keeps a whole
//! session within a few KiB.
//!
//! Numbering: a reliable message gets its reliable sequence number (`rseq`) when
//! it is first transmitted, not when it is queued, so an urgent message (an
//! `Interrupt`) queued behind others is numbered — and delivered — before them.
//! At most `W` numbered messages are unacknowledged, and all lie within `W` of the
//! send base, so a receiver with a window of `W` can always place them.
//!
//! Acknowledgements: `ack` is cumulative (every rseq < ack received), bit i of
//! `ack_bits` says rseq `ack + 1 + i` is received. A selectively acknowledged
//! message stops being retransmitted but keeps its slot until the cumulative
//! ack passes it (TCP's SACK rule, RFC 2018): if the peer reboots, its reorder
//! buffer is gone and such messages are sent again. Retransmission: per-message
//! timer `last_sent + RTO·2^timeouts` (RFC 6298 backoff, per message), plus a
//! fast retransmit (RFC 9002 §6.1): a message is declared lost as soon as a
//! later transmission is acknowledged and either [`LOSS_THRESHOLD`] reliable
//! transmissions came after it or it was sent more than 9/8 RTT ago. The
//! message holding up a full window (and every one at the tail) uses the
//! shorter probe timer ([`ProbeTimer`]), whose backoff is capped while the
//! peer is heard.
//!
//! Sequence arithmetic wraps (serial-number comparison), so a long session never
//! misorders at `u32::MAX`.

use crate::frame::MAX_PAYLOAD;
use crate::msg::MessageTag;

use super::rtt::RttEstimator;

/// The caller's millisecond clock, truncated to 32 bits (it wraps every ~49.7
/// days; only differences are used, so intervals up to ~24 days stay exact).
pub fn clock32(now: u64) -> u32 {
    now as u32
}

/// Milliseconds from `then` (on the [`clock32`] clock) to `now`.
pub fn elapsed(now: u64, then: u32) -> u64 {
    u64::from(clock32(now).wrapping_sub(then))
}

/// Reliable transmissions after which an unacknowledged message is declared lost.
pub const LOSS_THRESHOLD: u32 = 3;
/// Probe timeouts of one message that are not backed off: a radio loses
/// frames at random, not from congestion, so the first re-probes of a message
/// holding up the window go at the probe interval (RFC 9002 backs off from the
/// first; the RTO of messages not probed still does).
pub const PROBE_RETRIES_UNBACKED: u8 = 2;
/// Doublings of the probe timeout of one message while the peer is heard
/// ([`ProbeTimer::heard`]): its frames arrive, so the radio works and a
/// run of lost probes is bad luck, not an outage. Without the cap, a message
/// whose probes the radio lost nine times in a row (it happens at 30 % loss)
/// held a full window for 13 s of a live link.
pub const PROBE_BACKOFF_LINK_OK: u8 = 2;
/// Width of the selective-ack bitmap carried in every header.
pub const ACK_BITS: u32 = 64;

/// `a` comes before `b` in wrapping sequence space.
pub fn seq_before(a: u32, b: u32) -> bool {
    (a.wrapping_sub(b) as i32) < 0
}

/// Whether `rseq` is acknowledged by `(ack, ack_bits)`.
pub fn is_acked(rseq: u32, ack: u32, ack_bits: u64) -> bool {
    if seq_before(rseq, ack) {
        return true;
    }
    let offset = rseq.wrapping_sub(ack);
    // offset 0 is `ack` itself: by definition not yet received.
    (1..=ACK_BITS).contains(&offset) && ack_bits & (1u64 << (offset - 1)) != 0
}

/// One encoded reliable message: its tag and postcard body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Payload {
    pub tag: MessageTag,
    len: u8,
    bytes: [u8; MAX_PAYLOAD],
}

const _: () = assert!(MAX_PAYLOAD <= u8::MAX as usize);

impl Payload {
    pub const EMPTY: Payload = Payload {
        tag: MessageTag::Ack,
        len: 0,
        bytes: [0; MAX_PAYLOAD],
    };

    /// Copies a body; `None` if longer than [`MAX_PAYLOAD`].
    pub fn new(tag: MessageTag, body: &[u8]) -> Option<Payload> {
        let mut p = Payload {
            tag,
            ..Payload::EMPTY
        };
        p.bytes.get_mut(..body.len())?.copy_from_slice(body);
        p.len = body.len() as u8;
        Some(p)
    }

    /// Fills the body with `fill(buffer) -> Some(len)` (e.g. an encoder).
    pub fn build<E>(
        tag: MessageTag,
        fill: impl FnOnce(&mut [u8]) -> Result<usize, E>,
    ) -> Result<Payload, E> {
        let mut p = Payload {
            tag,
            ..Payload::EMPTY
        };
        let n = fill(&mut p.bytes)?;
        p.len = n.min(MAX_PAYLOAD) as u8;
        Ok(p)
    }

    pub fn body(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum TxState {
    Free,
    Queued {
        order: u32,
    },
    InFlight {
        rseq: u32,
        /// Latest transmission, on the wrapping 32-bit millisecond clock
        /// ([`clock32`]); with one transmission it is also the first.
        last_sent: u32,
        /// Transmissions so far (Karn: only `1` yields an RTT sample).
        tx_count: u8,
        /// Retransmission timeouts so far (backoff shift).
        timeouts: u8,
        /// Order of the latest transmission among all reliable transmissions.
        tx_ord: u32,
        /// Frame `seq` of the first transmission in the current session (None
        /// after a peer restart until it is sent again): once the message is
        /// acknowledged, the peer has accepted a frame at least this new.
        first_seq: Option<u32>,
        mark: Mark,
    },
}

/// Where an unacknowledged message stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mark {
    /// On the wire, its retransmission timer running.
    Sent,
    /// Declared lost (timeout, fast retransmit, peer restart): resend it.
    Resend,
    /// Selectively acknowledged. Kept until cumulatively acknowledged, as TCP
    /// keeps SACKed data (RFC 2018): a receiver that reboots loses its reorder
    /// buffer, and then the message must be sent again.
    Sacked,
}

#[derive(Clone, Copy, Debug)]
struct TxSlot {
    state: TxState,
    urgent: bool,
    payload: Payload,
}

/// The probe timeout for the messages it applies to ([`TxWindow::next_deadline`]):
/// `pto_ms`, doubled per probe after the first [`PROBE_RETRIES_UNBACKED`],
/// at most `max_backoff` times (and never beyond the backed-off RTO).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProbeTimer {
    pub pto_ms: u64,
    pub max_backoff: u8,
}

impl ProbeTimer {
    /// Backed off like the RTO (the peer is not heard: the link may be down).
    pub const fn silent(pto_ms: u64) -> Self {
        ProbeTimer {
            pto_ms,
            max_backoff: u8::MAX,
        }
    }

    /// Backed off at most [`PROBE_BACKOFF_LINK_OK`] times (the peer is heard).
    pub const fn heard(pto_ms: u64) -> Self {
        ProbeTimer {
            pto_ms,
            max_backoff: PROBE_BACKOFF_LINK_OK,
        }
    }

    /// The probe interval after `timeouts` expiries of one message.
    fn after(self, timeouts: u8, rtt: &RttEstimator) -> u64 {
        let shift = timeouts
            .saturating_sub(PROBE_RETRIES_UNBACKED)
            .min(self.max_backoff);
        rtt.backed_off_from(self.pto_ms, shift)
    }
}

impl From<u64> for ProbeTimer {
    fn from(pto_ms: u64) -> Self {
        ProbeTimer::silent(pto_ms)
    }
}

/// The window is full: the message was not queued (nothing was dropped).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WindowFull;

/// What acknowledgement processing found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AckOutcome {
    pub newly_acked: u32,
    /// Messages newly declared lost by the fast-retransmit rule.
    pub fast_lost: u32,
    /// The newest frame `seq` the peer must have accepted (the first
    /// transmission of the newest newly acknowledged message).
    pub highest_seq: Option<u32>,
}

/// Which transmission [`TxWindow::next`] picked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TxPick {
    pub slot: usize,
    pub retransmit: bool,
    pub urgent: bool,
}

/// The reliable send window: up to `W` queued or unacknowledged messages.
pub struct TxWindow<const W: usize> {
    slots: [TxSlot; W],
    next_rseq: u32,
    next_order: u32,
    next_tx_ord: u32,
}

impl<const W: usize> Default for TxWindow<W> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const W: usize> TxWindow<W> {
    const SLOT: TxSlot = TxSlot {
        state: TxState::Free,
        urgent: false,
        payload: Payload::EMPTY,
    };

    pub const fn new() -> Self {
        Self::starting_at(0)
    }

    /// A window whose first message gets reliable sequence number `rseq`.
    pub const fn starting_at(rseq: u32) -> Self {
        TxWindow {
            slots: [Self::SLOT; W],
            next_rseq: rseq,
            next_order: 0,
            next_tx_ord: 0,
        }
    }

    /// Queues a message; `urgent` ones are transmitted before every non-urgent one.
    pub fn enqueue(&mut self, payload: Payload, urgent: bool) -> Result<(), WindowFull> {
        let slot = self
            .slots
            .iter_mut()
            .find(|s| s.state == TxState::Free)
            .ok_or(WindowFull)?;
        slot.state = TxState::Queued {
            order: self.next_order,
        };
        slot.urgent = urgent;
        slot.payload = payload;
        self.next_order = self.next_order.wrapping_add(1);
        Ok(())
    }

    /// Numbered, unacknowledged messages.
    pub fn in_flight(&self) -> usize {
        self.slots
            .iter()
            .filter(|s| matches!(s.state, TxState::InFlight { .. }))
            .count()
    }

    /// Queued, not yet transmitted messages.
    pub fn queued(&self) -> usize {
        self.slots
            .iter()
            .filter(|s| matches!(s.state, TxState::Queued { .. }))
            .count()
    }

    pub fn free(&self) -> usize {
        self.slots
            .iter()
            .filter(|s| s.state == TxState::Free)
            .count()
    }

    /// Lowest unacknowledged rseq, or the next rseq when nothing is in flight.
    pub fn base(&self) -> u32 {
        self.slots
            .iter()
            .filter_map(|s| match s.state {
                TxState::InFlight { rseq, .. } => Some(rseq),
                _ => None,
            })
            .fold(self.next_rseq, |b, r| if seq_before(r, b) { r } else { b })
    }

    /// The rseq the next first transmission will get.
    pub fn next_rseq(&self) -> u32 {
        self.next_rseq
    }

    fn may_number(&self) -> bool {
        (self.next_rseq.wrapping_sub(self.base()) as usize) < W
    }

    /// The next transmission, by priority: urgent resend, urgent new, resend, new.
    /// New messages go in queue order, resends lowest rseq first.
    pub fn next(&self) -> Option<TxPick> {
        let may_number = self.may_number();
        let mut best: Option<((u8, u32), TxPick)> = None;
        for (i, s) in self.slots.iter().enumerate() {
            let (class, key, retransmit) = match s.state {
                TxState::InFlight {
                    mark: Mark::Resend,
                    rseq,
                    ..
                } => (0, rseq.wrapping_sub(self.base()), true),
                TxState::Queued { order } if may_number => {
                    (1, order.wrapping_sub(self.next_order), false)
                }
                _ => continue,
            };
            let rank = (if s.urgent { class } else { 2 + class }, key);
            let pick = TxPick {
                slot: i,
                retransmit,
                urgent: s.urgent,
            };
            if best.is_none_or(|(r, _)| rank < r) {
                best = Some((rank, pick));
            }
        }
        best.map(|(_, p)| p)
    }

    /// The payload and rseq the slot will carry (rseq assigned if new).
    pub fn payload(&self, slot: usize) -> Option<&Payload> {
        self.slots.get(slot).map(|s| &s.payload)
    }

    /// The rseq a transmission of `slot` carries (the next rseq for a queued slot).
    pub fn rseq_of(&self, slot: usize) -> Option<u32> {
        match self.slots.get(slot)?.state {
            TxState::InFlight { rseq, .. } => Some(rseq),
            TxState::Queued { .. } => Some(self.next_rseq),
            TxState::Free => None,
        }
    }

    /// Records that `slot` went on the wire at `now` in the frame numbered `seq`.
    pub fn mark_sent(&mut self, slot: usize, now: u64, seq: u32) {
        let tx_ord = self.next_tx_ord;
        let next_rseq = self.next_rseq;
        let Some(s) = self.slots.get_mut(slot) else {
            return;
        };
        match &mut s.state {
            TxState::Queued { .. } => {
                s.state = TxState::InFlight {
                    rseq: next_rseq,
                    last_sent: clock32(now),
                    tx_count: 1,
                    timeouts: 0,
                    tx_ord,
                    first_seq: Some(seq),
                    mark: Mark::Sent,
                };
                self.next_rseq = next_rseq.wrapping_add(1);
            }
            TxState::InFlight {
                last_sent,
                tx_count,
                tx_ord: ord,
                first_seq,
                mark,
                ..
            } => {
                *last_sent = clock32(now);
                *tx_count = tx_count.saturating_add(1);
                *ord = tx_ord;
                first_seq.get_or_insert(seq);
                *mark = Mark::Sent;
            }
            TxState::Free => return,
        }
        self.next_tx_ord = tx_ord.wrapping_add(1);
    }

    /// Frees every acknowledged message, feeds one RTT sample (Karn's rule:
    /// only from a message sent once) and applies the fast-retransmit loss rule.
    pub fn on_ack(
        &mut self,
        now: u64,
        ack: u32,
        ack_bits: u64,
        rtt: &mut RttEstimator,
    ) -> AckOutcome {
        let mut out = AckOutcome::default();
        let mut sample: Option<u64> = None; // RTT of the newest single transmission
        let mut newest_acked_ord: Option<u32> = None;
        for s in self.slots.iter_mut() {
            let TxState::InFlight {
                rseq,
                last_sent,
                tx_count,
                tx_ord,
                first_seq,
                mark,
                ..
            } = &mut s.state
            else {
                continue;
            };
            let cumulative = seq_before(*rseq, ack);
            if !cumulative && (*mark == Mark::Sacked || !is_acked(*rseq, ack, ack_bits)) {
                continue;
            }
            if *mark != Mark::Sacked {
                out.newly_acked += 1;
                let rtt_ms = elapsed(now, *last_sent);
                if *tx_count == 1 && sample.is_none_or(|r| rtt_ms < r) {
                    sample = Some(rtt_ms);
                }
                if newest_acked_ord.is_none_or(|o| seq_before(o, *tx_ord)) {
                    newest_acked_ord = Some(*tx_ord);
                }
                if let Some(f) = *first_seq
                    && out.highest_seq.is_none_or(|h| h < f)
                {
                    out.highest_seq = Some(f);
                }
            }
            if cumulative {
                s.state = TxState::Free;
            } else {
                *mark = Mark::Sacked;
            }
        }
        if let Some(r) = sample {
            rtt.on_sample(r);
        }
        if let Some(newest) = newest_acked_ord {
            // RFC 9002 §6.1: lost if a later transmission is acknowledged and
            // either LOSS_THRESHOLD transmissions came after it, or it was sent
            // more than 9/8 of the RTT ago (tolerates mild reordering).
            let time_threshold = rtt.srtt_ms().map(|s| s.max(rtt.latest_ms()) * 9 / 8);
            for s in self.slots.iter_mut() {
                if let TxState::InFlight {
                    tx_ord,
                    last_sent,
                    mark: mark @ Mark::Sent,
                    ..
                } = &mut s.state
                    && seq_before(*tx_ord, newest)
                    && (newest.wrapping_sub(*tx_ord) >= LOSS_THRESHOLD
                        || time_threshold.is_some_and(|t| elapsed(now, *last_sent) > t))
                {
                    *mark = Mark::Resend;
                    out.fast_lost += 1;
                }
            }
        }
        out
    }

    /// Marks every message not cumulatively acknowledged for resend (the peer
    /// restarted: its reorder buffer, and with it every selective ack, is gone).
    pub fn resend_all(&mut self) {
        for s in self.slots.iter_mut() {
            if let TxState::InFlight {
                mark, first_seq, ..
            } = &mut s.state
            {
                *mark = Mark::Resend;
                // Frames of the old session say nothing about the new one's seq.
                *first_seq = None;
            }
        }
    }

    /// The window is full of unacknowledged messages: the lowest one holds up
    /// the sender (the application gets [`WindowFull`] until it is acknowledged).
    pub fn blocked(&self) -> bool {
        self.in_flight() == W
    }

    /// The retransmission timer of one message: RTO·2^timeouts, except that the
    /// message blocking a full window uses the probe timer (QUIC style:
    /// SRTT + 4·RTTVAR + ack delay, no RFC 6298 floor; its backoff capped
    /// while the peer is heard).
    fn timer_ms(
        &self,
        rseq: u32,
        timeouts: u8,
        rtt: &RttEstimator,
        pto: ProbeTimer,
        probe: Option<Probe>,
    ) -> u64 {
        let rto = rtt.backed_off(timeouts);
        if probe == Some(Probe::All) || probe == Some(Probe::Base(rseq)) {
            rto.min(pto.after(timeouts, rtt))
        } else {
            rto
        }
    }

    /// Which messages use the probe timer: the base of a full window, and
    /// every message once nothing is queued (no later transmission will come
    /// to trigger a fast retransmit: the tail of a transfer, RFC 9002 §6.2).
    fn blocked_base(&self) -> Option<Probe> {
        if self.queued() == 0 {
            Some(Probe::All)
        } else {
            self.blocked().then(|| Probe::Base(self.base()))
        }
    }

    /// Earliest retransmission deadline (an instant at or after `now`) of a
    /// message not already marked for resend.
    pub fn next_deadline(
        &self,
        now: u64,
        rtt: &RttEstimator,
        pto: impl Into<ProbeTimer>,
    ) -> Option<u64> {
        let pto = pto.into();
        let blocked = self.blocked_base();
        self.slots
            .iter()
            .filter_map(|s| match s.state {
                TxState::InFlight {
                    rseq,
                    last_sent,
                    timeouts,
                    mark: Mark::Sent,
                    ..
                } => Some(
                    now.saturating_add(
                        self.timer_ms(rseq, timeouts, rtt, pto, blocked)
                            .saturating_sub(elapsed(now, last_sent)),
                    ),
                ),
                _ => None,
            })
            .min()
    }

    /// Marks every message whose timer expired at `now` for resend (backing its
    /// timer off); returns how many expired.
    pub fn on_timeout(&mut self, now: u64, rtt: &RttEstimator, pto: impl Into<ProbeTimer>) -> u32 {
        let pto = pto.into();
        let blocked = self.blocked_base();
        let mut expired = 0;
        for i in 0..W {
            let TxState::InFlight {
                rseq,
                last_sent,
                timeouts,
                mark: Mark::Sent,
                ..
            } = self.slots[i].state
            else {
                continue;
            };
            if elapsed(now, last_sent) < self.timer_ms(rseq, timeouts, rtt, pto, blocked) {
                continue;
            }
            if let TxState::InFlight { timeouts, mark, .. } = &mut self.slots[i].state {
                *timeouts = timeouts.saturating_add(1);
                *mark = Mark::Resend;
                expired += 1;
            }
        }
        expired
    }
}

/// Which in-flight messages the probe timeout applies to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Probe {
    Base(u32),
    All,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RxState {
    Free,
    /// Received out of order, waiting for the gap before it.
    Buffered {
        rseq: u32,
    },
    /// In order, waiting for the application; `order` is the delivery order.
    Ready {
        order: u32,
    },
}

#[derive(Clone, Copy, Debug)]
struct RxSlot {
    state: RxState,
    payload: Payload,
}

/// What the receive window makes of an incoming reliable rseq.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Offer {
    /// New: store it.
    New,
    /// Already received (delivered or buffered): drop, but re-acknowledge.
    Duplicate,
    /// Beyond what the window can hold now: drop unacknowledged (the sender retries).
    OutOfWindow,
    /// The sender's stream base is not known yet (fresh session or peer restart).
    Unsynced,
}

/// The receive side: reorder buffer and in-order delivery queue, `W` slots.
pub struct RxWindow<const W: usize> {
    slots: [RxSlot; W],
    /// Next rseq not yet received in order (the cumulative ack).
    expected: u32,
    synced: bool,
    next_order: u32,
    deliver_order: u32,
}

impl<const W: usize> Default for RxWindow<W> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const W: usize> RxWindow<W> {
    const SLOT: RxSlot = RxSlot {
        state: RxState::Free,
        payload: Payload::EMPTY,
    };

    pub const fn new() -> Self {
        RxWindow {
            slots: [Self::SLOT; W],
            expected: 0,
            synced: false,
            next_order: 0,
            deliver_order: 0,
        }
    }

    pub fn is_synced(&self) -> bool {
        self.synced
    }

    /// Next rseq expected in order.
    pub fn expected(&self) -> u32 {
        self.expected
    }

    /// Messages waiting for the application.
    pub fn ready(&self) -> usize {
        self.slots
            .iter()
            .filter(|s| matches!(s.state, RxState::Ready { .. }))
            .count()
    }

    fn buffered(&self, rseq: u32) -> Option<usize> {
        self.slots
            .iter()
            .position(|s| s.state == RxState::Buffered { rseq })
    }

    /// Classifies an incoming rseq without changing anything.
    pub fn offer(&self, rseq: u32) -> Offer {
        if !self.synced {
            return Offer::Unsynced;
        }
        if seq_before(rseq, self.expected) || self.buffered(rseq).is_some() {
            return Offer::Duplicate;
        }
        let offset = rseq.wrapping_sub(self.expected) as usize;
        if offset >= W.saturating_sub(self.ready()) {
            return Offer::OutOfWindow;
        }
        Offer::New
    }

    /// Stores a message [`Offer::New`] said to take; returns `false` if it was not new.
    pub fn store(&mut self, rseq: u32, payload: &Payload) -> bool {
        if self.offer(rseq) != Offer::New {
            return false;
        }
        let Some(slot) = self.slots.iter_mut().find(|s| s.state == RxState::Free) else {
            return false;
        };
        slot.payload = *payload;
        slot.state = RxState::Buffered { rseq };
        self.advance();
        true
    }

    /// Moves buffered messages that are now in order to the delivery queue.
    fn advance(&mut self) {
        for _ in 0..W {
            let Some(i) = self.buffered(self.expected) else {
                return;
            };
            self.slots[i].state = RxState::Ready {
                order: self.next_order,
            };
            self.next_order = self.next_order.wrapping_add(1);
            self.expected = self.expected.wrapping_add(1);
        }
    }

    /// Learns the sender's stream base (lowest rseq it still retransmits).
    ///
    /// Unsynced: the stream starts there. Synced and the base is ahead: the
    /// sender will never resend what lies below it (acknowledged to an earlier
    /// incarnation of this side), so skip the gap, delivering what is buffered.
    /// Returns how many rseqs were skipped unreceived.
    pub fn sync(&mut self, base: u32) -> u32 {
        if !self.synced {
            self.synced = true;
            self.expected = base;
            return 0;
        }
        let mut skipped: u32 = 0;
        // Bounded: each step either delivers a buffered message or skips one
        // rseq; at most W buffered, and the skip distance is bounded below.
        let mut steps = 0usize;
        while seq_before(self.expected, base) && steps < 2 * W + 2 * ACK_BITS as usize {
            steps += 1;
            if let Some(i) = self.buffered(self.expected) {
                self.slots[i].state = RxState::Ready {
                    order: self.next_order,
                };
                self.next_order = self.next_order.wrapping_add(1);
            } else {
                skipped += 1;
            }
            self.expected = self.expected.wrapping_add(1);
        }
        if seq_before(self.expected, base) {
            // Far ahead and nothing buffered that low: jump.
            skipped = skipped.saturating_add(base.wrapping_sub(self.expected));
            self.expected = base;
            for s in self.slots.iter_mut() {
                if let RxState::Buffered { rseq } = s.state
                    && seq_before(rseq, base)
                {
                    s.state = RxState::Free;
                }
            }
        }
        self.advance();
        skipped
    }

    /// Forgets the peer's stream (it restarted): out-of-order messages of the
    /// old incarnation are discarded (returns how many); in-order ones still
    /// waiting for the application are kept; the next base re-synchronises.
    pub fn restart(&mut self) -> u32 {
        let mut dropped = 0;
        for s in self.slots.iter_mut() {
            if matches!(s.state, RxState::Buffered { .. }) {
                s.state = RxState::Free;
                dropped += 1;
            }
        }
        self.synced = false;
        dropped
    }

    /// The cumulative ack and selective bitmap to send.
    pub fn ack_fields(&self) -> (u32, u64) {
        let mut bits = 0u64;
        for s in &self.slots {
            if let RxState::Buffered { rseq } = s.state {
                let offset = rseq.wrapping_sub(self.expected);
                if (1..=ACK_BITS).contains(&offset) {
                    bits |= 1u64 << (offset - 1);
                }
            }
        }
        (self.expected, bits)
    }

    /// Takes the next in-order message, handing its payload to `f`.
    pub fn pop_with<R>(&mut self, f: impl FnOnce(&Payload) -> R) -> Option<R> {
        let want = self.deliver_order;
        let slot = self
            .slots
            .iter_mut()
            .find(|s| s.state == RxState::Ready { order: want })?;
        slot.state = RxState::Free;
        self.deliver_order = want.wrapping_add(1);
        Some(f(&slot.payload))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A probe timeout so long that the RTO always applies.
    const NO_PTO: u64 = u64::MAX;

    fn p(b: u8) -> Payload {
        Payload::new(MessageTag::Control, &[b]).unwrap_or(Payload::EMPTY)
    }

    fn drain<const W: usize>(rx: &mut RxWindow<W>) -> heapless::Vec<u8, 64> {
        let mut v = heapless::Vec::new();
        while let Some(b) = rx.pop_with(|p| p.body()[0]) {
            let _ = v.push(b);
        }
        v
    }

    #[test]
    fn ack_bitmap_semantics() {
        assert!(is_acked(4, 5, 0));
        assert!(!is_acked(5, 5, u64::MAX), "ack itself is the first missing");
        assert!(is_acked(6, 5, 0b1));
        assert!(!is_acked(7, 5, 0b1));
        assert!(is_acked(5 + 64, 5, 1 << 63));
        assert!(!is_acked(5 + 65, 5, u64::MAX));
        // Wrapping.
        assert!(is_acked(u32::MAX, 2, 0));
        assert!(is_acked(1, u32::MAX, 0b10));
    }

    #[test]
    fn window_full_refuses_and_keeps_everything() {
        let mut tx: TxWindow<3> = TxWindow::new();
        for i in 0..3 {
            assert_eq!(tx.enqueue(p(i), false), Ok(()));
        }
        assert_eq!(tx.enqueue(p(9), true), Err(WindowFull));
        assert_eq!(tx.queued(), 3);
    }

    #[test]
    fn urgent_jumps_the_queue_and_is_numbered_first() {
        let mut tx: TxWindow<4> = TxWindow::new();
        let _ = tx.enqueue(p(1), false);
        let _ = tx.enqueue(p(2), false);
        let _ = tx.enqueue(p(3), true);
        let mut order = heapless::Vec::<(u8, u32), 4>::new();
        while let Some(pick) = tx.next() {
            let rseq = tx.rseq_of(pick.slot).unwrap_or(u32::MAX);
            let b = tx.payload(pick.slot).map_or(0, |p| p.body()[0]);
            let _ = order.push((b, rseq));
            tx.mark_sent(pick.slot, 0, 0);
        }
        assert_eq!(&order[..], &[(3, 0), (1, 1), (2, 2)]);
        assert_eq!(tx.in_flight(), 3);
    }

    #[test]
    fn ack_frees_samples_rtt_and_fast_retransmits_holes() {
        let mut tx: TxWindow<8> = TxWindow::new();
        let mut rtt = RttEstimator::new(10, 1000, 8000);
        for i in 0..6 {
            let _ = tx.enqueue(p(i), false);
            if let Some(pick) = tx.next() {
                tx.mark_sent(pick.slot, u64::from(i) * 10, 0);
            }
        }
        // rseq 0 lost; 1..=4 received: ack=0, bits for 1..4.
        let out = tx.on_ack(100, 0, 0b1111, &mut rtt);
        assert_eq!(out.newly_acked, 4);
        assert_eq!(out.fast_lost, 1, "rseq 0 is 4 transmissions behind rseq 4");
        assert_eq!(
            rtt.srtt_ms(),
            Some(60),
            "sample from the newest (rseq 4 sent at 40)"
        );
        let pick = tx.next().unwrap_or(TxPick {
            slot: 99,
            retransmit: false,
            urgent: false,
        });
        assert!(pick.retransmit);
        assert_eq!(tx.rseq_of(pick.slot), Some(0));
        assert_eq!(tx.base(), 0);
        tx.mark_sent(pick.slot, 110, 0);
        // Karn: acking the retransmitted rseq 0 gives no sample.
        let out = tx.on_ack(300, 1, 0, &mut rtt);
        assert_eq!(out.newly_acked, 1);
        assert_eq!(rtt.samples(), 1);
        // 1..=4 are only selectively acknowledged: kept (not resent) until cumulative.
        assert_eq!(tx.in_flight(), 5);
        assert_eq!(tx.base(), 1);
        assert_eq!(
            tx.on_ack(310, 5, 0, &mut rtt).newly_acked,
            0,
            "1..=4 counted once"
        );
        assert_eq!(tx.in_flight(), 1);
        assert_eq!(tx.base(), 5);
    }

    /// The packet threshold alone (acks come back well within 9/8 RTT of
    /// the hole's transmission, so the time threshold never applies): a hole
    /// is declared lost once a message [`LOSS_THRESHOLD`] transmissions after
    /// it is selectively acknowledged, not before, and only once.
    #[test]
    fn fast_retransmit_fires_after_the_packet_threshold_and_not_before() {
        let mut tx: TxWindow<8> = TxWindow::new();
        let mut rtt = RttEstimator::new(10, 1000, 8000);
        for i in 0..6 {
            let _ = tx.enqueue(p(i), false);
            let s = tx.next().map_or(99, |p| p.slot);
            tx.mark_sent(s, u64::from(i), u32::from(i));
        }
        // rseq 0 is missing; 1, 2, 3, … arrive one by one.
        let mut bits = 0u64;
        for later in 1..=5u32 {
            bits |= 1 << (later - 1);
            let out = tx.on_ack(100 + u64::from(later), 0, bits, &mut rtt);
            assert_eq!(out.newly_acked, 1);
            assert_eq!(
                out.fast_lost,
                u32::from(later == LOSS_THRESHOLD),
                "after {later} later acks"
            );
            let resend = tx.next().filter(|p| p.retransmit);
            assert_eq!(resend.is_some(), later >= LOSS_THRESHOLD);
        }
        assert!(rtt.srtt_ms().is_some_and(|s| s * 9 / 8 > 105));
    }

    /// Loss-free, in-order acks never declare anything lost.
    #[test]
    fn in_order_acks_declare_nothing_lost() {
        let mut tx: TxWindow<4> = TxWindow::new();
        let mut rtt = RttEstimator::new(10, 1000, 8000);
        for i in 0..40u32 {
            let _ = tx.enqueue(p(i as u8), false);
            let s = tx.next().map_or(99, |p| p.slot);
            tx.mark_sent(s, u64::from(i) * 20, i);
            if i >= 3 {
                // The ack of rseq i − 3 arrives 65 ms after it was sent.
                let out = tx.on_ack(u64::from(i) * 20 + 5, i - 2, 0, &mut rtt);
                assert_eq!((out.newly_acked, out.fast_lost), (1, 0), "at {i}");
            }
            assert!(tx.next().is_none_or(|p| !p.retransmit));
        }
    }

    #[test]
    fn selectively_acked_messages_are_resent_after_a_peer_restart() {
        let mut tx: TxWindow<4> = TxWindow::new();
        let mut rtt = RttEstimator::new(10, 100, 1000);
        for i in 0..3 {
            let _ = tx.enqueue(p(i), false);
            let s = tx.next().map_or(0, |p| p.slot);
            tx.mark_sent(s, 0, 0);
        }
        tx.on_ack(5, 0, 0b11, &mut rtt); // 1 and 2 buffered by the peer, 0 missing
        assert_eq!(
            tx.next_deadline(5, &rtt, NO_PTO),
            Some(rtt.rto_ms()),
            "only rseq 0 has a timer"
        );
        tx.resend_all();
        let mut resent = heapless::Vec::<u32, 4>::new();
        while let Some(pick) = tx.next() {
            assert!(pick.retransmit);
            let _ = resent.push(tx.rseq_of(pick.slot).unwrap_or(99));
            tx.mark_sent(pick.slot, 6, 0);
        }
        assert_eq!(&resent[..], &[0, 1, 2]);
    }

    #[test]
    fn timeouts_back_off_per_message() {
        let mut tx: TxWindow<2> = TxWindow::new();
        let rtt = RttEstimator::new(100, 100, 10_000);
        let _ = tx.enqueue(p(0), false);
        let pick = tx.next().map_or(0, |p| p.slot);
        tx.mark_sent(pick, 0, 0);
        assert_eq!(tx.next_deadline(0, &rtt, NO_PTO), Some(100));
        assert_eq!(tx.next_deadline(40, &rtt, NO_PTO), Some(100));
        assert_eq!(tx.on_timeout(99, &rtt, NO_PTO), 0);
        assert_eq!(tx.on_timeout(100, &rtt, NO_PTO), 1);
        assert_eq!(
            tx.next_deadline(100, &rtt, NO_PTO),
            None,
            "waiting for resend"
        );
        tx.mark_sent(pick, 100, 0);
        assert_eq!(tx.next_deadline(100, &rtt, NO_PTO), Some(300));
        assert_eq!(tx.on_timeout(300, &rtt, NO_PTO), 1);
        tx.mark_sent(pick, 300, 0);
        assert_eq!(tx.next_deadline(300, &rtt, NO_PTO), Some(700));
    }

    #[test]
    fn the_message_blocking_a_full_window_uses_the_probe_timeout() {
        let mut rtt = RttEstimator::new(200, 1000, 8000);
        rtt.on_sample(40);
        let send_two = |tx: &mut TxWindow<2>, tx3: &mut TxWindow<3>| {
            for i in 0..2 {
                let _ = tx.enqueue(p(i), false);
                let _ = tx3.enqueue(p(i), false);
                let s = tx.next().map_or(0, |p| p.slot);
                tx.mark_sent(s, i.into(), 0);
                let s = tx3.next().map_or(0, |p| p.slot);
                tx3.mark_sent(s, i.into(), 0);
            }
        };
        let mut full: TxWindow<2> = TxWindow::new();
        let mut roomy: TxWindow<3> = TxWindow::new();
        send_two(&mut full, &mut roomy);
        assert!(!roomy.blocked());
        // Nothing queued: no later transmission will trigger a fast
        // retransmit, so every message in flight probes (the tail).
        assert_eq!(roomy.next_deadline(1, &rtt, 70), Some(70), "tail: probe");
        let _ = roomy.enqueue(p(2), false);
        assert_eq!(
            roomy.next_deadline(1, &rtt, 70),
            Some(200),
            "RTO floor while more is queued and the window is open"
        );
        assert!(full.blocked());
        assert_eq!(
            full.next_deadline(1, &rtt, 70),
            Some(70),
            "base: probe timeout"
        );
        assert_eq!(full.on_timeout(70, &rtt, 70), 1);
        let pick = full.next().map_or(99, |p| p.slot);
        assert_eq!(full.rseq_of(pick), Some(0));
        full.mark_sent(pick, 70, 0);
        full.on_ack(75, 0, 0b1, &mut rtt); // rseq 1 sacked: only the base has a timer
        assert!(full.blocked(), "sacked messages keep their slots");
        assert_eq!(
            full.next_deadline(75, &rtt, 70),
            Some(70 + 70),
            "the first PROBE_RETRIES_UNBACKED probes are not backed off"
        );
        for t in [140, 210] {
            assert_eq!(full.on_timeout(t, &rtt, 70), 1);
            full.mark_sent(pick, t, 0);
        }
        assert_eq!(
            full.next_deadline(210, &rtt, 70),
            Some(210 + 140),
            "then backed off"
        );
    }

    /// A full window's base whose probes are all lost: while the peer is
    /// heard its probe interval stops doubling after
    /// [`PROBE_BACKOFF_LINK_OK`] doublings; once it is silent it backs off
    /// like the RTO, up to the maximum.
    #[test]
    fn probe_backoff_is_capped_while_the_peer_is_heard() {
        let mut rtt = RttEstimator::new(200, 1000, 8000);
        rtt.on_sample(40);
        let intervals = |pto: ProbeTimer| {
            let mut tx: TxWindow<1> = TxWindow::new();
            let _ = tx.enqueue(p(0), true);
            tx.mark_sent(0, 0, 0);
            assert!(tx.blocked());
            let mut now = 0;
            let mut out = heapless::Vec::<u64, 12>::new();
            for _ in 0..12 {
                let due = tx.next_deadline(now, &rtt, pto).unwrap_or(u64::MAX);
                assert_eq!(tx.on_timeout(due - 1, &rtt, pto), 0, "not before");
                assert_eq!(tx.on_timeout(due, &rtt, pto), 1);
                let _ = out.push(due - now);
                now = due;
                tx.mark_sent(0, now, 0);
            }
            out
        };
        let heard = intervals(ProbeTimer::heard(100));
        let cap = 100 << PROBE_BACKOFF_LINK_OK;
        assert_eq!(&heard[..4], &[100, 100, 100, 200]);
        assert!(heard.iter().all(|&i| i <= cap), "{heard:?}");
        assert_eq!(heard.last(), Some(&cap));
        let silent = intervals(ProbeTimer::silent(100));
        assert_eq!(&silent[..4], &heard[..4]);
        assert_eq!(silent.last(), Some(&8000), "{silent:?}");
    }

    #[test]
    fn timers_survive_the_32_bit_clock_wrap() {
        let mut tx: TxWindow<1> = TxWindow::new();
        let mut rtt = RttEstimator::new(100, 100, 10_000);
        let t0 = u64::from(u32::MAX) - 30;
        let _ = tx.enqueue(p(0), false);
        tx.mark_sent(0, t0, 0);
        assert_eq!(tx.next_deadline(t0 + 50, &rtt, NO_PTO), Some(t0 + 100));
        assert_eq!(tx.on_timeout(t0 + 99, &rtt, NO_PTO), 0);
        assert_eq!(tx.on_timeout(t0 + 100, &rtt, NO_PTO), 1);
        tx.mark_sent(0, t0 + 100, 0);
        tx.on_ack(t0 + 180, 1, 0, &mut rtt);
        assert_eq!(rtt.samples(), 0, "retransmitted: no sample (Karn)");
        let _ = tx.enqueue(p(1), false);
        tx.mark_sent(0, t0 + 200, 0);
        tx.on_ack(t0 + 260, 2, 0, &mut rtt);
        assert_eq!(rtt.srtt_ms(), Some(60));
    }

    #[test]
    fn numbering_stays_within_the_window_of_the_base() {
        let mut tx: TxWindow<2> = TxWindow::new();
        let mut rtt = RttEstimator::new(10, 100, 1000);
        for i in 0..2 {
            let _ = tx.enqueue(p(i), false);
            let s = tx.next().map_or(0, |p| p.slot);
            tx.mark_sent(s, 0, 0);
        }
        // rseq 1 selectively acked, 0 outstanding: rseq 2 would lie W past the
        // base, and the sacked message keeps its slot, so the window is full.
        tx.on_ack(5, 0, 0b1, &mut rtt);
        assert_eq!(tx.enqueue(p(2), false), Err(WindowFull));
        tx.on_ack(6, 2, 0, &mut rtt);
        assert_eq!(tx.enqueue(p(2), false), Ok(()));
        let pick = tx.next().map_or(99, |p| p.slot);
        assert_eq!(tx.rseq_of(pick), Some(2));
    }

    #[test]
    fn rx_delivers_in_order_exactly_once() {
        let mut rx: RxWindow<4> = RxWindow::new();
        assert_eq!(rx.offer(0), Offer::Unsynced);
        rx.sync(10);
        assert!(rx.store(12, &p(12)));
        assert!(rx.store(11, &p(11)));
        assert_eq!(rx.ack_fields(), (10, 0b11));
        assert!(drain(&mut rx).is_empty(), "gap at 10");
        assert_eq!(rx.offer(11), Offer::Duplicate);
        assert_eq!(rx.offer(14), Offer::OutOfWindow);
        assert!(rx.store(10, &p(10)));
        assert_eq!(rx.ack_fields(), (13, 0));
        assert_eq!(rx.offer(10), Offer::Duplicate);
        assert_eq!(&drain(&mut rx)[..], &[10, 11, 12]);
    }

    #[test]
    fn undelivered_messages_shrink_the_window() {
        let mut rx: RxWindow<3> = RxWindow::new();
        rx.sync(0);
        assert!(rx.store(0, &p(0)));
        assert!(rx.store(1, &p(1)));
        assert_eq!(rx.offer(3), Offer::OutOfWindow);
        assert_eq!(rx.offer(2), Offer::New);
        assert!(rx.store(2, &p(2)));
        assert_eq!(
            rx.offer(3),
            Offer::OutOfWindow,
            "application has not polled"
        );
        assert_eq!(&drain(&mut rx)[..], &[0, 1, 2]);
        assert_eq!(rx.offer(3), Offer::New);
    }

    #[test]
    fn sync_ahead_skips_the_gap_and_keeps_buffered() {
        let mut rx: RxWindow<4> = RxWindow::new();
        rx.sync(10);
        assert!(rx.store(11, &p(11)));
        assert!(rx.store(13, &p(13)));
        assert_eq!(rx.sync(12), 1, "rseq 10 skipped");
        assert_eq!(rx.expected(), 12);
        assert_eq!(&drain(&mut rx)[..], &[11]);
        assert_eq!(rx.sync(1000), 987);
        assert_eq!(rx.expected(), 1000);
        assert_eq!(&drain(&mut rx)[..], &[13]);
    }

    #[test]
    fn restart_keeps_ready_drops_buffered_and_resyncs() {
        let mut rx: RxWindow<4> = RxWindow::new();
        rx.sync(5);
        assert!(rx.store(5, &p(5)));
        assert!(rx.store(7, &p(7)));
        assert_eq!(rx.restart(), 1);
        assert_eq!(rx.offer(0), Offer::Unsynced);
        rx.sync(0);
        assert!(rx.store(0, &p(100)));
        assert_eq!(&drain(&mut rx)[..], &[5, 100]);
    }
}
