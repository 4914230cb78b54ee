//! The session's API contract, driven by hand (no simulator): priorities,
//! window limits, latest-value telemetry, attacks and reboots.

use crate::support::session::*;
use shared_msgs::frame::{
    self, AeadKey, FrameAuth, Header, RejectReason, WIRE_VERSION, Width, Widths, WireHeader,
};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::session::{
    ACK_REPEATS, Event, LINK_WINDOW, LinkState, Received, SendError, Session,
};
use shared_msgs::{Ack, AgentId, Message, MessageTag, TrafficClass};

fn drain_events(s: &mut Session<WINDOW>) -> Vec<Event> {
    std::iter::from_fn(|| s.poll_event()).collect()
}

/// Delivers frames both ways until neither side has anything to send at `now`.
fn exchange(a: &mut Session<WINDOW>, b: &mut Session<WINDOW>, now: u64) {
    for _ in 0..50 {
        let fa = drain_tx(a, now);
        let fb = drain_tx(b, now);
        if fa.is_empty() && fb.is_empty() {
            return;
        }
        fa.iter().for_each(|f| b.handle_bytes(now, f));
        fb.iter().for_each(|f| a.handle_bytes(now, f));
    }
}

fn messages(events: &[Event]) -> Vec<u32> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Message(m) => command_of(m),
            _ => None,
        })
        .collect()
}

/// The headers of `frames` (data frames cannot be opened without the session keys).
fn headers(frames: &[Vec<u8>]) -> Vec<Header> {
    frames
        .iter()
        .filter_map(|f| frame::parse(&f[..f.len() - 1]).ok())
        .map(|s| s.header())
        .collect()
}

/// Two sessions that have exchanged heartbeats (both synced, link Ok).
fn connected() -> (Session<WINDOW>, Session<WINDOW>) {
    let mut a = base(1, 0);
    let mut b = agent(1, 0);
    exchange(&mut a, &mut b, 0);
    assert_eq!(a.link_state(), LinkState::Ok);
    assert_eq!(b.link_state(), LinkState::Ok);
    drain_events(&mut a);
    drain_events(&mut b);
    (a, b)
}

#[test]
fn handshake_comes_first_then_heartbeats_bring_the_link_up() {
    let mut a = base(1, 0);
    let mut b = agent(1, 0);
    assert!(
        drain_tx(&mut a, 0).is_empty(),
        "the responder waits for an Init"
    );
    assert_eq!(
        b.poll_timeout(),
        Some(0),
        "the initiator's Init is due at once"
    );
    let init = drain_tx(&mut b, 0);
    assert_eq!(
        headers(&init).iter().map(|h| h.tag).collect::<Vec<_>>(),
        [MessageTag::HandshakeInit],
        "nothing but the Init before a session exists"
    );
    let Ok((_, Message::HandshakeInit(_))) =
        frame::decode(&key().handshake_key(), &init[0][..init[0].len() - 1])
    else {
        panic!("the Init is authenticated with the handshake key");
    };
    assert_eq!(b.link_state(), LinkState::Lost, "nothing heard yet");
    assert_eq!(b.last_heard(), None);
    assert_eq!(*b.config(), agent_config(), "the config it was made with");
    assert_eq!(a.poll_timeout(), None, "a responder waits");
    a.handle_bytes(5, &init[0]);
    assert_eq!(a.poll_timeout(), Some(5), "its response is due at once");
    assert_eq!(
        a.received(),
        Received {
            live: 0,
            handshake: 1
        },
        "an authentic Init, no session frame"
    );
    let resp = drain_tx(&mut a, 5);
    assert_eq!(
        headers(&resp).iter().map(|h| h.tag).collect::<Vec<_>>(),
        [MessageTag::HandshakeResponse],
        "the responder sends nothing else before the session is confirmed"
    );
    assert!(!a.is_established());
    b.handle_bytes(0, &resp[0]);
    assert!(b.is_established());
    assert_eq!(drain_events(&mut b), vec![Event::LinkState(LinkState::Ok)]);
    let confirm = drain_tx(&mut b, 0);
    assert_eq!(headers(&confirm)[0].tag, MessageTag::Heartbeat);
    // The wire names the session key by its id's low byte.
    assert_eq!(
        headers(&confirm)[0].session,
        u32::from(b.session_id().unwrap() as u8)
    );
    a.handle_bytes(0, &confirm.concat());
    assert_eq!(
        a.received(),
        Received {
            live: confirm.len() as u32,
            handshake: 0
        },
        "every confirming frame is live"
    );
    assert!(a.is_established());
    assert_eq!(a.session_id(), b.session_id());
    let ev = drain_events(&mut a);
    assert_eq!(ev[0], Event::LinkState(LinkState::Ok));
    assert!(matches!(ev[1], Event::PeerHeartbeat(_)), "{ev:?}");
}

