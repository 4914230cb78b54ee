//! The asynchronous optimistic team policy (issue #13's `baseline`) and the
//! true clairvoyant bound, both without the interrupt rule.
//!
//! [`run_optimistic`]: every agent drives its own optimistic shortest path
//! (unknown edges assumed open, ties toward known-open ones, as the paper's
//! non-collaborative planner), one edge at a time. Observations are shared
//! the moment they are made (arriving at a node reveals its incident edges),
//! each agent replans only itself at each node it reaches, and nobody ever
//! waits or is interrupted. Events are taken in time order, ties by agent
//! index, so a run is deterministic.
//!
//! [`true_bound`]: every agent drives its shortest path in the true weather
//! (and true pace) from t = 0 and never waits: the makespan no policy that
//! must discover the weather can beat on any trial.

use shared_msgs::NodeId;

use super::pace::TruePace;
use super::weather::Weather;
use crate::belief::Belief;
use crate::graph::{AgentSpec, Graph};
use crate::paths::{dijkstra, edge_between};
use crate::planner::route::{risk_cost, weather_cost};

/// One agent's figures in a run without waits.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentRun {
    /// Graph distance driven, m.
    pub distance_m: f64,
    /// When it reached its goal, s.
    pub finish_s: f64,
}

/// A run of the whole team.
#[derive(Clone, Debug, PartialEq)]
pub struct TeamRun {
    pub agents: Vec<AgentRun>,
}

impl TeamRun {
    /// The last finish time.
    pub fn makespan_s(&self) -> f64 {
        self.agents.iter().map(|a| a.finish_s).fold(0.0, f64::max)
    }
}

/// Why a run could not finish: some agent's goal is cut off in this weather
/// (evaluation samples only good weathers, so this names a bug or a bad input).
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("agent `{agent}` cannot reach its goal in this weather")]
pub struct Unreachable {
    pub agent: String,
}

fn pace_of(pace: Option<&TruePace>, agent: usize, edge: usize) -> f64 {
    pace.map_or(1.0, |p| p.factor(agent, edge))
}

/// The true clairvoyant bound: each agent's fastest route in the true weather.
pub fn true_bound(
    graph: &Graph,
    weather: &Weather,
    agents: &[AgentSpec],
    pace: Option<&TruePace>,
) -> Result<TeamRun, Unreachable> {
    let open = weather_cost(graph, &weather.blocked);
    let mut runs = Vec::with_capacity(agents.len());
    for (i, a) in agents.iter().enumerate() {
        // Seconds per edge at the agent's true speed on it.
        let tree = dijkstra(graph, a.goal, |e| {
            Some(open(e)? / (a.speed_mps * pace_of(pace, i, e.0 as usize)))
        });
        let unreachable = || Unreachable {
            agent: a.id.clone(),
        };
        let edges = tree.edges_from(a.start);
        if a.start != a.goal && edges.is_empty() {
            return Err(unreachable());
        }
        let finish_s = tree.distance(a.start).ok_or_else(unreachable)?;
        runs.push(AgentRun {
            distance_m: edges.iter().map(|&e| graph.edge(e).length_m).sum(),
            finish_s,
        });
    }
    Ok(TeamRun { agents: runs })
}

/// Where an agent is: at `node` from `since_s` (deciding), or done.
#[derive(Clone, Copy, Debug, PartialEq)]
struct At {
    node: NodeId,
    since_s: f64,
    done: bool,
}

/// Reveals every edge incident to `n`.
fn reveal(graph: &Graph, weather: &Weather, belief: &mut Belief, n: NodeId) {
    for &e in graph.incident(n) {
        let blocked = weather.blocked.get(e.0 as usize).copied().unwrap_or(false);
        belief.observe(e, !blocked);
    }
}

/// The asynchronous optimistic policy in `weather`, from the agents' starts.
pub fn run_optimistic(
    graph: &Graph,
    weather: &Weather,
    agents: &[AgentSpec],
    pace: Option<&TruePace>,
) -> Result<TeamRun, Unreachable> {
    let mut belief = Belief::prior(graph);
    for a in agents {
        reveal(graph, weather, &mut belief, a.start);
    }
    let mut at: Vec<At> = agents
        .iter()
        .map(|a| At {
            node: a.start,
            since_s: 0.0,
            done: false,
        })
        .collect();
    let mut runs: Vec<AgentRun> = agents
        .iter()
        .map(|_| AgentRun {
            distance_m: 0.0,
            finish_s: 0.0,
        })
        .collect();
    // Each step moves one agent over one edge (or finishes it). The belief
    // changes at most `unknown` times (each uncertain edge is revealed once),
    // and while it stands still every agent walks one shortest path (each
    // node at most once): a longer run is a bug, not a policy.
    let unknown = graph.edges.iter().filter(|e| e.p_blocked > 0.0).count();
    let max_steps = (unknown + 1) * (graph.nodes.len() + 1) * agents.len().max(1) + agents.len();
    for _ in 0..max_steps {
        // The next agent to decide: earliest arrival, then lowest index.
        let Some(i) = (0..agents.len())
            .filter(|&i| !at[i].done)
            .min_by(|&x, &y| at[x].since_s.total_cmp(&at[y].since_s).then(x.cmp(&y)))
        else {
            return Ok(TeamRun { agents: runs });
        };
        let a = &agents[i];
        let here = at[i];
        let unreachable = || Unreachable {
            agent: a.id.clone(),
        };
        // What it sees on arriving, shared before anyone decides later.
        reveal(graph, weather, &mut belief, here.node);
        if here.node == a.goal {
            at[i].done = true;
            runs[i].finish_s = here.since_s;
            continue;
        }
        let tree = dijkstra(graph, a.goal, risk_cost(graph, &belief, 0.0));
        let path = tree.path_from(here.node).ok_or_else(unreachable)?;
        let next = *path.get(1).ok_or_else(unreachable)?;
        let e = edge_between(graph, &belief, here.node, next).ok_or_else(unreachable)?;
        let len = graph.edge(e).length_m;
        let dt = len / (a.speed_mps * pace_of(pace, i, e.0 as usize));
        runs[i].distance_m += len;
        at[i] = At {
            node: next,
            since_s: here.since_s + dt,
            done: false,
        };
    }
    Err(Unreachable {
        agent: agents
            .iter()
            .zip(&at)
            .find(|(_, s)| !s.done)
            .map_or_else(String::new, |(a, _)| a.id.clone()),
    })
}
