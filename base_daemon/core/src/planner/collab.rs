//! The collaborative planner (paper III-A; Stadler et al. 2023): UCT over
//! pruned joint macro-actions with optimistic rollouts.
//!
//! - Per-agent candidates: the optimistic move (baseline), `GoToGoal` over a
//!   known-open route, `Sense` of the most promising frontier nodes (for the
//!   agent itself, ranked by the cheap bound "reach f + optimistic f→goal", and
//!   for teammates, the unknown edges on their optimistic routes), and `Wait`
//!   (until a teammate's next observation, bounded).
//! - Joint candidates are never enumerated: the optimistic joint action, every
//!   single-agent deviation from it, and "one senses, the ones who need that
//!   edge wait" combinations, capped at [`MAX_JOINT`] by a lower bound
//!   (each agent must still drive its optimistic distance).
//! - A tree search (UCT, minimising expected makespan) over decision points:
//!   each iteration draws a weather consistent with the belief (conditioned on
//!   every goal being reachable), walks the tree in the team simulator, adds
//!   one node and finishes with the optimistic team policy (an upper bound).
//!   Values are backed up as in MaxUCT (Keller & Helmert 2013): an arm's value
//!   is the outcome-weighted value of its children and a node's value is that
//!   of its best well-visited arm, so a deep branch's good choice is not
//!   diluted by the exploration around it (UCT's plain means are).
//!   At the root the `j`-th visit of every candidate uses the same `j`-th
//!   weather (common random numbers). Actions whose lower bound exceeds the
//!   best value are pruned. The subtree of the realised outcome is reused at
//!   the next decision.
//! - A cheap exit: when the optimistic policy matches the clairvoyant bound on
//!   every sampled weather, information has no value and it is returned at once.
//!
//! Determinism: the primary limit is an iteration budget
//! (`settings.rollouts` per root candidate, so the result depends only on the
//! seed); `settings.budget_ms` is only a safety cap on wall time, and a plan cut
//! short by it is the one case that depends on machine speed.

use std::time::{Duration, Instant};

use shared_msgs::{EdgeId, NodeId};

use super::baseline::{GoalTrees, RolloutScratch, optimistic_action, run_policy_with};
use super::route::{is_frontier, known_cost, weather_cost};
use crate::belief::{Belief, EdgeState};
use crate::graph::{Graph, PlannerSettings};
use crate::paths::{dijkstra, dijkstra_limited};
use crate::plan::{AgentView, Plan, PlanError, PlanRequest, PlannedAction, TeamPlanner};
use crate::sim::team::state_key;
use crate::sim::{GoodSampler, SimLimits, SimRng, TeamSim, Weather, derive_seed, rng};

/// Frontier nodes an agent considers sensing for its own route.
pub const K_SELF: usize = 5;
/// Frontier nodes an agent considers sensing for teammates.
pub const K_HELP: usize = 2;
/// Unknown edges of a teammate's optimistic route that are sensing targets.
pub const HELP_EDGES: usize = 2;
/// Most joint candidates per decision point.
pub const MAX_JOINT: usize = 24;
/// UCB exploration constant, relative to the node's remaining makespan.
pub const UCB_C: f64 = 1.0;
/// Draws per weather sample before accepting a bad weather.
pub const MAX_SAMPLE_TRIES: usize = 4096;
/// Root iterations at most `MAX_ITER_FACTOR × rollouts`.
pub const MAX_ITER_FACTOR: usize = 32;
/// Root iterations at least `MIN_ITER_FACTOR × rollouts`: a decision with few
/// candidates still grows its tree deep enough to tell them apart.
pub const MIN_ITER_FACTOR: usize = 16;
/// A node's value is the best of its arms visited at least this fraction of
/// its most visited arm (the max backup over barely sampled arms is biased low).
pub const VALUE_VISIT_FRACTION: f64 = 0.3;
/// Candidates visited fewer than this fraction of the most visited one are
/// not chosen at the root.
pub const MIN_VISIT_FRACTION: f64 = 0.25;

