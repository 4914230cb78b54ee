//! What an operator looks at: the mission as it unfolds, gathered from the
//! station's outputs and views into one model, shown live by the console and
//! written by the recorders. Sans-IO like the station: every call takes the
//! driver's `now` (ms), and nothing here knows about sockets, files or
//! wall-clock time.
//!
//! - [`MissionMap`]: the fixed picture (graph, robots), built once.
//! - [`Monitor::handle_output`]: each station output, in order (log lines,
//!   sense results, commands and their routes, plans).
//! - [`Monitor::handle_view`]: the team view and belief at the driver's rate
//!   (poses and tracks, links, edge states).
//! - [`Monitor::snapshot`]: everything that changes, as one serialisable
//!   value; [`Monitor::poll_event`]: what happened, in order, for recorders.
//!
//! - [`Feed`]: one monitor and the [`MonitorSink`]s it feeds.
//!
//! Bounds: tracks keep at most [`TRACK_POINTS`] points per robot (a point
//! every [`TRACK_STEP_M`] of travel, thinned by half when full), the log the
//! last [`LOG_ENTRIES`] lines, the sense history the last [`SENSE_ENTRIES`]
//! results, and the event queue at most [`EVENT_QUEUE`] events (the oldest
//! go first, counted in [`Snapshot::events_dropped`]).

mod describe;
mod feed;
mod map;

use std::collections::VecDeque;

use serde::Serialize;
use shared_msgs::geo::LocalFrame;
use shared_msgs::{AgentId, EdgeId, MacroKind, Message};

use crate::belief::{Belief, EdgeState};
use crate::coordinator::{Coordinator, LinkStatus, MissionEvent, Phase};
use crate::graph::Mission;
use crate::plan::{Plan, PlannedAction};
use crate::station::{Output, TeamView};

pub use describe::{
    Level, describe_command, describe_event, describe_note, describe_output, describe_result,
    describe_send,
};
pub use feed::{Feed, MonitorSink, VIEW_PERIOD_MS};
pub use map::{MapEdge, MapNode, MapRobot, MissionMap};

/// Track points kept per robot.
pub const TRACK_POINTS: usize = 1024;
/// Travel between two track points, metres.
pub const TRACK_STEP_M: f64 = 2.0;
/// Log lines kept.
pub const LOG_ENTRIES: usize = 500;
/// Log lines a snapshot carries (the newest).
pub const SNAPSHOT_LOG: usize = 60;
/// Sense results kept.
pub const SENSE_ENTRIES: usize = 256;
/// Events queued for [`Monitor::poll_event`].
pub const EVENT_QUEUE: usize = 4096;

/// One log line.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LogEntry {
    /// Increases by one per line, from 1: a viewer that reconnects merges by it.
    pub seq: u64,
    pub t_ms: u64,
    pub level: Level,
    pub text: String,
}

/// Where an edge's state came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Known from the map (`p_blocked` 0).
    Prior,
    /// A robot sensed it, or failed on it.
    Robot,
    /// The operator reported it.
    Operator,
}

/// One sense result as it arrived.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SenseRecord {
    pub t_ms: u64,
    pub robot: String,
    pub edge: u16,
    pub edge_name: String,
    pub traversable: bool,
}

/// An edge's state now.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EdgeView {
    /// `unknown`, `open` or `blocked`.
    pub state: &'static str,
    pub source: Source,
    /// The robot whose result settled it (`operator` for a report), and when.
    pub by: Option<String>,
    pub t_ms: Option<u64>,
}

/// A robot's pose in the mission frame (REP 103: ENU, heading from East,
/// counter-clockwise).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PoseView {
    pub x: f64,
    pub y: f64,
    pub heading_rad: f64,
    pub lon: f64,
    pub lat: f64,
}

/// The macro-action a robot is executing.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CommandView {
    pub id: u32,
    pub epoch: u32,
    pub kind: &'static str,
    /// Node indices of its route, from where it started.
    pub route: Vec<u16>,
    pub sense_edge: Option<u16>,
    pub wait_s: Option<f64>,
    pub sent_ms: u64,
}

/// A link as the team table shows it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LinkRow {
    /// `ok`, `degraded`, `lost` (of the session), or `none` for drivers without sessions.
    pub state: &'static str,
    pub established: bool,
    pub srtt_ms: u32,
    pub loss_permille: u16,
    pub retransmits: u32,
    pub rejected: u32,
    pub pending: usize,
    /// Time since the last authenticated frame.
    pub heard_ago_ms: Option<u64>,
}

