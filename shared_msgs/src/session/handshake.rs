//! The session handshake: fresh keys for every session, challenge–response
//! in both directions.
//!
//! ```text
//! initiator (agent)                                   responder (base)
//!   HandshakeInit { Ni, boot }        ── MAC(Kh) ──▶   picks fresh Nr, derives
//!                                                     pending keys K(Ni, Nr)
//!   derives K(Ni, Nr), session live ◀── MAC(Kh) ──    HandshakeResponse { Ni, Nr }
//!   any frame under K(Ni, Nr)         ── AEAD ───▶    opens it: session live
//! ```
//!
//! - `Kh` is HKDF(link key, "handshake mac"); the session keys are HKDF over
//!   the link key salted with `Ni ‖ Nr` ([`crate::frame::LinkKey::session_keys`]).
//! - The initiator's challenge is `Ni`: only a holder of the link key can answer
//!   it, and an answer to an old `Ni` is refused. The responder's challenge is
//!   `Nr`: only a frame sealed under keys derived from it makes the session
//!   live, so recorded traffic never completes a handshake.
//! - The responder keeps its current session until the new one is confirmed,
//!   so a replayed `HandshakeInit` cannot tear down a live link.
//! - A responder without a session that receives data frames (after a base
//!   restart) sends a [`HandshakeRequest`] naming the frame it could not open;
//!   the initiator honours it only if it names a frame it sent recently in its
//!   current session (or it has none), so a replayed request is ignored.
//! - Nonces come from a ChaCha20 DRBG seeded with 32 bytes of entropy the
//!   caller supplies at boot (the OS RNG on std; the board's TRNG on a
//!   microcontroller — a hard requirement of the no_std core). Since the
//!   session key depends on both nonces, it is fresh if either side's
//!   generator is.

use chacha20::ChaCha20Rng;
use rand_core::{Rng, SeedableRng};

use crate::frame::{
    AeadKey, HANDSHAKE_NONCE_LEN, LinkKey, MacKey, Role, SessionKeyBytes, SessionKeys,
};
use crate::ids::AgentId;
use crate::msg::{HandshakeInit, HandshakeRequest, HandshakeResponse, Message};

use super::config::SessionConfig;

/// A handshake nonce.
pub type Nonce = [u8; HANDSHAKE_NONCE_LEN];

/// A request naming a frame sent within this many frames of the initiator's
/// newest one counts as fresh.
pub const REQUEST_FRESH_FRAMES: u32 = 256;

/// Rekey (a new handshake) once a session has sent this many frames, far
/// before the 32-bit frame counter (the nonce) could wrap.
pub const REKEY_AFTER_FRAMES: u32 = 1 << 31;

/// Pending (answered, unconfirmed) sessions a responder keeps: a replayed
/// or duplicated Init then cannot displace the one the initiator confirms.
pub const PENDING_SESSIONS: usize = 2;

/// A session the responder answered and awaits confirmation of.
struct Pending {
    response: HandshakeResponse,
    /// As bytes: a key schedule is built only to try a frame and to install it.
    keys: SessionKeyBytes,
}

/// What an authentic handshake message did.
#[derive(Debug)]
pub(super) enum HandshakeOutcome {
    /// Nothing to do (the message was counted as refused).
    Refused,
    /// Nothing to do, but the message was fine.
    Ignored,
    /// Initiator: the session keys of a completed handshake (as bytes; the
    /// session builds its ciphers from them).
    Established(SessionKeyBytes),
}

/// The handshake half of a [`super::Session`].
pub(super) struct Handshake {
    role: Role,
    local: AgentId,
    peer: AgentId,
    mac: MacKey,
    rng: ChaCha20Rng,
    boot: u32,
    retry_ms: u32,
    max_retry_ms: u32,

    // Initiator.
    wanted: bool,
    outstanding: Option<Nonce>,
    next_init_at: u64,
    backoff_ms: u32,

    // Responder.
    response_due: Option<HandshakeResponse>,
    /// Newest first.
    pending: [Option<Pending>; PENDING_SESSIONS],
    request_due: Option<HandshakeRequest>,
    last_request_at: Option<u64>,
}

impl Handshake {
    pub(super) fn new(config: &SessionConfig, key: &LinkKey, entropy: [u8; 32], now: u64) -> Self {
        let retry_ms = config.handshake_retry_ms.max(1);
        Handshake {
            role: config.role,
            local: config.local,
            peer: config.peer,
            mac: key.handshake_key(),
            rng: ChaCha20Rng::from_seed(entropy),
            boot: config.boot_hint,
            retry_ms,
            max_retry_ms: config.max_rto_ms.max(retry_ms),
            wanted: config.role == Role::Initiator,
            outstanding: None,
            next_init_at: now,
            backoff_ms: retry_ms,
            response_due: None,
            pending: [const { None }; PENDING_SESSIONS],
            request_due: None,
            last_request_at: None,
        }
    }

    pub(super) fn mac(&self) -> &MacKey {
        &self.mac
    }

    /// A fresh 32-bit value (initial reliable sequence numbers).
    pub(super) fn random_u32(&mut self) -> u32 {
        self.rng.next_u32()
    }

    fn nonce(&mut self) -> Nonce {
        let mut n = [0u8; HANDSHAKE_NONCE_LEN];
        self.rng.fill_bytes(&mut n);
        n
    }

