//! The session over the deterministic link simulator: exactly-once in-order
//! delivery under loss, duplication, reordering, corruption, outages and the
//! 57600-baud limit; telemetry never blocks reliable traffic; link states.

use crate::support::session::*;
use proptest::prelude::*;
use shared_msgs::fault::{FaultConfig, GilbertElliott};
use shared_msgs::frame::RejectReason;
use shared_msgs::session::LinkState;

#[test]
fn clean_link_delivers_everything_once_in_order() {
    let mut sim = sim(&FaultConfig::radio_57600(1));
    let mut app = Transfer::new(40);
    assert!(sim.run_until(120_000, &mut app), "finished");
    app.assert_exactly_once_in_order();
    let s = sim.a.stats();
    assert_eq!(s.link.retransmits, 0);
    assert_eq!(s.rejects.total(), 0);
    assert_eq!(sim.a.link_state(), LinkState::Ok);
}

fn faulty(seed: u64, loss: f32, dup: f32, reorder: f32, corrupt: f32) -> FaultConfig {
    FaultConfig {
        loss,
        duplicate: dup,
        reorder,
        corrupt,
        ..FaultConfig::radio_57600(seed)
    }
}

/// One hour of simulated time: every transfer here must finish long before.
const DEADLINE_MS: u64 = 3_600_000;

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Loss up to 30 %, duplication, reordering, corruption and an optional
    /// outage of up to 30 s, at 57600 baud:
    /// every reliable message arrives exactly once and in order, both ways.
    #[test]
    fn faulty_link_delivers_exactly_once_in_order(
        seed in any::<u64>(),
        loss in 0.0f32..=0.3,
        dup in 0.0f32..=0.1,
        reorder in 0.0f32..=0.2,
        corrupt in 0.0f32..=0.1,
        n in 1u32..40,
        outage in prop::option::of((0u64..20_000, 1_000u64..=30_000)),
    ) {
        let mut faults = faulty(seed, loss, dup, reorder, corrupt);
        if let Some((start, duration)) = outage {
            prop_assert!(faults.add_outage(start, duration));
        }
        let mut sim = sim(&faults);
        let mut app = Transfer::new(n);
        prop_assert!(sim.run_until(DEADLINE_MS, &mut app), "unfinished: {:?} {:?}", app.delivered, sim.a.stats());
        app.assert_exactly_once_in_order();
    }
}

#[test]
fn thirty_percent_loss_over_many_seeds() {
    for seed in 0..8 {
        let mut sim = sim(&faulty(seed, 0.3, 0.05, 0.1, 0.05));
        let mut app = Transfer::new(60);
        assert!(sim.run_until(DEADLINE_MS, &mut app), "seed {seed}");
        app.assert_exactly_once_in_order();
        assert!(sim.a.stats().link.retransmits > 0);
    }
}

#[test]
fn bursty_gilbert_elliott_outages_are_survived() {
    let faults = FaultConfig {
        gilbert_elliott: Some(GilbertElliott {
            mean_good_ms: 4_000,
            mean_bad_ms: 2_000,
            loss_bad: 1.0,
        }),
        loss: 0.05,
        ..FaultConfig::radio_57600(77)
    };
    let mut sim = sim(&faults);
    let mut app = Transfer::new(150);
    assert!(sim.run_until(DEADLINE_MS, &mut app));
    app.assert_exactly_once_in_order();
    assert!(
        sim.a_to_b.stats().outage_dropped > 0,
        "the model produced bursts"
    );
}

/// A 30 s outage in the middle of a transfer with 5 Hz telemetry both ways:
/// each side sees Ok → Degraded → Lost → Ok, and nothing is lost or doubled.
#[test]
fn thirty_second_outage_degrades_loses_and_recovers() {
    let mut faults = FaultConfig::radio_57600(5);
    assert!(faults.add_outage(10_000, 30_000));
    let mut sim = sim(&faults);
    let mut app = Transfer::new(1_000).with_telemetry(200);
    assert!(
        !sim.run_until(90_000, &mut app),
        "telemetry apps never finish on their own"
    );
    app.assert_exactly_once_in_order();
    for side in 0..2 {
        let states: Vec<LinkState> = app.link_states[side].iter().map(|(_, s)| *s).collect();
        assert_eq!(
            states,
            [
                LinkState::Ok,
                LinkState::Degraded,
                LinkState::Lost,
                LinkState::Ok
            ],
            "side {side}: {:?}",
            app.link_states[side]
        );
        let (t_degraded, _) = app.link_states[side][1];
        let (t_lost, _) = app.link_states[side][2];
        let (t_back, _) = app.link_states[side][3];
        assert!(t_degraded > 10_000 && t_degraded <= 13_500, "{t_degraded}");
        assert!(t_lost > 19_000 && t_lost <= 20_500, "{t_lost}");
        assert!((40_000..42_000).contains(&t_back), "{t_back}");
    }
    let a = sim.a.stats();
    assert!(
        a.timeouts > 0,
        "retransmission timers fired during the outage"
    );
    assert!(app.telemetry_delivered[0] > 100 && app.telemetry_delivered[1] > 100);
}