/// A robot now.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RobotView {
    pub id: u8,
    pub name: String,
    /// `waiting`, `idle`, `navigate`, `sense`, `wait`, `hold`, `finished`, `absent`.
    pub phase: String,
    pub pose: Option<PoseView>,
    pub speed_mps: f64,
    /// `ok`, `degraded`, `lost` (the estimator's health).
    pub health: Option<&'static str>,
    pub node: u16,
    pub command: Option<CommandView>,
    /// Index into the command's route of the node being driven to.
    pub path_index: Option<u8>,
    /// Seconds to the end of the current route at the robot's nominal speed.
    pub eta_s: Option<f64>,
    pub link: LinkRow,
    /// The coordinator's view of the link (`up`, `degraded`, `lost`, `unknown`).
    pub coordinator_link: &'static str,
    pub finished: Option<String>,
    /// `[x, y, t_s]` points, oldest first.
    pub track: Vec<[f64; 3]>,
}

/// The team and the planner.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TeamRow {
    pub epoch: u32,
    /// `starting`, `executing`, `gathering`, `complete`.
    pub phase: &'static str,
    pub stopped: bool,
    pub planning: bool,
    pub elapsed_ms: u64,
    pub expected_remaining_ms: Option<u64>,
    /// The planner's expected makespan at the last replan, seconds from then.
    pub expected_makespan_s: Option<f64>,
    /// Wall-clock time of the last decision, and the mean over all.
    pub decision_ms: Option<f64>,
    pub mean_decision_ms: Option<f64>,
    pub decisions: u32,
    pub complete: bool,
}

/// Everything that changes, at one instant.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Snapshot {
    pub t_ms: u64,
    pub team: TeamRow,
    pub robots: Vec<RobotView>,
    /// Per edge, in graph order.
    pub edges: Vec<EdgeView>,
    /// The newest sense results, oldest first.
    pub sensed: Vec<SenseRecord>,
    /// The newest log lines, oldest first.
    pub log: Vec<LogEntry>,
    pub events_dropped: u64,
}

/// A plan as recorded.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanRecord {
    pub t_ms: u64,
    pub epoch: u32,
    pub expected_makespan_s: Option<f64>,
    /// One per robot, in mission order.
    pub actions: Vec<PlanLine>,
}

/// One robot's part of a plan, in words.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanLine {
    pub robot: String,
    /// e.g. `go to goal A→B→G`, `sense B-C via A→B`, `wait ≤ 30.0 s`.
    pub action: String,
}

/// What happened, in order, for recorders.
#[derive(Clone, Debug, PartialEq)]
pub enum MonitorEvent {
    Log(LogEntry),
    Sensed(SenseRecord),
    Planned(PlanRecord),
    /// A decision took this long (wall clock, ms).
    Decision {
        t_ms: u64,
        decision_ms: f64,
    },
    /// An edge's state changed (the snapshot has the new states).
    BeliefChanged {
        t_ms: u64,
    },
}

#[derive(Clone, Debug, Default)]
struct Robot {
    command: Option<CommandView>,
    track: VecDeque<[f64; 3]>,
}

/// The operator's model of the mission. See the module documentation.
pub struct Monitor {
    map: MissionMap,
    mission: Mission,
    frame: LocalFrame,
    robots: Vec<Robot>,
    edges: Vec<EdgeView>,
    sensed: VecDeque<SenseRecord>,
    log: VecDeque<LogEntry>,
    seq: u64,
    events: VecDeque<MonitorEvent>,
    events_on: bool,
    events_dropped: u64,
    expected_makespan_s: Option<f64>,
    decisions: Vec<f64>,
    view: Option<TeamView>,
    now: u64,
}

fn edge_state_name(s: EdgeState) -> &'static str {
    match s {
        EdgeState::Open => "open",
        EdgeState::Blocked => "blocked",
        EdgeState::Unknown => "unknown",
    }
}

fn kind_name(k: MacroKind) -> &'static str {
    match k {
        MacroKind::GoToGoal => "go to goal",
        MacroKind::Sense => "sense",
        MacroKind::Wait => "wait",
    }
}

