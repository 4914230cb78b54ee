//! The `session` target: one `shared_msgs::session::Session` driven by a
//! script of operations read from the input, as its peer and its clock.
//!
//! It lives in its own module because the session API is about to change (a
//! handshake is coming): it touches only `Session::{new, send, handle_bytes,
//! handle_timeout, poll_transmit, poll_event, poll_timeout, pending_reliable,
//! in_flight}` and `frame::{encode_raw, decode, decode_payload, Header}`
//! (`decode` only to read back what the session sends, under the same key).
//!
//! Byte 0: bit 0 picks the mode, bit 1 the window (`W` = 8, as deployed, or 2).
//! - Raw mode: received bytes are the input's own (only line noise and replays
//!   of what the session itself sent can reach past the AEAD).
//! - Sealed mode: the input describes plaintext frames (session id, seq, ack,
//!   ack bitmap, rseq, tag, class, body) that the harness seals under the link
//!   key, so hostile but authentic content reaches the reliability logic.
//!   Ack and rseq values are chosen relative to what the session has sent and
//!   what the "peer" has numbered, so they land near the windows.
//!
//! Then operations until the input ends (at most [`MAX_OPS`]); after each, the
//! driving contract: drain `poll_transmit` and `poll_event`. Invariants:
//! - at most `W` reliable messages pending, in flight ≤ pending; `send` refuses
//!   a reliable message with `Full` only when `W` are pending;
//! - every frame sent is at most `MAX_WIRE_FRAME` bytes, decodes under the key,
//!   is addressed local → peer with our session id, and never reuses a `seq`
//!   (the AEAD nonce);
//! - one instant produces a bounded number of frames and events (no storm);
//! - a reliable message is delivered at most once per distinct (peer session,
//!   rseq) the peer sent, only reliable-class messages are delivered as
//!   messages, and a restart is reported only after a higher session id.

use std::collections::HashSet;

use shared_msgs::frame::{self, Header};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::session::{Event, SendError, Session, SessionConfig};
use shared_msgs::{AgentId, MessageTag, TrafficClass};

use crate::input::Input;
use crate::{FUZZ_KEY, tag_of};

/// Operations per input.
pub const MAX_OPS: usize = 512;
/// Our session id (the peer's first one is [`PEER_SESSION`]).
pub const LOCAL_SESSION: u32 = 5;
pub const PEER_SESSION: u32 = 1000;
const LOCAL: AgentId = AgentId::BASE;
const PEER: AgentId = AgentId(1);

/// Operation codes (the byte before each operation, modulo their count).
pub mod op {
    pub const ADVANCE: u8 = 0;
    pub const RECEIVE: u8 = 1;
    pub const SEND: u8 = 2;
    pub const REPLAY: u8 = 3;
    pub const RAW: u8 = 4;
    pub const TIMEOUT: u8 = 5;
    pub const ECHO: u8 = 6;
    pub const COUNT: u8 = 7;
}

/// Runs one input (see the module doc).
pub fn run(data: &[u8]) {
    let mut inp = Input::new(data);
    let mode = inp.u8();
    let sealed = mode & 1 == 1;
    if mode & 2 == 0 {
        Harness::<8>::new(sealed).run(&mut inp);
    } else {
        Harness::<2>::new(sealed).run(&mut inp);
    }
}

struct Harness<const W: usize> {
    s: Session<W>,
    sealed: bool,
    now: u64,
    /// The last `seq` we saw the session send.
    last_seq: Option<u32>,
    /// rseqs of our reliable frames, and the send base our other frames carry.
    our_top_rseq: u32,
    our_base: u32,
    /// The fake peer's state.
    peer_session: u32,
    peer_seq: u32,
    peer_rseq: u32,
    /// Peer session ids of the authentic frames injected.
    sessions_sent: HashSet<u32>,
    restarts_seen: usize,
    /// Distinct (session, rseq) of sealed reliable frames injected, and deliveries.
    reliable_sent: HashSet<(u32, u32)>,
    delivered: usize,
    /// Frames injected (sealed) or sent by the session, for replays and echoes.
    injected: Vec<Vec<u8>>,
    sent: Vec<Vec<u8>>,
}

impl<const W: usize> Harness<W> {
    fn new(sealed: bool) -> Self {
        let config = SessionConfig::new(LOCAL, PEER);
        Harness {
            s: Session::new(config, FUZZ_KEY, LOCAL_SESSION, 0),
            sealed,
            now: 0,
            last_seq: None,
            our_top_rseq: 0,
            our_base: 0,
            peer_session: PEER_SESSION,
            peer_seq: 0,
            peer_rseq: 0,
            sessions_sent: HashSet::new(),
            restarts_seen: 0,
            reliable_sent: HashSet::new(),
            delivered: 0,
            injected: Vec::new(),
            sent: Vec::new(),
        }
    }

