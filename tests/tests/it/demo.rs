//! The README's main job, asserted: the paper's Fig. 1 mission run in the loop
//! (`examples/fig1/demo.toml`), collaborative against non-collaborative, on
//! several seeds (GPS/IMU/LIDAR noise, radio loss and planner rollouts all
//! change with the seed; the weather — shortcut N1–N2 blocked — does not).
//!
//! Expected behaviour (paper Fig. 1 / Table I): in the collaborative
//! run the scout (jackal) diverts to N2 and senses the shortcut while the heavy
//! vehicle (husky) waits at its start, then both go to their goals; in the
//! baseline the husky drives to N1, finds the shortcut blocked and backtracks;
//! the collaborative makespan is lower. Also: the same seed gives the same
//! report byte for byte, and another seed a different trajectory.
//!
//! Runs are shared between the tests of this file through [`cached`], so each
//! (seed, weather, planner) is simulated once.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use crate::support::{
    agent, assert_mission_consistent, belief_of, events_with, first_visit, node_enu, run,
    setup_with, wait_near,
};
use hil_sim::lockstep::RunReport;
use hil_sim::setup::{Setup, edge_by_name, edge_name};

const DEMO: &str = "examples/fig1/demo.toml";
const SHORTCUT: &str = "N1-N2";
/// The husky must have waited at its start at least this long for the scout's
/// observation: the graph model gives the scout 18.5 s to N2 (37.0 m at 2.0 m/s;
/// examples/fig1/README.md); in the loop it stops at the rim of N2's 3 m goal
/// region, 34 m at cruise speed, ≥ 17 s.
const MIN_HUSKY_WAIT_S: f64 = 15.0;
/// … and at most this long (issue #18: the scout cruises at its 2.0 m/s, so the
/// wait is the graph model's 18.5 s plus what the loop adds — the first plan
/// ~1.2 s, the scout's acceleration ~4 s, braking, the radio —: seed 7 measured
/// 22.6 s; a scout held at ~1.1 m/s made it ~35 s).
const MAX_HUSKY_WAIT_S: f64 = 28.0;
/// The wait the planner plans: the scout's 37.0 m to N2 at 2.0 m/s.
const GRAPH_MODEL_WAIT_S: f64 = 18.5;
/// "At SH": within the 3 m goal region plus the estimator's error.
const AT_NODE_M: f64 = 4.0;
/// In the good weather (shortcut open) collaboration costs the husky its wait for
/// the scout's observation (18.5 s at cruise speed by hand, ~23 s in the loop;
/// seed 7 measured collab 457.7 s against baseline 434.7 s). Collaboration may be
/// worse than the baseline by at most this much there.
const OPEN_WEATHER_MARGIN_S: f64 = 30.0;

