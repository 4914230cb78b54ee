//! The sans-IO link session: one state machine per peer, in the style of
//! quinn-proto. It owns no IO and no clock: the caller feeds received bytes and
//! the current instant in ([`Session::handle_bytes`], [`Session::handle_timeout`]),
//! takes frames and events out ([`Session::poll_transmit`], [`Session::poll_event`])
//! and asks when to call back ([`Session::poll_timeout`]).
//!
//! Driving contract: after every `send`, `handle_bytes` and `handle_timeout`,
//! call `poll_transmit` until it returns `None` (or until the radio is busy: what
//! is not taken waits, and telemetry left waiting is superseded or expires), drain
//! `poll_event`, and arrange to call `handle_timeout` + `poll_transmit` at
//! `poll_timeout()`.
//!
//! Traffic:
//! - Reliable (Hello, Welcome, MacroAction, Interrupt, MacroResult, Control):
//!   selective repeat ([`reliable`]), cumulative ack + 64-bit bitmap in every
//!   header, RFC 6298 RTO ([`rtt`]) with per-message exponential backoff and
//!   Karn's rule, fast retransmit (RFC 9002 packet and time thresholds), a
//!   probe timeout for the message holding up a full window and for the tail
//!   (the first re-probes not backed off, the backoff capped while the peer
//!   is heard), immediate acks while the receiver
//!   holds a hole, and one echo of every pure Ack with news. Delivered IN ORDER and
//!   exactly once per peer incarnation. Interrupts jump the queue.
//! - Telemetry: latest value only; never retransmitted; sent only when no
//!   reliable data waits, so under congestion it is superseded or expires first.
//! - Heartbeats (session-owned) both ways every `heartbeat_interval_ms`, carrying
//!   [`crate::msg::LinkStats`]; [`LinkState`] Ok → Degraded → Lost by silence, as events.
//!
//! Sessions and keys ([`handshake`]): nothing but handshake messages moves
//! until a handshake with fresh nonces from both sides has derived this
//! session's keys; every data frame is sealed under them and names them by
//! the session key id in its header. A frame under any other key is refused
//! as [`RejectReason::StaleSession`]. A new session replacing an older one
//! (the peer rebooted, or asked for a new handshake) resets the replay window
//! and the reliable receive stream, emits [`Event::PeerRestarted`] after the
//! messages already in order from the old session, and sends a heartbeat at
//! once. The receive stream re-synchronises from the `rseq` of the peer's
//! non-reliable frames (its send base), so neither side renumbers anything.
//! Messages of ours that were in flight in the old session are delivered in
//! the new one: exactly-once across reboots is the application's (by command id).
//!
//! Bounded memory: `W` reliable slots each way holding encoded payloads, one
//! telemetry slot each way, a fixed control-event queue ([`EVENT_CAPACITY`]).

pub mod config;
pub mod entropy;
pub mod handshake;
pub mod link;
pub mod reliable;
pub mod rtt;
pub mod stats;

use core::fmt;

use heapless::Deque;

use crate::frame::{
    self, Acks, DecodeError, EncodeError, Expect, FrameAuth, Header, LinkAccumulator, LinkKey,
    RejectReason, ReplayWindow, SessionKeys, WIRE_VERSION, Width, Widths,
};
use crate::limits::MAX_WIRE_FRAME;
use crate::msg::{Ack, Heartbeat, Message, MessageTag, Telemetry, TrafficClass};

pub use config::SessionConfig;
use handshake::{Handshake, HandshakeOutcome, REKEY_AFTER_FRAMES};
pub use link::{LinkMonitor, LinkState};
pub use reliable::{Payload, RxWindow, TxWindow};
pub use rtt::RttEstimator;
pub use stats::{LossEstimator, SessionStats};

/// The reliable window deployed on every link (agent firmware, base station,
/// simulators): messages in flight each way, and the const parameter of
/// [`Session`] both ends use (the receiver places only what lies within its
/// own window of its cumulative ack, so both ends must agree).
///
/// Sized to the recovery, not only the bandwidth-delay product: at 57600 baud
/// the round trip (a ~140 B frame, 2 × 20 ms latency, the ack) is about 3.5
/// frame times, and a lost message holds the window's base for about two
/// more round trips (SACK-driven detection, then the retransmission's own
/// round trip; longer when that is lost too). With 8 the sender stalls on
/// every loss at 30 % frame loss (83 % of the limit `(1 − p) ×` loss-free);
/// 16 covers it (≥ 95 %), see BENCHMARKS.md. Each slot costs a payload both
/// ways (~206 B), `Session<16>` ≈ 9.2 KiB. The wire carries it as is: rseq
/// and ack go truncated to one byte (±128 around the expected value) and the
/// selective-ack bitmap has [`reliable::ACK_BITS`] bits, both ≥ 2 × 16.
pub const LINK_WINDOW: usize = 16;

