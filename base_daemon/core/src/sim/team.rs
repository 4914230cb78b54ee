//! The abstract team simulator: event-driven, continuous time, on the graph.
//!
//! Agents stand at nodes or move along edges at their speeds and execute
//! [`PlannedAction`]s. Arriving at a node (and standing at the start) reveals
//! every unknown incident edge. A macro-action whose next edge turns out blocked
//! ends at that edge's start node. The interrupt rule of DESIGN.md: when any
//! agent finishes its macro-action, every other agent is interrupted — one
//! between nodes finishes its edge (and the sense primitives directly after it),
//! then stops; a waiting agent stops at once. When all have stopped the planner
//! is asked again, so every decision sees the whole team at nodes. An agent that
//! stops at its goal is finished; makespan = the last finish time.

use std::hash::Hasher;
use std::time::{Duration, Instant};

use shared_msgs::{EdgeId, NodeId};

use super::pace::TruePace;
use super::weather::Weather;
use crate::belief::{Belief, EdgeState};
use crate::graph::{AgentSpec, Graph};
use crate::paths::edge_between;
use crate::plan::{AgentView, PlanError, PlanRequest, PlannedAction, TeamPlanner};
use crate::speeds::{SpeedEstimate, SpeedModel};

/// Guards against planners that never finish.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimLimits {
    /// Most decisions (team replans) in one run.
    pub max_decisions: usize,
    /// Longest single wait, seconds (longer requested waits are cut to it).
    pub max_wait_s: f64,
}

impl SimLimits {
    /// Limits scaled to the problem: decisions grow with nodes, edges and
    /// agents; a wait never exceeds the time the slowest agent needs to drive
    /// every edge once.
    pub fn for_problem(graph: &Graph, agents: &[AgentSpec]) -> Self {
        let total_m: f64 = graph.edges.iter().map(|e| e.length_m).sum();
        let slowest = agents
            .iter()
            .map(|a| a.speed_mps)
            .fold(f64::INFINITY, f64::min);
        let max_wait_s = if slowest.is_finite() && slowest > 0.0 {
            (total_m / slowest).max(1.0)
        } else {
            1.0
        };
        SimLimits {
            max_decisions: 8 * (graph.nodes.len() + graph.edges.len() + 4) * agents.len().max(1),
            max_wait_s,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SimError {
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error("planner returned {got} actions for {expected} agents")]
    ActionCount { expected: usize, got: usize },
    #[error("agent `{agent}`: invalid action: {why}")]
    BadAction { agent: String, why: String },
    #[error("livelock guard: {decisions} decisions without every agent reaching its goal")]
    Livelock { decisions: usize },
    #[error(
        "stalled at t = {now_s:.3} s: no agent was given anything to do, but not every agent is at its goal"
    )]
    Stalled { now_s: f64 },
}

/// A hash of a decision point as a planner sees it: the belief and each
/// agent's `(node, done)`. Equal decision points hash equal.
///
/// The belief is packed two bits an edge, 32 edges a word, and the words and
/// agents go through `FxHasher` (rustc's multiply-rotate hash, a few cycles a
/// word; SipHash was 7 % of a planning run), then a SplitMix64 finaliser so
/// every input bit reaches every output bit.
pub fn state_key(belief: &Belief, agents: impl Iterator<Item = (NodeId, bool)>) -> u64 {
    let mut h = rustc_hash::FxHasher::default();
    h.write_usize(belief.edges.len());
    for chunk in belief.edges.chunks(32) {
        let mut word = 0u64;
        for (k, s) in chunk.iter().enumerate() {
            let bits: u64 = match s {
                EdgeState::Open => 1,
                EdgeState::Blocked => 2,
                EdgeState::Unknown => 3,
            };
            word |= bits << (2 * k);
        }
        h.write_u64(word);
    }
    for (node, done) in agents {
        h.write_u32(u32::from(node.0) << 1 | u32::from(done));
    }
    crate::sim::weather::derive_seed(h.finish(), 0)
}

/// Program buffers a rollout lends its simulator ([`TeamSim::swap_programs`]),
/// so a fresh simulator does not allocate its agents' programs again.
#[derive(Clone, Debug, Default)]
pub struct ProgramBuffers {
    programs: Vec<Vec<Prim>>,
    launched: Vec<usize>,
}