/// Telemetry offered at every instant (far above the link rate, both ways)
/// does not block the reliable class: it completes, at most one telemetry
/// frame already on the air ahead of each reliable frame (the radio cannot
/// preempt), and the surplus telemetry is superseded, not queued.
#[test]
fn telemetry_flood_never_blocks_reliable() {
    let faults = faulty(9, 0.1, 0.0, 0.0, 0.0);
    let mut quiet = sim(&faults);
    let mut app = Transfer::new(120);
    assert!(quiet.run_until(DEADLINE_MS, &mut app));
    let quiet_done = app.finished_at.unwrap_or(u64::MAX);

    let mut flooded = sim(&faults);
    let mut flood = Transfer::new(120).with_telemetry(1);
    flooded.run_until(quiet_done * 2, &mut flood);
    flood.assert_exactly_once_in_order();
    let flood_done = flood.finished_at.unwrap_or(u64::MAX);
    assert!(
        flood_done <= quiet_done + quiet_done / 2,
        "with flood {flood_done} ms vs quiet {quiet_done} ms"
    );
    let s = flooded.a.stats();
    assert!(s.telemetry_superseded > 1000, "{s:?}");
    assert!(s.telemetry_sent > 0, "telemetry still flows in the gaps");
}

#[test]
fn every_frame_duplicated_is_suppressed() {
    let mut sim = sim(&faulty(4, 0.0, 1.0, 0.0, 0.0));
    let mut app = Transfer::new(30);
    assert!(sim.run_until(DEADLINE_MS, &mut app));
    app.assert_exactly_once_in_order();
    let replays = sim.b.stats().rejects.get(RejectReason::Replay);
    assert!(
        replays >= 30,
        "duplicated frames refused by the replay window: {replays}"
    );
}

#[test]
fn same_seed_same_run_other_seed_other_run() {
    let run = |seed| {
        let mut sim = sim(&faulty(seed, 0.2, 0.05, 0.05, 0.05));
        let mut app = Transfer::new(50).with_telemetry(200);
        sim.run_until(30_000, &mut app);
        (
            sim.a.stats(),
            sim.b.stats(),
            sim.a_to_b.stats(),
            app.finished_at,
        )
    };
    assert_eq!(run(21), run(21));
    assert_ne!(run(21), run(22));
}

/// Heartbeats carry the sender's link statistics to the peer.
#[test]
fn heartbeats_report_the_peers_link_stats() {
    use shared_msgs::linksim::{Side, SimApp};
    use shared_msgs::session::{Event, Session};
    struct Watch(Option<shared_msgs::LinkStats>);
    impl SimApp<WINDOW> for Watch {
        fn on_event(&mut self, side: Side, _: u64, e: Event, _: &mut Session<WINDOW>) {
            if let (Side::A, Event::PeerHeartbeat(hb)) = (side, e) {
                self.0 = Some(hb.stats);
            }
        }
    }
    let mut sim = sim(&faulty(3, 0.2, 0.0, 0.0, 0.0));
    let mut w = Watch(None);
    sim.run_until(20_500, &mut w);
    let reported = w.0.unwrap_or_default();
    let actual = sim.b.stats().link;
    // The last heartbeat left B at most one interval ago.
    assert!(reported.frames_sent > 10 && reported.frames_sent <= actual.frames_sent);
    assert!(reported.frames_received > 5);
    assert!(
        reported.loss_permille > 50,
        "20 % loss is visible: {reported:?}"
    );
}

/// Only the return path is bad (acks and results lost four times in five:
/// half the time is no longer enough to lose an ack and its echo often): the
/// forward stream still completes exactly once, without lost-ack confusion.
#[test]
fn lossy_ack_path_only() {
    let forward = FaultConfig::radio_57600(8);
    let back = faulty(9, 0.8, 0.0, 0.0, 0.0);
    let mut sim: Sim =
        shared_msgs::linksim::LinkSim::new(0, base(1, 0), agent(1, 0), forward, back);
    let mut app = Transfer::new(80);
    assert!(sim.run_until(DEADLINE_MS, &mut app));
    app.assert_exactly_once_in_order();
    assert!(
        sim.b.stats().duplicates > 0,
        "lost acks caused retransmissions the receiver suppressed"
    );
}

/// Bulk transfers of `n` typical macro-actions from an established session,
/// one per seed, at frame loss `loss` both ways: what they cost in work.
fn bulk(
    loss: f32,
    seeds: std::ops::Range<u64>,
    n: u32,
) -> Vec<shared_msgs::linksim::GoodputReport> {
    bulk_with::<WINDOW>(loss, seeds, n)
}

/// [`bulk`] with a window of `W`.
fn bulk_with<const W: usize>(
    loss: f32,
    seeds: std::ops::Range<u64>,
    n: u32,
) -> Vec<shared_msgs::linksim::GoodputReport> {
    use shared_msgs::linksim::{bulk_transfer, establish};
    seeds
        .map(|seed| {
            let mut sim = sim_with::<W>(&faulty(seed, loss, 0.0, 0.0, 0.0));
            assert!(establish(&mut sim, DEADLINE_MS), "no session (seed {seed})");
            let r = bulk_transfer(&mut sim, &action(1), n, DEADLINE_MS);
            assert!(r.finished && r.delivered == n, "seed {seed}: {r:?}");
            r
        })
        .collect()
}