/// Control events (link state changes) held until polled; beyond this the oldest is dropped and counted.
pub const EVENT_CAPACITY: usize = 4;

/// Frames that repeat a changed acknowledgement state after the first one
/// carried it (so one lost frame does not lose the ack); heartbeats and pure
/// Acks always carry it.
pub const ACK_REPEATS: u8 = 2;

/// Why [`Session::send`] refused a message. Nothing is ever queued partially or dropped silently.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SendError {
    /// All `W` reliable slots are queued or unacknowledged; retry after acks arrive.
    Full,
    /// The message cannot fit one radio frame.
    TooLarge { needed: usize, limit: usize },
    /// Ack, Heartbeat and handshake frames are made by the session itself.
    SessionOwned(MessageTag),
    /// The payload encoder failed for another reason.
    Encode(EncodeError),
}

impl fmt::Display for SendError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SendError::Full => f.write_str("reliable send window is full"),
            SendError::TooLarge { needed, limit } => write!(
                f,
                "message needs a {needed}-byte frame, the radio limit is {limit}"
            ),
            SendError::SessionOwned(tag) => {
                write!(f, "{tag:?} frames are generated by the session, not sent")
            }
            SendError::Encode(e) => write!(f, "cannot encode message: {e}"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for SendError {}

/// What one [`Session::handle_bytes`] call accepted ([`Session::received`]): what a datagram
/// transport needs to decide where to answer (roaming as QUIC and WireGuard
/// do it: the peer's address changes only on an authenticated frame of the
/// live session).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Received {
    /// Frames authenticated under the live session's keys (or confirming a
    /// new session), accepted past the replay check.
    pub live: u32,
    /// Authentic handshake messages that this side answers or acts on.
    pub handshake: u32,
}

/// What a frame from [`Session::poll_transmit_kind`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameKind {
    /// A handshake message: a datagram transport sends it to whoever sent
    /// the handshake message it answers.
    Handshake,
    /// A frame of the live session: to the peer's authenticated address.
    Data,
}

/// What the session tells the application.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A reliable message: in order, exactly once per peer incarnation.
    Message(Message),
    /// The latest telemetry from the peer (older values are superseded, not queued).
    Telemetry(Telemetry),
    /// The peer's latest heartbeat (its view of the link).
    PeerHeartbeat(Heartbeat),
    LinkState(LinkState),
    /// The peer started a new session (rebooted): re-Hello / resynchronise state.
    PeerRestarted {
        session: u32,
    },
}

/// One peer's link session with a reliable window of `W` messages (1..=64).
pub struct Session<const W: usize> {
    config: SessionConfig,
    key: LinkKey,
    handshake: Handshake,
    /// The live session's keys (None until the first handshake completes).
    keys: Option<SessionKeys>,
    started_at: u64,
    /// The latest instant any call passed in (`poll_timeout` takes none).
    clock: u64,
    next_seq: u32,
    seq_exhausted: bool,
    /// A `seq` of ours the peer is known to have accepted in this session (a
    /// lower bound of its highest: from its heartbeats and its acks); our
    /// `seq` is truncated relative to it.
    peer_seq_floor: u32,
    /// The peer's receive stream is synchronised to ours (it sent an ack
    /// field in this session): `rseq` and the send base go out truncated,
    /// and non-reliable frames other than heartbeats omit the base.
    peer_synced: bool,
    /// The `rseq` field of the latest frame accepted from the peer (its
    /// message's rseq or its send base): its next rseq is within `W` of it,
    /// so an ack near it goes out truncated.
    peer_rseq_ref: Option<u32>,
    /// The ack fields last sent and how many more frames repeat them.
    last_acks: Option<Acks>,
    ack_repeats: u8,

    tx: TxWindow<W>,
    rtt: RttEstimator,
    /// Telemetry to send and when it was queued ([`reliable::clock32`]).
    telemetry_out: Option<(Telemetry, u32)>,
    next_heartbeat: u64,
    heartbeat_urgent: bool,
    /// Instant an acknowledgement became owed (None = nothing owed).
    ack_owed_since: Option<u64>,
    ack_immediate: bool,
    /// When a pure Ack that carried a new acknowledgement state is sent again
    /// (once, if no other frame carried that state meanwhile): on a lossy
    /// radio the lone ack of a stalled sender is otherwise lost with the
    /// frame's loss rate, and the sender waits out a timeout to resend what
    /// was received.
    ack_echo_at: Option<u64>,

    acc: LinkAccumulator,
    acc_overflows: u32,
    replay: ReplayWindow,
    rx: RxWindow<W>,
    telemetry_in: Option<Telemetry>,
    last_telemetry_seq: Option<u32>,
    heartbeat_in: Option<Heartbeat>,
    link: LinkMonitor,
    loss: LossEstimator,

