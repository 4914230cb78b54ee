//! A journal after the fact, as a recording (`base_daemon journal export`):
//! the same channels as a live recording, from the records alone; and/or as
//! a GIS export (`crate::geojson`, on the same feed).
//!
//! The state between two records is the coordinator's own: every record goes
//! through `base_core::coordinator::Replay`, and what the monitor is shown
//! comes from the replayed coordinator (belief, each agent's node, command,
//! finish and absence) and from the record itself, turned into the station
//! outputs a live run would have produced at that point (the plan and its
//! commands, interrupts, results with their observations, operator commands,
//! finishes). The monitor and the recorder then do what they do live.
//!
//! What a journal does not hold is not invented: there is no telemetry, so
//! each robot is placed at its last known node (heading along its last move)
//! as results arrive (so a GeoJSON track runs node to node, at the results'
//! times); no link statistics (no `/links/NAME` messages); no
//! decision times (`/planner` carries `decision_ms: null`). Times are the
//! records' own (`now_ms`; a record without one takes the previous time).

use std::path::Path;

use base_core::coordinator::{
    FinishReason, MissionEvent, OperatorCommand, Record, Replay, ResumeError,
};
use base_core::graph::Mission;
use base_core::monitor::{Feed, Level, MissionMap, VIEW_PERIOD_MS};
use base_core::plan::{Plan, PlannedAction};
use base_core::station::{Output, TeamView};
use shared_msgs::geo::Enu;
use shared_msgs::{
    AgentId, EstimatorHealth, Interrupt, MacroAction, MacroKind, Message, NodeId, Outcome,
    PrimitiveKind, Telemetry, VehicleClass,
};

use crate::geojson::GeoJsonSink;
use crate::recorder::{McapRecorder, RecordError};

/// What the GeoJSON export of a journal says its tracks are.
pub const JOURNAL_TRACKS: &str = "journal: nodes at result times";

/// What an export writes: at least one of the two files.
#[derive(Clone, Copy, Debug, Default)]
pub struct Outputs<'a> {
    /// The MCAP recording.
    pub mcap: Option<&'a Path>,
    /// The GIS export (`crate::geojson`; the journal's clock is the
    /// daemon's, Unix-epoch ms, so it carries ISO-8601 times).
    pub geojson: Option<&'a Path>,
    /// Per robot, its vehicle class (for the GeoJSON; missing ones are `other`).
    pub vehicles: &'a [VehicleClass],
}

/// What an export wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Exported {
    /// Records replayed into the recording.
    pub records: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("the journal holds no records")]
    Empty,
    #[error("nothing to write: give an MCAP or a GeoJSON output")]
    NoOutput,
    /// The journal is not this mission's, or names an agent it lacks: the
    /// records before it (`exported`) are in the recording, if one was made.
    #[error("{source}")]
    Replay {
        exported: usize,
        source: ResumeError,
    },
    #[error(transparent)]
    Record(#[from] RecordError),
    /// Writing an output failed (the error names the file).
    #[error("{0}")]
    Write(std::io::Error),
}

impl ExportError {
    /// How many records made it into the recording (0: none was made).
    pub fn exported(&self) -> usize {
        match self {
            ExportError::Replay { exported, .. } => *exported,
            _ => 0,
        }
    }
}

/// The record's time, if it has one.
fn record_ms(r: &Record) -> Option<u64> {
    match r {
        Record::Started { now_ms, .. }
        | Record::Plan { now_ms, .. }
        | Record::InterruptsSent { now_ms, .. }
        | Record::Result { now_ms, .. }
        | Record::AgentAbsent { now_ms, .. }
        | Record::AgentPresent { now_ms, .. }
        | Record::AgentFinished { now_ms, .. }
        | Record::Operator { now_ms, .. }
        | Record::PlannerFailed { now_ms, .. }
        | Record::Observed { now_ms, .. }
        | Record::Completed { now_ms } => Some(*now_ms),
        Record::AgentAt { .. } | Record::SpeedPriors { .. } => None,
    }
}

/// The plan a `Plan` record's commands carry out, one action per agent in
/// mission order (what the agents were sent; the planner's own answer is not
/// journaled).
fn plan_of(
    m: &Mission,
    commands: &[(AgentId, MacroAction)],
    finished: &[(AgentId, FinishReason)],
    makespan_ms: Option<u64>,
) -> Plan {
    let actions = (0..m.agents.len())
        .map(|i| {
            let id = base_core::coordinator::Coordinator::agent_id(i);
            let path = |a: &MacroAction| a.path.iter().map(|p| p.node).collect::<Vec<NodeId>>();
            match commands.iter().find(|(a, _)| *a == id).map(|(_, c)| c) {
                Some(a) => match (a.kind, a.sense_target) {
                    (MacroKind::Wait, _) => PlannedAction::Wait {
                        max_s: f64::from(a.wait_ms) / 1000.0,
                    },
                    (MacroKind::Sense, Some(edge)) => PlannedAction::Sense {
                        path: path(a),
                        edge,
                    },
                    _ => PlannedAction::GoToGoal { path: path(a) },
                },
                None => PlannedAction::Idle {
                    goal_unreachable: finished
                        .iter()
                        .any(|(a, r)| *a == id && *r == FinishReason::GoalUnreachable),
                },
            }
        })
        .collect();
    Plan {
        actions,
        expected_makespan_s: makespan_ms.map(|ms| ms as f64 / 1000.0),
    }
}

