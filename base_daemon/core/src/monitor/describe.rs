//! One line of text per station output (messages between the base and an
//! agent, mission events, link notes), the same in the daemon's log, the
//! simulator's event list, the console's log and the recordings.

use shared_msgs::{AgentId, MacroKind, MacroResult, Message};

use crate::coordinator::{MissionEvent, OperatorCommand};
use crate::graph::Graph;
use crate::station::{LINK_SEND_LIMIT, LinkNote, Output};

/// A command the base sent (`None` for messages that are not worth a line:
/// heartbeats, telemetry, control).
pub fn describe_send(g: &Graph, msg: &Message) -> Option<String> {
    match msg {
        Message::MacroAction(a) => {
            let path: Vec<String> = a.path.iter().map(|p| g.node_label(p.node)).collect();
            Some(match a.kind {
                MacroKind::Wait => {
                    format!("#{} Wait ≤ {:.1} s", a.command, a.wait_ms as f64 / 1000.0)
                }
                kind => format!(
                    "#{} {:?} {}{}",
                    a.command,
                    kind,
                    path.join("→"),
                    a.sense_target
                        .map_or(String::new(), |e| format!(" sense {}", g.edge_label(e)))
                ),
            })
        }
        Message::Interrupt(i) => Some(format!("interrupt #{}", i.command)),
        _ => None,
    }
}

/// A result an agent reported.
pub fn describe_result(g: &Graph, r: &MacroResult) -> String {
    let obs: Vec<String> = r
        .observations
        .iter()
        .map(|o| {
            format!(
                "{} {}",
                g.edge_label(o.edge),
                if o.traversable { "open" } else { "BLOCKED" }
            )
        })
        .collect();
    format!(
        "#{} {:?} at {}{}{}",
        r.command,
        r.outcome,
        g.node_label(r.final_node),
        if obs.is_empty() {
            String::new()
        } else {
            format!(", saw {}", obs.join(", "))
        },
        r.failure
            .map_or(String::new(), |f| format!(", failure {:?}", f.reason))
    )
}

/// How much a log line matters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    Debug,
    Info,
    Warn,
    Error,
}

/// The line a station output is logged with, if any. `name` gives an
/// agent's name. Journal, plan-request and completion outputs have none
/// (their effects are described elsewhere).
pub fn describe_output(
    g: &Graph,
    name: &dyn Fn(AgentId) -> String,
    out: &Output,
) -> Option<(Level, String)> {
    use Level::*;
    Some(match out {
        Output::Received { agent, message } => match message {
            Message::Hello(h) => (
                Info,
                format!(
                    "{} said hello (boot {}, {:?})",
                    name(*agent),
                    h.boot,
                    h.state
                ),
            ),
            Message::MacroResult(r) => (
                Info,
                format!("{} → base: {}", name(*agent), describe_result(g, r)),
            ),
            _ => return None,
        },
        Output::Sent { agent, message } => (
            Info,
            format!("base → {}: {}", name(*agent), describe_send(g, message)?),
        ),
        Output::Replanned { epoch, plan } => (
            Info,
            match plan.expected_makespan_s {
                Some(m) => format!("epoch {epoch}: team replanned, expected makespan {m:.1} s"),
                None => format!("epoch {epoch}: team replanned"),
            },
        ),
        Output::Mission(ev) => describe_event(g, name, ev),
        Output::Link { agent, note } => describe_note(&name(*agent), *agent, note),
        Output::Refused { agent, error } => (Error, format!("{}: {error}", name(*agent))),
        Output::Journal(_) | Output::Plan(_) | Output::Complete(_) => return None,
    })
}