    fn run(&mut self, inp: &mut Input<'_>) {
        self.drain();
        for _ in 0..MAX_OPS {
            if inp.is_empty() {
                break;
            }
            match inp.u8() % op::COUNT {
                op::ADVANCE => {
                    self.now += u64::from(inp.u16());
                    self.s.handle_timeout(self.now);
                }
                op::RECEIVE if self.sealed => {
                    let f = self.seal(inp);
                    self.s.handle_bytes(self.now, &f);
                    self.injected.push(f);
                }
                op::RECEIVE | op::RAW => {
                    let bytes = inp.bytes8();
                    self.s.handle_bytes(self.now, bytes);
                }
                op::SEND => self.send(inp),
                op::REPLAY => {
                    let i = usize::from(inp.u8());
                    if !self.injected.is_empty() {
                        let f = self.injected[i % self.injected.len()].clone();
                        self.s.handle_bytes(self.now, &f);
                    }
                }
                op::TIMEOUT => {
                    if let Some(t) = self.s.poll_timeout() {
                        // A deadline in the past is due now.
                        self.now = self.now.max(t);
                    }
                    self.s.handle_timeout(self.now);
                }
                _ => {
                    // Our own frames come back (a radio echo): misaddressed.
                    let i = usize::from(inp.u8());
                    if !self.sent.is_empty() {
                        let f = self.sent[i % self.sent.len()].clone();
                        self.s.handle_bytes(self.now, &f);
                    }
                }
            }
            self.drain();
        }
    }

    /// A sealed frame from the peer, its fields chosen relative to the state.
    fn seal(&mut self, inp: &mut Input<'_>) -> Vec<u8> {
        let session = match inp.u8() % 8 {
            0 => {
                self.peer_session = self.peer_session.wrapping_add(1);
                self.peer_seq = 0;
                self.peer_session
            }
            1 => self.peer_session.wrapping_sub(1),
            2 => inp.u32(),
            _ => self.peer_session,
        };
        if session > self.peer_session {
            self.peer_session = session;
            self.peer_seq = 0;
        }
        let seq = match inp.u8() % 8 {
            0 => self.peer_seq.wrapping_sub(1),
            1 => inp.u32(),
            2 => self.peer_seq.wrapping_add(u32::from(inp.u8())),
            _ => self.peer_seq,
        };
        self.peer_seq = self.peer_seq.max(seq.wrapping_add(1));
        let ack = match inp.u8() % 6 {
            0 => self.our_base,
            1 => self.our_top_rseq.wrapping_add(1),
            2 => self.our_base.wrapping_add(u32::from(inp.u8())),
            3 => self.our_base.wrapping_sub(u32::from(inp.u8())),
            4 => inp.u32(),
            _ => 0,
        };
        let ack_bits = match inp.u8() % 4 {
            0 => 0,
            1 => u64::MAX,
            _ => inp.u64(),
        };
        let tag = tag_of(inp.u8());
        let flags = inp.u8();
        let class = match (tag.class(), flags & 1 == 1) {
            (c, false) => c,
            (TrafficClass::Reliable, true) => TrafficClass::Telemetry,
            (TrafficClass::Telemetry, true) => TrafficClass::Reliable,
        };
        let rseq = match (class, inp.u8()) {
            (_, 0xFF) => inp.u32(),
            (TrafficClass::Telemetry, _) => self.peer_rseq,
            (TrafficClass::Reliable, d) => self
                .peer_rseq
                .wrapping_add(u32::from(d % 80))
                .wrapping_sub(8),
        };
        let (src, dst) = if flags & 2 == 2 {
            (LOCAL, PEER)
        } else {
            (PEER, LOCAL)
        };
        let body = inp.bytes8();
        let header = Header {
            version: frame::WIRE_VERSION,
            src,
            dst,
            session,
            seq,
            ack,
            ack_bits,
            class,
            tag,
            rseq,
        };
        let mut out = [0u8; MAX_WIRE_FRAME];
        let Ok(n) = frame::encode_raw(&FUZZ_KEY, &header, body, &mut out) else {
            return Vec::new();
        };
        let decodes = frame::decode(&FUZZ_KEY, &out[..n - 1]).is_ok();
        if decodes && (src, dst) == (PEER, LOCAL) {
            self.sessions_sent.insert(session);
        }
        if decodes
            && class == TrafficClass::Reliable
            && tag.class() == TrafficClass::Reliable
            && (src, dst) == (PEER, LOCAL)
        {
            self.reliable_sent.insert((session, rseq));
            if rseq == self.peer_rseq {
                self.peer_rseq = self.peer_rseq.wrapping_add(1);
            }
        }
        out[..n].to_vec()
    }

