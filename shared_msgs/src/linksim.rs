//! A deterministic two-peer link simulator: two [`Session`]s joined by two
//! [`FaultyChannel`]s (one per direction) on a simulated millisecond clock.
//!
//! The clock jumps straight to the next thing that can happen — a frame
//! delivery, a session timer, or the radio's transmitter becoming free — so an
//! hour of link time costs milliseconds, and a run is a pure function of the
//! sessions' inputs and the channels' seeds. With `pacing` (the default) a
//! session's `poll_transmit` is called only when its transmitter is idle, as a
//! UART with no deep buffer would; frames it does not take yet stay in the
//! session, where telemetry can be superseded and reliable data keeps priority.
//! Used by the session tests, the goodput benchmark and the link demo.

use crate::fault::{DEFAULT_CHANNEL_FRAMES, FaultConfig, FaultyChannel};
use crate::limits::MAX_WIRE_FRAME;
use crate::session::{Event, Session};

/// Frames one session may emit at one instant without pacing (bounds the loop).
pub const MAX_BURST: usize = 64;

/// Which peer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    A,
    B,
}

impl Side {
    pub fn other(self) -> Side {
        match self {
            Side::A => Side::B,
            Side::B => Side::A,
        }
    }
}

/// Two sessions over two faulty one-way channels.
pub struct LinkSim<const W: usize, const N: usize = DEFAULT_CHANNEL_FRAMES> {
    now: u64,
    pub a: Session<W>,
    pub b: Session<W>,
    /// Carries A's frames to B.
    pub a_to_b: FaultyChannel<N>,
    /// Carries B's frames to A.
    pub b_to_a: FaultyChannel<N>,
    /// Transmit only when the channel's transmitter is idle (default `true`).
    pub pacing: bool,
}

impl<const W: usize, const N: usize> LinkSim<W, N> {
    /// Starts at `now` (use the instant the sessions were created with).
    pub fn new(
        now: u64,
        a: Session<W>,
        b: Session<W>,
        a_to_b: FaultConfig,
        b_to_a: FaultConfig,
    ) -> Self {
        LinkSim {
            now,
            a,
            b,
            a_to_b: FaultyChannel::new(a_to_b),
            b_to_a: FaultyChannel::new(b_to_a),
            pacing: true,
        }
    }

    pub fn now(&self) -> u64 {
        self.now
    }

    pub fn session(&mut self, side: Side) -> &mut Session<W> {
        match side {
            Side::A => &mut self.a,
            Side::B => &mut self.b,
        }
    }

    /// Replaces one peer's session (a reboot: pass a session with a higher id).
    pub fn replace(&mut self, side: Side, session: Session<W>) {
        *self.session(side) = session;
    }

    /// The next instant anything can happen, never before `now + 1`.
    pub fn next_instant(&self) -> u64 {
        let floor = self.now + 1;
        let tx_wake = |ch: &FaultyChannel<N>| {
            let t = ch.tx_idle_at();
            (t > self.now).then_some(t)
        };
        [
            self.a.poll_timeout(),
            self.b.poll_timeout(),
            self.a_to_b.next_delivery(),
            self.b_to_a.next_delivery(),
            tx_wake(&self.a_to_b),
            tx_wake(&self.b_to_a),
        ]
        .into_iter()
        .flatten()
        .min()
        .map_or(u64::MAX, |t| t.max(floor))
    }

    /// Processes everything due at the current instant: deliveries, timers,
    /// events, the application's poll, then transmissions.
    pub fn process(&mut self, app: &mut impl SimApp<W>) {
        let now = self.now;
        let mut buf = [0u8; MAX_WIRE_FRAME];
        while let Some(n) = self.a_to_b.poll_deliver(now, &mut buf) {
            self.b.handle_bytes(now, &buf[..n]);
        }
        while let Some(n) = self.b_to_a.poll_deliver(now, &mut buf) {
            self.a.handle_bytes(now, &buf[..n]);
        }
        for side in [Side::A, Side::B] {
            let (s, _) = self.pair(side);
            if s.poll_timeout().is_some_and(|t| t <= now) {
                s.handle_timeout(now);
            }
            while let Some(ev) = s.poll_event() {
                app.on_event(side, now, ev, s);
            }
            app.poll(side, now, s);
        }
        for side in [Side::A, Side::B] {
            self.transmit(side);
        }
    }

    fn pair(&mut self, side: Side) -> (&mut Session<W>, &mut FaultyChannel<N>) {
        match side {
            Side::A => (&mut self.a, &mut self.a_to_b),
            Side::B => (&mut self.b, &mut self.b_to_a),
        }
    }

    fn transmit(&mut self, side: Side) {
        let now = self.now;
        let pacing = self.pacing;
        let (s, ch) = self.pair(side);
        let mut buf = [0u8; MAX_WIRE_FRAME];
        for _ in 0..MAX_BURST {
            if pacing && ch.tx_idle_at() > now {
                return;
            }
            let Some(n) = s.poll_transmit(now, &mut buf) else {
                return;
            };
            ch.push(now, &buf[..n]);
        }
    }

    /// Runs until `app.done()` (checked after every instant) or the clock
    /// reaches `t_end`; returns whether the app is done.
    pub fn run_until(&mut self, t_end: u64, app: &mut impl SimApp<W>) -> bool {
        self.process(app);
        while !app.done() {
            if self.now >= t_end {
                return false;
            }
            let mut next = self.next_instant();
            if let Some(w) = app.next_wakeup().filter(|w| *w > self.now) {
                next = next.min(w);
            }
            self.now = next.min(t_end);
            self.process(app);
        }
        true
    }
}