#[test]
fn interrupt_queued_last_is_transmitted_and_delivered_first() {
    let (mut a, mut b) = connected();
    for c in 0..3 {
        assert_eq!(a.send(1, action(c)), Ok(()));
    }
    assert_eq!(a.send(1, interrupt(7)), Ok(()));
    let frames = drain_tx(&mut a, 1);
    let tags: Vec<MessageTag> = headers(&frames).iter().map(|h| h.tag).collect();
    assert_eq!(
        tags,
        [
            MessageTag::Interrupt,
            MessageTag::MacroAction,
            MessageTag::MacroAction,
            MessageTag::MacroAction
        ]
    );
    frames.iter().for_each(|f| b.handle_bytes(2, f));
    assert_eq!(messages(&drain_events(&mut b)), [7 | 0x8000_0000, 0, 1, 2]);
}

#[test]
fn full_window_refuses_and_drops_nothing() {
    let (mut a, mut b) = connected();
    for c in 0..WINDOW as u32 {
        assert_eq!(a.send(1, action(c)), Ok(()));
    }
    assert!(!a.can_send());
    assert_eq!(a.send(1, action(99)), Err(SendError::Full));
    assert_eq!(a.send(1, interrupt(99)), Err(SendError::Full));
    // Telemetry is not windowed.
    assert_eq!(a.send(1, telemetry(1)), Ok(()));
    exchange(&mut a, &mut b, 30);
    exchange(&mut a, &mut b, 60); // after the ack delay
    assert_eq!(
        messages(&drain_events(&mut b)),
        (0..WINDOW as u32).collect::<Vec<_>>()
    );
    assert_eq!(a.in_flight(), 0, "all acknowledged");
    assert!(a.can_send());
    assert_eq!(a.send(61, action(99)), Ok(()));
}

#[test]
fn oversize_and_session_owned_messages_are_refused() {
    let (mut a, _) = connected();
    let mut big = action(1);
    if let Message::MacroAction(m) = &mut big {
        while m.path.len() < m.path.capacity() {
            let node = m.path[2].clone();
            let _ = m.path.push(node);
        }
    }
    let too_large = a.send(0, big).unwrap_err();
    let SendError::TooLarge { needed, limit } = too_large else {
        panic!("{too_large:?}");
    };
    let owned = a.send(0, Message::Ack(Ack)).unwrap_err();
    assert_eq!(owned, SendError::SessionOwned(MessageTag::Ack));
    assert_eq!(a.pending_reliable(), 0);
    // The refusals explain themselves, naming the sizes and the message type.
    let text = too_large.to_string();
    assert!(
        text.contains(&needed.to_string()) && text.contains(&limit.to_string()),
        "{text}"
    );
    assert!(owned.to_string().contains("Ack"), "{owned}");
    assert!(SendError::Full.to_string().contains("full"));
}

#[test]
fn telemetry_is_latest_value_only() {
    let (mut a, mut b) = connected();
    for i in 0..5 {
        assert_eq!(a.send(1, telemetry(i)), Ok(()));
    }
    let frames = drain_tx(&mut a, 1);
    assert_eq!(frames.len(), 1);
    assert_eq!(a.stats().telemetry_superseded, 4);
    frames.iter().for_each(|f| b.handle_bytes(1, f));
    assert_eq!(
        drain_events(&mut b),
        vec![Event::Telemetry(match telemetry(4) {
            Message::Telemetry(t) => t,
            _ => unreachable!(),
        })]
    );
}