    fn send(&mut self, inp: &mut Input<'_>) {
        let tag = tag_of(inp.u8());
        let body = inp.bytes8();
        let Ok(msg) = frame::decode_payload(tag, body) else {
            return;
        };
        let pending = self.s.pending_reliable();
        let reliable = msg.class() == TrafficClass::Reliable;
        match self.s.send(self.now, msg) {
            Ok(()) => {
                assert!(!reliable || self.s.pending_reliable() == pending + 1);
            }
            Err(SendError::Full) => assert_eq!(pending, W, "Full with {pending} of {W} pending"),
            Err(SendError::SessionOwned(t)) => {
                assert!(matches!(t, MessageTag::Ack | MessageTag::Heartbeat))
            }
            // A canonical body is never longer than the one it was decoded from.
            Err(SendError::TooLarge { .. }) => assert!(
                body.len() > frame::MAX_PAYLOAD,
                "a {}-byte body that fits one frame is too large to send",
                body.len()
            ),
            Err(SendError::Encode(e)) => panic!("a decoded message does not encode: {e}"),
        }
    }

    /// Takes every frame and event due now, checking each.
    fn drain(&mut self) {
        let max_frames = 2 * W + 8;
        let mut buf = [0u8; MAX_WIRE_FRAME];
        let mut frames = 0;
        while let Some(n) = self.s.poll_transmit(self.now, &mut buf) {
            frames += 1;
            assert!(
                frames <= max_frames,
                "more than {max_frames} frames at one instant"
            );
            assert!((1..=MAX_WIRE_FRAME).contains(&n) && buf[n - 1] == 0);
            let (h, msg) = frame::decode(&FUZZ_KEY, &buf[..n - 1]).expect("own frame decodes");
            assert_eq!((h.src, h.dst, h.session), (LOCAL, PEER, LOCAL_SESSION));
            assert_eq!(h.class, msg.class());
            if let Some(last) = self.last_seq {
                assert!(h.seq > last, "seq {} after {last}: nonce reuse", h.seq);
            }
            self.last_seq = Some(h.seq);
            match h.class {
                TrafficClass::Reliable => {
                    // Serial-number order: a retransmission does not move it back.
                    if h.rseq.wrapping_sub(self.our_top_rseq) < 1 << 31 || self.sent.is_empty() {
                        self.our_top_rseq = h.rseq;
                    }
                }
                TrafficClass::Telemetry => self.our_base = h.rseq,
            }
            if self.sent.len() < 64 {
                self.sent.push(buf[..n].to_vec());
            }
        }
        assert!(self.s.pending_reliable() <= W);
        assert!(self.s.in_flight() <= self.s.pending_reliable());

        let max_events = 2 * W + 16;
        let mut events = 0;
        while let Some(ev) = self.s.poll_event() {
            events += 1;
            assert!(
                events <= max_events,
                "more than {max_events} events at one instant"
            );
            match ev {
                Event::Message(m) => {
                    assert_eq!(
                        m.class(),
                        TrafficClass::Reliable,
                        "{:?} delivered as a message",
                        m.tag()
                    );
                    self.delivered += 1;
                }
                Event::PeerRestarted { session } => {
                    self.restarts_seen += 1;
                    assert!(
                        self.sessions_sent.contains(&session),
                        "restart to unseen {session}"
                    );
                }
                Event::Telemetry(_) | Event::PeerHeartbeat(_) | Event::LinkState(_) => {}
            }
        }
        if self.sealed {
            assert!(
                self.delivered <= self.reliable_sent.len(),
                "{} deliveries of {} distinct reliable messages",
                self.delivered,
                self.reliable_sent.len()
            );
            assert!(self.restarts_seen < self.sessions_sent.len().max(1));
        } else {
            assert_eq!(self.delivered, 0, "a forged frame was delivered");
            assert_eq!(self.restarts_seen, 0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::Seed;
    use shared_msgs::{Control, ControlKind, Message};

    fn tag_index(t: MessageTag) -> u8 {
        MessageTag::ALL.iter().position(|x| *x == t).unwrap() as u8
    }

    /// Guards the harness itself: a sealed script must reach delivery, or the
    /// target would only ever exercise rejection paths.
    #[test]
    fn a_sealed_reliable_message_is_delivered_once() {
        let mut body = [0u8; MAX_WIRE_FRAME];
        let control = Message::Control(Control {
            kind: ControlKind::Stop,
        });
        let n = frame::encode_payload(&control, &mut body).unwrap();
        // (session, seq, ack, ack_bits selectors), tag, flags, rseq selector, body.
        let recv = |s: Seed, tag: MessageTag, rseq: u8, body: &[u8]| {
            s.u8(op::RECEIVE)
                .u8(7)
                .u8(7)
                .u8(5)
                .u8(0)
                .u8(tag_index(tag))
                .u8(0)
                .u8(rseq)
                .bytes8(body)
        };
        let mut s = recv(Seed::new(), MessageTag::Ack, 0, &[]); // syncs the receive stream
        s = recv(s, MessageTag::Control, 8, &body[..n]); // rseq = the peer's base
        s = s.u8(op::REPLAY).u8(1); // a replay is refused
        let mut h = Harness::<8>::new(true);
        h.run(&mut Input::new(&s.0));
        assert_eq!(h.delivered, 1);
        assert_eq!(h.reliable_sent.len(), 1);
    }
}