impl Monitor {
    pub fn new(mission: &Mission) -> Self {
        let belief = Belief::prior(&mission.graph);
        let edges = (0..mission.graph.edges.len())
            .map(|i| EdgeView {
                state: edge_state_name(belief.state(EdgeId(i as u16))),
                source: Source::Prior,
                by: None,
                t_ms: None,
            })
            .collect();
        Monitor {
            map: MissionMap::new(mission),
            mission: mission.clone(),
            frame: LocalFrame::new(mission.graph.datum),
            robots: vec![Robot::default(); mission.agents.len()],
            edges,
            sensed: VecDeque::new(),
            log: VecDeque::new(),
            seq: 0,
            events: VecDeque::new(),
            events_on: false,
            events_dropped: 0,
            expected_makespan_s: None,
            decisions: Vec::new(),
            view: None,
            now: 0,
        }
    }

    /// Queue [`MonitorEvent`]s for [`Self::poll_event`] from now on (a
    /// recorder calls this; without it nothing is queued).
    pub fn enable_events(&mut self) {
        self.events_on = true;
    }

    pub fn map(&self) -> &MissionMap {
        &self.map
    }

    /// An agent's name (its id if it is not in the mission).
    pub fn name(&self, agent: AgentId) -> String {
        self.mission
            .agents
            .get((agent.0 as usize).wrapping_sub(1))
            .map_or_else(|| agent.to_string(), |a| a.id.clone())
    }

    fn push_event(&mut self, e: MonitorEvent) {
        if !self.events_on {
            return;
        }
        if self.events.len() >= EVENT_QUEUE {
            self.events.pop_front();
            self.events_dropped += 1;
        }
        self.events.push_back(e);
    }

    /// The next event, in order.
    pub fn poll_event(&mut self) -> Option<MonitorEvent> {
        self.events.pop_front()
    }

    /// A line for the log from the driver itself (e.g. an operator's command
    /// from the console).
    pub fn handle_note(&mut self, now: u64, level: Level, text: String) {
        self.seq += 1;
        let entry = LogEntry {
            seq: self.seq,
            t_ms: now,
            level,
            text,
        };
        if self.log.len() >= LOG_ENTRIES {
            self.log.pop_front();
        }
        self.log.push_back(entry.clone());
        self.push_event(MonitorEvent::Log(entry));
    }

    /// How long the driver's last decision took (wall clock).
    pub fn handle_decision(&mut self, now: u64, decision_ms: f64) {
        self.decisions.push(decision_ms);
        self.push_event(MonitorEvent::Decision {
            t_ms: now,
            decision_ms,
        });
    }

    /// One station output, in the order the station gave them.
    pub fn handle_output(&mut self, now: u64, out: &Output) {
        self.now = self.now.max(now);
        let g = &self.mission.graph;
        let names = |a: AgentId| self.name(a);
        if let Some((level, text)) = describe_output(g, &names, out) {
            self.handle_note(now, level, text);
        }
        match out {
            Output::Sent {
                agent,
                message: Message::MacroAction(a),
            } => {
                if let Some(r) = self.robots.get_mut((agent.0 as usize).wrapping_sub(1)) {
                    r.command = Some(CommandView {
                        id: a.command.0,
                        epoch: a.epoch.0,
                        kind: kind_name(a.kind),
                        route: a.path.iter().map(|p| p.node.0).collect(),
                        sense_edge: a.sense_target.map(|e| e.0),
                        wait_s: (a.kind == MacroKind::Wait).then_some(a.wait_ms as f64 / 1000.0),
                        sent_ms: now,
                    });
                }
            }
            Output::Received {
                agent,
                message: Message::MacroResult(res),
            } => {
                let robot = self.name(*agent);
                if let Some(r) = self.robots.get_mut((agent.0 as usize).wrapping_sub(1))
                    && r.command.as_ref().is_some_and(|c| c.id == res.command.0)
                {
                    r.command = None;
                }
                for o in &res.observations {
                    if (o.edge.0 as usize) >= self.edges.len() {
                        continue;
                    }
                    let rec = SenseRecord {
                        t_ms: now,
                        robot: robot.clone(),
                        edge: o.edge.0,
                        edge_name: self.mission.graph.edge_label(o.edge),
                        traversable: o.traversable,
                    };
                    if self.sensed.len() >= SENSE_ENTRIES {
                        self.sensed.pop_front();
                    }
                    self.sensed.push_back(rec.clone());
                    self.push_event(MonitorEvent::Sensed(rec));
                }
                let failed_on = res.failure.and_then(|f| f.edge);
                let settled = res.observations.iter().map(|o| o.edge).chain(failed_on);
                for e in settled {
                    if let Some(v) = self.edges.get_mut(e.0 as usize)
                        && v.state == "unknown"
                        && v.source == Source::Prior
                    {
                        v.source = Source::Robot;
                        v.by = Some(robot.clone());
                        v.t_ms = Some(now);
                    }
                }
            }
            Output::Mission(MissionEvent::OperatorObserved { edge, .. }) => {
                if let Some(v) = self.edges.get_mut(edge.0 as usize) {
                    v.source = Source::Operator;
                    v.by = Some("operator".to_string());
                    v.t_ms = Some(now);
                }
            }
            Output::Replanned { epoch, plan } => {
                self.expected_makespan_s = plan.expected_makespan_s;
                let rec = self.plan_record(now, epoch.0, plan);
                self.push_event(MonitorEvent::Planned(rec));
            }
            _ => {}
        }
    }