/// Where each robot is drawn: its node, heading along its last move.
struct Placement {
    node: Vec<NodeId>,
    heading: Vec<f32>,
}

impl Placement {
    fn view(&mut self, m: &Mission, replay: &Replay, now: u64) -> TeamView {
        let c = replay.coordinator();
        let mut team = c.status(now);
        for (i, a) in team.agents.iter_mut().enumerate() {
            let (Some(prev), Some(h)) = (self.node.get_mut(i), self.heading.get_mut(i)) else {
                continue;
            };
            if a.node != *prev && (a.node.0 as usize) < m.graph.nodes.len() {
                let (x0, y0) = m.graph.node(*prev).enu;
                let (x1, y1) = m.graph.node(a.node).enu;
                *h = (y1 - y0).atan2(x1 - x0) as f32;
                *prev = a.node;
            }
            let (x, y) = m.graph.node(*prev).enu;
            let command = c.outstanding(a.id);
            a.telemetry = Some(Telemetry {
                pos: Enu {
                    e: x as f32,
                    n: y as f32,
                },
                heading: *h,
                speed_mps: 0.0,
                primitive: match (a.finished, command.map(|c| c.kind)) {
                    (Some(_), _) | (None, None) => PrimitiveKind::Idle,
                    (None, Some(MacroKind::Wait)) => PrimitiveKind::Wait,
                    (None, Some(_)) => PrimitiveKind::Navigate,
                },
                command: command.map(|c| c.command),
                path_index: 0,
                health: EstimatorHealth::Ok,
            });
        }
        TeamView {
            team,
            planning: false,
            links: Vec::new(),
        }
    }
}

/// What the replayed coordinator says of each agent: finished, absent.
fn agent_flags(replay: &Replay, agents: usize) -> Vec<(Option<FinishReason>, bool)> {
    let st = replay.coordinator().status(0);
    (0..agents)
        .map(|i| {
            st.agents
                .get(i)
                .map_or((None, false), |a| (a.finished, a.absent))
        })
        .collect()
}

/// The station outputs a live run would have shown for `rec`, given the
/// coordinator before (`before`) and after it.
fn outputs(
    m: &Mission,
    replay: &Replay,
    before: &[(Option<FinishReason>, bool)],
    rec: &Record,
) -> (Vec<Output>, Vec<(Level, String)>) {
    let mut out = Vec::new();
    let mut notes = Vec::new();
    let name = |a: AgentId| {
        replay
            .coordinator()
            .agent_name(a)
            .map_or_else(|| a.to_string(), str::to_string)
    };
    match rec {
        Record::Started { mission, .. } => notes.push((
            Level::Info,
            format!("mission {mission} started (from its journal)"),
        )),
        Record::Plan {
            epoch,
            expected_makespan_ms,
            commands,
            finished,
            ..
        } => {
            out.push(Output::Replanned {
                epoch: *epoch,
                plan: plan_of(m, commands, finished, *expected_makespan_ms),
            });
            for (agent, a) in commands {
                out.push(Output::Sent {
                    agent: *agent,
                    message: Message::MacroAction(a.clone()),
                });
            }
        }
        Record::InterruptsSent { epoch, .. } => {
            for i in 0..m.agents.len() {
                let agent = base_core::coordinator::Coordinator::agent_id(i);
                if let Some(a) = replay.coordinator().outstanding(agent) {
                    out.push(Output::Sent {
                        agent,
                        message: Message::Interrupt(Interrupt {
                            epoch: *epoch,
                            command: a.command,
                        }),
                    });
                }
            }
        }
        Record::Result { agent, result, .. } => {
            out.push(Output::Received {
                agent: *agent,
                message: Message::MacroResult(result.clone()),
            });
            if let (Outcome::Failed, Some(f)) = (result.outcome, result.failure)
                && let Some(edge) = f.edge
                && f.reason.is_blockage()
            {
                out.push(Output::Mission(MissionEvent::EdgeBlocked {
                    agent: *agent,
                    edge,
                }));
            }
        }
        Record::AgentAt { agent, node } => notes.push((
            Level::Info,
            format!(
                "{} said it stands at {}",
                name(*agent),
                m.graph.node_label(*node)
            ),
        )),
        Record::Operator { command, .. } => match command {
            OperatorCommand::Stop => out.push(Output::Mission(MissionEvent::Stopped)),
            OperatorCommand::Resume => out.push(Output::Mission(MissionEvent::Resumed)),
            OperatorCommand::Abort => {
                notes.push((Level::Warn, "mission aborted by the operator".to_string()))
            }
            // Journaled only when it changed the belief (as live).
            OperatorCommand::Observe { edge, traversable } => {
                out.push(Output::Mission(MissionEvent::OperatorObserved {
                    edge: *edge,
                    traversable: *traversable,
                }))
            }
        },
        Record::PlannerFailed { message, .. } => {
            notes.push((Level::Error, format!("the planner failed: {message}")))
        }
        Record::Completed { .. } => notes.push((Level::Info, "mission complete".to_string())),
        Record::Observed {
            agent,
            command,
            observations,
            ..
        } => out.push(Output::Mission(MissionEvent::LateObservations {
            agent: *agent,
            command: *command,
            edges: observations.iter().map(|o| o.edge).collect(),
        })),
        Record::SpeedPriors { priors } => {
            for (agent, p) in priors {
                notes.push((
                    Level::Info,
                    format!(
                        "{} starts from a learned speed of {:.3} m/s",
                        name(*agent),
                        p.speed_mps
                    ),
                ))
            }
        }
        Record::AgentAbsent { .. } | Record::AgentPresent { .. } | Record::AgentFinished { .. } => {
        }
    }
    // Finishes and absences, as the coordinator now has them.
    for (i, (now, was)) in agent_flags(replay, m.agents.len())
        .iter()
        .zip(before)
        .enumerate()
    {
        let agent = base_core::coordinator::Coordinator::agent_id(i);
        if let (Some(reason), None) = (now.0, was.0) {
            out.push(Output::Mission(MissionEvent::AgentFinished {
                agent,
                reason,
            }));
        }
        match (now.1, was.1) {
            (true, false) => out.push(Output::Mission(MissionEvent::AgentAbsent { agent })),
            (false, true) => out.push(Output::Mission(MissionEvent::AgentReturned { agent })),
            _ => {}
        }
    }
    (out, notes)
}