    events: Deque<LinkState, EVENT_CAPACITY>,
    /// A peer restart to report once `.1` older in-order messages are delivered.
    restart: Option<(u32, u32)>,
    stats: SessionStats,
    /// What the current `handle_bytes` call accepted.
    received: Received,
}

impl<const W: usize> Session<W> {
    const WINDOW_OK: () = assert!(W >= 1 && W <= reliable::ACK_BITS as usize);

    /// A session for `config.local ⇄ config.peer` under the link's pre-shared key.
    ///
    /// `entropy` must be 32 bytes from a real random source, fresh at every
    /// boot (the OS RNG on std, the board's TRNG on a microcontroller): it seeds
    /// the handshake nonces. No data frame is sent before a handshake has
    /// derived this session's keys.
    pub fn new(config: SessionConfig, key: LinkKey, entropy: [u8; 32], now: u64) -> Self {
        let () = Self::WINDOW_OK;
        let mut handshake = Handshake::new(&config, &key, entropy, now);
        let isn = handshake.random_u32();
        Session {
            config,
            key,
            handshake,
            keys: None,
            started_at: now,
            clock: now,
            next_seq: 0,
            seq_exhausted: false,
            peer_seq_floor: 0,
            peer_synced: false,
            peer_rseq_ref: None,
            last_acks: None,
            ack_repeats: 0,
            tx: TxWindow::starting_at(isn),
            rtt: RttEstimator::new(
                config.min_rto_ms.into(),
                config.initial_rto_ms.into(),
                config.max_rto_ms.into(),
            ),
            telemetry_out: None,
            next_heartbeat: now,
            heartbeat_urgent: true,
            ack_owed_since: None,
            ack_immediate: false,
            ack_echo_at: None,
            acc: LinkAccumulator::new(),
            acc_overflows: 0,
            replay: ReplayWindow::new(),
            rx: RxWindow::new(),
            telemetry_in: None,
            last_telemetry_seq: None,
            heartbeat_in: None,
            link: LinkMonitor::new(config.degraded_after_ms, config.lost_after_ms),
            loss: LossEstimator::default(),
            events: Deque::new(),
            restart: None,
            stats: SessionStats::default(),
            received: Received::default(),
        }
    }

    pub fn config(&self) -> &SessionConfig {
        &self.config
    }

    /// The live session's key id (as sent in every data frame's header), once
    /// a handshake has completed. Both ends of a session share it.
    pub fn session_id(&self) -> Option<u32> {
        self.keys.as_ref().map(|k| k.id)
    }

    /// Whether a session is live (a handshake completed): only then do
    /// messages flow.
    pub fn is_established(&self) -> bool {
        self.keys.is_some()
    }

    pub fn link_state(&self) -> LinkState {
        self.link.state()
    }

    /// When the last authenticated frame arrived (the caller's `now`).
    pub fn last_heard(&self) -> Option<u64> {
        self.link.last_heard()
    }

    pub fn rtt(&self) -> &RttEstimator {
        &self.rtt
    }

    /// Numbered, unacknowledged reliable messages.
    pub fn in_flight(&self) -> usize {
        self.tx.in_flight()
    }

    /// Reliable messages queued or in flight (`W` = full).
    pub fn pending_reliable(&self) -> usize {
        W - self.tx.free()
    }

    /// Whether a reliable `send` would be accepted now.
    pub fn can_send(&self) -> bool {
        self.tx.free() > 0
    }

    pub fn stats(&self) -> SessionStats {
        let mut s = self.stats;
        s.link.srtt_ms = self
            .rtt
            .srtt_ms()
            .map_or(0, |v| u32::try_from(v).unwrap_or(u32::MAX));
        s.link.loss_permille = self.loss.permille();
        s.link.frames_rejected = s.rejects.total();
        s
    }

    /// Queues a message. Reliable: kept until acknowledged ([`SendError::Full`]
    /// when `W` are pending); an `Interrupt` goes before every queued
    /// non-interrupt. Telemetry: replaces any telemetry not yet sent.
    pub fn send(&mut self, now: u64, msg: Message) -> Result<(), SendError> {
        self.tick(now);
        let tag = msg.tag();
        match msg {
            Message::Ack(_)
            | Message::Heartbeat(_)
            | Message::HandshakeInit(_)
            | Message::HandshakeResponse(_)
            | Message::HandshakeRequest(_) => Err(SendError::SessionOwned(tag)),
            Message::Telemetry(t) => {
                if self
                    .telemetry_out
                    .replace((t, reliable::clock32(now)))
                    .is_some()
                {
                    bump(&mut self.stats.telemetry_superseded);
                }
                Ok(())
            }
            _ => {
                if !self.can_send() {
                    return Err(SendError::Full);
                }
                let payload = Payload::build(tag, |buf| frame::encode_payload(&msg, buf)).map_err(
                    |e| match e {
                        EncodeError::TooLarge { needed, limit } => {
                            SendError::TooLarge { needed, limit }
                        }
                        other => SendError::Encode(other),
                    },
                )?;
                self.tx
                    .enqueue(payload, tag == MessageTag::Interrupt)
                    .map_err(|_| SendError::Full)?;
                bump(&mut self.stats.reliable_queued);
                Ok(())
            }
        }
    }

