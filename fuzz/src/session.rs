//! The `session` target: a base-side `shared_msgs::session::Session` (the
//! handshake responder) driven by a script of operations read from the input;
//! the harness plays the agent (the initiator) and the clock.
//!
//! The harness performs real handshakes by hand: it seals a `HandshakeInit`
//! (a nonce taken from the input) under `FUZZ_KEY.handshake_key()`, reads the
//! session's `HandshakeResponse` back under the same MAC key, and derives the
//! session's keys with `session_keys(PEER, LOCAL, &ni, &nr)`. Data frames
//! then go under `initiator_to_responder` with `session = secrets.id`.
//!
//! Byte 0: bit 0 picks the mode, bit 1 the window (`W` = 8, as deployed, or
//! 2), bit 2 (raw mode) whether a session is established first. Byte 1 seeds
//! the session's entropy.
//! - Raw mode: received bytes are the input's own (only line noise and replays
//!   of what the session itself sent can reach past the MAC and the AEAD).
//! - Sealed mode: a handshake, confirmed by an Ack under the new keys, starts
//!   every script; then the input describes plaintext frames (which session
//!   and key, seq, ack, ack bitmap, rseq, tag, class, body) that the harness
//!   seals, so hostile but authentic content reaches the reliability logic,
//!   plus unknown session ids, forged tags, stale sessions, new handshakes
//!   (rekeys and agent restarts, confirmed at once or left pending) and
//!   replays of old handshake and data frames.
//!
//! Then operations until the input ends (at most [`MAX_OPS`]); after each, the
//! driving contract: drain `poll_transmit` and `poll_event`. Invariants:
//! - at most `W` reliable messages pending, in flight ≤ pending; `send` refuses
//!   a reliable message with `Full` only when `W` are pending;
//! - every frame sent is at most `MAX_WIRE_FRAME` bytes and addressed
//!   local → peer; handshake frames verify under the MAC key and are
//!   responses or requests; data frames go only while a session is live,
//!   under its id, open under that handshake's `responder_to_initiator` key,
//!   and never reuse a `seq` (the AEAD nonce) under one key;
//! - every authentic `HandshakeInit` is answered; a session becomes live only
//!   under keys the harness derived and confirmed with a frame of its own;
//! - one instant produces a bounded number of frames and events (no storm);
//! - a reliable message is delivered at most once per distinct (session,
//!   rseq) the peer sent, only reliable-class messages are delivered as
//!   messages, and a restart is reported only for a session that replaced a
//!   live one (at once when the harness confirms a new handshake).

use std::collections::{HashMap, HashSet};

use shared_msgs::frame::{self, Acks, AeadKey, Expect, Header, MacKey, Width, Widths};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::msg::{HandshakeInit, HandshakeResponse};
use shared_msgs::session::{Event, FrameKind, LINK_WINDOW, SendError, Session, SessionConfig};
use shared_msgs::{AgentId, Message, MessageTag, TrafficClass};

use crate::input::Input;
use crate::{FUZZ_KEY, tag_of};

/// Operations per input.
pub const MAX_OPS: usize = 512;
/// The session under test is the base; the harness is agent 1.
pub const LOCAL: AgentId = AgentId::BASE;
pub const PEER: AgentId = AgentId(1);

/// Operation codes (the byte before each operation, modulo their count).
pub mod op {
    pub const ADVANCE: u8 = 0;
    pub const RECEIVE: u8 = 1;
    pub const SEND: u8 = 2;
    pub const REPLAY: u8 = 3;
    pub const RAW: u8 = 4;
    pub const TIMEOUT: u8 = 5;
    pub const ECHO: u8 = 6;
    pub const HANDSHAKE: u8 = 7;
    pub const COUNT: u8 = 8;
}