type Key = (u64, bool, &'static str);
type Slot = Arc<OnceLock<(Arc<Setup>, RunReport)>>;

/// The run of `planner` on the demo with `seed`, shortcut blocked or open;
/// simulated once per key and shared between the tests of this file.
fn cached(seed: u64, blocked: bool, planner: &'static str) -> (Arc<Setup>, RunReport) {
    static CACHE: OnceLock<Mutex<HashMap<Key, Slot>>> = OnceLock::new();
    let slot = {
        let mut map = CACHE
            .get_or_init(Default::default)
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        map.entry((seed, blocked, planner)).or_default().clone()
    };
    slot.get_or_init(|| {
        let weather: &[&str] = if blocked { &[SHORTCUT] } else { &[] };
        let setup = setup_with(DEMO, seed, Some(weather));
        let report = run(&setup, planner);
        (Arc::new(setup), report)
    })
    .clone()
}

/// The observation label of the shortcut as the event log writes it.
fn shortcut_label(setup: &Setup) -> String {
    let e = edge_by_name(setup.graph(), SHORTCUT).expect("the shortcut exists");
    edge_name(setup.graph(), e)
}

/// Collaborative run, shortcut blocked: scout senses, husky waits, detour.
fn check_collab_blocked(seed: u64) -> f64 {
    let (setup, r) = cached(seed, true, "collab");
    assert_mission_consistent(&setup, &r);
    let log = r.events.join("\n");
    let jackal = agent(&r, "jackal");
    let husky = agent(&r, "husky");

    // The scout visits N2 (the far end of the shortcut) before its goal.
    let n2 = first_visit(&jackal.route, "N2");
    let gj = jackal.route.iter().rposition(|n| n == "GJ");
    assert!(
        matches!((n2, gj), (Some(a), Some(b)) if a < b),
        "seed {seed}: jackal route {:?} should visit N2 before GJ",
        jackal.route
    );
    // The scout's report carries the observation "shortcut BLOCKED".
    let label = shortcut_label(&setup);
    let seen = events_with(&r, &format!("{label} BLOCKED"));
    assert!(
        seen.iter().any(|e| e.contains("jackal → base")),
        "seed {seed}: no jackal result saw {label} blocked:\n{log}"
    );
    assert!(
        events_with(&r, "husky → base")
            .iter()
            .all(|e| !e.contains(&label)),
        "seed {seed}: the husky should never sense the shortcut itself:\n{log}"
    );
    // The husky waits at SH for it, never goes to N1, and takes the detour.
    let sh = node_enu(setup.graph(), "SH");
    let waited = wait_near(husky, sh, AT_NODE_M);
    assert!(
        (MIN_HUSKY_WAIT_S..=MAX_HUSKY_WAIT_S).contains(&waited),
        "seed {seed}: husky waited {waited:.1} s at SH, not in \
         [{MIN_HUSKY_WAIT_S}, {MAX_HUSKY_WAIT_S}] s (waits {:?})",
        husky.waits
    );
    // The paper's Table I reports the planned wait: the scout's drive to N2 in
    // the graph model (18.5 s), and the measured one covers it.
    assert!(
        (husky.planned_wait_s - GRAPH_MODEL_WAIT_S).abs() < 0.5,
        "seed {seed}: planned wait {} s",
        husky.planned_wait_s
    );
    assert!(husky.wait_s >= husky.planned_wait_s, "seed {seed}");
    assert!(
        first_visit(&husky.route, "N1").is_none(),
        "seed {seed}: husky route {:?} visits N1",
        husky.route
    );
    assert_eq!(
        husky.route,
        ["SH", "W1", "W2", "W3", "GH"],
        "seed {seed}: husky should take the known detour"
    );
    assert_eq!(belief_of(&setup, &r, SHORTCUT), "blocked", "seed {seed}");
    r.makespan_s.unwrap_or(f64::INFINITY)
}

/// Baseline run, shortcut blocked: husky drives to N1, senses, backtracks.
fn check_baseline_blocked(seed: u64) -> f64 {
    let (setup, r) = cached(seed, true, "baseline");
    assert_mission_consistent(&setup, &r);
    let husky = agent(&r, "husky");
    assert_eq!(
        husky.route.get(..3),
        Some(&["SH".to_string(), "N1".into(), "SH".into()][..]),
        "seed {seed}: husky route {:?} should go SH→N1 and back",
        husky.route
    );
    assert!(
        first_visit(&husky.route, "N2").is_none(),
        "seed {seed}: husky crossed the blocked shortcut: {:?}",
        husky.route
    );
    let label = shortcut_label(&setup);
    assert!(
        events_with(&r, &format!("{label} BLOCKED"))
            .iter()
            .any(|e| e.contains("husky → base")),
        "seed {seed}: the husky should discover the blockage itself:\n{}",
        r.events.join("\n")
    );
    assert_eq!(
        agent(&r, "jackal").route,
        ["SJ", "GJ"],
        "seed {seed}: the baseline scout goes straight to its goal"
    );
    assert_eq!(belief_of(&setup, &r, SHORTCUT), "blocked", "seed {seed}");
    r.makespan_s.unwrap_or(f64::INFINITY)
}

fn check_seed(seed: u64) {
    let collab = check_collab_blocked(seed);
    let baseline = check_baseline_blocked(seed);
    assert!(
        collab < baseline,
        "seed {seed}: collaborative makespan {collab} s should beat the baseline's {baseline} s"
    );
}

#[test]
fn shortcut_blocked_seed_7_collaboration_pays() {
    check_seed(7);
}

#[test]
fn shortcut_blocked_seed_8_collaboration_pays() {
    check_seed(8);
}

#[test]
fn shortcut_blocked_seed_9_collaboration_pays() {
    check_seed(9);
}

/// Good weather (shortcut open): both planners complete; the husky takes the
/// shortcut in both; collaboration costs at most the wait for the observation.
#[test]
fn shortcut_open_collab_completes_and_is_not_much_worse() {
    let seed = 7;
    let (setup, collab) = cached(seed, false, "collab");
    let (_, baseline) = cached(seed, false, "baseline");
    assert_mission_consistent(&setup, &collab);
    assert_mission_consistent(&setup, &baseline);
    for r in [&collab, &baseline] {
        assert_eq!(
            agent(r, "husky").route,
            ["SH", "N1", "N2", "GH"],
            "{}: the husky should take the open shortcut",
            r.planner
        );
        assert_eq!(belief_of(&setup, r, SHORTCUT), "open", "{}", r.planner);
    }
    let (c, b) = (
        collab.makespan_s.unwrap_or(f64::INFINITY),
        baseline.makespan_s.unwrap_or(f64::INFINITY),
    );
    eprintln!("open weather, seed {seed}: collab makespan {c} s, baseline {b} s");
    assert!(
        c <= b + OPEN_WEATHER_MARGIN_S,
        "open weather: collab {c} s vs baseline {b} s (margin {OPEN_WEATHER_MARGIN_S} s)"
    );
}

/// Same seed ⇒ the same report, byte for byte (a fresh run against the shared one).
#[test]
fn same_seed_gives_the_same_report_byte_for_byte() {
    let (setup, first) = cached(7, true, "collab");
    let second = run(&setup, "collab");
    let a = serde_json::to_string(&first).expect("report serialises");
    let b = serde_json::to_string(&second).expect("report serialises");
    assert!(a.len() > 1000, "suspiciously small report");
    assert!(a == b, "two runs of seed 7 differ");
}

/// Another seed ⇒ other noise ⇒ a different driven trajectory (same weather).
#[test]
fn different_seed_gives_a_different_trajectory() {
    let (_, a) = cached(7, true, "collab");
    let (_, b) = cached(8, true, "collab");
    for id in ["jackal", "husky"] {
        assert_ne!(
            agent(&a, id).trajectory,
            agent(&b, id).trajectory,
            "{id}: seeds 7 and 8 drove the same trajectory"
        );
    }
    let ja = serde_json::to_string(&a).expect("report serialises");
    let jb = serde_json::to_string(&b).expect("report serialises");
    assert_ne!(ja, jb);
}