/// The line of a link note.
pub fn describe_note(name: &str, agent: AgentId, note: &LinkNote) -> (Level, String) {
    use Level::*;
    match note {
        LinkNote::State(s) => (Info, format!("{name}: link {s}")),
        LinkNote::Restarted { session } => {
            (Info, format!("{name} restarted (session {session:#010x})"))
        }
        LinkNote::Unexpected(tag) => (
            Warn,
            format!("{name}: unexpected {tag:?} message from the agent ignored"),
        ),
        LinkNote::AuthFailures { total } => (
            Error,
            format!("frames from {name} fail authentication ({total} so far): wrong key?"),
        ),
        LinkNote::Misaddressed { total } => (
            Error,
            format!(
                "frames on the {name} link are addressed from another agent id ({total} so far; expected agent {agent}): wrong --link?"
            ),
        ),
        LinkNote::StaleSession { total } => (
            Warn,
            format!("frames from an older session of {name} refused ({total} so far)"),
        ),
        LinkNote::Dropped { tag, why } => (
            Error,
            format!("{name}: {tag:?} message dropped (limit {LINK_SEND_LIMIT}): {why}"),
        ),
    }
}

/// The line of a mission event.
pub fn describe_event(
    g: &Graph,
    name: &dyn Fn(AgentId) -> String,
    ev: &MissionEvent,
) -> (Level, String) {
    use Level::*;
    match ev {
        MissionEvent::AgentFinished { agent, reason } => {
            (Info, format!("{} finished: {reason}", name(*agent)))
        }
        MissionEvent::AgentAbsent { agent } => (
            Warn,
            format!(
                "{}: link lost beyond the timeout; planning without it",
                name(*agent)
            ),
        ),
        MissionEvent::AgentReturned { agent } => (Info, format!("{} is back", name(*agent))),
        MissionEvent::EdgeBlocked { agent, edge } => (
            Warn,
            format!(
                "{}: macro-action failed; edge {} marked blocked",
                name(*agent),
                g.edge_label(*edge)
            ),
        ),
        MissionEvent::EdgeSuspect {
            agent,
            edge,
            reason,
            p_blocked,
        } => (
            Warn,
            format!(
                "{}: macro-action failed ({reason:?}) on edge {}; not blocked, but suspect (p_blocked now {p_blocked:.2}): to be sensed again",
                name(*agent),
                g.edge_label(*edge)
            ),
        ),
        MissionEvent::StaleResult { agent, command } => (
            Info,
            format!("{}: stale result #{command} ignored", name(*agent)),
        ),
        MissionEvent::LateObservations {
            agent,
            command,
            edges,
        } => (
            Info,
            format!(
                "{}: late result #{command} settles {}",
                name(*agent),
                edges
                    .iter()
                    .map(|e| g.edge_label(*e))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ),
        MissionEvent::DuplicateResult { agent, command } => (
            Debug,
            format!("{}: duplicate result #{command} ignored", name(*agent)),
        ),
        MissionEvent::InvalidResult { agent, command } => (
            Warn,
            format!(
                "{}: result #{command} named nodes or edges not in the graph; those parts were dropped",
                name(*agent)
            ),
        ),
        MissionEvent::PathTruncated { agent, command } => (
            Debug,
            format!(
                "{}: path of #{command} cut at a node boundary; the replan continues it",
                name(*agent)
            ),
        ),
        MissionEvent::Stopped => (Warn, "mission stopped by the operator".to_string()),
        MissionEvent::Resumed => (Info, "mission resumed".to_string()),
        MissionEvent::OperatorObserved { edge, traversable } => (
            Warn,
            format!(
                "operator report: edge {} (e{edge}) is {}; taken into the belief",
                g.edge_label(*edge),
                if *traversable { "open" } else { "BLOCKED" }
            ),
        ),
    }
}

/// An operator command in words, e.g. `stop`, `report A-B blocked`.
pub fn describe_command(g: &Graph, command: &OperatorCommand) -> String {
    match command {
        OperatorCommand::Stop => "stop".into(),
        OperatorCommand::Resume => "resume".into(),
        OperatorCommand::Abort => "abort".into(),
        OperatorCommand::Observe { edge, traversable } => format!(
            "report {} (e{edge}) {}",
            g.edge_label(*edge),
            if *traversable { "open" } else { "blocked" }
        ),
    }
}