    /// Feeds received bytes (any chunking; frames are split at 0x00). Frames
    /// that fail to decode, authenticate, or pass the address, session and
    /// replay checks are counted by reason and otherwise ignored.
    ///
    /// [`Self::received`] then says what was accepted, for transports that roam.
    pub fn handle_bytes(&mut self, now: u64, bytes: &[u8]) {
        self.tick(now);
        self.received = Received::default();
        self.stats.bytes_received = self.stats.bytes_received.saturating_add(bytes.len() as u64);
        let mut frame_buf = [0u8; MAX_WIRE_FRAME];
        for &b in bytes {
            let Some(f) = self.acc.push(b) else {
                continue;
            };
            let n = f.len().min(MAX_WIRE_FRAME);
            frame_buf[..n].copy_from_slice(&f[..n]);
            self.on_frame(now, &frame_buf[..n]);
        }
        let overflows = self.acc.overflows();
        for _ in self.acc_overflows..overflows {
            self.stats.rejects.record(RejectReason::Overflow);
        }
        self.acc_overflows = overflows;
    }

    /// Feeds one datagram (UDP): whole frames only. Bytes an earlier datagram
    /// left unterminated are discarded first, and an unterminated tail of
    /// this one is discarded after, so junk datagrams from anyone can never
    /// corrupt the next legitimate frame (frames never span datagrams).
    pub fn handle_datagram(&mut self, now: u64, bytes: &[u8]) {
        self.acc.clear();
        self.handle_bytes(now, bytes);
        self.acc.clear();
    }

    /// What the latest [`Self::handle_bytes`] call accepted.
    pub fn received(&self) -> Received {
        self.received
    }

    /// The probe timer: backed off without the cap only once the peer has
    /// fallen silent ([`LinkState::Ok`] no longer holds).
    fn probe_timer(&self) -> reliable::ProbeTimer {
        let pto = self.pto_ms();
        if self.link.state() == LinkState::Ok {
            reliable::ProbeTimer::heard(pto)
        } else {
            reliable::ProbeTimer::silent(pto)
        }
    }

    /// Probe timeout for a window-blocking message: the peer delays acks by up
    /// to its `ack_delay_ms` (assumed equal to ours).
    fn pto_ms(&self) -> u64 {
        let delay = u64::from(self.config.ack_delay_ms);
        let pto = self.rtt.pto_ms(delay);
        // The peer acks at once while it holds a hole (and the blocking base
        // is one), so one smoothed RTT with a quarter margin is enough.
        self.rtt
            .srtt_ms()
            .map_or(pto, |s| (s + s / 4 + delay).min(pto))
    }

    fn tick(&mut self, now: u64) {
        self.clock = self.clock.max(now);
    }

    /// What this side expects of the peer's next frame under session `id`
    /// (`live`: the current session; else a pending one, which starts afresh).
    fn expect(&self, id: u32, live: bool) -> Expect {
        Expect {
            session: id,
            seq: if live {
                self.replay.highest().map_or(0, |h| h.wrapping_add(1))
            } else {
                0
            },
            rseq: if live { self.rx.expected() } else { 0 },
            ack: self.tx.next_rseq(),
        }
    }

