//! The handshake as an attacker on the radio meets it: fresh keys every
//! session even when a device forgets everything, recorded traffic that never
//! completes a handshake, replayed handshake messages that change nothing.

use std::collections::HashSet;

use crate::support::session::*;
use shared_msgs::frame::{self, RejectReason};
use shared_msgs::session::{Event, Session, SessionConfig};
use shared_msgs::{Control, ControlKind, Message, MessageTag};

fn events(s: &mut Session<WINDOW>) -> Vec<Event> {
    std::iter::from_fn(|| s.poll_event()).collect()
}

/// Runs both sides for `ms` at 10 ms steps over a perfect line, recording
/// every frame each side sent.
fn run(
    a: &mut Session<WINDOW>,
    b: &mut Session<WINDOW>,
    from: u64,
    ms: u64,
    sent_a: &mut Vec<Vec<u8>>,
    sent_b: &mut Vec<Vec<u8>>,
) {
    let mut now = from;
    while now < from + ms {
        a.handle_timeout(now);
        b.handle_timeout(now);
        let fa = drain_tx(a, now);
        let fb = drain_tx(b, now);
        fa.iter().for_each(|f| b.handle_bytes(now, f));
        fb.iter().for_each(|f| a.handle_bytes(now, f));
        sent_a.extend(fa);
        sent_b.extend(fb);
        now += 10;
    }
}

fn header(f: &[u8]) -> frame::Header {
    frame::parse(&f[..f.len() - 1])
        .expect("own frame parses")
        .header()
}

/// The agent loses its NV store and its RNG repeats itself (the same
/// entropy at both boots, the same boot counter): still no (key, nonce)
/// pair repeats, because the base's fresh nonce makes a new session key.
#[test]
fn a_device_that_forgets_everything_never_repeats_a_key_and_nonce() {
    let mut base = base(1, 0);
    let mut used = HashSet::new();
    let mut ids = Vec::new();
    for boot in 0..3u64 {
        // Same entropy (boot 1) and same boot hint every time.
        let mut agent = agent(1, boot * 10_000);
        let (mut sa, mut sb) = (Vec::new(), Vec::new());
        for c in 0..5 {
            let _ = agent.send(boot * 10_000, result(c));
            let _ = base.send(boot * 10_000, action(c));
        }
        run(
            &mut base,
            &mut agent,
            boot * 10_000,
            3_000,
            &mut sa,
            &mut sb,
        );
        let id = agent.session_id().expect("handshake completed");
        assert_eq!(base.session_id(), Some(id));
        ids.push(id);
        for f in sa.iter().chain(&sb) {
            let h = header(f);
            if h.tag.is_handshake() {
                continue;
            }
            // One key per (session, direction); the nonce is (session, seq, src, dst).
            assert!(
                used.insert((h.session, h.src, h.seq)),
                "boot {boot}: key/nonce reused: {h:?}"
            );
        }
    }
    assert_eq!(ids.len(), 3);
    assert!(
        ids[0] != ids[1] && ids[1] != ids[2] && ids[0] != ids[2],
        "{ids:?}"
    );
}

/// Everything the base sent in a session, replayed to the rebooted agent with
/// no base listening: the agent never completes a handshake and never
/// delivers a message (no Welcome, no MacroAction, no Control).
#[test]
fn recorded_base_traffic_never_completes_a_handshake_after_reboot() {
    let mut base = base(1, 0);
    let mut agent = agent(1, 0);
    let (mut from_base, mut from_agent) = (Vec::new(), Vec::new());
    let _ = base.send(0, action(1));
    let _ = base.send(
        0,
        Message::Control(Control {
            kind: ControlKind::Resume,
        }),
    );
    run(
        &mut base,
        &mut agent,
        0,
        3_000,
        &mut from_base,
        &mut from_agent,
    );
    assert!(agent.is_established());
    let delivered: Vec<Event> = events(&mut agent);
    assert!(
        delivered.iter().any(|e| matches!(e, Event::Message(_))),
        "the original session delivered its messages"
    );
    assert!(
        from_base
            .iter()
            .any(|f| header(f).tag == MessageTag::HandshakeResponse)
    );

    for boot in 2..4 {
        let mut rebooted = agent_with(boot, 5_000);
        // The attacker replays the whole recording, interleaved with whatever
        // the rebooted agent sends, several times over.
        let mut now = 5_000;
        for _ in 0..3 {
            for f in &from_base {
                rebooted.handle_timeout(now);
                let _ = drain_tx(&mut rebooted, now);
                rebooted.handle_bytes(now, f);
                now += 7;
            }
        }
        assert!(
            !rebooted.is_established(),
            "boot {boot}: a replay completed the handshake"
        );
        let got = events(&mut rebooted);
        assert!(
            !got.iter().any(|e| matches!(e, Event::Message(_))),
            "boot {boot}: replayed traffic delivered {got:?}"
        );
        let r = rebooted.stats().rejects;
        assert!(
            r.get(RejectReason::Handshake) > 0,
            "the old response is refused"
        );
        assert!(
            r.get(RejectReason::StaleSession) > 0,
            "the old data frames are refused"
        );
    }
}