/// A primitive of a compiled macro-action.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Prim {
    Goto(NodeId),
    Sense,
    Wait(f64),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Motion {
    Stopped,
    Moving {
        edge: EdgeId,
        to: NodeId,
        depart: f64,
        arrive: f64,
    },
    Waiting {
        since: f64,
        until: f64,
    },
}

/// One agent in the simulator.
#[derive(Clone, Debug)]
pub struct SimAgent {
    pub spec: AgentSpec,
    /// The last node reached.
    pub at: NodeId,
    /// When the agent last arrived at `at`.
    pub arrived_s: f64,
    pub finished: bool,
    /// The planner reported the goal unreachable.
    pub unreachable: bool,
    pub finish_s: Option<f64>,
    /// Graph distance travelled.
    pub distance_m: f64,
    /// Time spent moving.
    pub moving_s: f64,
    /// Time spent in `Wait` actions.
    pub explicit_wait_s: f64,
    motion: Motion,
    program: Vec<Prim>,
    pc: usize,
    interrupted: bool,
}

impl SimAgent {
    fn new(spec: AgentSpec, at: NodeId, now_s: f64, finished: bool) -> Self {
        SimAgent {
            spec,
            at,
            arrived_s: now_s,
            finished,
            unreachable: false,
            finish_s: finished.then_some(now_s),
            distance_m: 0.0,
            moving_s: 0.0,
            explicit_wait_s: 0.0,
            motion: Motion::Stopped,
            program: Vec::new(),
            pc: 0,
            interrupted: false,
        }
    }
    /// Done for this run: at the goal or reported unreachable.
    pub fn done(&self) -> bool {
        self.finished || self.unreachable
    }
    /// Time standing still while not done (explicit waits plus waiting for the
    /// team to stop after an interrupt), up to `end_s`.
    pub fn wait_s(&self, end_s: f64) -> f64 {
        (self.finish_s.unwrap_or(end_s) - self.moving_s).max(0.0)
    }
    fn busy(&self) -> bool {
        self.motion != Motion::Stopped
    }
    fn next_event(&self) -> Option<f64> {
        match self.motion {
            Motion::Stopped => None,
            Motion::Moving { arrive, .. } => Some(arrive),
            Motion::Waiting { until, .. } => Some(until),
        }
    }
}

/// What starting or resuming a program at a node led to.
#[derive(PartialEq)]
enum Advance {
    Busy,
    Done,
}

/// The simulator state for one trial.
#[derive(Clone, Debug)]
pub struct TeamSim<'a> {
    graph: &'a Graph,
    weather: &'a Weather,
    pub belief: Belief,
    pub agents: Vec<SimAgent>,
    pub now_s: f64,
    /// Decisions (steps) so far.
    pub decisions: usize,
    limits: SimLimits,
    /// How much faster or slower than planned each agent drives each edge
    /// (`None`: exactly as planned, as in a planner's rollouts).
    pace: Option<TruePace>,
    /// `step`'s list of launched agents, kept for its buffer.
    launched: Vec<usize>,
}

impl<'a> TeamSim<'a> {
    /// A fresh trial: prior belief, agents at their starts (start nodes revealed).
    pub fn new(
        graph: &'a Graph,
        weather: &'a Weather,
        specs: &[AgentSpec],
        limits: SimLimits,
    ) -> Self {
        let agents = specs
            .iter()
            .map(|s| SimAgent::new(s.clone(), s.start, 0.0, s.start == s.goal))
            .collect();
        Self::assemble(graph, weather, Belief::prior(graph), agents, 0.0, limits)
    }

    /// Resumes from a decision point (used by planners for rollouts): agents
    /// at their nodes; finished ones count as finished at `now_s`.
    pub fn resume(
        graph: &'a Graph,
        weather: &'a Weather,
        belief: Belief,
        views: &[AgentView],
        now_s: f64,
        limits: SimLimits,
    ) -> Self {
        let agents = views
            .iter()
            .map(|v| {
                SimAgent::new(
                    v.spec.clone(),
                    v.at,
                    now_s,
                    v.finished || v.at == v.spec.goal,
                )
            })
            .collect();
        Self::assemble(graph, weather, belief, agents, now_s, limits)
    }