/// `seal`'s first selector: which session id and key a frame goes under.
pub mod key_sel {
    /// An input-chosen session id, sealed under the current key.
    pub const UNKNOWN_ID: u8 = 0;
    /// One of the harness's earlier sessions (stale or still pending), under its key.
    pub const OLDER: u8 = 1;
    /// The current id under a key nobody derived (a forged tag).
    pub const FORGED: u8 = 2;
    /// The current id under the handshake MAC key instead of the AEAD.
    pub const MAC_FOR_DATA: u8 = 3;
    /// Anything else: the current session, its key.
    pub const CURRENT: u8 = 4;
}

/// `HANDSHAKE` flags: bit 0 keeps sealing under the old session (the new one
/// stays pending); bit 1 confirms the new one at once with an Ack.
pub mod hs_flag {
    pub const KEEP_OLD: u8 = 1;
    pub const CONFIRM: u8 = 2;
}

/// Runs one input (see the module doc).
pub fn run(data: &[u8]) {
    let mut inp = Input::new(data);
    let mode = inp.u8();
    let entropy = [inp.u8(); 32];
    let sealed = mode & 1 == 1;
    let establish = sealed || mode & 4 == 4;
    if mode & 2 == 0 {
        Harness::<LINK_WINDOW>::new(sealed, entropy).run(&mut inp, establish);
    } else {
        Harness::<2>::new(sealed, entropy).run(&mut inp, establish);
    }
}

/// A session the harness derived from a completed handshake.
struct PeerSession {
    id: u32,
    i2r: AeadKey,
    r2i: AeadKey,
    /// The harness's next frame number in this session.
    seq: u32,
}

struct Harness<const W: usize> {
    s: Session<W>,
    sealed: bool,
    now: u64,
    mac: MacKey,
    /// Every session the harness derived, oldest first, and the one it seals under.
    sessions: Vec<PeerSession>,
    current: Option<usize>,
    /// Ids under which the harness fed an authentic, well-addressed frame
    /// (the only ones that may become live).
    confirmed: HashSet<u32>,
    /// The live session id after the last operation, and the ids that became
    /// live while another one was (a restart may be reported only for those).
    live: Option<u32>,
    replaced: HashSet<u32>,
    /// The last `seq` the session sent under each session key.
    last_seq: HashMap<u32, u32>,
    /// Handshake responses the session sent (since the last `take_responses`).
    responses: Vec<HandshakeResponse>,
    /// rseqs of our reliable frames, and the send base our other frames carry.
    our_top_rseq: u32,
    our_base: u32,
    seen_reliable: bool,
    /// The fake peer's reliable stream position.
    peer_rseq: u32,
    /// The rseq fields of the latest authentic frames injected (newest last):
    /// the session truncates an ack only near the latest it accepted.
    rseq_refs: Vec<u32>,
    restarts_seen: usize,
    restarts_of: Vec<u32>,
    /// Distinct (session, rseq) of sealed reliable frames injected, and deliveries.
    reliable_sent: HashSet<(u32, u32)>,
    delivered: usize,
    /// Frames injected (sealed data and handshake frames) or sent by the
    /// session, for replays and echoes.
    injected: Vec<Vec<u8>>,
    sent: Vec<Vec<u8>>,
}

fn handshake_header(tag: MessageTag) -> Header {
    Header {
        version: frame::WIRE_VERSION,
        src: PEER,
        dst: LOCAL,
        class: TrafficClass::Telemetry,
        tag,
        session: 0,
        seq: 0,
        rseq: None,
        ack: None,
        widths: Widths::COMPACT,
    }
}

impl<const W: usize> Harness<W> {
    fn new(sealed: bool, entropy: [u8; 32]) -> Self {
        let config = SessionConfig::new(LOCAL, PEER);
        let key = frame::LinkKey::new(*FUZZ_KEY.expose_secret());
        Harness {
            s: Session::new(config, key, entropy, 0),
            sealed,
            now: 0,
            mac: FUZZ_KEY.handshake_key(),
            sessions: Vec::new(),
            current: None,
            confirmed: HashSet::new(),
            live: None,
            replaced: HashSet::new(),
            last_seq: HashMap::new(),
            responses: Vec::new(),
            our_top_rseq: 0,
            our_base: 0,
            seen_reliable: false,
            peer_rseq: 0,
            rseq_refs: Vec::new(),
            restarts_seen: 0,
            restarts_of: Vec::new(),
            reliable_sent: HashSet::new(),
            delivered: 0,
            injected: Vec::new(),
            sent: Vec::new(),
        }
    }

