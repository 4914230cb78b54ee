//! The daemon's runtime (`base_daemon run`): tokio, one task per agent link
//! (a `shared_msgs` session over serial or UDP), the sans-IO
//! [`Coordinator`] in one task fed by channels, the journal written ahead of
//! every send, operator input from stdin and a control socket, console status
//! lines and the final Table-I summary.
//!
//! Setup failures (mission, planner, `--link`, key file, serial device, UDP
//! socket, journal, control socket) are [`RunError`]s naming the thing at
//! fault. Nothing an agent sends can make it panic: frames are checked by the
//! session, Hellos and results by the coordinator, refusals are logged.
//!
//! Clocks: sessions use a monotonic clock; the coordinator is given Unix-epoch
//! milliseconds, so the times journaled before a crash and after the restart
//! are on one scale.
//!
//! Queues: every queue between the tasks is bounded, each with a policy for
//! when it is full (also in ARCHITECTURE.md):
//!
//! | queue | bound | when full |
//! | --- | --- | --- |
//! | link events, link tasks → coordinator | [`EVENT_QUEUE`] | the link task waits (backpressure); telemetry never queues (the session keeps the latest value only) |
//! | operator commands, stdin/socket → coordinator | [`operator::OPERATOR_QUEUE`] | `stop`/`resume` refused with `error: busy`; `abort` waits for room |
//! | messages to one agent, coordinator → link task | [`operator::LINK_SEND_QUEUE`] for operator commands, [`LINK_SEND_LIMIT`] in all | at the first, `stop`/`resume` are refused as busy; at the second a message is dropped, logged and counted |
//! | control-socket connections | [`operator::MAX_CONTROL_CONNECTIONS`] | the extra connection gets one error line and is closed |
//! | one operator line | [`operator::MAX_OPERATOR_LINE`] bytes | answered with an error, discarded up to its newline |

pub mod console;
pub mod link;
pub mod operator;
pub mod transport;

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use shared_msgs::nvstore::{FileStore, next_session};
use tokio::sync::mpsc;

use crate::coordinator::{
    Action, Coordinator, CoordinatorConfig, LinkStatus, MissionEvent, MissionSummary,
    OperatorCommand, ResumeError,
};
use crate::journal::{CorruptPolicy, Journal, JournalError};
use crate::load::LoadError;
use crate::planner::PlanError;

pub use link::{LinkSpec, LinkSpecError};
pub use operator::{OPERATOR_HELP, OperatorGate, OperatorInput, parse_operator};
pub use transport::TransportSpec;

/// How long, after the mission ends, the daemon waits for the last messages
/// (final controls, acks) to be acknowledged before exiting.
pub const FLUSH_TIMEOUT: Duration = Duration::from_secs(3);
/// Events queued from the link tasks to the coordinator task; when full a
/// link task waits until there is room (it then stops reading its transport,
/// whose own queue is bounded too).
pub const EVENT_QUEUE: usize = 256;
/// Messages to one agent not yet acknowledged beyond which the coordinator's
/// messages to it are dropped (logged and counted) instead of queued. The
/// coordinator itself sends at most a command, an interrupt and a control per
/// agent and round, and operator commands stop at
/// [`operator::LINK_SEND_QUEUE`], so only an agent that acknowledges nothing
/// for a whole mission gets here; a returning agent is re-sent its current
/// command by the coordinator.
pub const LINK_SEND_LIMIT: usize = 1024;
/// Longest single sleep of a task (far deadlines are re-checked after it).
pub const MAX_SLEEP: Duration = Duration::from_secs(3600);

/// The tokio instant `deadline_ms` (on the clock `now_ms` reads) stands for, capped at [`MAX_SLEEP`].
pub fn deadline_instant(deadline_ms: u64, now_ms: u64) -> tokio::time::Instant {
    tokio::time::Instant::now()
        + Duration::from_millis(deadline_ms.saturating_sub(now_ms)).min(MAX_SLEEP)
}

