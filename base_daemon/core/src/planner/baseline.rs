//! The paper's non-collaborative planner: every agent follows its optimistic
//! shortest path (unknown edges assumed open, ties broken toward known-open
//! edges) to its own goal and replans when it meets a blocked edge;
//! observations are shared through the base (one belief). It is also the
//! rollout policy of the collaborative planner.

use shared_msgs::NodeId;

use super::route::risk_cost;
use crate::belief::Belief;
use crate::graph::Graph;
use crate::paths::{ShortestPaths, dijkstra};
use crate::plan::{Plan, PlanError, PlanRequest, PlannedAction, TeamPlanner};

/// Optimistic distance-to-goal trees, one per distinct goal.
pub struct GoalTrees {
    trees: Vec<ShortestPaths>,
}

impl GoalTrees {
    /// Trees for `goals` under the optimistic metric of `belief`.
    pub fn optimistic(
        graph: &Graph,
        belief: &Belief,
        goals: impl IntoIterator<Item = NodeId>,
    ) -> Self {
        Self::with_risk(graph, belief, goals, 0.0)
    }
    /// Trees under [`risk_cost`] (`risk = 0`: optimistic).
    pub fn with_risk(
        graph: &Graph,
        belief: &Belief,
        goals: impl IntoIterator<Item = NodeId>,
        risk: f64,
    ) -> Self {
        let mut trees: Vec<ShortestPaths> = Vec::new();
        for g in goals {
            if !trees.iter().any(|t| t.root == g) {
                trees.push(dijkstra(graph, g, risk_cost(graph, belief, risk)));
            }
        }
        GoalTrees { trees }
    }
    pub fn get(&self, goal: NodeId) -> Option<&ShortestPaths> {
        self.trees.iter().find(|t| t.root == goal)
    }
}

/// The optimistic action of an agent at `at` heading for the root of `tree`.
pub fn optimistic_action(tree: Option<&ShortestPaths>, at: NodeId, done: bool) -> PlannedAction {
    if done {
        return PlannedAction::Idle {
            goal_unreachable: false,
        };
    }
    match tree.and_then(|t| t.path_from(at)) {
        Some(path) if path.len() > 1 => PlannedAction::GoToGoal { path },
        Some(_) => PlannedAction::Idle {
            goal_unreachable: false,
        },
        None => PlannedAction::Idle {
            goal_unreachable: true,
        },
    }
}

/// The optimistic joint action for agents given as `(at, goal, done)`.
pub fn optimistic_joint(
    graph: &Graph,
    belief: &Belief,
    agents: impl Iterator<Item = (NodeId, NodeId, bool)> + Clone,
) -> Vec<PlannedAction> {
    risk_joint(graph, belief, agents, 0.0)
}

/// Like [`optimistic_joint`] under [`risk_cost`].
pub fn risk_joint(
    graph: &Graph,
    belief: &Belief,
    agents: impl Iterator<Item = (NodeId, NodeId, bool)> + Clone,
    risk: f64,
) -> Vec<PlannedAction> {
    let trees = GoalTrees::with_risk(
        graph,
        belief,
        agents.clone().filter(|a| !a.2).map(|a| a.1),
        risk,
    );
    agents
        .map(|(at, goal, done)| optimistic_action(trees.get(goal), at, done))
        .collect()
}

/// The `baseline` planner.
#[derive(Clone, Debug, Default)]
pub struct Baseline;

impl TeamPlanner for Baseline {
    fn name(&self) -> &'static str {
        "baseline"
    }
    fn plan(&mut self, req: &PlanRequest<'_>) -> Result<Plan, PlanError> {
        let actions = optimistic_joint(
            req.graph,
            req.belief,
            req.agents.iter().map(|a| (a.at, a.spec.goal, a.finished)),
        );
        Ok(Plan {
            actions,
            expected_makespan_s: None,
        })
    }
}

/// Runs the optimistic team policy in `sim` until every agent is done (the
/// rollout policy of `collab`).
pub fn run_optimistic(sim: &mut crate::sim::TeamSim<'_>) -> Result<(), crate::sim::SimError> {
    run_policy(sim, 0.0)
}

/// Runs the [`risk_joint`] team policy in `sim` until every agent is done.
pub fn run_policy(
    sim: &mut crate::sim::TeamSim<'_>,
    risk: f64,
) -> Result<(), crate::sim::SimError> {
    while !sim.all_done() {
        let actions = risk_joint(
            sim.graph(),
            &sim.belief,
            sim.agents.iter().map(|a| (a.at, a.spec.goal, a.done())),
            risk,
        );
        sim.step(&actions)?;
    }
    Ok(())
}