/// A joint candidate and its statistics at one decision point.
#[derive(Clone, Debug)]
struct Arm {
    joint: Vec<PlannedAction>,
    /// Lower bound on the makespan (absolute mission time).
    lb: f64,
    n: u32,
    /// Outcome state key → (node index, times reached).
    children: Vec<(u64, usize, u32)>,
    /// Iterations the simulator rejected this action in.
    fails: u32,
    /// Backed-up value (absolute mission time): the outcome-weighted values of
    /// the children; infinite until visited.
    q: f64,
}

#[derive(Clone, Debug)]
struct Node {
    now_s: f64,
    /// None until the node is first visited after its expansion.
    arms: Option<Vec<Arm>>,
    visits: u32,
    /// Rollouts evaluated from this node while it was a leaf.
    leaf_n: u32,
    leaf_sum: f64,
    /// Backed-up value (absolute mission time).
    value: f64,
}

impl Node {
    fn new(now_s: f64) -> Self {
        Node {
            now_s,
            arms: None,
            visits: 0,
            leaf_n: 0,
            leaf_sum: 0.0,
            value: f64::INFINITY,
        }
    }

    /// The value once expanded: the best well-visited arm's (see
    /// [`VALUE_VISIT_FRACTION`]); before, the mean of its rollouts.
    fn backed_up(&self) -> f64 {
        let Some(arms) = self.arms.as_ref() else {
            return self.value;
        };
        let max_n = arms.iter().map(|a| a.n).max().unwrap_or(0);
        if max_n == 0 {
            return self.value;
        }
        arms.iter()
            .filter(|a| a.n > 0 && a.n as f64 >= VALUE_VISIT_FRACTION * max_n as f64)
            .map(|a| a.q)
            .fold(f64::INFINITY, f64::min)
    }
}

/// The `collab` planner.
pub struct Collab {
    settings: PlannerSettings,
    rng: SimRng,
    arena: Vec<Node>,
    /// The last root and the arm chosen there (for subtree reuse).
    last: Option<(usize, usize)>,
    /// The root of the search in progress.
    last_root: usize,
    params: Params,
    /// Tree-search iterations of the last `plan` call (0 when it returned
    /// without a search), for the benches' iterations per second.
    iterations: usize,
    /// The rollouts' buffers, reused by every rollout.
    rollout: RolloutScratch,
}

/// Tuning of the search (defaults are the constants above).
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub ucb_c: f64,
    pub k_self: usize,
    /// Risk weight of the rollout policy's metric (0 = optimistic).
    pub risk: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            ucb_c: UCB_C,
            k_self: K_SELF,
            risk: 0.0,
        }
    }
}

/// What a candidate generator needs of an agent.
struct AgentAt<'a> {
    spec: &'a crate::graph::AgentSpec,
    at: NodeId,
    done: bool,
}

impl Collab {
    pub fn new(settings: &PlannerSettings) -> Self {
        Collab {
            settings: settings.clone(),
            rng: rng(settings.seed),
            arena: Vec::new(),
            last: None,
            last_root: 0,
            params: Params::default(),
            iterations: 0,
            rollout: RolloutScratch::default(),
        }
    }

    /// Tree-search iterations the last [`TeamPlanner::plan`] ran (0 when it
    /// returned without searching: one candidate, or information of no value).
    pub fn last_iterations(&self) -> usize {
        self.iterations
    }

    fn rollouts(&self) -> usize {
        (self.settings.rollouts as usize).max(1)
    }
}