#[test]
fn stale_telemetry_expires_instead_of_being_sent() {
    let (mut a, _) = connected();
    assert_eq!(a.send(1, telemetry(1)), Ok(()));
    let late = 2 + u64::from(a.config().telemetry_max_age_ms);
    let tags: Vec<MessageTag> = headers(&drain_tx(&mut a, late))
        .iter()
        .map(|h| h.tag)
        .collect();
    assert!(!tags.contains(&MessageTag::Telemetry), "{tags:?}");
    assert_eq!(a.stats().telemetry_expired, 1);
}

#[test]
fn reliable_data_goes_before_telemetry() {
    let (mut a, _) = connected();
    assert_eq!(a.send(1, telemetry(1)), Ok(()));
    assert_eq!(a.send(1, result(1)), Ok(()));
    let tags: Vec<MessageTag> = headers(&drain_tx(&mut a, 1))
        .iter()
        .map(|h| h.tag)
        .collect();
    assert_eq!(tags, [MessageTag::MacroResult, MessageTag::Telemetry]);
}

#[test]
fn pure_ack_after_the_ack_delay_when_nothing_to_piggyback() {
    let (mut a, mut b) = connected();
    assert_eq!(a.send(1, action(0)), Ok(()));
    drain_tx(&mut a, 1)
        .iter()
        .for_each(|f| b.handle_bytes(1, f));
    assert!(
        drain_tx(&mut b, 1).is_empty(),
        "ack waits for a frame to ride on"
    );
    let due = b.poll_timeout().unwrap_or(u64::MAX);
    assert_eq!(due, 1 + u64::from(b.config().ack_delay_ms));
    let frames = drain_tx(&mut b, due);
    let d = headers(&frames);
    assert_eq!(d.len(), 1);
    assert_eq!(d[0].tag, MessageTag::Ack);
    assert_eq!(d[0].class, TrafficClass::Telemetry);
    frames.iter().for_each(|f| a.handle_bytes(due, f));
    assert_eq!(a.in_flight(), 0);
    assert!(a.rtt().srtt_ms().is_some(), "RTT sampled");
}

/// `b` has received a reliable message from `a` at `now` and owes an ack.
fn owe_an_ack(a: &mut Session<WINDOW>, b: &mut Session<WINDOW>, now: u64) {
    assert_eq!(a.send(now, action(0)), Ok(()));
    drain_tx(a, now).iter().for_each(|f| b.handle_bytes(now, f));
    assert_eq!(messages(&drain_events(b)), [0]);
}

#[test]
fn a_pure_ack_with_news_is_echoed_once_an_ack_delay_later() {
    let (mut a, mut b) = connected();
    owe_an_ack(&mut a, &mut b, 1);
    let delay = u64::from(b.config().ack_delay_ms);
    let first = headers(&drain_tx(&mut b, 1 + delay));
    assert_eq!(
        first.iter().map(|h| h.tag).collect::<Vec<_>>(),
        [MessageTag::Ack]
    );
    assert_eq!(b.poll_timeout(), Some(1 + 2 * delay), "the echo is due");
    let echo = headers(&drain_tx(&mut b, 1 + 2 * delay));
    assert_eq!(
        echo.iter().map(|h| h.tag).collect::<Vec<_>>(),
        [MessageTag::Ack]
    );
    assert_eq!(echo[0].ack, first[0].ack, "the same acknowledgement again");
    assert!(drain_tx(&mut b, 1 + 3 * delay).is_empty(), "only one echo");
    assert_eq!((b.stats().acks_sent, b.stats().ack_echoes), (2, 1));
}

/// News arriving after a pure ack: its ack falls due when the echo of the
/// first does, and goes out once, counted as an ack with news, not an echo.
#[test]
fn an_ack_with_news_due_with_the_echo_is_no_echo() {
    let (mut a, mut b) = connected();
    owe_an_ack(&mut a, &mut b, 1);
    let delay = u64::from(b.config().ack_delay_ms);
    assert_eq!(headers(&drain_tx(&mut b, 1 + delay)).len(), 1);
    owe_an_ack(&mut a, &mut b, 1 + delay);
    let both = headers(&drain_tx(&mut b, 1 + 2 * delay));
    assert_eq!(
        both.iter().map(|h| h.tag).collect::<Vec<_>>(),
        [MessageTag::Ack]
    );
    assert_eq!((b.stats().acks_sent, b.stats().ack_echoes), (2, 0));
}

