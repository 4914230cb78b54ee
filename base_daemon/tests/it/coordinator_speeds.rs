//! Learned traversal speeds in the coordinator: agents that drive slower than
//! their mission's `speed_mps` are planned with their effective speed once
//! they have reported a drive (and not with `SpeedModel::Nominal`), the
//! estimate comes only from journaled results (a resumed coordinator has the
//! same one), and a failed macro is no evidence of pace.

use base_core::coordinator::{Coordinator, CoordinatorConfig};
use base_core::graph::Mission;
use base_core::planner::baseline::Baseline;
use base_core::speeds::{PRIOR_M, SpeedModel};
use base_core::station::Output;
use shared_msgs::{Failure, FailureReason, Outcome};

use crate::support::exec::Weather;
use crate::support::harness::{Harness, sim_config};
use crate::support::{graph, mission};

/// Two agents leave S together; `b` reaches its goal first, which interrupts
/// `a` at N, so `a` is planned again after one drive.
fn diamond() -> Mission {
    let g = graph(
        &[
            ("S", 0.0, 0.0),
            ("N", 50.0, 50.0),
            ("E", 100.0, 0.0),
            ("T", 30.0, 0.0),
        ],
        &[(0, 1, 0.0), (1, 2, 0.0), (0, 3, 0.0)],
    );
    mission("diamond", g, &[("a", 2.0, 0, 2), ("b", 1.0, 0, 3)])
}

/// The diamond mission, all open, planned by the baseline under `config`.
fn baseline_harness(config: CoordinatorConfig) -> Harness {
    let m = diamond();
    let weather = Weather::all_open(&m.graph);
    Harness::new(m, Box::new(Baseline), weather, config)
}

/// Runs the mission with every scripted agent at `fraction` of its nominal speed.
fn run(model: SpeedModel, fraction: f64) -> Harness {
    let mut h = baseline_harness(CoordinatorConfig {
        speeds: model,
        ..sim_config()
    });
    for a in &mut h.agents {
        a.speed *= fraction;
    }
    assert!(h.run(100), "the mission completes");
    h
}

/// Agent `a`'s planned speed in every plan job, in order.
fn planned_speeds(h: &Harness) -> Vec<f64> {
    h.actions
        .iter()
        .filter_map(|o| match o {
            Output::Plan(job) => job
                .agents
                .first()
                .filter(|v| !v.finished)
                .map(|v| v.spec.speed_mps),
            _ => None,
        })
        .collect()
}

#[test]
fn a_slow_agent_is_planned_with_its_learned_speed() {
    let h = run(SpeedModel::Learned, 0.5);
    let speeds = planned_speeds(&h);
    assert!(speeds.len() >= 2, "a is planned twice: {speeds:?}");
    assert_eq!(
        speeds[0], 2.0,
        "the first plan knows only the mission's speed"
    );
    // After 70.7 m at 1 m/s: (25 + 70.7) / (25/2 + 70.7) = 1.150 m/s.
    let d = 50.0_f64.hypot(50.0);
    let expect = (PRIOR_M + d) / (PRIOR_M / 2.0 + d / 1.0);
    assert!(
        (speeds[1] - expect).abs() < 0.01,
        "second plan: {} m/s, expected {expect:.3}",
        speeds[1]
    );
    let s = h.coord().summary();
    assert!(s.agents[0].speed.samples() >= 2);
    assert!(s.agents[0].speed.speed_mps() < speeds[1]);
    assert!(s.agents[1].speed.speed_mps() < 1.0);
    assert!(
        s.to_string().contains("effective speed"),
        "the summary says it: {s}"
    );
}

#[test]
fn the_nominal_model_keeps_the_missions_speeds() {
    let h = run(SpeedModel::Nominal, 0.5);
    let speeds = planned_speeds(&h);
    assert!(speeds.len() >= 2);
    assert!(speeds.iter().all(|&v| v == 2.0), "{speeds:?}");
    // The estimate is still kept (and reported), only not planned with.
    assert!(h.coord().summary().agents[0].speed.speed_mps() < 2.0);
}

#[test]
fn an_agent_at_its_nominal_speed_keeps_it() {
    let h = run(SpeedModel::Learned, 1.0);
    for a in h.coord().summary().agents {
        assert!(
            (a.speed.factor() - 1.0).abs() < 1e-3,
            "{}: {}",
            a.name,
            a.speed.factor()
        );
    }
}

#[test]
fn a_resumed_coordinator_has_the_learned_speeds() {
    let h = run(SpeedModel::Learned, 0.5);
    let m = diamond();
    let config = CoordinatorConfig {
        speeds: SpeedModel::Learned,
        ..sim_config()
    };
    let resumed = Coordinator::open(m, "baseline", config, &h.journal, h.now).unwrap();
    let (live, back) = (h.coord().summary(), resumed.summary());
    for (a, b) in live.agents.iter().zip(&back.agents) {
        assert_eq!(a.speed, b.speed, "{}", a.name);
        assert!(a.speed.samples() > 0);
    }
}

#[test]
fn a_failed_macro_is_no_evidence_of_pace() {
    let m = diamond();
    let mut h = Harness::new(
        m.clone(),
        Box::new(Baseline),
        Weather::all_open(&m.graph),
        sim_config(),
    );
    let (_, mut res) = h.finish_of(0).expect("a is driving");
    res.outcome = Outcome::Failed;
    res.failure = Some(Failure {
        reason: FailureReason::Stalled,
        edge: None,
    });
    res.elapsed_ms = 1_000_000;
    h.finish_agent(0, res);
    let a = h.coord().summary().agents[0].speed;
    assert_eq!(a.samples(), 0);
    assert_eq!(a.speed_mps(), 2.0);
}

#[test]
fn speed_priors_are_journaled_planned_with_and_kept_on_resume() {
    use base_core::coordinator::Record;
    use base_core::speeds::SpeedPrior;
    let m = diamond();
    let prior = SpeedPrior {
        speed_mps: 1.2,
        weight_m: 400.0,
    };
    let mut h = baseline_harness(CoordinatorConfig {
        speed_priors: vec![Some(prior)],
        ..sim_config()
    });
    assert!(matches!(h.journal[0], Record::Started { .. }));
    assert_eq!(
        h.journal[1],
        Record::SpeedPriors {
            priors: vec![(Coordinator::agent_id(0), prior)]
        }
    );
    assert_eq!(planned_speeds(&h)[0], 1.2, "the first plan uses the prior");
    assert!(h.run(100));
    // Resumed with no priors configured, the journal's are kept.
    let resumed = Coordinator::open(m, "baseline", sim_config(), &h.journal, h.now).unwrap();
    let (live, back) = (h.coord().summary(), resumed.summary());
    assert_eq!(live.agents[0].speed.prior(), prior);
    assert_eq!(back.agents[0].speed, live.agents[0].speed);
    assert_eq!(back.agents[1].speed.prior().speed_mps, 1.0, "b had none");
}