/// Loss-free: no retransmission at all, one frame per message plus the
/// heartbeats, and the line kept busy (simulated time: the payload share of
/// the line rate is what framing allows, no idle gaps from the window).
#[test]
fn a_loss_free_bulk_transfer_retransmits_nothing_and_keeps_the_line_busy() {
    for r in bulk(0.0, 0..3, 120) {
        assert_eq!((r.retransmits, r.spurious, r.timeouts), (0, 0, 0), "{r:?}");
        let heartbeats = r.elapsed_ms / 1_000 + 2;
        assert!(
            u64::from(r.frames_sent) <= 120 + heartbeats,
            "{} frames for 120 messages: {r:?}",
            r.frames_sent
        );
        // Wire bytes A sent over the simulated time: the line (5760 B/s) was
        // busy at least 95 % of the transfer.
        let busy = r.wire_bytes as f64 / (r.elapsed_ms as f64 * 5.76);
        assert!(busy > 0.95, "line busy {busy:.3}: {r:?}");
    }
}

/// At 10 % loss both ways the retransmissions are the lost frames, not
/// more: none is spurious (the ack of a stalled sender is echoed), each
/// message costs about 1/(1 − p) transmissions, and the goodput (simulated
/// time) stays within 10 % of the limit `(1 − p) × loss-free` for these small
/// (72-byte) messages (the bench's 101-byte ones: see ARCHITECTURE.md).
#[test]
fn ten_percent_loss_costs_only_the_lost_frames() {
    let rate = |rs: &[shared_msgs::linksim::GoodputReport]| {
        rs.iter().map(|r| r.payload_bytes_per_s()).sum::<f64>() / rs.len() as f64
    };
    let clean = rate(&bulk(0.0, 0..4, 150));
    let lossy = bulk(0.1, 0..4, 150);
    let spurious: u32 = lossy.iter().map(|r| r.spurious).sum();
    let retransmits: u32 = lossy.iter().map(|r| r.retransmits).sum();
    assert!(
        spurious <= 1,
        "{spurious} spurious retransmissions: {lossy:?}"
    );
    // 4 × 150 messages at p = 0.1: 600 × p/(1 − p) ≈ 67 expected.
    assert!(
        (40..=100).contains(&retransmits),
        "{retransmits}: {lossy:?}"
    );
    let share = rate(&lossy) / (0.9 * clean);
    assert!(share >= 0.9, "{share:.3} of the limit");
}

/// At 30 % loss both ways: few spurious retransmissions (the protocol
/// before these changes made 11–12 per 300-message transfer of the bench).
#[test]
fn thirty_percent_loss_keeps_spurious_retransmissions_rare() {
    let lossy = bulk(0.3, 0..3, 150);
    let spurious: u32 = lossy.iter().map(|r| r.spurious).sum();
    assert!(spurious <= 9, "{spurious} spurious in 3 runs: {lossy:?}");
    for r in &lossy {
        assert!(r.retransmits >= 150 * 3 / 10, "{r:?}");
        assert!(r.fast_retransmits > 0 && r.timeouts > 0, "{r:?}");
    }
}

/// Mean goodput (simulated time) of [`bulk_with`] and its spurious retransmissions.
fn goodput<const W: usize>(loss: f32, n: u32) -> (f64, u32) {
    let rs = bulk_with::<W>(loss, 0..4, n);
    let rate = rs.iter().map(|r| r.payload_bytes_per_s()).sum::<f64>() / rs.len() as f64;
    (rate, rs.iter().map(|r| r.spurious).sum())
}

/// The deployed window is sized to the recovery time at 30 % loss (the
/// bandwidth-delay product plus about two round trips), where the window of
/// 8 deployed before stalled: at 30 % loss it gains more than 10 % of the
/// limit `(1 − p) × loss-free` over 8 and makes fewer spurious
/// retransmissions; loss-free the window changes nothing. (These 72-byte
/// messages: 8 → 0.78, 16 → 0.90, 32 → 0.94 of the limit; the bench's
/// 101-byte ones reach 0.95 with 16, BENCHMARKS.md.)
#[test]
fn the_deployed_window_recovers_what_a_window_of_8_lost_to_stalls() {
    const N: u32 = 200;
    let (clean, _) = goodput::<WINDOW>(0.0, N);
    assert_eq!(goodput::<8>(0.0, N).0, clean, "loss-free: same goodput");
    let share = |rate: f64| rate / (0.7 * clean);
    let (deployed, spurious) = goodput::<WINDOW>(0.3, N);
    let (eight, spurious_eight) = goodput::<8>(0.3, N);
    let (deployed, eight) = (share(deployed), share(eight));
    assert!(deployed >= eight + 0.1, "{deployed:.3} vs {eight:.3}");
    assert!(deployed >= 0.88, "{deployed:.3} of the limit");
    assert!(spurious < spurious_eight, "{spurious} vs {spurious_eight}");
}
