//! Faults on the timeline: a 30 s link outage of the husky, a 50 m
//! GPS glitch on the scout, a reboot of either robot mid-macro-action
//! (executor restored from its NV store), a husky motor stall and a scout GPS
//! dropout — all on the Fig. 1 mission with the shortcut blocked, collaborative
//! planner. Each mission must still complete with a consistent result: every
//! robot in its goal region, the blocked edge known blocked in the final
//! belief, every route a walk on the graph, a finite makespan, and no command
//! executed twice (the husky drives the detour exactly once: route and graph
//! distance are those of one pass).
//!
//! The scenario files are `examples/scenarios/*.toml`; each test also checks
//! from the event log that its fault struck while a macro-action was running.

use crate::support::{agent, assert_mission_consistent, belief_of, run, scenario, setup_of};
use hil_sim::lockstep::RunReport;
use hil_sim::scenario::FaultKind;
use hil_sim::setup::{Setup, edge_by_name};

const SHORTCUT: &str = "N1-N2";
/// The husky's known detour, driven once.
const DETOUR: [&str; 5] = ["SH", "W1", "W2", "W3", "GH"];

/// Simulated time of an event line (`"  123.45 s  …"`).
fn event_time(line: &str) -> Option<f64> {
    line.split_whitespace().next()?.parse().ok()
}

/// The command id of an event line that names one (`… #12 …`).
fn event_command(line: &str) -> Option<u32> {
    let rest = line.split_once('#')?.1;
    rest.split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}

/// Panics unless a macro-action (not a Wait) sent to `who` before `t_s` had its
/// result reported only after `t_s`: the fault struck mid-macro-action.
fn assert_mid_macro_action(r: &RunReport, who: &str, t_s: f64) {
    let log = r.events.join("\n");
    let sent = format!("base → {who}: #");
    let back = format!("{who} → base: #");
    let (cmd, at) = r
        .events
        .iter()
        .rev()
        .filter(|e| e.contains(&sent) && !e.contains("interrupt") && !e.contains("Wait"))
        .filter_map(|e| Some((event_command(e)?, event_time(e)?)))
        .find(|(_, t)| *t <= t_s)
        .unwrap_or_else(|| panic!("no macro-action was sent to {who} before {t_s} s:\n{log}"));
    let done = r
        .events
        .iter()
        .filter(|e| e.contains(&back) && event_command(e) == Some(cmd))
        .filter_map(|e| event_time(e))
        .next()
        .unwrap_or_else(|| panic!("{who} never reported command #{cmd}:\n{log}"));
    assert!(
        at <= t_s && t_s < done,
        "{who}'s command #{cmd} ran {at}–{done} s, not across the fault at {t_s} s:\n{log}"
    );
}

/// Sum of the graph lengths of the edges along `route`, m.
fn route_length(setup: &Setup, route: &[String]) -> f64 {
    let g = setup.graph();
    route
        .windows(2)
        .map(|w| {
            let e = edge_by_name(g, &format!("{}-{}", w[0], w[1])).expect("route is a walk");
            g.edges[e].length_m
        })
        .sum()
}

/// Runs the scenario `file`, checks that it holds a fault of `kind` and that
/// the mission is consistent; returns the setup, the report and the fault time.
fn run_fault(file: &str, kind: FaultKind) -> (Setup, RunReport, f64) {
    let sc = scenario(&format!("examples/scenarios/{file}"));
    let at = sc
        .faults
        .iter()
        .find(|f| f.kind == kind)
        .map(|f| f.at_s)
        .unwrap_or_else(|| panic!("{file} has no {kind:?} fault"));
    let setup = setup_of(sc);
    let r = run(&setup, "collab");
    assert_mission_consistent(&setup, &r);
    assert_eq!(
        belief_of(&setup, &r, SHORTCUT),
        "blocked",
        "{file}: final belief"
    );
    for a in &r.agents {
        let walked = route_length(&setup, &a.route);
        assert!(
            (walked - a.graph_distance_m).abs() < 0.5,
            "{file}: {} route {:?} is {walked:.1} m but the base counted {:.1} m",
            a.id,
            a.route,
            a.graph_distance_m
        );
    }
    (setup, r, at)
}

