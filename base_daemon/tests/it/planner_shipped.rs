//! The collaborative planner on every mission the repository ships (and a
//! 20-node CTP benchmark): never worse than the baseline by more than the
//! Monte-Carlo error of the difference, never better than clairvoyant on any
//! trial.

use crate::planner_support::{assert_never_below_clairvoyant, benchmark, example};
use base_core::eval::{EvalConfig, EvalReport, evaluate_with};
use base_core::graph::Mission;
use base_core::load::{load_ctp, load_mission};

fn run(m: &Mission, trials: usize) -> EvalReport {
    let config = EvalConfig {
        planners: vec!["collab".into(), "baseline".into(), "clairvoyant".into()],
        trials,
        seed: 5,
        budget_ms: Some(600_000),
        rollouts: Some(16),
        threads: 2,
        pace: None,
        speeds: base_core::speeds::SpeedModel::Nominal,
    };
    evaluate_with(m, &config, |_| {}).unwrap()
}

fn assert_not_worse_than_baseline(what: &str, r: &EvalReport) {
    let mean = |name: &str| {
        r.planners
            .iter()
            .find(|p| p.name == name)
            .map(|p| p.mean_makespan)
            .unwrap()
    };
    // The standard error of the paired difference (common weathers).
    let diffs: Vec<f64> = r
        .per_trial
        .iter()
        .map(|t| t.makespan.get("collab").unwrap() - t.makespan.get("baseline").unwrap())
        .collect();
    let n = diffs.len() as f64;
    let d_mean = diffs.iter().sum::<f64>() / n;
    let var = diffs.iter().map(|d| (d - d_mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let se = (var / n).sqrt();
    assert!(
        d_mean <= 2.0 * se + 1e-9,
        "{what}: collab {} vs baseline {}: worse by {d_mean:.3} ± {se:.3}",
        mean("collab"),
        mean("baseline")
    );
    assert_never_below_clairvoyant(r);
}

#[test]
fn collab_is_never_worse_than_baseline_on_the_shipped_missions() {
    for rel in ["fig1/fig1.toml", "scenarios/bush_mission.toml"] {
        let m = load_mission(&example(rel)).unwrap();
        assert_not_worse_than_baseline(rel, &run(&m, 100));
    }
}

#[test]
fn collab_is_never_worse_than_baseline_on_a_20_node_benchmark() {
    let m = load_ctp(&benchmark("aaai/test00_20_T.graph")).unwrap();
    let r = run(&m, 100);
    assert_not_worse_than_baseline("aaai/test00_20_T", &r);
}