    /// The responder's pending (not yet confirmed) sessions whose key id has
    /// the low byte `key_id` (what a data frame's header carries), newest first.
    /// Each comes as its id and the cipher that opens the initiator's frames.
    pub(super) fn pending_with(&self, key_id: u8) -> impl Iterator<Item = (u32, AeadKey)> + '_ {
        self.pending
            .iter()
            .flatten()
            .map(|p| &p.keys)
            .filter(move |k| k.id as u8 == key_id)
            .map(|k| (k.id, k.rx(Role::Responder)))
    }

    /// The responder's pending session `id`, now confirmed by a frame sealed
    /// under it; every other pending session is dropped.
    pub(super) fn take_pending(&mut self, id: u32) -> Option<SessionKeys> {
        let mut found = None;
        for slot in &mut self.pending {
            if let Some(p) = slot.take()
                && p.keys.id == id
                && found.is_none()
            {
                found = Some(SessionKeys::for_role(p.keys.secrets(), Role::Responder));
            }
        }
        found
    }

    /// Initiator: start a new handshake now (keeps the current session until it completes).
    pub(super) fn want(&mut self, now: u64) {
        if self.role == Role::Initiator && !self.wanted && self.outstanding.is_none() {
            self.wanted = true;
            self.next_init_at = now;
            self.backoff_ms = self.retry_ms;
        }
    }

    /// Responder: a data frame under a key it does not hold arrived while it
    /// has no session: ask the initiator for a handshake (rate-limited). The
    /// request names the frame as its header did: the key id byte and the
    /// (possibly truncated) seq.
    pub(super) fn on_unknown_session(&mut self, now: u64, session: u32, seq: u32) {
        if self.role != Role::Responder || self.request_due.is_some() {
            return;
        }
        let min_gap = u64::from(self.retry_ms / 4);
        if self
            .last_request_at
            .is_some_and(|t| now < t.saturating_add(min_gap))
        {
            return;
        }
        self.request_due = Some(HandshakeRequest { session, seq });
    }

    /// An authentic handshake message from the peer. `current` is this side's
    /// live session id and its next frame number, if a session is live.
    pub(super) fn handle(
        &mut self,
        now: u64,
        msg: &Message,
        key: &LinkKey,
        current: Option<(u32, u32)>,
    ) -> HandshakeOutcome {
        match (self.role, msg) {
            // Every authentic Init is answered (its cost, one HKDF, is bounded by
            // the radio's frame rate); a newer one replaces the pending session.
            (Role::Responder, Message::HandshakeInit(init)) => {
                // A duplicate of an Init already answered gets the same answer.
                if let Some(p) = self
                    .pending
                    .iter()
                    .flatten()
                    .find(|p| p.response.init_nonce == init.nonce)
                {
                    self.response_due = Some(p.response);
                    return HandshakeOutcome::Ignored;
                }
                let nonce = self.nonce();
                let secrets = key.session_key_bytes(self.peer, self.local, &init.nonce, &nonce);
                let response = HandshakeResponse {
                    init_nonce: init.nonce,
                    nonce,
                };
                self.pending.rotate_right(1);
                self.pending[0] = Some(Pending {
                    response,
                    keys: secrets,
                });
                self.response_due = Some(response);
                HandshakeOutcome::Ignored
            }
            (Role::Initiator, Message::HandshakeResponse(resp)) => {
                match self.outstanding {
                    // Constant-time comparison is unnecessary: the nonce is public.
                    Some(ni) if ni == resp.init_nonce => {
                        self.outstanding = None;
                        self.wanted = false;
                        self.backoff_ms = self.retry_ms;
                        HandshakeOutcome::Established(key.session_key_bytes(
                            self.local,
                            self.peer,
                            &ni,
                            &resp.nonce,
                        ))
                    }
                    _ => HandshakeOutcome::Refused,
                }
            }
            (Role::Initiator, Message::HandshakeRequest(req)) => {
                let fresh = match current {
                    None => true,
                    // The request names the frame by what its header carried:
                    // the key id's low byte and the seq, perhaps truncated to
                    // its low byte(s). Fresh if some frame among the last
                    // REQUEST_FRESH_FRAMES had those low bytes.
                    Some((id, next_seq)) => {
                        let mask = match req.seq {
                            0..=0xff => 0xff,
                            0x100..=0xffff => 0xffff,
                            _ => u32::MAX,
                        };
                        req.session == u32::from(id as u8)
                            && (1..=REQUEST_FRESH_FRAMES.min(next_seq))
                                .any(|back| (next_seq - back) & mask == req.seq)
                    }
                };
                if !fresh {
                    return HandshakeOutcome::Refused;
                }
                self.want(now);
                HandshakeOutcome::Ignored
            }
            _ => HandshakeOutcome::Refused,
        }
    }

    /// The next handshake message due at `now`, if any (marks it sent).
    pub(super) fn poll(&mut self, now: u64) -> Option<Message> {
        match self.role {
            Role::Initiator => {
                if !(self.wanted || self.outstanding.is_some()) || now < self.next_init_at {
                    return None;
                }
                let nonce = self.nonce();
                self.outstanding = Some(nonce);
                self.next_init_at = now.saturating_add(u64::from(self.backoff_ms));
                self.backoff_ms = self.backoff_ms.saturating_mul(2).min(self.max_retry_ms);
                Some(Message::HandshakeInit(HandshakeInit {
                    nonce,
                    boot: self.boot,
                }))
            }
            Role::Responder => {
                if let Some(resp) = self.response_due.take() {
                    return Some(Message::HandshakeResponse(resp));
                }
                let req = self.request_due.take()?;
                self.last_request_at = Some(now);
                Some(Message::HandshakeRequest(req))
            }
        }
    }

    /// When [`Self::poll`] has something to send next.
    pub(super) fn next_deadline(&self, now: u64) -> Option<u64> {
        match self.role {
            Role::Initiator => {
                (self.wanted || self.outstanding.is_some()).then_some(self.next_init_at)
            }
            Role::Responder => {
                (self.response_due.is_some() || self.request_due.is_some()).then_some(now)
            }
        }
    }
}