fn agent_with(boot: u32, now: u64) -> Session<WINDOW> {
    Session::new(
        SessionConfig {
            boot_hint: 1,
            ..agent_config()
        },
        key(),
        entropy(0xA6, boot),
        now,
    )
}

/// A replayed Init reaches the base while the real agent's session is live:
/// the live session carries on (the base keeps it until a new one is confirmed).
#[test]
fn a_replayed_init_does_not_tear_down_the_live_session() {
    let mut base = base(1, 0);
    let mut agent = agent(1, 0);
    let (mut sa, mut sb) = (Vec::new(), Vec::new());
    run(&mut base, &mut agent, 0, 1_000, &mut sa, &mut sb);
    let live = base.session_id().expect("live");
    let init: Vec<&Vec<u8>> = sb
        .iter()
        .filter(|f| header(f).tag == MessageTag::HandshakeInit)
        .collect();
    assert_eq!(init.len(), 1);
    for i in 0..5 {
        base.handle_bytes(1_000 + i, init[0]);
        let _ = drain_tx(&mut base, 1_000 + i);
    }
    assert_eq!(base.session_id(), Some(live));
    let _ = agent.send(1_100, result(9));
    let (mut sa, mut sb) = (Vec::new(), Vec::new());
    run(&mut base, &mut agent, 1_100, 1_000, &mut sa, &mut sb);
    assert_eq!(base.session_id(), Some(live));
    let got = events(&mut base);
    assert!(
        got.iter()
            .any(|e| matches!(e, Event::Message(m) if command_of(m) == Some(9))),
        "{got:?}"
    );
    assert!(!got.iter().any(|e| matches!(e, Event::PeerRestarted { .. })));
}

/// After a base restart, the base asks for a handshake and the agent gives
/// one at once; a recorded request replayed later changes nothing.
#[test]
fn a_restarted_base_gets_a_new_session_and_a_replayed_request_is_ignored() {
    let mut base1 = base(1, 0);
    let mut agent = agent(1, 0);
    let (mut sa, mut sb) = (Vec::new(), Vec::new());
    run(&mut base1, &mut agent, 0, 1_000, &mut sa, &mut sb);
    let first = agent.session_id().expect("live");
    drop(base1);

    let mut base2 = base(2, 2_000);
    let (mut sa, mut sb) = (Vec::new(), Vec::new());
    run(&mut base2, &mut agent, 2_000, 2_000, &mut sa, &mut sb);
    let second = agent.session_id().expect("live");
    assert_ne!(first, second);
    assert_eq!(base2.session_id(), Some(second));
    assert!(
        events(&mut agent).contains(&Event::PeerRestarted { session: second }),
        "the agent learns that the base restarted"
    );
    let request = sa
        .iter()
        .find(|f| header(f).tag == MessageTag::HandshakeRequest)
        .expect("the restarted base asked for a handshake")
        .clone();

    // Much later, the recorded request is replayed: the agent keeps its session.
    let refused = agent.stats().rejects.get(RejectReason::Handshake);
    agent.handle_bytes(10_000, &request);
    let out = drain_tx(&mut agent, 10_000);
    assert!(
        !out.iter()
            .any(|f| header(f).tag == MessageTag::HandshakeInit),
        "a stale request started a handshake"
    );
    assert_eq!(
        agent.stats().rejects.get(RejectReason::Handshake),
        refused + 1
    );
    assert_eq!(agent.session_id(), Some(second));
}