#[test]
fn an_ack_carried_by_a_data_frame_is_not_echoed() {
    let (mut a, mut b) = connected();
    owe_an_ack(&mut a, &mut b, 1);
    assert_eq!(b.send(1, result(0)), Ok(()));
    let reply = headers(&drain_tx(&mut b, 1));
    assert_eq!(reply.len(), 1);
    assert!(reply[0].ack.is_some(), "the result carries the ack");
    let delay = u64::from(b.config().ack_delay_ms);
    assert!(
        drain_tx(&mut b, 1 + 3 * delay).is_empty(),
        "no echo, no pure Ack"
    );
    assert_eq!(b.stats().acks_sent, 0);
}

/// A new acknowledgement state rides on the next frame and is repeated on
/// the ACK_REPEATS frames after it (one lost frame does not lose it), then
/// frames go without ack fields.
#[test]
fn a_new_ack_state_is_repeated_on_the_next_frames_then_dropped() {
    let (mut a, mut b) = connected();
    owe_an_ack(&mut a, &mut b, 1);
    let carried: Vec<bool> = (1..=ACK_REPEATS as u32 + 3)
        .map(|i| {
            assert_eq!(b.send(u64::from(i), telemetry(i)), Ok(()));
            let h = headers(&drain_tx(&mut b, u64::from(i)));
            assert_eq!(h.len(), 1);
            h[0].ack.is_some()
        })
        .collect();
    let mut want = vec![true; 1 + usize::from(ACK_REPEATS)];
    want.resize(carried.len(), false);
    assert_eq!(carried, want);
}

/// Once the peer is in sync, only heartbeats carry our reliable send base
/// (other non-reliable frames omit it to save bytes).
#[test]
fn a_synced_peer_gets_our_send_base_in_heartbeats_only() {
    let (mut a, mut b) = connected();
    owe_an_ack(&mut a, &mut b, 1);
    let now = 1 + u64::from(b.config().ack_delay_ms);
    drain_tx(&mut b, now)
        .iter()
        .for_each(|f| a.handle_bytes(now, f));
    assert_eq!(a.in_flight(), 0, "b's ack shows it is in sync");
    assert_eq!(a.send(now, telemetry(1)), Ok(()));
    let beat = u64::from(a.config().heartbeat_interval_ms);
    let sent = headers(&[drain_tx(&mut a, now), drain_tx(&mut a, beat)].concat());
    let base: Vec<(MessageTag, bool)> = sent.iter().map(|h| (h.tag, h.rseq.is_some())).collect();
    assert_eq!(
        base,
        [
            (MessageTag::Telemetry, false),
            (MessageTag::Heartbeat, true)
        ]
    );
}

/// Once the peer has accepted our frames (its heartbeats say which), our
/// seq goes out in one byte however far it has counted.
#[test]
fn seq_stays_one_byte_while_the_peer_keeps_up() {
    let (mut a, mut b) = connected();
    let mut now = 0;
    for i in 0..300 {
        now += 10;
        assert_eq!(a.send(now, telemetry(i)), Ok(()));
        exchange(&mut a, &mut b, now);
    }
    assert!(a.stats().link.frames_sent > 300);
    assert_eq!(a.send(now + 1, telemetry(0)), Ok(()));
    let next = headers(&drain_tx(&mut a, now + 1));
    assert_eq!(next[0].widths.seq, Width::U8, "{next:?}");
}

