//! Agent reboots in the middle of a two-way transfer over a faulty link.
//!
//! Properties (per DESIGN.md, exactly-once across reboots is the
//! application's, by command id; the session guarantees no loss and
//! exactly-once in order per peer incarnation):
//! - the new agent's stream reaches the base exactly once, in order, after
//!   the base's `PeerRestarted` event;
//! - every message the base sent reaches the old or the new agent (none lost,
//!   also those only selectively acknowledged by the old one), in order per
//!   incarnation;
//! - no stall: everything completes.

use crate::support::session::*;
use proptest::prelude::*;
use shared_msgs::fault::FaultConfig;
use shared_msgs::linksim::Side;

fn reboot_run(seed: u64, loss: f32, dup: f32, reorder: f32, corrupt: f32, reboot_at: u64) {
    let faults = FaultConfig {
        loss,
        duplicate: dup,
        reorder,
        corrupt,
        ..FaultConfig::radio_57600(seed)
    };
    let n = 20;
    let mut sim = sim(&faults);
    // Telemetry keeps the app running until the deadline (done() stays false).
    let mut app = Transfer::new(n).with_telemetry(100_000);
    sim.run_until(reboot_at, &mut app);
    let old_agent_got = std::mem::take(&mut app.delivered[1]);
    let now = sim.now();
    let base_had_session = sim.a.is_established();
    sim.replace(Side::B, agent(2, now));
    app.sent[1] = 0;
    let base_got_before = app.delivered[0].len();
    // Run in 5 s steps until both streams are complete (or 10 min: then the asserts say why).
    let complete = |app: &Transfer| {
        let mut all: Vec<u32> = old_agent_got
            .iter()
            .chain(&app.delivered[1])
            .copied()
            .collect();
        all.sort_unstable();
        all.dedup();
        all.len() == n as usize
            && app.delivered[0][base_got_before..].ends_with(&(0..n).collect::<Vec<_>>())
    };
    while sim.now() < reboot_at + 600_000 && !complete(&app) {
        let next = sim.now() + 5_000;
        sim.run_until(next, &mut app);
    }

    // Base: the old agent's tail (increasing), then the new agent's 0..n exactly.
    let got = &app.delivered[0][base_got_before..];
    let split = got.len().saturating_sub(n as usize);
    assert_eq!(
        got[split..],
        (0..n).collect::<Vec<_>>()[..],
        "seed {seed}: {got:?}"
    );
    assert!(
        got[..split].windows(2).all(|w| w[0] < w[1]),
        "seed {seed}: {got:?}"
    );
    // The base saw the new agent's session replace the old one exactly once.
    // If the reboot came before the base had confirmed the old agent's
    // session, the new one may be its first (no restart), or replace the old
    // one that late frames of the old agent confirmed after all.
    let new_session = sim.b.session_id().expect("the new agent has a session");
    let restarts = &app.restarts[0];
    assert!(
        restarts.iter().all(|s| *s == new_session) && restarts.len() <= 1,
        "seed {seed}: {restarts:?}"
    );
    assert!(
        !base_had_session || restarts.len() == 1,
        "seed {seed}: {restarts:?}"
    );
    // Agent: nothing lost across the two incarnations, in order within each.
    let new_agent_got = &app.delivered[1];
    assert!(
        new_agent_got.windows(2).all(|w| w[0] < w[1]),
        "seed {seed}: {new_agent_got:?}"
    );
    let mut all: Vec<u32> = old_agent_got.iter().chain(new_agent_got).copied().collect();
    all.sort_unstable();
    all.dedup();
    assert_eq!(all, (0..n).collect::<Vec<_>>(), "seed {seed}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn reboot_mid_transfer_loses_nothing(
        seed in any::<u64>(),
        loss in 0.0f32..=0.3,
        dup in 0.0f32..=0.1,
        reorder in 0.0f32..=0.2,
        corrupt in 0.0f32..=0.1,
        reboot_at in 100u64..3_000,
    ) {
        reboot_run(seed, loss, dup, reorder, corrupt, reboot_at);
    }
}

/// The two races found while building the session, pinned: (1) the base's
/// acks for the old agent's numbering must not acknowledge the new agent's
/// messages (initial rseq per session); (2) messages the old agent buffered out
/// of order (selectively acked) must be resent to the new one (no SACK reneging loss).
#[test]
fn known_reboot_races() {
    for seed in [1u64, 14, 26] {
        let r =
            |k: u64| ((seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> k) & 0xffff) as f32 / 65535.0;
        reboot_run(
            seed,
            0.3 * r(0),
            0.1 * r(16),
            0.2 * r(32),
            0.1 * r(48),
            100 + seed % 3000,
        );
    }
}