    fn on_frame(&mut self, now: u64, bytes: &[u8]) {
        let sealed = match frame::parse(bytes) {
            Ok(v) => v,
            Err(e) => return self.stats.rejects.record(e.reason()),
        };
        let wire = *sealed.wire();
        if wire.src != self.config.peer || wire.dst != self.config.local {
            return self.stats.rejects.record(RejectReason::Misaddressed);
        }
        let Some(key_id) = wire.key_id else {
            return match sealed.open(FrameAuth::Mac(self.handshake.mac())) {
                Ok(msg) => self.on_handshake(now, &msg),
                Err(e) => self.stats.rejects.record(e.reason()),
            };
        };
        // A data frame: under the live session's keys, or confirming one of
        // the responder's pending sessions. The header names the key by the
        // low byte of its id; every key with that byte is tried (at most
        // 1 + PENDING_SESSIONS verifies).
        let mut opened: Option<(Header, Message, bool)> = None;
        let mut error: Option<DecodeError> = None;
        if let Some(keys) = self.keys.as_ref().filter(|k| k.id as u8 == key_id) {
            match sealed.open_with(&keys.rx, &self.expect(keys.id, true)) {
                Ok((h, m)) => opened = Some((h, m, false)),
                Err(e) => error = Some(e),
            }
        }
        if opened.is_none() {
            for (id, rx) in self.handshake.pending_with(key_id) {
                match sealed.open_with(&rx, &self.expect(id, false)) {
                    Ok((h, m)) => {
                        opened = Some((h, m, true));
                        break;
                    }
                    Err(e) => error = Some(e),
                }
            }
        }
        let (header, msg, confirms_pending) = match (opened, error) {
            (Some(v), _) => v,
            (None, Some(e)) => return self.stats.rejects.record(e.reason()),
            (None, None) => {
                if self.keys.is_none() {
                    self.handshake
                        .on_unknown_session(now, u32::from(key_id), wire.seq);
                }
                return self.stats.rejects.record(RejectReason::StaleSession);
            }
        };
        if confirms_pending && let Some(keys) = self.handshake.take_pending(header.session) {
            self.install(now, keys);
        }
        if header.class != msg.class() {
            return self.stats.rejects.record(RejectReason::Payload);
        }
        if !self.replay.check(header.seq) {
            return self.stats.rejects.record(RejectReason::Replay);
        }
        self.replay.accept(header.seq);
        bump(&mut self.received.live);

        bump(&mut self.stats.link.frames_received);
        self.loss.on_frame(header.seq);
        if let Some(state) = self.link.heard(now) {
            self.push_event(state);
        }
        if header.rseq.is_some() {
            self.peer_rseq_ref = header.rseq;
        }
        if let Some(acks) = header.ack {
            // The peer acknowledges only once its receive stream is in sync with ours.
            self.peer_synced = true;
            self.on_ack(now, acks.ack, acks.bits);
        }

        match header.class {
            TrafficClass::Reliable => self.on_reliable(now, &header, &msg),
            TrafficClass::Telemetry => {
                if let Some(base) = header.rseq {
                    self.stats.skipped = self.stats.skipped.saturating_add(self.rx.sync(base));
                }
                match msg {
                    Message::Telemetry(t) => self.on_telemetry(header.seq, t),
                    Message::Heartbeat(hb) => {
                        bump(&mut self.stats.heartbeats_received);
                        self.raise_seq_floor(hb.rx_seq);
                        self.heartbeat_in = Some(hb);
                    }
                    _ => {}
                }
            }
        }
    }

    /// The peer has accepted our frame `seq` (a value beyond anything we sent is ignored).
    fn raise_seq_floor(&mut self, seq: u32) {
        if seq < self.next_seq && seq > self.peer_seq_floor {
            self.peer_seq_floor = seq;
        }
    }

    fn on_handshake(&mut self, now: u64, msg: &Message) {
        let current = self.keys.as_ref().map(|k| (k.id, self.next_seq));
        match self.handshake.handle(now, msg, &self.key, current) {
            HandshakeOutcome::Refused => self.stats.rejects.record(RejectReason::Handshake),
            HandshakeOutcome::Ignored => bump(&mut self.received.handshake),
            HandshakeOutcome::Established(keys) => {
                bump(&mut self.received.handshake);
                // The response answered our fresh nonce: the peer is alive.
                if let Some(state) = self.link.heard(now) {
                    self.push_event(state);
                }
                self.install(now, SessionKeys::for_role(keys.secrets(), self.config.role));
            }
        }
    }

    /// Makes `keys` the live session. Replacing an older session is a peer
    /// restart as far as the streams are concerned.
    fn install(&mut self, now: u64, keys: SessionKeys) {
        let id = keys.id;
        let replaced = self.keys.replace(keys).is_some();
        self.next_seq = 0;
        self.seq_exhausted = false;
        self.peer_seq_floor = 0;
        self.peer_synced = false;
        self.peer_rseq_ref = None;
        self.last_acks = None;
        self.ack_repeats = 0;
        self.ack_echo_at = None;
        self.replay.reset();
        self.loss.reset_sequence();
        self.last_telemetry_seq = None;
        bump(&mut self.stats.handshakes);
        // Tell the peer our stream base at once (for the responder this also
        // confirms nothing: its confirmation was the frame it just opened).
        self.heartbeat_urgent = true;
        self.next_heartbeat = self.next_heartbeat.max(now);
        if replaced {
            self.on_peer_restart(id);
        }
    }

    fn on_peer_restart(&mut self, session: u32) {
        let dropped = self.rx.restart();
        self.stats.discarded_on_restart = self.stats.discarded_on_restart.saturating_add(dropped);
        bump(&mut self.stats.peer_restarts);
        let old_ready = self.rx.ready() as u32;
        self.restart = Some((session, old_ready));
        // Tell the new incarnation our stream base at once, then resend what it lacks.
        self.heartbeat_urgent = true;
        self.tx.resend_all();
    }

    fn on_ack(&mut self, now: u64, ack: u32, ack_bits: u64) {
        // An ack beyond anything we numbered is bogus: ignore it.
        if reliable::seq_before(self.tx.next_rseq(), ack) {
            return;
        }
        let out = self.tx.on_ack(now, ack, ack_bits, &mut self.rtt);
        if let Some(seq) = out.highest_seq {
            self.raise_seq_floor(seq);
        }
        self.stats.reliable_acked = self.stats.reliable_acked.saturating_add(out.newly_acked);
        self.stats.fast_retransmits = self.stats.fast_retransmits.saturating_add(out.fast_lost);
    }