/// The husky drove the detour exactly once.
fn assert_single_detour(file: &str, r: &RunReport) {
    assert_eq!(
        agent(r, "husky").route,
        DETOUR,
        "{file}: husky route (a repeated command would drive part of it twice)"
    );
}

#[test]
fn link_outage_of_30_s_mid_macro_action() {
    let file = "link_outage.toml";
    let (setup, r, at) = run_fault(file, FaultKind::LinkOutage);
    assert_mid_macro_action(&r, "husky", at);
    assert_single_detour(file, &r);
    assert!(
        r.radio_dropped > 0,
        "the outage dropped no frames (dropped {})",
        r.radio_dropped
    );
    // The scout finishes during the outage: the base's interrupt to the husky
    // is sent into the dead link, and the husky's answer comes only after it.
    let end = at
        + setup
            .scenario
            .faults
            .iter()
            .find(|f| f.kind == FaultKind::LinkOutage)
            .map_or(0.0, |f| f.duration_s);
    let log = r.events.join("\n");
    let (cmd, _) = r
        .events
        .iter()
        .filter(|e| e.contains("base → husky: interrupt"))
        .filter_map(|e| Some((event_command(e)?, event_time(e)?)))
        .find(|(_, t)| (at..end).contains(t))
        .unwrap_or_else(|| panic!("no interrupt to the husky during the outage:\n{log}"));
    let answered = r
        .events
        .iter()
        .filter(|e| e.contains("husky → base") && event_command(e) == Some(cmd))
        .find_map(|e| event_time(e))
        .unwrap_or_else(|| panic!("the husky never answered interrupt #{cmd}:\n{log}"));
    assert!(
        answered >= end,
        "husky answered #{cmd} at {answered} s, inside the outage ending at {end} s"
    );
}

#[test]
fn gps_glitch_of_50_m_on_the_scout() {
    let file = "gps_glitch.toml";
    let (_, r, at) = run_fault(file, FaultKind::GpsGlitch);
    assert_mid_macro_action(&r, "jackal", at);
    assert_single_detour(file, &r);
    let jackal = agent(&r, "jackal");
    assert_eq!(
        jackal.route,
        ["SJ", "N2", "SJ", "GJ"],
        "{file}: the scout should still sense at N2 and go to its goal"
    );
    // The glitch's effect on the estimator: the jumped fixes are refused as
    // outliers until `relocate_after` consistent ones make it believe the jump
    // (3 s of glitch is long enough), and when the glitch ends the true fixes
    // are refused in turn until it relocates back: two relocations, and at
    // least `relocate_after` refusals each way. An unglitched run refuses none.
    let after =
        u32::from(agent_fw::perception::estimator::EstimatorConfig::default().relocate_after);
    let on = jackal.onboard;
    assert_eq!(on.gps_relocations, 2, "{file}: {on:?}");
    assert!(on.gps_rejected >= 2 * after, "{file}: {on:?}");
    let calm = crate::support::run(&setup_of(scenario("examples/fig1/demo.toml")), "collab");
    assert_eq!(agent(&calm, "jackal").onboard.gps_rejected, 0);
}

#[test]
fn reboot_mid_macro_action_resumes_from_nv_store() {
    let file = "reboot.toml";
    let (_, r, at) = run_fault(file, FaultKind::Reboot);
    assert_mid_macro_action(&r, "jackal", at);
    assert_single_detour(file, &r);
}

/// The heavy vehicle reboots while driving its detour: it has to re-learn its
/// heading from motion at its 0.25 m/s cruise speed (the estimator's speed gates
/// scale with the vehicle's top speed) and resume from its NV store.
#[test]
fn heavy_vehicle_reboot_mid_detour_resumes() {
    let file = "reboot_husky.toml";
    let (_, r, at) = run_fault(file, FaultKind::Reboot);
    assert_mid_macro_action(&r, "husky", at);
    assert_single_detour(file, &r);
}

