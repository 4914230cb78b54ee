//! The evaluation engine: determinism, bad-weather accounting, the clairvoyant
//! bound on every trial, clear errors.

use crate::planner_support::{agent, assert_never_below_clairvoyant, eval_config, graph, mission};
use base_core::eval::{EvalConfig, EvalError, EvalReport, evaluate, evaluate_with};
use base_core::plan::PlanError;
use base_core::sim::random::random_mission;

fn config(planners: &[&str], trials: usize, seed: u64) -> EvalConfig {
    EvalConfig {
        budget_ms: Some(60_000),
        threads: 2,
        ..eval_config(planners, trials, seed)
    }
}

/// The report without the wall-clock fields.
fn timeless(mut r: EvalReport) -> EvalReport {
    for p in &mut r.planners {
        p.mean_plan_ms = 0.0;
        p.max_plan_ms = 0.0;
    }
    r
}

#[test]
fn same_seed_gives_the_same_report() {
    let mut m = random_mission(12, 2, 0.6, 5);
    m.planner.rollouts = 8;
    let planners = ["collab", "baseline", "clairvoyant"];
    let a = timeless(evaluate_with(&m, &config(&planners, 12, 9), |_| {}).unwrap());
    let b = timeless(
        evaluate_with(
            &m,
            &{
                let mut c = config(&planners, 12, 9);
                c.threads = 1;
                c
            },
            |_| {},
        )
        .unwrap(),
    );
    assert_eq!(a, b, "thread count must not change the report");
    let c = timeless(evaluate_with(&m, &config(&planners, 12, 10), |_| {}).unwrap());
    assert_ne!(
        a.per_trial, c.per_trial,
        "another seed gives other weathers"
    );
}

#[test]
fn bad_weathers_are_rejected_and_counted() {
    // The only route 0-1 is blocked half the time.
    let m = mission(
        "bridge",
        graph(2, &[(0, 1, 3.0, 0.5)]),
        vec![agent("a", 1.0, 0, 1)],
        4,
    );
    let mut progress = Vec::new();
    let r = evaluate(&m, &["baseline", "clairvoyant"], 200, 1, None, |d| {
        progress.push(d)
    })
    .unwrap();
    assert_eq!(r.trials, 200);
    assert!(
        r.bad_weather_fraction > 0.4 && r.bad_weather_fraction < 0.6,
        "{}",
        r.bad_weather_fraction
    );
    assert!(
        r.per_trial.iter().all(|t| t.blocked.is_empty()),
        "good weathers only"
    );
    assert_eq!(r.planners[0].mean_makespan, 3.0);
    assert_eq!(progress.last(), Some(&200));

    let certain = mission(
        "certain",
        graph(2, &[(0, 1, 3.0, 0.0)]),
        vec![agent("a", 1.0, 0, 1)],
        4,
    );
    let r = evaluate(&certain, &["baseline"], 5, 1, None, |_| {}).unwrap();
    assert_eq!(r.bad_weather_fraction, 0.0);
}

#[test]
fn no_planner_beats_clairvoyant_on_any_trial() {
    for (nodes, agents, seed) in [(8, 1, 1), (10, 2, 2), (14, 3, 3)] {
        let mut m = random_mission(nodes, agents, 0.7, seed);
        m.planner.rollouts = 8;
        let planners: &[&str] = if agents == 1 {
            &["collab", "baseline", "exact", "clairvoyant"]
        } else {
            &["collab", "baseline", "clairvoyant"]
        };
        let r = evaluate_with(&m, &config(planners, 15, seed), |_| {}).unwrap();
        assert_never_below_clairvoyant(&r);
        let blocked: usize = r.per_trial.iter().map(|t| t.blocked.len()).sum();
        assert!(
            blocked > 0,
            "the instances must have blocked edges to be a test"
        );
    }
}

#[test]
fn collab_plays_the_optimal_policy_on_a_toy() {
    // The exact test's toy: probing node 1 is optimal; collab must find it,
    // so every trial's cost equals the exact planner's.
    let g = graph(3, &[(0, 1, 1.0, 0.0), (1, 2, 1.0, 0.5), (0, 2, 10.0, 0.0)]);
    let m = mission("toy", g, vec![agent("a", 1.0, 0, 2)], 64);
    let r = evaluate(
        &m,
        &["collab", "exact", "baseline", "clairvoyant"],
        40,
        4,
        Some(60_000),
        |_| {},
    )
    .unwrap();
    for t in &r.per_trial {
        assert_eq!(t.makespan.get("collab"), t.makespan.get("exact"), "{:?}", t);
    }
    assert!((r.planners[1].mean_makespan - 7.0).abs() < 2.0);
}

#[test]
fn errors_name_the_problem() {
    let m = random_mission(12, 1, 0.5, 1);
    let err = evaluate(&m, &["collab", "greedy"], 1, 1, None, |_| {}).unwrap_err();
    assert!(
        matches!(err, EvalError::Plan(PlanError::UnknownPlanner { ref name, .. }) if name == "greedy")
    );
    assert_eq!(
        err.to_string(),
        "unknown planner `greedy` (known: collab, baseline, baseline-sync, clairvoyant, clairvoyant-sync, exact)"
    );
    let err = evaluate(&m, &["exact"], 1, 1, None, |_| {}).unwrap_err();
    assert!(
        err.to_string().contains("12 nodes") && err.to_string().contains("limited to 10"),
        "{err}"
    );
    let err = evaluate(&m, &["baseline", "baseline"], 1, 1, None, |_| {}).unwrap_err();
    assert!(matches!(err, EvalError::DuplicatePlanner(_)));
    assert!(matches!(
        evaluate(&m, &["baseline"], 0, 1, None, |_| {}),
        Err(EvalError::NoTrials)
    ));
}