    fn on_reliable(&mut self, now: u64, header: &Header, msg: &Message) {
        // The header parser refuses a reliable frame without rseq.
        let Some(rseq) = header.rseq else {
            return self.stats.rejects.record(RejectReason::Flags);
        };
        match self.rx.offer(rseq) {
            reliable::Offer::New => {
                // Out of order (a hole before it), or while holes exist: ack
                // at once, so the sender's SACK-driven fast retransmit runs
                // without waiting for the ack delay (RFC 5681 §4.2).
                let (expected, holes) = self.rx.ack_fields();
                let immediate = rseq != expected || holes != 0;
                match Payload::build(header.tag, |buf| frame::encode_payload(msg, buf)) {
                    Ok(p) => {
                        self.rx.store(rseq, &p);
                        self.owe_ack(now, immediate);
                    }
                    // Cannot happen (it was just decoded from a frame of this size).
                    Err(_) => self.stats.rejects.record(RejectReason::Payload),
                }
            }
            reliable::Offer::Duplicate => {
                bump(&mut self.stats.duplicates);
                // Our ack was probably lost: resend it without delay.
                self.owe_ack(now, true);
            }
            reliable::Offer::OutOfWindow => {
                bump(&mut self.stats.out_of_window);
                self.owe_ack(now, false);
            }
            reliable::Offer::Unsynced => bump(&mut self.stats.unsynced),
        }
    }

    fn on_telemetry(&mut self, seq: u32, t: Telemetry) {
        if self.last_telemetry_seq.is_some_and(|last| seq < last) {
            bump(&mut self.stats.telemetry_stale);
            return;
        }
        self.last_telemetry_seq = Some(seq);
        bump(&mut self.stats.telemetry_received);
        self.telemetry_in = Some(t);
    }

    fn owe_ack(&mut self, now: u64, immediate: bool) {
        if self.ack_owed_since.is_none() {
            self.ack_owed_since = Some(now);
        }
        self.ack_immediate |= immediate;
    }

    fn push_event(&mut self, state: LinkState) {
        if self.events.is_full() {
            self.events.pop_front();
            bump(&mut self.stats.events_dropped);
        }
        let _ = self.events.push_back(state);
    }

    /// The next event for the application, if any.
    pub fn poll_event(&mut self) -> Option<Event> {
        if let Some((session, old)) = self.restart {
            if old == 0 {
                self.restart = None;
                return Some(Event::PeerRestarted { session });
            }
            self.restart = Some((session, old - 1));
            if let Some(m) = self.pop_message() {
                return Some(m);
            }
            self.restart = None;
            return Some(Event::PeerRestarted { session });
        }
        if let Some(state) = self.events.pop_front() {
            return Some(Event::LinkState(state));
        }
        if let Some(m) = self.pop_message() {
            return Some(m);
        }
        if let Some(t) = self.telemetry_in.take() {
            return Some(Event::Telemetry(t));
        }
        self.heartbeat_in.take().map(Event::PeerHeartbeat)
    }

    fn pop_message(&mut self) -> Option<Event> {
        // A stored payload always decodes (it was encoded from a decoded message);
        // should it not, it is counted and skipped, never delivered corrupted.
        for _ in 0..W {
            let decoded = self
                .rx
                .pop_with(|p| frame::decode_payload(p.tag, p.body()))?;
            match decoded {
                Ok(m) => {
                    bump(&mut self.stats.delivered);
                    return Some(Event::Message(m));
                }
                Err(_) => self.stats.rejects.record(RejectReason::Payload),
            }
        }
        None
    }

    /// The next instant [`Self::handle_timeout`] (then `poll_transmit`) must run.
    pub fn poll_timeout(&self) -> Option<u64> {
        let handshake = self.handshake.next_deadline(self.clock);
        if self.keys.is_none() {
            return [handshake, self.link.next_change()]
                .into_iter()
                .flatten()
                .min();
        }
        let ack = self
            .ack_owed_since
            .map(|t| {
                if self.ack_immediate {
                    t
                } else {
                    t.saturating_add(self.config.ack_delay_ms.into())
                }
            })
            .into_iter()
            .chain(self.ack_echo_at)
            .min();
        [
            handshake,
            self.tx
                .next_deadline(self.clock, &self.rtt, self.probe_timer()),
            Some(self.next_heartbeat),
            ack,
            self.link.next_change(),
        ]
        .into_iter()
        .flatten()
        .min()
    }

