//! The collaborative planner's quality on the standard small CTP instances,
//! against the exact optimum on common weathers (the cheap, deterministic form
//! of the quality target; the full figures are in the closing note).

use crate::planner_support::benchmark;
use base_core::eval::{EvalConfig, evaluate_with};
use base_core::load::load_ctp;

/// Trials per instance: the issue's ≥ 1000 weathers, enough for the sums to
/// separate the planners (at 200 the Monte-Carlo spread is ~0.5 %).
const TRIALS: usize = 1000;

/// Summed mean makespan of `collab`, `exact` and `baseline` over the ten
/// `small/` instances with `nodes` nodes.
fn sums(nodes: usize, rollouts: u32) -> (f64, f64, f64) {
    let planners = ["collab", "exact", "baseline"];
    let config = EvalConfig {
        planners: planners.iter().map(|s| s.to_string()).collect(),
        trials: TRIALS,
        seed: 7,
        budget_ms: Some(600_000),
        rollouts: Some(rollouts),
        threads: 2,
        pace: None,
        speeds: base_core::speeds::SpeedModel::Nominal,
    };
    let mut sum = [0.0; 3];
    for k in 0..10 {
        let path = benchmark(&format!("small/test0{k}_{nodes}.graph"));
        let mission = load_ctp(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let report = evaluate_with(&mission, &config, |_| {}).unwrap();
        for (s, name) in sum.iter_mut().zip(planners) {
            let p = report.planners.iter().find(|p| p.name == name).unwrap();
            *s += p.mean_makespan;
        }
    }
    (sum[0], sum[1], sum[2])
}

#[test]
fn collab_is_within_half_a_percent_of_the_optimum_on_7_node_instances() {
    let (collab, exact, baseline) = sums(7, 16);
    let gap = collab / exact - 1.0;
    assert!(
        gap < 0.005,
        "collab {collab:.2} vs exact {exact:.2}: {:.2} % over",
        100.0 * gap
    );
    // And the search is what gets it there: the optimistic policy alone is
    // clearly worse on the same weathers.
    assert!(
        baseline / exact - 1.0 > 2.0 * gap.max(0.002),
        "baseline {baseline:.2} vs exact {exact:.2}, collab {collab:.2}"
    );
}