/// An ack of several messages tells the sender the peer accepted the newest
/// of their frames: our seq then goes out in one byte even after many frames
/// that nothing acknowledged in between.
#[test]
fn an_ack_of_several_messages_raises_the_seq_floor_to_the_newest() {
    let (mut a, mut b) = connected();
    /// `a` sends `msg` to `b`; whatever `b` answers is lost.
    fn deliver(a: &mut Session<WINDOW>, b: &mut Session<WINDOW>, now: u64, msg: Message) {
        assert_eq!(a.send(now, msg), Ok(()));
        drain_tx(a, now).iter().for_each(|f| b.handle_bytes(now, f));
        drain_tx(b, now);
    }
    deliver(&mut a, &mut b, 1, action(1));
    for i in 0..200 {
        deliver(&mut a, &mut b, 2 + u64::from(i), telemetry(i));
    }
    deliver(&mut a, &mut b, 300, action(2));
    let delay = u64::from(b.config().ack_delay_ms);
    let ack = drain_tx(&mut b, 300 + delay);
    assert_eq!(
        headers(&ack).iter().map(|h| h.tag).collect::<Vec<_>>(),
        [MessageTag::Ack]
    );
    a.handle_bytes(300 + delay, &ack[0]);
    assert_eq!(a.in_flight(), 0, "both acknowledged at once");
    assert_eq!(a.send(301 + delay, telemetry(0)), Ok(()));
    let next = headers(&drain_tx(&mut a, 301 + delay));
    assert_eq!(next[0].widths.seq, Width::U8, "{next:?}");
}

#[test]
fn lost_frame_is_retransmitted_after_rto_and_delivered_once() {
    let (mut a, mut b) = connected();
    assert_eq!(a.send(1, action(5)), Ok(()));
    let lost = drain_tx(&mut a, 1);
    assert_eq!(lost.len(), 1);
    let rto = 1 + a.rtt().rto_ms();
    assert_eq!(
        rto,
        1 + u64::from(a.config().initial_rto_ms),
        "no RTT sample yet"
    );
    a.handle_timeout(rto - 1);
    let early = headers(&drain_tx(&mut a, rto - 1));
    assert!(early.iter().all(|h| h.tag != MessageTag::MacroAction));
    a.handle_timeout(rto);
    let again: Vec<Vec<u8>> = drain_tx(&mut a, rto)
        .into_iter()
        .filter(|f| headers(std::slice::from_ref(f))[0].tag == MessageTag::MacroAction)
        .collect();
    assert_eq!(again.len(), 1);
    assert_eq!(a.stats().link.retransmits, 1);
    // The original shows up late too: delivered once, the copy is a duplicate.
    b.handle_bytes(rto + 5, &again[0]);
    b.handle_bytes(rto + 6, &lost[0]);
    assert_eq!(messages(&drain_events(&mut b)), [5]);
    assert_eq!(b.stats().duplicates, 1);
    // The duplicate makes b re-ack at once.
    assert!(!drain_tx(&mut b, rto + 6).is_empty());
}

/// A frame as the peer would send it, with arbitrary header fields.
fn craft<'k>(key: impl Into<FrameAuth<'k>>, header: Header, msg: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_WIRE_FRAME];
    let n = frame::encode(key, &header, msg, &mut buf).unwrap_or(0);
    buf[..n].to_vec()
}

fn agent_header(session: u32, seq: u32, tag: MessageTag) -> Header {
    Header {
        version: WIRE_VERSION,
        src: AGENT,
        dst: AgentId::BASE,
        class: tag.class(),
        tag,
        session,
        seq,
        rseq: Some(0),
        ack: None,
        widths: Widths::FULL,
    }
}