    fn run(&mut self, inp: &mut Input<'_>, establish: bool) {
        self.drain();
        assert!(!self.s.is_established() && self.s.session_id().is_none());
        if establish {
            let mut ni = [0u8; 16];
            ni[..8].copy_from_slice(&inp.u64().to_le_bytes());
            ni[8..].copy_from_slice(&inp.u64().to_le_bytes());
            self.handshake(ni, 0, hs_flag::CONFIRM);
        }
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
                op::ECHO => {
                    // Our own frames come back (a radio echo): misaddressed.
                    let i = usize::from(inp.u8());
                    if !self.sent.is_empty() {
                        let f = self.sent[i % self.sent.len()].clone();
                        self.s.handle_bytes(self.now, &f);
                    }
                }
                _ => {
                    let flags = inp.u8();
                    let mut ni = [0u8; 16];
                    ni[..8].copy_from_slice(&inp.u64().to_le_bytes());
                    ni[8..].copy_from_slice(&inp.u64().to_le_bytes());
                    let boot = inp.u32();
                    if self.sealed {
                        self.handshake(ni, boot, flags);
                    } else {
                        // Raw mode: the Init's bytes with one bit flipped.
                        let mut f = self.init_frame(ni, boot);
                        let bit = usize::from(flags) % ((f.len() - 1) * 8);
                        f[bit / 8] ^= 1 << (bit % 8);
                        self.s.handle_datagram(self.now, &f);
                    }
                }
            }
            self.drain();
        }
    }

    fn init_frame(&self, nonce: [u8; 16], boot: u32) -> Vec<u8> {
        let msg = Message::HandshakeInit(HandshakeInit { nonce, boot });
        let mut out = [0u8; MAX_WIRE_FRAME];
        let n = frame::encode(
            &self.mac,
            &handshake_header(MessageTag::HandshakeInit),
            &msg,
            &mut out,
        )
        .expect("a HandshakeInit fits one frame");
        out[..n].to_vec()
    }

    /// One handshake by hand: Init in, Response out, keys derived.
    fn handshake(&mut self, ni: [u8; 16], boot: u32, flags: u8) {
        let f = self.init_frame(ni, boot);
        self.responses.clear();
        self.s.handle_datagram(self.now, &f);
        assert_eq!(self.s.received().handshake, 1, "an authentic Init refused");
        self.injected.push(f);
        self.drain();
        let resp = *self
            .responses
            .iter()
            .rev()
            .find(|r| r.init_nonce == ni)
            .expect("an authentic HandshakeInit is answered");
        let secrets = FUZZ_KEY.session_keys(PEER, LOCAL, &ni, &resp.nonce);
        let index = match self.sessions.iter().position(|p| p.id == secrets.id) {
            // A duplicate Init of a pending session gets the same answer.
            Some(i) => i,
            None => {
                self.sessions.push(PeerSession {
                    id: secrets.id,
                    i2r: secrets.initiator_to_responder,
                    r2i: secrets.responder_to_initiator,
                    seq: 0,
                });
                self.sessions.len() - 1
            }
        };
        if flags & hs_flag::KEEP_OLD == 0 || self.current.is_none() {
            self.current = Some(index);
        }
        if flags & hs_flag::CONFIRM == 0 {
            return;
        }
        let id = self.sessions[index].id;
        let was_live = self.s.session_id();
        let restarts = self.restarts_of.len();
        let ack = Message::Ack(shared_msgs::Ack);
        let p = &mut self.sessions[index];
        let header = Header {
            version: frame::WIRE_VERSION,
            src: PEER,
            dst: LOCAL,
            class: TrafficClass::Telemetry,
            tag: MessageTag::Ack,
            session: id,
            seq: p.seq,
            rseq: Some(self.peer_rseq),
            ack: None,
            widths: Widths::FULL,
        };
        p.seq = p.seq.wrapping_add(1);
        let mut out = [0u8; MAX_WIRE_FRAME];
        let n = frame::encode(&p.i2r, &header, &ack, &mut out).expect("an Ack fits one frame");
        self.confirmed.insert(id);
        self.s.handle_datagram(self.now, &out[..n]);
        self.injected.push(out[..n].to_vec());
        self.drain();
        if was_live == Some(id) {
            return;
        }
        // The id was just answered, so it is pending: its first authentic frame
        // makes it live.
        assert_eq!(
            self.s.session_id(),
            Some(id),
            "a confirmed handshake did not make its session live"
        );
        if was_live.is_some() {
            assert!(
                self.restarts_of[restarts..].contains(&id),
                "a new session replaced {was_live:?} without a restart event"
            );
        }
    }

    /// A sealed frame from the peer, its fields chosen relative to the state.
    fn seal(&mut self, inp: &mut Input<'_>) -> Vec<u8> {
        let Some(cur) = self.current else {
            return Vec::new();
        };
        let sel = inp.u8() % 8;
        let mut index = cur;
        if sel == key_sel::OLDER {
            index = usize::from(inp.u8()) % self.sessions.len();
        }
        let session = if sel == key_sel::UNKNOWN_ID {
            inp.u32()
        } else {
            self.sessions[index].id
        };
        let peer_seq = self.sessions[index].seq;
        let seq = match inp.u8() % 8 {
            0 => peer_seq.wrapping_sub(1),
            1 => inp.u32(),
            2 => peer_seq.wrapping_add(u32::from(inp.u8())),
            _ => peer_seq,
        };
        let p = &mut self.sessions[index];
        p.seq = p.seq.max(seq.wrapping_add(1));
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
        // Optional fields and truncation: a telemetry-class frame may omit
        // its base, any frame its acks; counters go in full or truncated
        // (the session expands them around its own state).
        let rseq = (class == TrafficClass::Reliable || flags & 4 == 0).then_some(rseq);
        let ack = (flags & 8 == 0).then_some(Acks {
            ack,
            bits: ack_bits,
        });
        let width = |b: u8| match b % 4 {
            1 => Width::U8,
            2 => Width::U16,
            _ => Width::U32,
        };
        let widths = Widths {
            seq: width(flags >> 4),
            rseq: if rseq.is_some() {
                width(flags >> 6)
            } else {
                Width::U32
            },
            ack: if ack.is_some() {
                width(flags >> 5)
            } else {
                Width::U32
            },
        };
        let body = inp.bytes8();
        let header = Header {
            version: frame::WIRE_VERSION,
            src,
            dst,
            class,
            tag,
            session,
            seq,
            rseq,
            ack,
            widths,
        };
        let forged;
        let auth: frame::FrameAuth<'_> = if tag.is_handshake() || sel == key_sel::MAC_FOR_DATA {
            (&self.mac).into()
        } else if sel == key_sel::FORGED {
            forged = AeadKey::new(&[0x13; 32]);
            (&forged).into()
        } else {
            (&self.sessions[index].i2r).into()
        };
        let mut out = [0u8; MAX_WIRE_FRAME];
        let Ok(n) = frame::encode_raw(auth, &header, body, &mut out) else {
            return Vec::new();
        };
        let authentic_data = !tag.is_handshake()
            && (src, dst) == (PEER, LOCAL)
            && (sel == key_sel::OLDER || sel >= key_sel::CURRENT)
            && frame::parse(&out[..n - 1]).is_ok();
        if authentic_data {
            self.confirmed.insert(session);
        }
        // Whether it decodes for a receiver that expands every counter right.
        let expect = Expect {
            session,
            seq,
            rseq: rseq.unwrap_or(0),
            ack: ack.map_or(0, |a| a.ack),
        };
        let decodes = frame::parse(&out[..n - 1])
            .and_then(|f| f.open_with(auth, &expect))
            .is_ok();
        if authentic_data
            && decodes
            && let Some(r) = rseq
        {
            if self.rseq_refs.len() >= 64 {
                self.rseq_refs.remove(0);
            }
            self.rseq_refs.push(r);
        }
        if let Some(rseq) = rseq
            && authentic_data
            && decodes
            && class == TrafficClass::Reliable
            && tag.class() == TrafficClass::Reliable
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
                assert!(matches!(t, MessageTag::Ack | MessageTag::Heartbeat) || t.is_handshake())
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
        // Which session is live: only one the harness derived and confirmed.
        let live = self.s.session_id();
        assert_eq!(live.is_some(), self.s.is_established());
        if live != self.live {
            let id = live.expect("a live session never goes back to none");
            assert!(
                self.confirmed.contains(&id),
                "session {id:#x} went live without the harness confirming it"
            );
            assert!(
                self.sessions.iter().any(|p| p.id == id),
                "session {id:#x} is not one the harness derived"
            );
            if self.live.is_some() {
                self.replaced.insert(id);
            }
            self.live = live;
        }

        let max_frames = 2 * W + 8;
        let mut buf = [0u8; MAX_WIRE_FRAME];
        let mut frames = 0;
        while let Some((n, kind)) = self.s.poll_transmit_kind(self.now, &mut buf) {
            frames += 1;
            assert!(
                frames <= max_frames,
                "more than {max_frames} frames at one instant"
            );
            assert!((1..=MAX_WIRE_FRAME).contains(&n) && buf[n - 1] == 0);
            let sealed = frame::parse(&buf[..n - 1]).expect("own frame parses");
            let w = *sealed.wire();
            assert_eq!((w.src, w.dst), (LOCAL, PEER));
            assert_eq!(kind == FrameKind::Handshake, w.tag.is_handshake());
            assert_eq!(w.key_id.is_none(), w.tag.is_handshake());
            if w.tag.is_handshake() {
                match sealed
                    .open(&self.mac)
                    .expect("own handshake frame verifies")
                {
                    Message::HandshakeResponse(r) => self.responses.push(r),
                    Message::HandshakeRequest(_) => {}
                    m => panic!("the responder sent {:?}", m.tag()),
                }
            } else {
                let id = self
                    .s
                    .session_id()
                    .expect("a data frame before a handshake");
                let p = self
                    .sessions
                    .iter()
                    .find(|p| p.id == id)
                    .expect("live session derived by the harness");
                // Expand as the peer would: seq after the last one, rseq near
                // our stream, the ack near an rseq field the harness sent.
                let expect = |ack: u32| Expect {
                    session: id,
                    seq: self.last_seq.get(&id).map_or(0, |s| s.wrapping_add(1)),
                    rseq: if self.seen_reliable {
                        self.our_top_rseq
                    } else {
                        self.our_base
                    },
                    ack,
                };
                let (h, msg) = std::iter::once(self.peer_rseq)
                    .chain(self.rseq_refs.iter().rev().copied())
                    .find_map(|r| sealed.open_with(&p.r2i, &expect(r)).ok())
                    .expect("own data frame opens");
                assert_eq!(h.session, id, "a data frame under another session id");
                assert_eq!(h.class, msg.class());
                if let Some(&last) = self.last_seq.get(&id) {
                    assert!(
                        h.seq > last,
                        "seq {} after {last} in session {id:#x}: nonce reuse",
                        h.seq
                    );
                }
                self.last_seq.insert(id, h.seq);
                match h.class {
                    TrafficClass::Reliable => {
                        let r = h.rseq.expect("a reliable frame carries its rseq");
                        // Serial-number order: a retransmission does not move it back.
                        if r.wrapping_sub(self.our_top_rseq) < 1 << 31 || !self.seen_reliable {
                            self.our_top_rseq = r;
                            self.seen_reliable = true;
                        }
                    }
                    TrafficClass::Telemetry => {
                        if let Some(b) = h.rseq {
                            self.our_base = b;
                        }
                    }
                }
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
                    self.restarts_of.push(session);
                    assert!(
                        self.replaced.contains(&session),
                        "restart to {session:#x}, which replaced no live session"
                    );
                }
                Event::Telemetry(_) | Event::PeerHeartbeat(_) | Event::LinkState(_) => {}
            }
        }
        assert!(
            self.delivered <= self.reliable_sent.len(),
            "{} deliveries of {} distinct reliable messages",
            self.delivered,
            self.reliable_sent.len()
        );
        assert!(self.restarts_seen <= self.replaced.len());
        if !self.sealed {
            assert_eq!(self.delivered, 0, "a forged frame was delivered");
            assert_eq!(self.restarts_seen, 0);
            assert!(self.sessions.len() <= 1 && self.replaced.is_empty());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::Seed;
    use shared_msgs::{Control, ControlKind};

    fn tag_index(t: MessageTag) -> u8 {
        MessageTag::ALL.iter().position(|x| *x == t).unwrap() as u8
    }

    /// (key, seq, ack, ack_bits selectors), tag, flags, rseq selector, body.
    fn recv(s: Seed, tag: MessageTag, rseq: u8, body: &[u8]) -> Seed {
        s.u8(op::RECEIVE)
            .u8(key_sel::CURRENT)
            .u8(7)
            .u8(5)
            .u8(0)
            .u8(tag_index(tag))
            .u8(0)
            .u8(rseq)
            .bytes8(body)
    }

    fn control() -> Vec<u8> {
        let mut body = [0u8; MAX_WIRE_FRAME];
        let msg = Message::Control(Control {
            kind: ControlKind::Stop,
        });
        let n = frame::encode_payload(&msg, &mut body).unwrap();
        body[..n].to_vec()
    }

    /// Guards the harness itself: a sealed script must reach delivery, or the
    /// target would only ever exercise rejection paths.
    #[test]
    fn a_sealed_reliable_message_is_delivered_once() {
        let mut s = Seed::new().u64(1).u64(2);
        s = recv(s, MessageTag::Ack, 0, &[]); // syncs the receive stream
        s = recv(s, MessageTag::Control, 8, &control()); // rseq = the peer's base
        s = s.u8(op::REPLAY).u8(2); // a replay is refused
        let mut h = Harness::<LINK_WINDOW>::new(true, [9; 32]);
        h.run(&mut Input::new(&s.0), true);
        assert_eq!(h.delivered, 1);
        assert_eq!(h.reliable_sent.len(), 1);
        assert_eq!(h.s.session_id(), Some(h.sessions[0].id));
    }

    /// A confirmed second handshake replaces the live session with a restart
    /// event; a pending one leaves the live session alone.
    #[test]
    fn a_rekey_restarts_and_a_pending_one_does_not() {
        let mut s = Seed::new().u64(1).u64(2);
        s = s
            .u8(op::HANDSHAKE)
            .u8(hs_flag::KEEP_OLD)
            .u64(3)
            .u64(4)
            .u32(1);
        s = recv(s, MessageTag::Ack, 0, &[]);
        s = s
            .u8(op::HANDSHAKE)
            .u8(hs_flag::CONFIRM)
            .u64(5)
            .u64(6)
            .u32(2);
        s = recv(s, MessageTag::Control, 8, &control());
        s = s.u8(op::REPLAY).u8(0); // the first Init again: answered, harmless
        let mut h = Harness::<LINK_WINDOW>::new(true, [9; 32]);
        h.run(&mut Input::new(&s.0), true);
        assert_eq!(h.sessions.len(), 3);
        assert_eq!(h.s.session_id(), Some(h.sessions[2].id));
        assert_eq!(h.restarts_of, vec![h.sessions[2].id]);
        assert_eq!(h.delivered, 1);
    }
}