/// Handshake frames are refused under the wrong link key and when reflected
/// back at their sender; data is never sent before a session exists.
#[test]
fn handshake_frames_are_bound_to_the_key_and_the_direction() {
    let mut agent = agent(1, 0);
    let init = drain_tx(&mut agent, 0);
    assert_eq!(init.len(), 1);
    // Reflected back at the agent: misaddressed.
    agent.handle_bytes(1, &init[0]);
    assert_eq!(agent.stats().rejects.get(RejectReason::Misaddressed), 1);
    // Another link's key.
    let mut other_base = Session::<WINDOW>::new(
        base_config(),
        shared_msgs::frame::LinkKey::new([0x43; 32]),
        entropy(0xBA, 1),
        0,
    );
    other_base.handle_bytes(1, &init[0]);
    assert_eq!(other_base.stats().rejects.get(RejectReason::Auth), 1);
    assert!(drain_tx(&mut other_base, 1).is_empty());
    // Data waits for the session.
    assert_eq!(agent.send(2, result(1)), Ok(()));
    assert!(
        drain_tx(&mut agent, 2).is_empty(),
        "nothing but handshakes before a session"
    );
}

/// Feeds a frame of `agent`'s live session to `base` (which does not hold
/// its key) at `now`; returns how many handshake requests `base` then sends.
fn requests_after_an_unknown_frame(
    agent: &mut Session<WINDOW>,
    base: &mut Session<WINDOW>,
    now: u64,
) -> usize {
    assert_eq!(agent.send(now, telemetry(1)), Ok(()));
    base.handle_bytes(now, &drain_tx(agent, now).concat());
    drain_tx(base, now)
        .iter()
        .filter(|f| header(f).tag == MessageTag::HandshakeRequest)
        .count()
}

/// A base without a session asks for a handshake at once, then at most once
/// per quarter of the handshake retry interval however many frames of an
/// unknown session arrive.
#[test]
fn handshake_requests_are_rate_limited() {
    let mut agent = agent(1, 0);
    handshake(&mut base(1, 0), &mut agent, 0);
    let mut restarted = base(2, 0);
    let gap = u64::from(restarted.config().handshake_retry_ms / 4);
    let requests: Vec<usize> = [10, 11, 10 + gap - 1, 10 + gap]
        .into_iter()
        .map(|now| requests_after_an_unknown_frame(&mut agent, &mut restarted, now))
        .collect();
    assert_eq!(requests, [1, 0, 0, 1]);
}

/// A restarted base asks the agent for a handshake, the agent's Init is lost,
/// and more frames of the old session make the base ask again: the Init is
/// retried on its backoff, not hurried by every request.
#[test]
fn a_repeated_request_does_not_hurry_an_unanswered_init() {
    let mut agent = agent(1, 0);
    handshake(&mut base(1, 0), &mut agent, 0);
    let mut restarted = base(2, 0);
    let retry = u64::from(agent.config().handshake_retry_ms);
    let gap = u64::from(restarted.config().handshake_retry_ms / 4);
    assert!(gap < retry);
    // Inits the agent sends at `now` after a frame of its old session reached
    // the restarted base and the base's answer (a request) reached the agent.
    let mut inits_after_a_request = |now: u64| {
        assert_eq!(agent.send(now, telemetry(1)), Ok(()));
        restarted.handle_bytes(now, &drain_tx(&mut agent, now).concat());
        let requests = drain_tx(&mut restarted, now);
        assert_eq!(requests.len(), 1, "one request at {now}");
        let refused = agent.stats().rejects.get(RejectReason::Handshake);
        agent.handle_bytes(now, &requests[0]);
        assert_eq!(
            agent.stats().rejects.get(RejectReason::Handshake),
            refused,
            "a fresh request"
        );
        drain_tx(&mut agent, now)
            .iter()
            .filter(|f| header(f).tag == MessageTag::HandshakeInit)
            .count()
    };
    assert_eq!(inits_after_a_request(10), 1, "at once");
    assert_eq!(
        inits_after_a_request(10 + gap),
        0,
        "the Init is outstanding"
    );
    let retried = drain_tx(&mut agent, 10 + retry);
    assert_eq!(
        retried
            .iter()
            .filter(|f| header(f).tag == MessageTag::HandshakeInit)
            .count(),
        1,
        "retried one backoff after the first"
    );
}