    fn assemble(
        graph: &'a Graph,
        weather: &'a Weather,
        belief: Belief,
        agents: Vec<SimAgent>,
        now_s: f64,
        limits: SimLimits,
    ) -> Self {
        let mut sim = TeamSim {
            graph,
            weather,
            belief,
            agents,
            now_s,
            decisions: 0,
            limits,
            pace: None,
            launched: Vec::new(),
        };
        for i in 0..sim.agents.len() {
            sim.reveal(sim.agents[i].at);
        }
        sim
    }

    /// Agents drive at `pace` × their planned speed (`eval`'s true speeds).
    pub fn with_pace(mut self, pace: TruePace) -> Self {
        self.pace = Some(pace);
        self
    }

    pub fn graph(&self) -> &'a Graph {
        self.graph
    }
    pub fn weather(&self) -> &'a Weather {
        self.weather
    }

    fn reveal(&mut self, n: NodeId) {
        for &e in self.graph.incident(n) {
            if self.belief.state(e) == EdgeState::Unknown {
                self.belief.observe(e, !self.weather.is_blocked(e));
            }
        }
    }

    /// The agents as a planner sees them.
    pub fn views(&self) -> Vec<AgentView> {
        self.agents
            .iter()
            .map(|a| AgentView {
                spec: a.spec.clone(),
                at: a.at,
                finished: a.done(),
            })
            .collect()
    }

    /// True when every agent is at its goal (or reported it unreachable).
    pub fn all_done(&self) -> bool {
        self.agents.iter().all(SimAgent::done)
    }

    /// The last finish time so far (0 if nobody finished).
    pub fn makespan_s(&self) -> f64 {
        self.agents
            .iter()
            .filter_map(|a| a.finish_s)
            .fold(0.0, f64::max)
    }

    /// Swaps the agents' program buffers (and `step`'s launched list) with `bufs` (grown to one per agent
    /// on first use). Called at a decision point (every agent stopped, so no
    /// program is running) and again when the rollout is over, it lends a
    /// fresh simulator warm buffers and takes them back; the contents are
    /// cleared, as `step` compiles every program anew.
    pub fn swap_programs(&mut self, bufs: &mut ProgramBuffers) {
        if bufs.programs.len() < self.agents.len() {
            bufs.programs.resize_with(self.agents.len(), Vec::new);
        }
        std::mem::swap(&mut self.launched, &mut bufs.launched);
        for (a, b) in self.agents.iter_mut().zip(bufs.programs.iter_mut()) {
            debug_assert!(!a.busy());
            std::mem::swap(&mut a.program, b);
            a.program.clear();
            a.pc = 0;
        }
    }

    /// A hash of what a planner can see: belief, positions, done flags.
    pub fn state_key(&self) -> u64 {
        state_key(&self.belief, self.agents.iter().map(|a| (a.at, a.done())))
    }

    /// Runs `planner` until every agent is done; `on_decision` gets the wall
    /// time of each `plan` call.
    pub fn run(
        &mut self,
        planner: &mut dyn TeamPlanner,
        on_decision: impl FnMut(Duration),
    ) -> Result<(), SimError> {
        self.run_with(planner, SpeedModel::Nominal, on_decision)
    }

    /// [`TeamSim::run`] with the speeds `model` shows the planner: with
    /// `Learned`, each agent's [`SpeedEstimate`], fed after every decision
    /// with the graph length it drove and the time it spent moving, as the
    /// coordinator feeds it from each result.
    pub fn run_with(
        &mut self,
        planner: &mut dyn TeamPlanner,
        model: SpeedModel,
        mut on_decision: impl FnMut(Duration),
    ) -> Result<(), SimError> {
        let mut estimates: Vec<SpeedEstimate> = self
            .agents
            .iter()
            .map(|a| SpeedEstimate::new(a.spec.speed_mps))
            .collect();
        while !self.all_done() {
            let mut views = self.views();
            for (v, e) in views.iter_mut().zip(&estimates) {
                v.spec = model.planned(&v.spec, e);
            }
            let before: Vec<(f64, f64)> = self
                .agents
                .iter()
                .map(|a| (a.distance_m, a.moving_s))
                .collect();
            let req = PlanRequest {
                graph: self.graph,
                belief: &self.belief,
                agents: &views,
                now_s: self.now_s,
            };
            let t0 = Instant::now();
            let plan = planner.plan(&req)?;
            on_decision(t0.elapsed());
            self.step(&plan.actions)?;
            for ((a, (d0, m0)), e) in self.agents.iter().zip(before).zip(&mut estimates) {
                e.observe(a.distance_m - d0, a.moving_s - m0);
            }
        }
        Ok(())
    }

    fn bad(&self, i: usize, why: impl Into<String>) -> SimError {
        SimError::BadAction {
            agent: self.agents[i].spec.id.clone(),
            why: why.into(),
        }
    }

    /// Checks a node path against the graph and the agent's position.
    fn check_path(&self, i: usize, path: &[NodeId]) -> Result<(), SimError> {
        let at = self.agents[i].at;
        match path.first() {
            None => return Err(self.bad(i, "empty path")),
            Some(&p) if p != at => {
                return Err(self.bad(
                    i,
                    format!("path starts at node {} but the agent is at {}", p.0, at.0),
                ));
            }
            _ => {}
        }
        for w in path.windows(2) {
            let (u, v) = (w[0], w[1]);
            let adjacent = (u.0 as usize) < self.graph.nodes.len()
                && self
                    .graph
                    .incident(u)
                    .iter()
                    .any(|&e| self.graph.edge(e).other(u) == v);
            if !adjacent {
                return Err(self.bad(i, format!("no edge between nodes {} and {}", u.0, v.0)));
            }
        }
        if path.len() > 1
            && (self.agents[i].spec.speed_mps.is_nan() || self.agents[i].spec.speed_mps <= 0.0)
        {
            return Err(self.bad(i, "speed must be positive to move"));
        }
        Ok(())
    }

    /// Turns an action into agent `i`'s program.
    fn compile(&mut self, i: usize, action: &PlannedAction) -> Result<(), SimError> {
        // Checked first, so a refused action leaves the agent as it was.
        match action {
            PlannedAction::GoToGoal { path } => self.check_path(i, path)?,
            PlannedAction::Sense { path, edge } => {
                self.check_path(i, path)?;
                let last = path.last().copied().unwrap_or(self.agents[i].at);
                let incident = self.graph.incident(last).contains(edge);
                if !incident {
                    return Err(self.bad(
                        i,
                        format!("sense edge {} is not incident to node {}", edge.0, last.0),
                    ));
                }
            }
            PlannedAction::Wait { .. } | PlannedAction::Idle { .. } => {}
        }
        // The agent's old program buffer is reused (no allocation once warm).
        let mut program = std::mem::take(&mut self.agents[i].program);
        program.clear();
        match action {
            PlannedAction::GoToGoal { path } => {
                program.extend(path.iter().skip(1).map(|&n| Prim::Goto(n)));
            }
            PlannedAction::Sense { path, .. } => {
                program.extend(path.iter().skip(1).map(|&n| Prim::Goto(n)));
                program.push(Prim::Sense);
            }
            PlannedAction::Wait { max_s } => {
                let d = if max_s.is_nan() {
                    0.0
                } else {
                    max_s.clamp(0.0, self.limits.max_wait_s)
                };
                program.push(Prim::Wait(d));
            }
            PlannedAction::Idle { goal_unreachable } => {
                if *goal_unreachable {
                    self.agents[i].unreachable = true;
                }
            }
        }
        let a = &mut self.agents[i];
        a.program = program;
        a.pc = 0;
        a.interrupted = false;
        Ok(())
    }

    /// Runs agent `i`'s program from its node at `now_s` until it starts a
    /// timed primitive (`Busy`) or the macro-action ends (`Done`).
    fn advance(&mut self, i: usize) -> Advance {
        let now = self.now_s;
        loop {
            let a = &self.agents[i];
            let Some(&p) = a.program.get(a.pc) else {
                let a = &mut self.agents[i];
                a.program.clear();
                a.pc = 0;
                return Advance::Done;
            };
            match p {
                Prim::Sense => self.agents[i].pc += 1,
                Prim::Goto(v) => {
                    let at = a.at;
                    let Some(e) = edge_between(self.graph, &self.belief, at, v) else {
                        // Every edge to `v` is known blocked: the macro-action ends here.
                        let a = &mut self.agents[i];
                        a.program.clear();
                        a.pc = 0;
                        return Advance::Done;
                    };
                    let factor = self
                        .pace
                        .as_ref()
                        .map_or(1.0, |p| p.factor(i, e.0 as usize));
                    let dt = self.graph.edge(e).length_m / (a.spec.speed_mps * factor);
                    let a = &mut self.agents[i];
                    a.motion = Motion::Moving {
                        edge: e,
                        to: v,
                        depart: now,
                        arrive: now + dt,
                    };
                    a.pc += 1;
                    return Advance::Busy;
                }
                Prim::Wait(d) => {
                    let a = &mut self.agents[i];
                    a.motion = Motion::Waiting {
                        since: now,
                        until: now + d,
                    };
                    a.pc += 1;
                    return Advance::Busy;
                }
            }
        }
    }

    /// Interrupts every agent but `except`.
    fn interrupt(&mut self, except: usize) {
        let now = self.now_s;
        for (j, a) in self.agents.iter_mut().enumerate() {
            if j == except {
                continue;
            }
            match a.motion {
                Motion::Waiting { since, .. } => {
                    a.explicit_wait_s += now - since;
                    a.motion = Motion::Stopped;
                    a.program.clear();
                    a.pc = 0;
                }
                Motion::Moving { .. } => a.interrupted = true,
                Motion::Stopped => {
                    a.program.clear();
                    a.pc = 0;
                }
            }
        }
    }

    /// Executes one joint decision: launches every agent's action and runs
    /// events until the whole team has stopped.
    pub fn step(&mut self, actions: &[PlannedAction]) -> Result<(), SimError> {
        if actions.len() != self.agents.len() {
            return Err(SimError::ActionCount {
                expected: self.agents.len(),
                got: actions.len(),
            });
        }
        self.decisions += 1;
        if self.decisions > self.limits.max_decisions {
            return Err(SimError::Livelock {
                decisions: self.limits.max_decisions,
            });
        }
        let mut launched = std::mem::take(&mut self.launched);
        launched.clear();
        for (i, action) in actions.iter().enumerate() {
            if self.agents[i].done() {
                continue;
            }
            if let Err(e) = self.compile(i, action) {
                self.launched = launched;
                return Err(e);
            }
            if !self.agents[i].program.is_empty() {
                launched.push(i);
            }
        }
        if launched.is_empty() {
            self.launched = launched;
            return if self.all_done() {
                Ok(())
            } else {
                Err(SimError::Stalled { now_s: self.now_s })
            };
        }
        let mut interrupted = false;
        let mut first_done = None;
        for &i in &launched {
            if self.advance(i) == Advance::Done && first_done.is_none() {
                first_done = Some(i);
            }
        }
        self.launched = launched;
        if let Some(i) = first_done {
            self.interrupt(i);
            interrupted = true;
        }
        while let Some((j, t)) = self
            .agents
            .iter()
            .enumerate()
            .filter_map(|(j, a)| a.next_event().map(|t| (j, t)))
            .min_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)))
        {
            self.now_s = t.max(self.now_s);
            let finished_macro = match self.agents[j].motion {
                Motion::Moving {
                    edge,
                    to,
                    depart,
                    arrive,
                } => {
                    let len = self.graph.edge(edge).length_m;
                    let a = &mut self.agents[j];
                    a.at = to;
                    a.arrived_s = self.now_s;
                    a.distance_m += len;
                    a.moving_s += arrive - depart;
                    a.motion = Motion::Stopped;
                    self.reveal(to);
                    let a = &mut self.agents[j];
                    if a.interrupted {
                        // Finish the sense primitives directly after this edge
                        // (arriving revealed them), then stop.
                        while a.program.get(a.pc) == Some(&Prim::Sense) {
                            a.pc += 1;
                        }
                        a.program.clear();
                        a.pc = 0;
                        false
                    } else {
                        self.advance(j) == Advance::Done
                    }
                }
                Motion::Waiting { since, until } => {
                    let a = &mut self.agents[j];
                    a.explicit_wait_s += until - since;
                    a.motion = Motion::Stopped;
                    self.advance(j) == Advance::Done
                }
                Motion::Stopped => false,
            };
            if finished_macro && !interrupted {
                self.interrupt(j);
                interrupted = true;
            }
        }
        for a in &mut self.agents {
            debug_assert!(!a.busy());
            if !a.finished && a.at == a.spec.goal {
                a.finished = true;
                a.finish_s = Some(a.arrived_s);
            }
        }
        Ok(())
    }
}