/// Writes `records` (a journal of `mission`) to `out` as a recording. A
/// journal of another mission is refused before `out` is created; a later
/// record the replay refuses ends the recording there (it is finished and
/// complete up to that record) and is returned as the error.
pub fn export(mission: &Mission, records: &[Record], out: &Path) -> Result<Exported, ExportError> {
    let outs = Outputs {
        mcap: Some(out),
        ..Outputs::default()
    };
    export_to(mission, records, &outs)
}

/// Writes `records` (a journal of `mission`) to each of `outs`, as
/// [`export`] does: nothing is created for a journal of another mission.
pub fn export_to(
    mission: &Mission,
    records: &[Record],
    outs: &Outputs<'_>,
) -> Result<Exported, ExportError> {
    if outs.mcap.is_none() && outs.geojson.is_none() {
        return Err(ExportError::NoOutput);
    }
    let first = records.first().ok_or(ExportError::Empty)?;
    let mut replay = Replay::new(mission.clone());
    let mut flags = agent_flags(&replay, mission.agents.len());
    replay.apply(first).map_err(|source| ExportError::Replay {
        exported: 0,
        source,
    })?;
    let mut t = record_ms(first).unwrap_or(0);
    let mut feed = Feed::new(mission, VIEW_PERIOD_MS);
    if let Some(out) = outs.mcap {
        let recorder = McapRecorder::create(out, &MissionMap::new(mission))?;
        feed.add(Box::new(recorder));
    }
    if let Some(out) = outs.geojson {
        let sink = GeoJsonSink::create(out, mission, outs.vehicles, true)
            .with_track_source(JOURNAL_TRACKS);
        feed.add(Box::new(sink));
    }
    let mut place = Placement {
        node: mission.agents.iter().map(|a| a.start).collect(),
        heading: vec![0.0; mission.agents.len()],
    };
    let show = |feed: &mut Feed,
                replay: &Replay,
                rec: &Record,
                flags: &[(Option<FinishReason>, bool)],
                t: u64| {
        let (outs, notes) = outputs(mission, replay, flags, rec);
        for o in &outs {
            feed.handle_output(t, o);
        }
        for (level, text) in notes {
            feed.monitor_mut().handle_note(t, level, text);
        }
    };
    show(&mut feed, &replay, first, &flags, t);
    flags = agent_flags(&replay, mission.agents.len());
    let mut failed = None;
    for (index, rec) in records.iter().enumerate().skip(1) {
        let at = record_ms(rec).unwrap_or(t).max(t);
        if at > t {
            // Everything at `t` is in: show it before time moves on.
            let view = place.view(mission, &replay, t);
            feed.handle_view(t, view, replay.coordinator().belief())
                .map_err(ExportError::Write)?;
            t = at;
        }
        if let Err(source) = replay.apply(rec) {
            failed = Some(ExportError::Replay {
                exported: index,
                source,
            });
            break;
        }
        show(&mut feed, &replay, rec, &flags, t);
        flags = agent_flags(&replay, mission.agents.len());
    }
    let view = place.view(mission, &replay, t);
    feed.finish(t, view, replay.coordinator().belief())
        .map_err(ExportError::Write)?;
    match failed {
        Some(e) => Err(e),
        None => Ok(Exported {
            records: replay.applied(),
        }),
    }
}
