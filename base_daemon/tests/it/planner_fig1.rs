//! The paper's Fig. 1 mission (examples/fig1): the collaborative planner sends
//! the scout to sense the heavy vehicle's shortcut while the heavy vehicle
//! waits, and beats the baseline on expected makespan.

use crate::planner_support::example;
use base_core::belief::Belief;
use base_core::eval::{EvalConfig, evaluate_with};
use base_core::load::load_mission;
use base_core::plan::{AgentView, PlanRequest, PlannedAction};
use base_core::planner::by_name;

#[test]
fn collab_scout_senses_the_shortcut_while_the_heavy_vehicle_waits() {
    let m = load_mission(&example("fig1/fig1.toml")).unwrap();
    let g = &m.graph;
    let node = |name: &str| g.node_by_name(name).unwrap();
    let shortcut = g.edges.iter().position(|e| e.p_blocked > 0.0).unwrap();
    let mut belief = Belief::prior(g);
    // The start nodes' edges are revealed (none of them is the shortcut).
    for a in &m.agents {
        for &e in g.incident(a.start) {
            belief.observe(e, true);
        }
    }
    let views: Vec<AgentView> = m
        .agents
        .iter()
        .map(|a| AgentView {
            spec: a.clone(),
            at: a.start,
            finished: false,
        })
        .collect();
    let mut settings = m.planner.clone();
    settings.rollouts = 16;
    settings.budget_ms = 60_000;
    let mut planner = by_name("collab", &settings).unwrap();
    let plan = planner
        .plan(&PlanRequest {
            graph: g,
            belief: &belief,
            agents: &views,
            now_s: 0.0,
        })
        .unwrap();
    let jackal = m.agents.iter().position(|a| a.id == "jackal").unwrap();
    let husky = m.agents.iter().position(|a| a.id == "husky").unwrap();
    let drive_s = match &plan.actions[jackal] {
        PlannedAction::Sense { path, edge } => {
            assert_eq!(path.last(), Some(&node("N2")));
            assert_eq!(edge.0 as usize, shortcut);
            let metres: f64 = path
                .windows(2)
                .map(|w| g.edge(g.edges_between(w[0], w[1])[0]).length_m)
                .sum();
            metres / m.agents[jackal].speed_mps
        }
        other => panic!("jackal should sense the shortcut, got {other:?}"),
    };
    // The paper's Wait: planned for as long as the scout needs to reach N2
    // (18.5 s), not "until interrupted".
    match plan.actions[husky] {
        PlannedAction::Wait { max_s } => {
            assert!(
                (max_s - drive_s).abs() < 1e-9,
                "{max_s} s, the drive {drive_s} s"
            );
            assert!((max_s - 18.5).abs() < 0.5, "{max_s}");
        }
        ref other => panic!("husky should wait, got {other:?}"),
    }
}

#[test]
fn collab_beats_baseline_on_fig1() {
    let m = load_mission(&example("fig1/fig1.toml")).unwrap();
    let config = EvalConfig {
        planners: vec!["collab".into(), "baseline".into(), "clairvoyant".into()],
        trials: 40,
        seed: 1,
        budget_ms: Some(60_000),
        rollouts: Some(16),
        threads: 2,
        pace: None,
        speeds: base_core::speeds::SpeedModel::Nominal,
    };
    let r = evaluate_with(&m, &config, |_| {}).unwrap();
    let (c, b) = (&r.planners[0], &r.planners[1]);
    assert!(
        c.mean_makespan + 2.0 * (c.stderr.powi(2) + b.stderr.powi(2)).sqrt() < b.mean_makespan,
        "collab {} ± {} vs baseline {} ± {}",
        c.mean_makespan,
        c.stderr,
        b.mean_makespan,
        b.stderr
    );
    let husky = c.agents.iter().find(|a| a.id == "husky").unwrap();
    assert!(husky.mean_wait_s > 0.0, "the husky waits for the jackal");
}