/// Agent `i`'s per-agent candidates: (action, lower bound on its finish time
/// relative to now, frontier node sensed if any).
fn agent_candidates(
    graph: &Graph,
    belief: &Belief,
    agents: &[AgentAt<'_>],
    trees: &GoalTrees,
    i: usize,
    max_wait_s: f64,
    params: &Params,
) -> Vec<(PlannedAction, f64, Option<NodeId>)> {
    let a = &agents[i];
    let speed = a.spec.speed_mps;
    let opt = trees.get(a.spec.goal);
    let opt_d = |n: NodeId| opt.map_or(f64::INFINITY, |t| t.dist(n));
    let base = optimistic_action(opt, a.at, a.done);
    let mut out = vec![(base.clone(), opt_d(a.at) / speed, None)];
    if !matches!(base, PlannedAction::GoToGoal { .. }) {
        return out;
    }
    // A known-open route to the goal.
    let known = dijkstra(graph, a.spec.goal, known_cost(graph, belief));
    if let Some(path) = known.path_from(a.at) {
        let act = PlannedAction::GoToGoal { path };
        if act != base {
            out.push((act, known.dist(a.at) / speed, None));
        }
    }
    // Frontier nodes reachable over known-open edges through non-frontier nodes.
    let goal = a.spec.goal;
    let reach = dijkstra_limited(graph, a.at, known_cost(graph, belief), |n| {
        n != goal && !is_frontier(graph, belief, n)
    });
    let frontier: Vec<NodeId> = (0..graph.nodes.len())
        .map(|k| NodeId(k as u16))
        .filter(|&n| n != a.at && n != goal && reach.reachable(n) && is_frontier(graph, belief, n))
        .collect();
    let sense = |f: NodeId, edge: Option<EdgeId>| {
        let path = reach.path_to(f)?;
        let edge = edge.or_else(|| {
            graph
                .incident(f)
                .iter()
                .copied()
                .find(|&e| belief.state(e) == EdgeState::Unknown)
        })?;
        Some((
            PlannedAction::Sense { path, edge },
            (reach.dist(f) + opt_d(f)) / speed,
            Some(f),
        ))
    };
    let mut own: Vec<NodeId> = frontier.clone();
    own.sort_by(|&x, &y| {
        (reach.dist(x) + opt_d(x))
            .total_cmp(&(reach.dist(y) + opt_d(y)))
            .then(x.0.cmp(&y.0))
    });
    let mut chosen: Vec<NodeId> = own
        .into_iter()
        .filter(|&f| opt_d(f).is_finite())
        .take(params.k_self)
        .collect();
    // Sensing for teammates: ends of the first unknown edges on their routes.
    let mut help: Vec<(NodeId, EdgeId)> = Vec::new();
    for (j, b) in agents.iter().enumerate() {
        if j == i || b.done {
            continue;
        }
        let Some(t) = trees.get(b.spec.goal) else {
            continue;
        };
        for e in t
            .edges_from(b.at)
            .into_iter()
            .filter(|&e| belief.state(e) == EdgeState::Unknown)
            .take(HELP_EDGES)
        {
            let ed = graph.edge(e);
            for f in [ed.a, ed.b] {
                if frontier.contains(&f) && !chosen.contains(&f) && !help.iter().any(|h| h.0 == f) {
                    help.push((f, e));
                }
            }
        }
    }
    help.sort_by(|x, y| {
        reach
            .dist(x.0)
            .total_cmp(&reach.dist(y.0))
            .then(x.0.0.cmp(&y.0.0))
    });
    help.truncate(K_HELP);
    out.extend(chosen.drain(..).filter_map(|f| sense(f, None)));
    out.extend(help.into_iter().filter_map(|(f, e)| sense(f, Some(e))));
    if agents.iter().enumerate().any(|(j, b)| j != i && !b.done) {
        out.push((
            PlannedAction::Wait { max_s: max_wait_s },
            opt_d(a.at) / speed,
            None,
        ));
    }
    out
}

/// The length of a walk along `path` (the edges the team simulator walks),
/// metres; infinite if two of its nodes are not joined by a usable edge.
fn path_length(graph: &Graph, belief: &Belief, path: &[NodeId]) -> f64 {
    path.windows(2)
        .map(|w| {
            crate::paths::edge_between(graph, belief, w[0], w[1])
                .map_or(f64::INFINITY, |e| graph.edge(e).length_m)
        })
        .sum()
}

/// The joint candidates at a decision point, sorted by lower bound (the
/// optimistic joint action first).
fn joint_candidates(
    graph: &Graph,
    belief: &Belief,
    agents: &[AgentAt<'_>],
    now_s: f64,
    max_wait_s: f64,
    params: &Params,
) -> Vec<Arm> {
    let trees = GoalTrees::optimistic(
        graph,
        belief,
        agents.iter().filter(|a| !a.done).map(|a| a.spec.goal),
    );
    let per: Vec<Vec<(PlannedAction, f64, Option<NodeId>)>> = (0..agents.len())
        .map(|i| agent_candidates(graph, belief, agents, &trees, i, max_wait_s, params))
        .collect();
    let base: Vec<PlannedAction> = per.iter().map(|c| c[0].0.clone()).collect();
    let base_lb: Vec<f64> = per.iter().map(|c| c[0].1).collect();
    let lb_of = |over: &[(usize, f64)]| {
        let mut lb = base_lb.clone();
        for &(i, v) in over {
            lb[i] = v;
        }
        now_s + lb.into_iter().filter(|v| v.is_finite()).fold(0.0, f64::max)
    };
    let mut arms: Vec<Arm> = Vec::new();
    let mut push = |joint: Vec<PlannedAction>, lb: f64| {
        if !arms.iter().any(|a| a.joint == joint) {
            arms.push(Arm {
                joint,
                lb,
                n: 0,
                children: Vec::new(),
                fails: 0,
                q: f64::INFINITY,
            });
        }
    };
    push(base.clone(), lb_of(&[]));
    // Which agents' optimistic routes cross an unknown edge at `f`.
    let needs = |f: NodeId, except: usize| -> Vec<usize> {
        agents
            .iter()
            .enumerate()
            .filter(|(j, b)| *j != except && !b.done)
            .filter(|(_, b)| {
                trees.get(b.spec.goal).is_some_and(|t| {
                    t.edges_from(b.at).into_iter().any(|e| {
                        belief.state(e) == EdgeState::Unknown
                            && (graph.edge(e).a == f || graph.edge(e).b == f)
                    })
                })
            })
            .map(|(j, _)| j)
            .collect()
    };
    let mut combos = Vec::new();
    for (i, cands) in per.iter().enumerate() {
        for (act, lb, sensed) in cands.iter().skip(1) {
            let mut joint = base.clone();
            joint[i] = act.clone();
            combos.push((joint, lb_of(&[(i, *lb)])));
            if let Some(f) = sensed {
                let waiters = needs(*f, i);
                if !waiters.is_empty() {
                    let mut joint = base.clone();
                    joint[i] = act.clone();
                    let mut over = vec![(i, *lb)];
                    // The paper's Wait: for the planned time until the
                    // observation (the sensing agent's drive to `f`).
                    let until = match act {
                        PlannedAction::Sense { path, .. } => {
                            path_length(graph, belief, path) / agents[i].spec.speed_mps
                        }
                        _ => max_wait_s,
                    };
                    let wait = PlannedAction::Wait {
                        max_s: if until.is_finite() {
                            until.min(max_wait_s)
                        } else {
                            max_wait_s
                        },
                    };
                    for &j in &waiters {
                        joint[j] = wait.clone();
                        over.push((j, base_lb[j]));
                    }
                    combos.push((joint, lb_of(&over)));
                }
            }
        }
    }
    combos.sort_by(|x, y| x.1.total_cmp(&y.1));
    for (joint, lb) in combos {
        push(joint, lb);
    }
    arms.truncate(MAX_JOINT);
    arms
}

fn arms_for(sim: &TeamSim<'_>, max_wait_s: f64, params: &Params) -> Vec<Arm> {
    let agents: Vec<AgentAt<'_>> = sim
        .agents
        .iter()
        .map(|a| AgentAt {
            spec: &a.spec,
            at: a.at,
            done: a.done(),
        })
        .collect();
    joint_candidates(
        sim.graph(),
        &sim.belief,
        &agents,
        sim.now_s,
        max_wait_s,
        params,
    )
}

/// UCB choice at a node (minimising), skipping arms whose bound exceeds the best value.
fn select(node: &Node, params: &Params) -> usize {
    let Some(arms) = &node.arms else { return 0 };
    let best_q = arms.iter().map(|a| a.q).fold(f64::INFINITY, f64::min);
    if let Some(i) = arms.iter().position(|a| a.n == 0 && a.lb < best_q) {
        return i;
    }
    let ln_n = (node.visits.max(1) as f64).ln();
    let scale = (best_q - node.now_s).abs().max(1e-9);
    let mut best = (0, f64::INFINITY);
    for (i, a) in arms.iter().enumerate() {
        if a.n == 0 || (a.lb > best_q && a.q > best_q) {
            continue;
        }
        let score = a.q - params.ucb_c * scale * (ln_n / a.n as f64).sqrt();
        if score < best.1 {
            best = (i, score);
        }
    }
    best.0
}

impl Collab {
    /// Finds (or creates) the root for the decision point `key`.
    fn root_for(&mut self, key: u64, now_s: f64) -> usize {
        if let Some((r, a)) = self.last.take()
            && let Some(child) = self
                .arena
                .get(r)
                .and_then(|n| n.arms.as_ref())
                .and_then(|arms| arms.get(a))
                .and_then(|arm| arm.children.iter().find(|c| c.0 == key).map(|c| c.1))
        {
            return child;
        }
        self.arena.clear();
        self.arena.push(Node::new(now_s));
        0
    }

    /// One tree-search iteration from `root` on `weather`.
    fn iterate(
        &mut self,
        graph: &Graph,
        weather: &Weather,
        start: &TeamSim<'_>,
        root_arm: usize,
        limits: SimLimits,
    ) {
        let mut sim = TeamSim::resume(
            graph,
            weather,
            start.belief.clone(),
            &start.views(),
            start.now_s,
            limits,
        );
        let mut path: Vec<(usize, usize)> = Vec::new();
        let mut node = self.last_root;
        let mut arm = Some(root_arm);
        let mut failed = false;
        let mut leaf = None;
        while !sim.all_done() {
            if self.arena[node].arms.is_none() {
                let arms = arms_for(&sim, limits.max_wait_s, &self.params);
                self.arena[node].arms = Some(arms);
            }
            let a = arm
                .take()
                .unwrap_or_else(|| select(&self.arena[node], &self.params));
            let Some(joint) = self.arena[node]
                .arms
                .as_ref()
                .and_then(|arms| arms.get(a))
                .map(|x| &x.joint)
            else {
                leaf = Some(node);
                break;
            };
            let stepped = sim.step(joint);
            path.push((node, a));
            let next = self.arena.len();
            let Some(x) = self.arena[node]
                .arms
                .as_mut()
                .and_then(|arms| arms.get_mut(a))
            else {
                break;
            };
            if stepped.is_err() {
                x.fails += 1;
                failed = true;
                break;
            }
            let key = sim.state_key();
            let existing = x.children.iter_mut().find(|c| c.0 == key).map(|c| {
                c.2 += 1;
                c.1
            });
            match existing {
                Some(child) => {
                    node = child;
                    if sim.all_done() {
                        leaf = Some(child);
                    }
                }
                None => {
                    x.children.push((key, next, 1));
                    self.arena.push(Node::new(sim.now_s));
                    leaf = Some(next);
                    break;
                }
            }
        }
        let value =
            if failed || run_policy_with(&mut sim, self.params.risk, &mut self.rollout).is_err() {
                FAIL_VALUE
            } else {
                sim.makespan_s()
            };
        if let Some(l) = leaf {
            let nd = &mut self.arena[l];
            nd.leaf_n += 1;
            nd.leaf_sum += value;
            nd.value = nd.leaf_sum / nd.leaf_n as f64;
        }
        // Back up: each arm on the path takes the count-weighted value of its
        // children (plus its failures), each node its best well-visited arm.
        for &(n, a) in path.iter().rev() {
            let total = self.arena[n]
                .arms
                .as_ref()
                .and_then(|arms| arms.get(a))
                .map_or(0.0, |x| {
                    x.children
                        .iter()
                        .map(|c| c.2 as f64 * self.arena[c.1].value)
                        .sum::<f64>()
                        + x.fails as f64 * FAIL_VALUE
                });
            let nd = &mut self.arena[n];
            nd.visits += 1;
            if let Some(x) = nd.arms.as_mut().and_then(|arms| arms.get_mut(a)) {
                x.n += 1;
                x.q = total / x.n as f64;
            }
            nd.value = nd.backed_up();
        }
    }
}

/// The value of an action the simulator rejects: never worth choosing, and
/// small enough that sums of it stay finite.
const FAIL_VALUE: f64 = 1e30;

/// True when one more unit of work (the mean of the `done` units since
/// `loop_start`) would overrun the wall-time cap that started at `t0`.
fn over_budget(t0: Instant, cap: Duration, loop_start: Instant, done: usize) -> bool {
    let per = if done == 0 {
        Duration::ZERO
    } else {
        loop_start.elapsed() / done as u32
    };
    t0.elapsed() + per >= cap
}

/// Pairs (node, goal) that good weather must connect, for agents still under way.
fn pairs(views: &[AgentView]) -> Vec<(NodeId, NodeId)> {
    views
        .iter()
        .filter(|v| !v.finished)
        .map(|v| (v.at, v.spec.goal))
        .collect()
}

impl Collab {
    fn plan_inner(&mut self, req: &PlanRequest<'_>) -> Result<Plan, PlanError> {
        self.iterations = 0;
        let graph = req.graph;
        let t0 = Instant::now();
        let cap = Duration::from_millis(self.settings.budget_ms.max(1));
        let specs: Vec<_> = req.agents.iter().map(|a| a.spec.clone()).collect();
        let limits = SimLimits::for_problem(graph, &specs);
        // Agents whose goal is optimistically unreachable are reported so and
        // left out of the good-weather condition.
        let trees =
            GoalTrees::optimistic(graph, req.belief, req.agents.iter().map(|a| a.spec.goal));
        let views: Vec<AgentView> = req
            .agents
            .iter()
            .map(|v| {
                let unreachable =
                    !v.finished && !trees.get(v.spec.goal).is_some_and(|t| t.reachable(v.at));
                AgentView {
                    finished: v.finished || unreachable,
                    ..v.clone()
                }
            })
            .collect();
        let idle_or_unreachable = |v: &AgentView| {
            let unreachable =
                !v.finished && !trees.get(v.spec.goal).is_some_and(|t| t.reachable(v.at));
            PlannedAction::Idle {
                goal_unreachable: unreachable,
            }
        };
        if views.iter().all(|v| v.finished) {
            return Ok(Plan {
                actions: req.agents.iter().map(idle_or_unreachable).collect(),
                expected_makespan_s: Some(0.0),
            });
        }
        let m = self.rollouts();
        let mut sampler = GoodSampler::new(graph, req.belief, &pairs(&views));
        let mut pool: Vec<Weather> = (0..m)
            .map(|_| sampler.sample(graph, &mut self.rng, MAX_SAMPLE_TRIES))
            .collect();
        let Some(first) = pool.first().cloned() else {
            return Err(PlanError::Unsupported {
                planner: "collab",
                why: "no rollouts configured".into(),
            });
        };
        let start = TeamSim::resume(graph, &first, req.belief.clone(), &views, req.now_s, limits);
        let mut arms = arms_for(&start, limits.max_wait_s, &self.params);
        let finish = |joint: Vec<PlannedAction>, est: Option<f64>| {
            let actions = joint
                .into_iter()
                .zip(req.agents)
                .map(|(a, v)| {
                    if matches!(a, PlannedAction::Idle { .. }) {
                        idle_or_unreachable(v)
                    } else {
                        a
                    }
                })
                .collect();
            Ok(Plan {
                actions,
                expected_makespan_s: est,
            })
        };
        if arms.len() <= 1 {
            self.last = None;
            let joint = arms.pop().map(|a| a.joint).unwrap_or_default();
            return finish(joint, None);
        }
        // Value of information: if the optimistic policy is clairvoyant on every
        // sampled weather, no sensing or waiting can help.
        let mut all_tight = true;
        let mut base_sum = 0.0;
        let voi_start = Instant::now();
        for (k, w) in pool.iter().enumerate() {
            if over_budget(t0, cap, voi_start, k) {
                all_tight = false;
                break;
            }
            let mut sim = TeamSim::resume(graph, w, req.belief.clone(), &views, req.now_s, limits);
            let base = if run_policy_with(&mut sim, 0.0, &mut self.rollout).is_ok() {
                sim.makespan_s()
            } else {
                f64::INFINITY
            };
            base_sum += base - req.now_s;
            let clair = views
                .iter()
                .filter(|v| !v.finished)
                .map(|v| {
                    dijkstra(graph, v.spec.goal, weather_cost(graph, &w.blocked)).dist(v.at)
                        / v.spec.speed_mps
                })
                .fold(0.0, f64::max);
            if base - req.now_s > clair + 1e-6 * (1.0 + clair) {
                all_tight = false;
            }
        }
        if all_tight {
            self.last = None;
            return finish(arms.swap_remove(0).joint, Some(base_sum / m as f64));
        }
        // Tree search.
        let key = state_key(req.belief, views.iter().map(|v| (v.at, v.finished)));
        let root = self.root_for(key, req.now_s);
        self.last_root = root;
        if self.arena[root].arms.is_none() {
            self.arena[root].arms = Some(arms);
        }
        let n_arms = self.arena[root].arms.as_ref().map_or(1, Vec::len);
        let iterations = m * n_arms.clamp(MIN_ITER_FACTOR, MAX_ITER_FACTOR);
        let search_start = Instant::now();
        for it in 0..iterations {
            if over_budget(t0, cap, search_start, it) {
                break;
            }
            let a = select(&self.arena[root], &self.params);
            let visits = self.arena[root]
                .arms
                .as_ref()
                .and_then(|x| x.get(a))
                .map_or(0, |x| x.n as usize);
            // The j-th visit of every root arm meets the j-th weather (common
            // random numbers); the pool grows as visits do, so deep nodes see
            // many distinct weathers.
            while pool.len() <= visits {
                pool.push(sampler.sample(graph, &mut self.rng, MAX_SAMPLE_TRIES));
            }
            let Some(w) = pool.get(visits) else { break };
            self.iterate(graph, w, &start, a, limits);
            self.iterations += 1;
        }
        let Some(arms) = self.arena[root].arms.as_ref() else {
            return finish(Vec::new(), None);
        };
        let max_n = arms.iter().map(|a| a.n).max().unwrap_or(0);
        let mut choice = 0;
        let mut best = f64::INFINITY;
        for (i, a) in arms.iter().enumerate() {
            if a.n > 0 && a.n as f64 >= MIN_VISIT_FRACTION * max_n as f64 && a.q < best {
                choice = i;
                best = a.q;
            }
        }
        let arm = &arms[choice];
        let est = arm.q - req.now_s;
        let joint = arm.joint.clone();
        self.last = Some((root, choice));
        finish(joint, Some(est))
    }
}

impl TeamPlanner for Collab {
    fn name(&self) -> &'static str {
        "collab"
    }
    fn plan(&mut self, req: &PlanRequest<'_>) -> Result<Plan, PlanError> {
        self.plan_inner(req)
    }
    fn new_trial(&mut self, seed: u64) {
        self.rng = rng(derive_seed(self.settings.seed, seed));
        self.arena.clear();
        self.last = None;
    }
}