    /// Runs the timers due at `now`: retransmission timeouts and link state.
    pub fn handle_timeout(&mut self, now: u64) {
        self.tick(now);
        if self.keys.is_none() {
            if let Some(state) = self.link.update(now) {
                self.push_event(state);
            }
            return;
        }
        let expired = self.tx.on_timeout(now, &self.rtt, self.probe_timer());
        self.stats.timeouts = self.stats.timeouts.saturating_add(expired);
        if let Some(state) = self.link.update(now) {
            self.push_event(state);
        }
    }

    /// Writes the next frame to transmit into `out` (give it [`MAX_WIRE_FRAME`]
    /// bytes) and returns its length, or `None` when nothing is due.
    ///
    /// Order: handshake messages, an urgent heartbeat (new session), interrupts,
    /// a due heartbeat, other reliable (re)transmissions, telemetry, and a pure
    /// Ack when one is owed and nothing else carried it.
    pub fn poll_transmit(&mut self, now: u64, out: &mut [u8]) -> Option<usize> {
        self.poll_transmit_kind(now, out).map(|(n, _)| n)
    }

    /// [`Self::poll_transmit`], saying whether the frame is a handshake
    /// message or a frame of the live session (where a datagram transport sends it).
    pub fn poll_transmit_kind(&mut self, now: u64, out: &mut [u8]) -> Option<(usize, FrameKind)> {
        self.tick(now);
        if let Some(msg) = self.handshake.poll(now) {
            return self
                .transmit_handshake(&msg, out)
                .map(|n| (n, FrameKind::Handshake));
        }
        self.poll_data(now, out).map(|n| (n, FrameKind::Data))
    }

    fn poll_data(&mut self, now: u64, out: &mut [u8]) -> Option<usize> {
        if self.keys.is_none() || self.seq_exhausted {
            return None;
        }
        if self.heartbeat_urgent {
            return self.transmit_heartbeat(now, out);
        }
        let pick = self.tx.next();
        if let Some(p) = pick.filter(|p| p.urgent) {
            return self.transmit_reliable(now, p, out);
        }
        if now >= self.next_heartbeat {
            return self.transmit_heartbeat(now, out);
        }
        if let Some(p) = pick {
            return self.transmit_reliable(now, p, out);
        }
        if let Some((t, queued_at)) = self.telemetry_out {
            if reliable::elapsed(now, queued_at) > u64::from(self.config.telemetry_max_age_ms) {
                self.telemetry_out = None;
                bump(&mut self.stats.telemetry_expired);
            } else {
                let n = self.transmit_control(&Message::Telemetry(t), out)?;
                self.telemetry_out = None;
                bump(&mut self.stats.telemetry_sent);
                return Some(n);
            }
        }
        let due = self.ack_owed_since.is_some_and(|t| {
            self.ack_immediate || now >= t.saturating_add(self.config.ack_delay_ms.into())
        });
        let echo = self.ack_echo_at.is_some_and(|t| now >= t);
        if due || echo {
            // At most one echo per state: `transmit` re-arms it only for news.
            self.ack_echo_at = None;
            let n = self.transmit_control(&Message::Ack(Ack), out)?;
            bump(&mut self.stats.acks_sent);
            if echo && !due {
                bump(&mut self.stats.ack_echoes);
            }
            return Some(n);
        }
        None
    }

    fn transmit_heartbeat(&mut self, now: u64, out: &mut [u8]) -> Option<usize> {
        let mut stats = self.stats().link;
        stats.loss_permille = self.loss.close_interval();
        let hb = Heartbeat {
            uptime_ms: u32::try_from(now.saturating_sub(self.started_at)).unwrap_or(u32::MAX),
            stats,
            rx_seq: self.replay.highest().unwrap_or(0),
        };
        let n = self.transmit_control(&Message::Heartbeat(hb), out)?;
        self.heartbeat_urgent = false;
        self.next_heartbeat =
            now.saturating_add(u64::from(self.config.heartbeat_interval_ms.max(1)));
        bump(&mut self.stats.heartbeats_sent);
        Some(n)
    }

    fn transmit_reliable(
        &mut self,
        now: u64,
        pick: reliable::TxPick,
        out: &mut [u8],
    ) -> Option<usize> {
        let rseq = self.tx.rseq_of(pick.slot)?;
        let payload = *self.tx.payload(pick.slot)?;
        let seq = self.next_seq;
        let n = self.transmit(
            TrafficClass::Reliable,
            Some(rseq),
            payload.tag,
            Body::Raw(payload.body()),
            out,
        )?;
        self.tx.mark_sent(pick.slot, now, seq);
        if pick.retransmit {
            bump(&mut self.stats.link.retransmits);
        }
        Some(n)
    }