#[test]
fn json_report_has_the_documented_shape() {
    let g = graph(3, &[(0, 1, 1.0, 0.0), (1, 2, 1.0, 0.5), (0, 2, 10.0, 0.0)]);
    let m = mission("toy", g, vec![agent("a", 1.0, 0, 2)], 4);
    let r = evaluate(&m, &["baseline", "clairvoyant"], 30, 2, None, |_| {}).unwrap();
    let v = serde_json::to_value(&r).unwrap();
    let keys = |v: &serde_json::Value| {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    };
    assert_eq!(
        keys(&v),
        [
            "bad_weather_fraction",
            "instance",
            "per_trial",
            "planners",
            "trials"
        ]
    );
    assert_eq!(
        keys(&v["planners"][0]),
        [
            "agents",
            "max_plan_ms",
            "mean_makespan",
            "mean_plan_ms",
            "name",
            "stderr"
        ]
    );
    assert_eq!(
        keys(&v["planners"][0]["agents"][0]),
        ["id", "mean_distance_m", "mean_wait_s"]
    );
    let blocked_trial = v["per_trial"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| !t["blocked"].as_array().unwrap().is_empty())
        .expect("some trial has the unknown edge blocked");
    assert_eq!(blocked_trial["blocked"], serde_json::json!([["1", "2"]]));
    assert_eq!(
        blocked_trial["makespan"]["baseline"],
        serde_json::json!(12.0)
    );
    assert_eq!(
        blocked_trial["makespan"]["clairvoyant"],
        serde_json::json!(10.0)
    );
}

mod speeds {
    //! Agents that do not drive at their planned speeds (`EvalConfig::pace`),
    //! planned with the mission's speeds or with learned ones.
    use super::*;
    use base_core::sim::PaceModel;
    use base_core::speeds::SpeedModel;

    fn run(
        m: &base_core::graph::Mission,
        pace: Option<PaceModel>,
        speeds: SpeedModel,
    ) -> EvalReport {
        let mut c = config(&["collab", "baseline", "clairvoyant"], 30, 3);
        c.pace = pace;
        c.speeds = speeds;
        evaluate_with(m, &c, |_| {}).unwrap()
    }

    fn slow_scout() -> PaceModel {
        PaceModel {
            agent_factor: vec![0.4, 1.0, 0.8],
            edge_noise: 0.15,
        }
    }

    #[test]
    fn learning_changes_nothing_when_agents_drive_as_planned() {
        for seed in 0..3 {
            let mut m = random_mission(20, 3, 0.5, seed);
            m.planner.rollouts = 8;
            let n = timeless(run(&m, None, SpeedModel::Nominal));
            let l = timeless(run(&m, None, SpeedModel::Learned));
            assert_eq!(n, l, "mission {seed}");
        }
    }

    #[test]
    fn slower_agents_move_the_bound_up_on_the_same_weathers() {
        for seed in 0..3 {
            let mut m = random_mission(20, 3, 0.5, seed);
            m.planner.rollouts = 8;
            let exact = run(&m, None, SpeedModel::Nominal);
            for model in [SpeedModel::Nominal, SpeedModel::Learned] {
                // (Not a per-trial bound here: under the interrupt rule, noisy
                // edge times let a planner that waits beat the clairvoyant's
                // replans on some trials; the true bound is issue #13's.)
                let everyone_slower = PaceModel {
                    agent_factor: vec![0.4, 0.9, 0.8],
                    edge_noise: 0.0,
                };
                let slow = run(&m, Some(everyone_slower), model);
                for (e, s) in exact.per_trial.iter().zip(&slow.per_trial) {
                    // Same weathers: the pace has a seed stream of its own.
                    assert_eq!(e.blocked, s.blocked);
                }
                // Every agent is slower on every edge: the bound moves up.
                let bound = |r: &EvalReport| r.planners[2].mean_makespan;
                assert!(bound(&slow) > bound(&exact), "mission {seed}, {model}");
            }
        }
    }

    #[test]
    fn the_pace_is_drawn_from_the_seed() {
        let mut m = random_mission(20, 3, 0.5, 4);
        m.planner.rollouts = 8;
        let a = timeless(run(&m, Some(slow_scout()), SpeedModel::Learned));
        let b = timeless(run(&m, Some(slow_scout()), SpeedModel::Learned));
        assert_eq!(a, b);
    }

    #[test]
    fn a_factor_out_of_range_is_refused_by_name() {
        let m = random_mission(8, 2, 0.5, 1);
        let mut c = config(&["baseline"], 2, 1);
        c.pace = Some(PaceModel {
            agent_factor: vec![1.0, 0.0],
            edge_noise: 0.0,
        });
        let e = evaluate_with(&m, &c, |_| {}).unwrap_err().to_string();
        assert_eq!(
            e,
            "speed factor of agent 2 = 0.0 is out of range (valid: [0.05, 10.0])"
        );
    }
}