#[test]
fn motor_stall_and_gps_dropout() {
    let file = "motor_stall_dropout.toml";
    let (_, r, at) = run_fault(file, FaultKind::MotorStall);
    assert_mid_macro_action(&r, "husky", at);
    assert_single_detour(file, &r);
    // The stall's effect: a stalled navigation attempt, retried at an
    // alternative goal (goal adjustment), and the macro-action still done.
    let husky = agent(&r, "husky").onboard;
    assert!(
        husky.nav.stalled >= 1,
        "{file}: no stalled attempt: {husky:?}"
    );
    assert!(husky.nav.retries >= 1, "{file}: no retry: {husky:?}");
    let sc = scenario(&format!("examples/scenarios/{file}"));
    let dropout = sc
        .faults
        .iter()
        .find(|f| f.kind == FaultKind::GpsDropout)
        .map(|f| f.at_s)
        .expect("the scenario has a GPS dropout");
    assert_mid_macro_action(&r, "jackal", dropout);
}

/// A GPS dropout far longer than the estimator trusts dead reckoning: 30 s
/// after the last fix its health is `Lost`, and the scout stops where it is
/// (mid-edge, not at the next node); 30 s later (the executor's grace period)
/// its macro-action fails with `EstimatorUnhealthy`, naming no edge, and the
/// base replans. When the fixes return, the scout drives on and the mission
/// completes as before.
#[test]
fn a_long_gps_dropout_stops_the_scout_and_fails_its_macro_action_as_estimator_unhealthy() {
    const AT_S: f64 = 5.0;
    const DROPOUT_S: f64 = 70.0;
    let mut sc = scenario("examples/fig1/demo.toml");
    sc.faults.push(hil_sim::scenario::FaultSpec {
        at_s: AT_S,
        duration_s: DROPOUT_S,
        agent: "jackal".into(),
        kind: FaultKind::GpsDropout,
        de: None,
        dn: None,
    });
    let setup = setup_of(sc);
    let r = run(&setup, "collab");
    let log = r.events.join("\n");
    let failed: Vec<f64> = r
        .events
        .iter()
        .filter(|e| e.contains("jackal → base: #") && e.contains("failure EstimatorUnhealthy"))
        .filter_map(|e| event_time(e))
        .collect();
    let [t_fail] = failed[..] else {
        panic!("expected one EstimatorUnhealthy failure of the jackal, got {failed:?}:\n{log}");
    };
    // Lost 30 s after the last fix (one before the dropout), failed 30 s later
    // (+ radio and tick slack).
    let lost_s = AT_S + 30.0;
    assert!(
        (lost_s + 29.0..lost_s + 32.0).contains(&t_fail),
        "failed at {t_fail} s:\n{log}"
    );
    // Standing still while lost (after a second to brake).
    let track = &agent(&r, "jackal").trajectory;
    let held: Vec<_> = track
        .iter()
        .filter(|p| p.t_s >= lost_s + 1.5 && p.t_s <= t_fail - 0.2)
        .collect();
    assert!(held.len() >= 10, "track samples while held: {}", held.len());
    let first = held[0].enu;
    let moved = held
        .iter()
        .map(|p| (p.enu.0 - first.0).hypot(p.enu.1 - first.1))
        .fold(0.0, f64::max);
    assert!(moved < 0.2, "the scout moved {moved} m on a lost estimate");
    // Mid-edge, not at a node: it stopped where the estimate was lost.
    let g = setup.graph();
    let nearest_node_m = g
        .nodes
        .iter()
        .map(|n| (n.enu.0 - first.0).hypot(n.enu.1 - first.1))
        .fold(f64::INFINITY, f64::min);
    assert!(nearest_node_m > 3.0, "held {nearest_node_m} m from a node");
    // The failure names no edge: nothing became suspect or blocked because of it.
    assert!(
        !log.contains("jackal: macro-action failed"),
        "an edge was blamed:\n{log}"
    );
    assert_mission_consistent(&setup, &r);
}