/// Refused frames are counted by reason and the legitimate peer still gets through.
#[test]
fn wrong_key_replay_forgery_downgrade_misaddress_and_stale_session_are_refused() {
    let (mut a, mut b) = connected();
    let rejected = |a: &Session<WINDOW>, r| a.stats().rejects.get(r);
    let live = a.session_id().unwrap();

    // Wrong key (under the live session's id).
    let wrong = AeadKey::new(&[0x13; 32]);
    a.handle_bytes(
        5,
        &craft(
            &wrong,
            agent_header(live, 500, MessageTag::MacroResult),
            &result(1),
        ),
    );
    assert_eq!(rejected(&a, RejectReason::Auth), 1);

    // Replay of a legitimate frame.
    assert_eq!(b.send(5, result(2)), Ok(()));
    let legit = drain_tx(&mut b, 5);
    legit.iter().for_each(|f| a.handle_bytes(6, f));
    legit.iter().for_each(|f| a.handle_bytes(7, f));
    assert_eq!(rejected(&a, RejectReason::Replay), legit.len() as u32);

    // Forgery: flip a ciphertext bit under valid framing: the AEAD check catches it.
    let mut raw = [0u8; MAX_WIRE_FRAME];
    let f = &legit[0];
    let n = cobs::decode(&f[..f.len() - 1], &mut raw)
        .map(|r| r.frame_size())
        .unwrap_or(0);
    let header_len = WireHeader::parse(&raw[..n]).map_or(0, |h| h.len);
    raw[header_len] ^= 0x01;
    let mut forged = vec![0u8; MAX_WIRE_FRAME];
    let m = cobs::try_encode(&raw[..n], &mut forged).unwrap_or(0);
    forged.truncate(m);
    forged.push(0);
    a.handle_bytes(8, &forged);
    assert_eq!(rejected(&a, RejectReason::Auth), 2);

    // Downgrade: an older protocol version byte.
    let mut old = agent_header(live, 600, MessageTag::MacroResult);
    old.version = WIRE_VERSION - 1;
    a.handle_bytes(9, &craft(&wrong, old, &result(3)));
    assert_eq!(rejected(&a, RejectReason::Version), 1);

    // Misaddressed: addressed to another agent (refused before any key is tried).
    let mut other = agent_header(live, 601, MessageTag::MacroResult);
    other.dst = AgentId(9);
    a.handle_bytes(9, &craft(&wrong, other, &result(3)));
    assert_eq!(rejected(&a, RejectReason::Misaddressed), 1);

    // Stale session: after the agent reboots, a recorded frame of the old
    // session (under the old keys) is refused by its key id alone.
    let mut b2 = agent(2, 10);
    exchange(&mut a, &mut b2, 10);
    assert_ne!(a.session_id(), Some(live));
    let stale_before = rejected(&a, RejectReason::StaleSession);
    assert_eq!(b.send(10, result(5)), Ok(()));
    let old_session = drain_tx(&mut b, 10);
    old_session.iter().for_each(|f| a.handle_bytes(11, f));
    assert_eq!(
        rejected(&a, RejectReason::StaleSession),
        stale_before + old_session.len() as u32
    );

    // The legitimate (new) peer still gets through both ways.
    let events = drain_events(&mut a);
    assert!(
        messages(&events).contains(&2),
        "the legit result was delivered once"
    );
    assert_eq!(messages(&events).iter().filter(|c| **c == 2).count(), 1);
    assert_eq!(b2.send(12, result(4)), Ok(()));
    assert_eq!(a.send(12, action(8)), Ok(()));
    exchange(&mut a, &mut b2, 12);
    assert_eq!(messages(&drain_events(&mut a)), [4]);
    assert!(messages(&drain_events(&mut b2)).contains(&8));
    assert_eq!(a.link_state(), LinkState::Ok);
}

#[test]
fn peer_reboot_is_detected_and_both_streams_resynchronise() {
    let (mut a, mut b) = connected();
    for c in 0..3 {
        assert_eq!(a.send(1, action(c)), Ok(()));
        assert_eq!(b.send(1, result(c)), Ok(()));
    }
    exchange(&mut a, &mut b, 1);
    exchange(&mut a, &mut b, 30); // acks after the ack delay
    assert_eq!(messages(&drain_events(&mut a)), [0, 1, 2]);
    assert_eq!(messages(&drain_events(&mut b)), [0, 1, 2]);
    // A sends one more that the old agent never receives, then the agent reboots.
    assert_eq!(a.send(2, action(3)), Ok(()));
    let _lost = drain_tx(&mut a, 2);
    let mut b = agent(2, 100);
    exchange(&mut a, &mut b, 100);
    let ev = drain_events(&mut a);
    let new = b.session_id().unwrap();
    assert!(
        ev.contains(&Event::PeerRestarted { session: new }),
        "{ev:?}"
    );
    assert_eq!(a.session_id(), Some(new));
    // The new agent gets what was in flight (rseq continues; it synced from the base).
    assert_eq!(messages(&drain_events(&mut b)), [3]);
    // And the new agent's own stream (rseq from 0 again) is accepted by the base.
    assert_eq!(b.send(101, result(10)), Ok(()));
    assert_eq!(a.send(101, action(11)), Ok(()));
    exchange(&mut a, &mut b, 101);
    assert_eq!(messages(&drain_events(&mut a)), [10]);
    assert_eq!(messages(&drain_events(&mut b)), [11]);
    assert_eq!(a.stats().peer_restarts, 1);
}