    /// A handshake frame: outside any session, authenticated with the
    /// handshake MAC key (no nonce), carrying no stream state.
    fn transmit_handshake(&mut self, msg: &Message, out: &mut [u8]) -> Option<usize> {
        let header = Header {
            version: WIRE_VERSION,
            src: self.config.local,
            dst: self.config.peer,
            class: TrafficClass::Telemetry,
            tag: msg.tag(),
            session: 0,
            seq: 0,
            rseq: None,
            ack: None,
            widths: Widths::COMPACT,
        };
        let n = frame::encode(FrameAuth::Mac(self.handshake.mac()), &header, msg, out).ok()?;
        bump(&mut self.stats.link.frames_sent);
        bump(&mut self.stats.handshake_frames_sent);
        self.stats.bytes_sent = self.stats.bytes_sent.saturating_add(n as u64);
        Some(n)
    }

    /// A non-reliable frame: carries our reliable send base in `rseq` until
    /// the peer is known to be synchronised, then in heartbeats only.
    fn transmit_control(&mut self, msg: &Message, out: &mut [u8]) -> Option<usize> {
        let base =
            (!self.peer_synced || msg.tag() == MessageTag::Heartbeat).then(|| self.tx.base());
        self.transmit(
            TrafficClass::Telemetry,
            base,
            msg.tag(),
            Body::Message(msg),
            out,
        )
    }

    /// Encodes one frame with the current ack state and the next sequence number.
    fn transmit(
        &mut self,
        class: TrafficClass,
        rseq: Option<u32>,
        tag: MessageTag,
        body: Body<'_>,
        out: &mut [u8],
    ) -> Option<usize> {
        let acks = self.acks_to_send(tag);
        let keys = self.keys.as_ref()?;
        // Widths the peer is sure to expand: our seq is at most this far past
        // a seq it has accepted; rseq lies within W of what it expects once
        // its stream is in sync (before that, rseq goes in full); the ack lies
        // within W of the peer's next rseq when it is near the peer's latest
        // rseq field (else, e.g. long after a resync, it goes in full).
        let ack_near = |a: &Acks| {
            self.peer_rseq_ref.is_some_and(|r| {
                let d = a.ack.wrapping_sub(r);
                !(64..=u32::MAX - 64).contains(&d)
            })
        };
        let widths = Widths {
            seq: Width::for_distance(self.next_seq.wrapping_sub(self.peer_seq_floor)),
            rseq: if self.peer_synced {
                Width::U8
            } else {
                Width::U32
            },
            ack: if acks.as_ref().is_some_and(ack_near) {
                Width::U8
            } else {
                Width::U32
            },
        };
        let header = Header {
            version: WIRE_VERSION,
            src: self.config.local,
            dst: self.config.peer,
            class,
            tag,
            session: keys.id,
            seq: self.next_seq,
            rseq,
            ack: acks,
            widths,
        };
        let auth = FrameAuth::Aead(&keys.tx);
        let n = match body {
            Body::Message(msg) => frame::encode(auth, &header, msg, out),
            Body::Raw(bytes) => frame::encode_raw(auth, &header, bytes, out),
        }
        .ok()?;
        match self.next_seq.checked_add(1) {
            Some(s) => self.next_seq = s,
            // Never reuse a nonce: this session stops transmitting.
            None => self.seq_exhausted = true,
        }
        if self.next_seq >= REKEY_AFTER_FRAMES {
            self.handshake.want(self.clock);
        }
        if acks.is_some() {
            self.ack_owed_since = None;
            self.ack_immediate = false;
            let changed = acks != self.last_acks;
            self.ack_repeats = if changed {
                ACK_REPEATS
            } else {
                self.ack_repeats.saturating_sub(1)
            };
            // A pure Ack with news is echoed once, ack_delay later; any other
            // frame carrying the acks makes the echo unnecessary.
            self.ack_echo_at = (changed && tag == MessageTag::Ack).then(|| {
                self.clock
                    .saturating_add(u64::from(self.config.ack_delay_ms.max(1)))
            });
            self.last_acks = acks;
        }
        bump(&mut self.stats.link.frames_sent);
        self.stats.bytes_sent = self.stats.bytes_sent.saturating_add(n as u64);
        Some(n)
    }
}

impl<const W: usize> Session<W> {
    /// The ack fields a frame of type `tag` carries: only once our receive
    /// stream is in sync, and only when there is something to acknowledge —
    /// an ack owed, a state not yet repeated [`ACK_REPEATS`] times — or in
    /// heartbeats and pure Acks.
    fn acks_to_send(&self, tag: MessageTag) -> Option<Acks> {
        if !self.rx.is_synced() {
            return None;
        }
        let (ack, bits) = self.rx.ack_fields();
        let acks = Acks { ack, bits };
        let wanted = self.ack_owed_since.is_some()
            || self.ack_repeats > 0
            || self.last_acks != Some(acks)
            || matches!(tag, MessageTag::Heartbeat | MessageTag::Ack);
        wanted.then_some(acks)
    }
}

/// What a frame carries: a message to serialize, or an already serialized body.
enum Body<'a> {
    Message(&'a Message),
    Raw(&'a [u8]),
}

fn bump(c: &mut u32) {
    *c = c.saturating_add(1);
}