    fn plan_record(&self, now: u64, epoch: u32, plan: &Plan) -> PlanRecord {
        let g = &self.mission.graph;
        let route = |p: &[shared_msgs::NodeId]| {
            p.iter()
                .map(|n| g.node_label(*n))
                .collect::<Vec<_>>()
                .join("→")
        };
        let actions = plan
            .actions
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let what = match a {
                    PlannedAction::GoToGoal { path } => format!("go to goal {}", route(path)),
                    PlannedAction::Sense { path, edge } => {
                        format!("sense {} via {}", g.edge_label(*edge), route(path))
                    }
                    PlannedAction::Wait { max_s } => format!("wait ≤ {max_s:.1} s"),
                    PlannedAction::Idle { goal_unreachable } => if *goal_unreachable {
                        "idle (goal unreachable)"
                    } else {
                        "idle"
                    }
                    .to_string(),
                };
                PlanLine {
                    robot: self.name(Coordinator::agent_id(i)),
                    action: what,
                }
            })
            .collect();
        PlanRecord {
            t_ms: now,
            epoch,
            expected_makespan_s: plan.expected_makespan_s,
            actions,
        }
    }

    /// The team view and the belief at `now` (call at the rate the viewers
    /// need; tracks are sampled here).
    pub fn handle_view(&mut self, now: u64, view: TeamView, belief: &Belief) {
        self.now = self.now.max(now);
        let t_s = now as f64 / 1000.0;
        for (r, a) in self.robots.iter_mut().zip(&view.team.agents) {
            let Some(t) = a.telemetry else { continue };
            let (x, y) = (t.pos.e as f64, t.pos.n as f64);
            let far = r
                .track
                .back()
                .is_none_or(|p| (p[0] - x).hypot(p[1] - y) >= TRACK_STEP_M);
            if far {
                if r.track.len() >= TRACK_POINTS {
                    // Keep the first point and every other one after it.
                    let kept: VecDeque<[f64; 3]> = r
                        .track
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| i % 2 == 0)
                        .map(|(_, p)| *p)
                        .collect();
                    r.track = kept;
                }
                r.track.push_back([x, y, t_s]);
            }
        }
        let mut changed = false;
        for (i, e) in self.edges.iter_mut().enumerate() {
            let state = edge_state_name(belief.state(EdgeId(i as u16)));
            if e.state != state {
                changed = true;
                e.state = state;
                if e.source == Source::Prior {
                    // Settled by nothing this monitor saw (it started late).
                    e.source = Source::Operator;
                    e.t_ms = Some(now);
                }
            }
        }
        self.view = Some(view);
        if changed {
            self.push_event(MonitorEvent::BeliefChanged { t_ms: now });
        }
    }

    /// Everything that changes, now.
    pub fn snapshot(&self) -> Snapshot {
        let now = self.now;
        let view = self.view.as_ref();
        let team = view.map(|v| &v.team);
        let robots = self
            .mission
            .agents
            .iter()
            .enumerate()
            .map(|(i, spec)| self.robot_view(i, spec.speed_mps, view))
            .collect();
        let mean = (!self.decisions.is_empty())
            .then(|| self.decisions.iter().sum::<f64>() / self.decisions.len() as f64);
        Snapshot {
            t_ms: now,
            team: TeamRow {
                epoch: team.map_or(0, |t| t.epoch.0),
                phase: match team.map(|t| t.phase) {
                    None | Some(Phase::Starting) => "starting",
                    Some(Phase::Executing) => "executing",
                    Some(Phase::Gathering) => "gathering",
                    Some(Phase::Complete) => "complete",
                },
                stopped: team.is_some_and(|t| t.stopped),
                planning: view.is_some_and(|v| v.planning),
                elapsed_ms: team.map_or(0, |t| t.elapsed_ms),
                expected_remaining_ms: team.and_then(|t| t.expected_remaining_ms),
                expected_makespan_s: self.expected_makespan_s,
                decision_ms: self.decisions.last().copied(),
                mean_decision_ms: mean,
                decisions: self.decisions.len() as u32,
                complete: team.is_some_and(|t| t.phase == Phase::Complete),
            },
            robots,
            edges: self.edges.clone(),
            sensed: self.sensed.iter().cloned().collect(),
            log: self
                .log
                .iter()
                .skip(self.log.len().saturating_sub(SNAPSHOT_LOG))
                .cloned()
                .collect(),
            events_dropped: self.events_dropped,
        }
    }

    fn robot_view(&self, i: usize, speed: f64, view: Option<&TeamView>) -> RobotView {
        let id = Coordinator::agent_id(i);
        let robot = self.robots.get(i);
        let status = view.and_then(|v| v.team.agents.iter().find(|a| a.id == id));
        let link = view.and_then(|v| v.links.iter().find(|l| l.agent == id));
        let tel = status.and_then(|s| s.telemetry);
        let command = robot.and_then(|r| r.command.clone());
        let path_index = tel.filter(|t| t.command.is_some()).map(|t| t.path_index);
        let pose = tel.map(|t| {
            let (x, y) = (t.pos.e as f64, t.pos.n as f64);
            let (lat, lon) = self.frame.to_geo_deg(x, y);
            PoseView {
                x,
                y,
                heading_rad: t.heading as f64,
                lon,
                lat,
            }
        });
        let eta_s = match (&command, pose, path_index) {
            (Some(c), Some(p), Some(k)) if c.kind != "wait" => {
                let g = &self.mission.graph;
                let k = k as usize;
                let mut left = 0.0;
                let mut from = (p.x, p.y);
                for n in c.route.iter().skip(k.max(1)) {
                    let Some(node) = g.nodes.get(*n as usize) else {
                        break;
                    };
                    left += (node.enu.0 - from.0).hypot(node.enu.1 - from.1);
                    from = node.enu;
                }
                Some(left / speed)
            }
            _ => None,
        };
        let phase = match (status, tel) {
            (None, _) => "waiting".to_string(),
            (Some(s), _) if s.finished.is_some() => "finished".to_string(),
            (Some(s), _) if s.absent => "absent".to_string(),
            (Some(_), Some(t)) => format!("{:?}", t.primitive).to_lowercase(),
            (Some(_), None) => "waiting".to_string(),
        };
        RobotView {
            id: id.0,
            name: self.name(id),
            phase,
            pose,
            speed_mps: tel.map_or(0.0, |t| t.speed_mps as f64),
            health: tel.map(|t| match t.health {
                shared_msgs::EstimatorHealth::Ok => "ok",
                shared_msgs::EstimatorHealth::Degraded => "degraded",
                shared_msgs::EstimatorHealth::Lost => "lost",
            }),
            node: status.map_or(0, |s| s.node.0),
            command,
            path_index,
            eta_s,
            link: match link {
                Some(l) => LinkRow {
                    state: l.state.name(),
                    established: l.established,
                    srtt_ms: l.stats.link.srtt_ms,
                    loss_permille: l.stats.link.loss_permille,
                    retransmits: l.stats.link.retransmits,
                    rejected: l.stats.link.frames_rejected,
                    pending: l.pending,
                    heard_ago_ms: l.last_heard_ms.map(|t| self.now.saturating_sub(t)),
                },
                None => LinkRow {
                    state: "none",
                    established: false,
                    srtt_ms: 0,
                    loss_permille: 0,
                    retransmits: 0,
                    rejected: 0,
                    pending: 0,
                    heard_ago_ms: None,
                },
            },
            coordinator_link: match status.map(|s| s.link) {
                Some(LinkStatus::Up) => "up",
                Some(LinkStatus::Degraded) => "degraded",
                Some(LinkStatus::Lost) => "lost",
                Some(LinkStatus::Unknown) | None => "unknown",
            },
            finished: status.and_then(|s| s.finished).map(|f| f.to_string()),
            track: robot.map_or_else(Vec::new, |r| r.track.iter().copied().collect()),
        }
    }
}
