//! The paper's non-collaborative planner: every agent follows its optimistic
//! shortest path (unknown edges assumed open, ties broken toward known-open
//! edges) to its own goal and replans when it meets a blocked edge;
//! observations are shared through the base (one belief). It is also the
//! rollout policy of the collaborative planner.

use shared_msgs::NodeId;

use super::route::risk_cost;
use crate::belief::Belief;
use crate::graph::Graph;
use crate::paths::{DijkstraScratch, ShortestPaths, dijkstra, dijkstra_into};
use crate::plan::{Plan, PlanError, PlanRequest, PlannedAction, TeamPlanner};

/// Optimistic distance-to-goal trees, one per distinct goal.
#[derive(Clone, Debug, Default)]
pub struct GoalTrees {
    trees: Vec<ShortestPaths>,
    /// Trees of an earlier [`GoalTrees::refill_for`], kept for their buffers.
    spare: Vec<ShortestPaths>,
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
        GoalTrees {
            trees,
            spare: Vec::new(),
        }
    }
    /// The trees of [`GoalTrees::with_risk`] for agents at `(at, goal)`, in
    /// place (the trees' vectors and `scratch` are reused: a warm refill
    /// allocates nothing), each search stopped once every agent heading for
    /// its goal is settled: those agents' distances and paths are exactly
    /// the full trees', other nodes' may be missing.
    pub fn refill_for(
        &mut self,
        graph: &Graph,
        belief: &Belief,
        agents: impl Iterator<Item = (NodeId, NodeId)> + Clone,
        risk: f64,
        scratch: &mut DijkstraScratch,
        targets: &mut Vec<NodeId>,
    ) {
        self.spare.append(&mut self.trees);
        for (_, g) in agents.clone() {
            if self.trees.iter().any(|t| t.root == g) {
                continue;
            }
            targets.clear();
            targets.extend(agents.clone().filter(|a| a.1 == g).map(|a| a.0));
            targets.sort_unstable();
            targets.dedup();
            let mut tree = self.spare.pop().unwrap_or_else(|| ShortestPaths {
                root: g,
                dist: Vec::new(),
                prev: Vec::new(),
            });
            dijkstra_into(
                graph,
                g,
                risk_cost(graph, belief, risk),
                |_| true,
                targets,
                scratch,
                &mut tree,
            );
            self.trees.push(tree);
        }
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
    run_policy_with(sim, risk, &mut RolloutScratch::default())
}

/// What a rollout reuses from one to the next: the goal trees, the Dijkstra
/// heap, the joint action and each agent's path buffer.
#[derive(Clone, Debug, Default)]
pub struct RolloutScratch {
    trees: GoalTrees,
    dijkstra: DijkstraScratch,
    actions: Vec<PlannedAction>,
    paths: Vec<Vec<NodeId>>,
    targets: Vec<NodeId>,
    programs: crate::sim::ProgramBuffers,
}

/// [`run_policy`] on `scratch`'s buffers: the same decisions, and once the
/// buffers are warm (a rollout of the same team on the same graph) no
/// allocation at all (the `alloc_count` tests count them).
pub fn run_policy_with(
    sim: &mut crate::sim::TeamSim<'_>,
    risk: f64,
    scratch: &mut RolloutScratch,
) -> Result<(), crate::sim::SimError> {
    let RolloutScratch {
        trees,
        dijkstra,
        actions,
        paths,
        targets,
        programs,
    } = scratch;
    sim.swap_programs(programs);
    let result = rollout(sim, risk, trees, dijkstra, actions, paths, targets);
    sim.swap_programs(programs);
    result
}

/// The loop of [`run_policy_with`].
fn rollout(
    sim: &mut crate::sim::TeamSim<'_>,
    risk: f64,
    trees: &mut GoalTrees,
    dijkstra: &mut DijkstraScratch,
    actions: &mut Vec<PlannedAction>,
    paths: &mut Vec<Vec<NodeId>>,
    targets: &mut Vec<NodeId>,
) -> Result<(), crate::sim::SimError> {
    let n = sim.agents.len();
    actions.truncate(n);
    while actions.len() < n {
        actions.push(PlannedAction::Idle {
            goal_unreachable: false,
        });
    }
    paths.resize_with(n.max(paths.len()), Vec::new);
    while !sim.all_done() {
        trees.refill_for(
            sim.graph(),
            &sim.belief,
            sim.agents
                .iter()
                .filter(|a| !a.done())
                .map(|a| (a.at, a.spec.goal)),
            risk,
            dijkstra,
            targets,
        );
        for ((a, act), buf) in sim
            .agents
            .iter()
            .zip(actions.iter_mut())
            .zip(paths.iter_mut())
        {
            // Take the last step's path buffer back before overwriting the action.
            if let PlannedAction::GoToGoal { path } = act {
                std::mem::swap(path, buf);
            }
            *act = if a.done() {
                PlannedAction::Idle {
                    goal_unreachable: false,
                }
            } else {
                match trees.get(a.spec.goal) {
                    Some(t) if t.path_from_into(a.at, buf) => {
                        if buf.len() > 1 {
                            PlannedAction::GoToGoal {
                                path: std::mem::take(buf),
                            }
                        } else {
                            PlannedAction::Idle {
                                goal_unreachable: false,
                            }
                        }
                    }
                    _ => PlannedAction::Idle {
                        goal_unreachable: true,
                    },
                }
            };
        }
        sim.step(actions)?;
    }
    Ok(())
}