#[test]
fn restart_event_comes_after_the_old_incarnations_pending_messages() {
    let (mut a, mut b) = connected();
    assert_eq!(b.send(1, result(1)), Ok(()));
    exchange(&mut a, &mut b, 1);
    // Not polled yet; the agent reboots and says hello.
    let mut b = agent(5, 50);
    assert_eq!(b.send(50, result(2)), Ok(()));
    exchange(&mut a, &mut b, 50);
    let ev = drain_events(&mut a);
    let pos_old = ev
        .iter()
        .position(|e| matches!(e, Event::Message(m) if command_of(m) == Some(1)));
    let pos_restart = ev.iter().position(|e| {
        *e == Event::PeerRestarted {
            session: b.session_id().unwrap(),
        }
    });
    let pos_new = ev
        .iter()
        .position(|e| matches!(e, Event::Message(m) if command_of(m) == Some(2)));
    assert!(pos_old < pos_restart && pos_restart < pos_new, "{ev:?}");
    assert!(pos_old.is_some());
}

#[test]
fn silence_degrades_then_loses_the_link_and_a_frame_restores_it() {
    let (mut a, mut b) = connected();
    let cfg = *a.config();
    let mut states = Vec::new();
    let mut now = 0;
    // Drive a's timers with no input until it declares the link lost.
    while a.link_state() != LinkState::Lost && now < 60_000 {
        now = a.poll_timeout().unwrap_or(now + 1).max(now + 1);
        a.handle_timeout(now);
        drain_tx(&mut a, now);
        for e in drain_events(&mut a) {
            if let Event::LinkState(s) = e {
                states.push((now, s));
            }
        }
    }
    assert_eq!(
        states,
        [
            (u64::from(cfg.degraded_after_ms), LinkState::Degraded),
            (u64::from(cfg.lost_after_ms), LinkState::Lost)
        ]
    );
    drain_tx(&mut b, now)
        .iter()
        .for_each(|f| a.handle_bytes(now, f));
    assert_eq!(
        drain_events(&mut a).first(),
        Some(&Event::LinkState(LinkState::Ok))
    );
    assert_eq!(a.last_heard(), Some(now));
}

#[test]
fn a_session_with_the_deployed_window_fits_in_10_kib() {
    let size = core::mem::size_of::<Session<LINK_WINDOW>>();
    assert!(size <= 10 * 1024, "Session<{LINK_WINDOW}> is {size} bytes");
    // What a window slot costs: a payload each way, nothing else grows.
    let per_slot = (size - core::mem::size_of::<Session<1>>()) / (LINK_WINDOW - 1);
    assert!(per_slot <= 2 * 230, "{per_slot} bytes per slot");
}

#[test]
fn reordered_older_telemetry_is_dropped_as_stale() {
    let (mut a, mut b) = connected();
    assert_eq!(a.send(1, telemetry(1)), Ok(()));
    let first = drain_tx(&mut a, 1);
    assert_eq!(a.send(2, telemetry(2)), Ok(()));
    let second = drain_tx(&mut a, 2);
    second.iter().for_each(|f| b.handle_bytes(3, f));
    first.iter().for_each(|f| b.handle_bytes(4, f));
    let got: Vec<Event> = drain_events(&mut b);
    assert_eq!(got.len(), 1);
    assert_eq!(
        got[0],
        Event::Telemetry(match telemetry(2) {
            Message::Telemetry(t) => t,
            _ => unreachable!(),
        })
    );
    assert_eq!(b.stats().telemetry_stale, 1);
}