/// The application on both ends of a [`LinkSim`].
pub trait SimApp<const W: usize> {
    /// An event from `side`'s session (the callback may `send` on it).
    fn on_event(&mut self, side: Side, now: u64, event: Event, session: &mut Session<W>);
    /// Called for each side at every processed instant, before transmission.
    fn poll(&mut self, _side: Side, _now: u64, _session: &mut Session<W>) {}
    /// An instant the application wants to run at (e.g. its next telemetry tick).
    fn next_wakeup(&self) -> Option<u64> {
        None
    }
    /// Stop the run.
    fn done(&self) -> bool {
        false
    }
}

/// Runs until both sessions have completed their handshake and the link is
/// up both ways (each has heard the other since), or `deadline_ms` passes;
/// returns whether it is. A goodput measurement starts from there, so that it
/// measures the reliable stream, not the handshake's retry timer.
pub fn establish<const W: usize, const N: usize>(
    sim: &mut LinkSim<W, N>,
    deadline_ms: u64,
) -> bool {
    struct Up;
    impl<const W: usize> SimApp<W> for Up {
        fn on_event(&mut self, _: Side, _: u64, _: Event, _: &mut Session<W>) {}
    }
    let end = sim.now().saturating_add(deadline_ms);
    let up = |sim: &LinkSim<W, N>| {
        sim.a.is_established()
            && sim.b.is_established()
            && sim.a.link_state() == crate::session::LinkState::Ok
            && sim.b.link_state() == crate::session::LinkState::Ok
    };
    let mut app = Up;
    sim.process(&mut app);
    while !up(sim) {
        if sim.now() >= end {
            return false;
        }
        let next = sim.next_instant().min(end);
        sim.now = next;
        sim.process(&mut app);
    }
    true
}

/// Result of [`bulk_transfer`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoodputReport {
    /// Messages delivered to B's application.
    pub delivered: u32,
    /// Application payload (postcard body) bytes delivered.
    pub payload_bytes: u64,
    /// Simulated time from the first send to the last delivery.
    pub elapsed_ms: u64,
    /// Bytes A put on the line (frames, retransmissions, heartbeats, acks).
    pub wire_bytes: u64,
    pub retransmits: u32,
    /// Retransmissions B had already received (its duplicate count): spurious.
    pub spurious: u32,
    /// Frames A put on the line (every kind).
    pub frames_sent: u32,
    /// A's retransmission timer expiries and fast-retransmit declarations.
    pub timeouts: u32,
    pub fast_retransmits: u32,
    /// Whether every message arrived before the deadline.
    pub finished: bool,
}

impl GoodputReport {
    /// Delivered payload bytes per second of simulated time.
    pub fn payload_bytes_per_s(&self) -> f64 {
        if self.elapsed_ms == 0 {
            0.0
        } else {
            self.payload_bytes as f64 * 1000.0 / self.elapsed_ms as f64
        }
    }
}

struct Bulk<'m> {
    msg: &'m crate::msg::Message,
    count: u32,
    sent: u32,
    delivered: u32,
    last_delivery: u64,
}

impl<const W: usize> SimApp<W> for Bulk<'_> {
    fn on_event(&mut self, side: Side, now: u64, event: Event, _: &mut Session<W>) {
        if side == Side::B && matches!(event, Event::Message(_)) {
            self.delivered += 1;
            self.last_delivery = now;
        }
    }

    fn poll(&mut self, side: Side, now: u64, session: &mut Session<W>) {
        while side == Side::A && self.sent < self.count && session.can_send() {
            if session.send(now, self.msg.clone()).is_err() {
                // Not windowed out (checked), so the message itself is unsendable.
                self.count = self.sent;
                return;
            }
            self.sent += 1;
        }
    }

    fn done(&self) -> bool {
        self.delivered >= self.count
    }
}

/// Sends `count` copies of the reliable `msg` from A to B as fast as the
/// window allows and measures what arrives (the goodput benchmark and demo).
pub fn bulk_transfer<const W: usize, const N: usize>(
    sim: &mut LinkSim<W, N>,
    msg: &crate::msg::Message,
    count: u32,
    deadline_ms: u64,
) -> GoodputReport {
    let start = sim.now();
    let (a0, b0) = (sim.a.stats(), sim.b.stats());
    let mut app = Bulk {
        msg,
        count,
        sent: 0,
        delivered: 0,
        last_delivery: start,
    };
    let finished = sim.run_until(start.saturating_add(deadline_ms), &mut app);
    let mut body = [0u8; crate::frame::MAX_PAYLOAD];
    let body_len = crate::frame::encode_payload(msg, &mut body).unwrap_or(0) as u64;
    let (a1, b1) = (sim.a.stats(), sim.b.stats());
    GoodputReport {
        delivered: app.delivered,
        payload_bytes: u64::from(app.delivered) * body_len,
        elapsed_ms: app.last_delivery.saturating_sub(start),
        wire_bytes: a1.bytes_sent.saturating_sub(a0.bytes_sent),
        retransmits: a1.link.retransmits.saturating_sub(a0.link.retransmits),
        spurious: b1.duplicates.saturating_sub(b0.duplicates),
        frames_sent: a1.link.frames_sent.saturating_sub(a0.link.frames_sent),
        timeouts: a1.timeouts.saturating_sub(a0.timeouts),
        fast_retransmits: a1.fast_retransmits.saturating_sub(a0.fast_retransmits),
        finished,
    }
}