/// Everything `base_daemon run` was asked to do.
#[derive(Clone, Debug)]
pub struct RunConfig {
    pub mission: PathBuf,
    pub links: Vec<LinkSpec>,
    /// Directory of the `<agent>.key` files.
    pub key_dir: PathBuf,
    /// The journal; without one a crash loses the mission.
    pub journal: Option<PathBuf>,
    /// On a corrupt journal record, truncate there (and log it) instead of refusing to start.
    pub journal_truncate_corrupt: bool,
    /// A Unix control socket to create.
    pub control: Option<PathBuf>,
    /// Where the base's boot counter (session ids) lives; default: the key directory.
    pub state_dir: Option<PathBuf>,
    /// Planner name overriding the mission's.
    pub planner: Option<String>,
    pub coordinator: CoordinatorConfig,
    /// Status lines every this often (`None`: never, only on `status`).
    pub status_interval: Option<Duration>,
    /// Read operator commands from stdin.
    pub stdin: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{0}")]
    Mission(#[from] LoadError),
    #[error("planner: {0}")]
    Planner(#[from] PlanError),
    #[error(transparent)]
    LinkSpec(#[from] LinkSpecError),
    #[error(
        "--link names agent `{agent}`, which is not in mission `{mission}` (its agents: {known})"
    )]
    UnknownAgent {
        agent: String,
        mission: String,
        known: String,
    },
    #[error("agent `{0}` of the mission has no --link")]
    MissingLink(String),
    #[error("agent `{0}` has two --link options")]
    DuplicateLink(String),
    #[error(transparent)]
    Key(#[from] link::KeyFileError),
    #[error("link of agent `{agent}`: {source}")]
    Transport {
        agent: String,
        source: transport::TransportError,
    },
    #[error("{0}")]
    Journal(#[from] JournalError),
    #[error("cannot resume from the journal: {0}")]
    Resume(#[from] ResumeError),
    #[error("cannot seed the link handshakes from the OS RNG: {0}")]
    Entropy(std::io::Error),
    #[error("boot counter in {dir}: {why}")]
    State { dir: PathBuf, why: String },
    #[error(transparent)]
    Control(#[from] operator::ControlSocketError),
    #[error("cannot start the tokio runtime: {0}")]
    Runtime(std::io::Error),
}

/// Wall-clock milliseconds since the Unix epoch (the coordinator's clock).
pub fn wall_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_millis()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

/// Runs a mission to its end on a new tokio runtime.
pub fn run_blocking(cfg: RunConfig) -> Result<MissionSummary, RunError> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(RunError::Runtime)?;
    let r = rt.block_on(run(cfg));
    // The stdin reader blocks in a thread tokio cannot interrupt: do not wait for it.
    rt.shutdown_timeout(Duration::from_millis(100));
    r
}

/// Runs a mission to its end (completed or aborted) and returns its summary.
pub async fn run(cfg: RunConfig) -> Result<MissionSummary, RunError> {
    let mission = crate::load::load_any(&cfg.mission)?;
    let planner_name = cfg
        .planner
        .clone()
        .unwrap_or_else(|| mission.planner.kind.clone());
    let planner = crate::planner::by_name(&planner_name, &mission.planner)?;

    // Every agent has exactly one link, every link an agent.
    let mut specs: Vec<Option<LinkSpec>> = vec![None; mission.agents.len()];
    for l in &cfg.links {
        let Some(i) = mission.agents.iter().position(|a| a.id == l.agent) else {
            return Err(RunError::UnknownAgent {
                agent: l.agent.clone(),
                mission: mission.name.clone(),
                known: mission
                    .agents
                    .iter()
                    .map(|a| a.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        };
        if let Some(slot) = specs.get_mut(i) {
            if slot.is_some() {
                return Err(RunError::DuplicateLink(l.agent.clone()));
            }
            *slot = Some(l.clone());
        }
    }
    let mut keys = Vec::new();
    for (a, s) in mission.agents.iter().zip(&specs) {
        if s.is_none() {
            return Err(RunError::MissingLink(a.id.clone()));
        }
        keys.push(link::load_key(&cfg.key_dir, &a.id)?);
    }

    // The base's session id: a persisted boot counter, new for every start.
    let state_dir = cfg.state_dir.clone().unwrap_or_else(|| cfg.key_dir.clone());
    let session_id = {
        let state_err = |why: String| RunError::State {
            dir: state_dir.clone(),
            why,
        };
        let mut store = FileStore::open(state_dir.clone()).map_err(|e| state_err(e.to_string()))?;
        next_session(&mut store).map_err(|e| state_err(e.to_string()))?
    };

    let (mut journal, records) = match &cfg.journal {
        Some(p) => {
            // A torn tail (or, with the flag, a corrupt record) is logged by the journal.
            let policy = if cfg.journal_truncate_corrupt {
                CorruptPolicy::Truncate
            } else {
                CorruptPolicy::Refuse
            };
            let (j, rec) = Journal::open_with(p, policy)?;
            (Some(j), rec.records)
        }
        None => {
            tracing::warn!("no --journal: a crash of the daemon loses the mission");
            (None, Vec::new())
        }
    };
    let resuming = !records.is_empty();
    let mut coord = Coordinator::open(
        mission.clone(),
        planner,
        cfg.coordinator.clone(),
        &records,
        wall_ms(),
    )?;
    if resuming {
        tracing::info!(
            mission = %mission.name,
            records = records.len(),
            epoch = %coord.epoch(),
            "resuming from the journal"
        );
    }

    // Links.
    let (ev_tx, mut ev_rx) = mpsc::channel(EVENT_QUEUE);
    let mut handles = Vec::new();
    for (i, (spec, key)) in specs.into_iter().zip(keys).enumerate() {
        let Some(spec) = spec else { continue };
        let agent = Coordinator::agent_id(i);
        let transport = transport::Transport::open(&spec.transport)
            .await
            .map_err(|source| RunError::Transport {
                agent: spec.agent.clone(),
                source,
            })?;
        let (tx, rx) = mpsc::unbounded_channel();
        let pending = Arc::new(AtomicUsize::new(0));
        tracing::info!(agent = %spec.agent, id = %agent, link = %spec.transport, "link open");
        tokio::spawn(
            link::LinkTask {
                agent,
                name: spec.agent.clone(),
                key,
                boot: session_id,
                entropy: shared_msgs::session::entropy::os().map_err(RunError::Entropy)?,
                transport,
                events: ev_tx.clone(),
                messages: rx,
                pending: pending.clone(),
            }
            .run(),
        );
        handles.push(link::LinkHandle {
            agent,
            name: spec.agent,
            tx,
            pending,
        });
    }
    drop(ev_tx);

    // Operator input.
    let status_text = Arc::new(Mutex::new(String::new()));
    let (op_tx, mut op_rx) = mpsc::channel::<OperatorCommand>(operator::OPERATOR_QUEUE);
    let gate =
        operator::OperatorGate::new(op_tx, handles.iter().map(|h| h.pending.clone()).collect());
    if let Some(path) = &cfg.control {
        let listener = operator::bind_control(path)?;
        tracing::info!(socket = %path.display(), "control socket open");
        tokio::spawn(operator::control_task(
            listener,
            gate.clone(),
            status_text.clone(),
        ));
    }
    if cfg.stdin {
        tokio::spawn(operator::stdin_task(gate.clone(), status_text.clone()));
    }
    drop(gate);
    let mut dropped_sends = 0u64;

    let mut status_tick = cfg.status_interval.map(|d| {
        let mut t = tokio::time::interval(d.max(Duration::from_millis(100)));
        t.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        t
    });
    let mut operator_open = true;
    let summary = loop {
        // Perform the coordinator's actions in order: journal before send.
        let mut done = None;
        while let Some(action) = coord.poll_action() {
            match action {
                Action::Journal(r) => {
                    if let Some(j) = journal.as_mut() {
                        j.append(&r)?;
                    }
                }
                Action::Send { agent, message } => {
                    match handles.iter().find(|h| h.agent == agent) {
                        Some(h) if h.pending.load(Ordering::Relaxed) >= LINK_SEND_LIMIT => {
                            dropped_sends += 1;
                            tracing::error!(
                                agent = %h.name,
                                tag = ?message.tag(),
                                limit = LINK_SEND_LIMIT,
                                dropped = dropped_sends,
                                "message dropped: the agent has acknowledged nothing for too long"
                            );
                        }
                        Some(h) => {
                            tracing::debug!(agent = %h.name, tag = ?message.tag(), "send");
                            let _ = h.tx.send(message);
                        }
                        None => tracing::error!(agent = %agent, "no link for agent"),
                    }
                }
                Action::Replanned { epoch, plan } => {
                    tracing::info!(
                        epoch = %epoch,
                        expected_makespan_s = ?plan.expected_makespan_s,
                        actions = ?plan.actions,
                        "replanned"
                    );
                }
                Action::MissionStatus(ev) => log_event(&coord, &ev),
                Action::MissionComplete { summary } => done = Some(summary),
            }
        }
        let text = console::status_lines(&coord.status(wall_ms()));
        if let Ok(mut s) = status_text.lock() {
            *s = text;
        }
        if let Some(s) = done {
            break s;
        }
        let deadline = coord.poll_timeout().map(|t| deadline_instant(t, wall_ms()));
        tokio::select! {
            ev = ev_rx.recv() => match ev {
                Some(ev) => planning(|| handle_link_event(&mut coord, ev)),
                None => {
                    tracing::error!("every link task ended");
                    coord.handle_operator(wall_ms(), OperatorCommand::Abort);
                }
            },
            cmd = op_rx.recv(), if operator_open => match cmd {
                Some(c) => {
                    tracing::info!(command = ?c, "operator");
                    planning(|| coord.handle_operator(wall_ms(), c));
                }
                None => operator_open = false,
            },
            () = async {
                match deadline {
                    Some(d) => tokio::time::sleep_until(d).await,
                    None => std::future::pending().await,
                }
            } => planning(|| coord.handle_timeout(wall_ms())),
            _ = async {
                match status_tick.as_mut() {
                    Some(t) => t.tick().await,
                    None => std::future::pending().await,
                }
            } => {
                if let Ok(s) = status_text.lock() {
                    eprintln!("{}", *s);
                }
            }
        }
    };

    // Let the last messages (final controls, acks) reach the agents.
    let flush_until = tokio::time::Instant::now() + FLUSH_TIMEOUT;
    while tokio::time::Instant::now() < flush_until
        && handles
            .iter()
            .any(|h| h.pending.load(Ordering::Relaxed) > 0)
    {
        tokio::select! {
            ev = ev_rx.recv() => if ev.is_none() { break },
            () = tokio::time::sleep(Duration::from_millis(20)) => {}
        }
    }
    Ok(summary)
}

/// Runs a coordinator step that may call the planner (which can take its whole
/// time budget): on a multi-thread runtime the link tasks move to other workers
/// meanwhile.
fn planning<R>(f: impl FnOnce() -> R) -> R {
    let multi = tokio::runtime::Handle::try_current()
        .is_ok_and(|h| h.runtime_flavor() == tokio::runtime::RuntimeFlavor::MultiThread);
    if multi {
        tokio::task::block_in_place(f)
    } else {
        f()
    }
}

fn handle_link_event(coord: &mut Coordinator, ev: link::FromLink) {
    let now = wall_ms();
    let name = coord
        .agent_name(ev.agent)
        .map(str::to_string)
        .unwrap_or_else(|| ev.agent.to_string());
    let r = match ev.event {
        link::LinkEvent::Hello(h) => {
            tracing::info!(agent = %name, boot = h.boot, state = ?h.state, "hello");
            coord.handle_hello(now, ev.agent, h)
        }
        link::LinkEvent::Result(r) => {
            tracing::info!(
                agent = %name,
                command = %r.command,
                outcome = ?r.outcome,
                node = %r.final_node,
                observations = r.observations.len(),
                "result"
            );
            coord.handle_result(now, ev.agent, r).map(|_| ())
        }
        link::LinkEvent::Telemetry(t) => coord.handle_telemetry(ev.agent, t),
        link::LinkEvent::State(s) => {
            tracing::info!(agent = %name, link = %s, "link state");
            coord.handle_link_state(now, ev.agent, LinkStatus::from(s))
        }
        link::LinkEvent::Restarted(session) => {
            tracing::info!(agent = %name, session, "agent restarted");
            Ok(())
        }
    };
    if let Err(e) = r {
        tracing::error!(agent = %name, "{e}");
    }
}

fn log_event(coord: &Coordinator, ev: &MissionEvent) {
    let name = |a: shared_msgs::AgentId| {
        coord
            .agent_name(a)
            .map(str::to_string)
            .unwrap_or_else(|| a.to_string())
    };
    match ev {
        MissionEvent::AgentFinished { agent, reason } => {
            tracing::info!(agent = %name(*agent), reason = %reason, "agent finished")
        }
        MissionEvent::AgentAbsent { agent } => tracing::warn!(
            agent = %name(*agent),
            "link lost beyond the timeout: planning without it"
        ),
        MissionEvent::AgentReturned { agent } => {
            tracing::info!(agent = %name(*agent), "agent back")
        }
        MissionEvent::EdgeBlocked { agent, edge } => {
            tracing::warn!(agent = %name(*agent), edge = %edge, "macro-action failed: edge marked blocked")
        }
        MissionEvent::StaleResult { agent, command } => {
            tracing::info!(agent = %name(*agent), command = %command, "stale result ignored")
        }
        MissionEvent::DuplicateResult { agent, command } => {
            tracing::debug!(agent = %name(*agent), command = %command, "duplicate result ignored")
        }
        MissionEvent::InvalidResult { agent, command } => tracing::warn!(
            agent = %name(*agent),
            command = %command,
            "result named nodes or edges not in the graph; those parts were dropped"
        ),
        MissionEvent::PathTruncated { agent, command } => tracing::debug!(
            agent = %name(*agent),
            command = %command,
            "path cut at a node boundary; the replan continues it"
        ),
        MissionEvent::Stopped => tracing::warn!("mission stopped by the operator"),
        MissionEvent::Resumed => tracing::info!("mission resumed"),
    }
}
