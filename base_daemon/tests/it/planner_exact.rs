//! The exact DP oracle against values computed by hand.

use crate::planner_support::{agent, graph};
use base_core::belief::Belief;
use base_core::graph::PlannerSettings;
use base_core::plan::{AgentView, PlanError, PlanRequest, PlannedAction, TeamPlanner};
use base_core::planner::by_name;
use base_core::planner::exact::Exact;
use shared_msgs::NodeId;

/// The belief at the start: prior plus the start node's edges revealed (all
/// open in these toys).
fn start_belief(g: &base_core::graph::Graph, start: u16) -> Belief {
    let mut b = Belief::prior(g);
    for &e in g.incident(NodeId(start)) {
        b.observe(e, true);
    }
    b
}

fn first_plan(g: &base_core::graph::Graph, start: u16, goal: u16) -> (PlannedAction, f64) {
    let b = start_belief(g, start);
    let agents = [AgentView {
        spec: agent("a", 1.0, start, goal),
        at: NodeId(start),
        finished: false,
    }];
    let req = PlanRequest {
        graph: g,
        belief: &b,
        agents: &agents,
        now_s: 0.0,
    };
    let plan = Exact::new().plan(&req).unwrap();
    (plan.actions[0].clone(), plan.expected_makespan_s.unwrap())
}

#[test]
fn exact_matches_hand_value_on_three_node_toy() {
    // 0-1 open (1), 1-2 unknown (1), 0-2 open (10); from 0 to 2.
    // Probe 1: open -> 2, blocked -> 1 + 1 + 10 = 12.
    // p_blocked 0.5: probe = 0.5*2 + 0.5*12 = 7 < 10.
    let g = graph(3, &[(0, 1, 1.0, 0.0), (1, 2, 1.0, 0.5), (0, 2, 10.0, 0.0)]);
    let (action, value) = first_plan(&g, 0, 2);
    assert!((value - 7.0).abs() < 1e-9, "value {value}");
    assert!(
        matches!(action, PlannedAction::Sense { ref path, .. } if path == &[NodeId(0), NodeId(1)]),
        "{action:?}"
    );
    // p_blocked 0.9: probe = 0.1*2 + 0.9*12 = 11 > 10, so go direct.
    let g = graph(3, &[(0, 1, 1.0, 0.0), (1, 2, 1.0, 0.9), (0, 2, 10.0, 0.0)]);
    let (action, value) = first_plan(&g, 0, 2);
    assert!((value - 10.0).abs() < 1e-9, "value {value}");
    assert_eq!(
        action,
        PlannedAction::GoToGoal {
            path: vec![NodeId(0), NodeId(2)]
        }
    );
}

#[test]
fn exact_conditions_on_good_weather() {
    // 0-1 (1), 1-3 unknown 0.5 (1), 0-2 (2), 2-3 unknown 0.5 (1); goal 3.
    // Given good weather P(1-3 open) = 0.5/0.75 = 2/3. Probe 1 first:
    // 2/3 * 2 + 1/3 * (1 + 1 + 2 + 1) = 3. Probe 2 first: 2/3 * 3 + 1/3 * 6 = 4.
    let g = graph(
        4,
        &[
            (0, 1, 1.0, 0.0),
            (1, 3, 1.0, 0.5),
            (0, 2, 2.0, 0.0),
            (2, 3, 1.0, 0.5),
        ],
    );
    let (action, value) = first_plan(&g, 0, 3);
    assert!((value - 3.0).abs() < 1e-9, "value {value}");
    assert!(
        matches!(action, PlannedAction::Sense { ref path, .. } if path.last() == Some(&NodeId(1)))
    );
}

#[test]
fn exact_refuses_large_or_team_problems() {
    let big = graph(
        11,
        &(0..10).map(|i| (i, i + 1, 1.0, 0.0)).collect::<Vec<_>>(),
    );
    let b = Belief::prior(&big);
    let agents = [AgentView {
        spec: agent("a", 1.0, 0, 10),
        at: NodeId(0),
        finished: false,
    }];
    let err = by_name("exact", &PlannerSettings::default())
        .unwrap()
        .plan(&PlanRequest {
            graph: &big,
            belief: &b,
            agents: &agents,
            now_s: 0.0,
        })
        .unwrap_err();
    assert!(
        matches!(err, PlanError::Unsupported { planner: "exact", ref why } if why.contains("11 nodes")),
        "{err}"
    );

    let small = graph(3, &[(0, 1, 1.0, 0.0), (1, 2, 1.0, 0.0)]);
    let b = Belief::prior(&small);
    let two = [
        AgentView {
            spec: agent("a", 1.0, 0, 2),
            at: NodeId(0),
            finished: false,
        },
        AgentView {
            spec: agent("b", 1.0, 2, 0),
            at: NodeId(2),
            finished: false,
        },
    ];
    let err = Exact::new()
        .plan(&PlanRequest {
            graph: &small,
            belief: &b,
            agents: &two,
            now_s: 0.0,
        })
        .unwrap_err();
    assert!(err.to_string().contains("single-agent"), "{err}");
}
