//! The daemon's runtime (`base_daemon run`): tokio around the sans-IO
//! [`Station`] (every link session and the coordinator, in one task). One IO
//! task per agent link (serial or UDP) moves bytes; the journal is written
//! ahead of every send; plans run on a blocking thread while the station keeps
//! serving the links; operator input comes from stdin, a control socket and
//! the web console (`--console`, [`base_console`], fed by the monitor
//! `feed` module); status lines and the final Table-I summary.
//!
//! Setup failures (mission, planner, `--link`, key file, serial device, UDP
//! socket, journal, control socket) are [`RunError`]s naming the thing at
//! fault. Nothing an agent sends can make it panic: frames are checked by the
//! session, Hellos and results by the coordinator, refusals are logged.
//!
//! Clock: one monotonic clock on the Unix-epoch scale (the wall time at start
//! plus the monotonic time since), so session timers never jump and the times
//! journaled before a crash and after the restart are on one scale.
//!
//! Queues: every queue between the tasks is bounded, each with a policy for
//! when it is full (also in ARCHITECTURE.md):
//!
//! | queue | bound | when full |
//! | --- | --- | --- |
//! | received bytes, link tasks → station | [`EVENT_QUEUE`] | the link task waits (backpressure), then its transport's own bounded queue fills |
//! | frames, station → one link task | [`link::LINK_TX_QUEUE`] | the frame is dropped; the session retransmits |
//! | operator commands, stdin/socket → coordinator | [`operator::OPERATOR_QUEUE`] | `stop`/`resume`/`report` refused with `error: busy`; `abort` waits for room |
//! | messages to one agent not yet acknowledged | [`operator::LINK_SEND_QUEUE`] for operator commands, [`LINK_SEND_LIMIT`] in all | at the first, `stop`/`resume`/`report` are refused as busy; at the second the station drops the message and reports it |
//! | console commands, HTTP → station | [`base_console::COMMAND_QUEUE`], then the operator queue | `stop`/`resume`/`report` answered 503 busy; `abort` waits up to [`base_console::COMMAND_TIMEOUT`] |
//! | console snapshots → viewers | one `watch` slot; [`base_console::MAX_VIEWERS`] streams | a slow viewer skips to the latest; the extra viewer gets 503 |
//! | control-socket connections | [`operator::MAX_CONTROL_CONNECTIONS`] | the extra connection gets one error line and is closed |
//! | one operator line | [`operator::MAX_OPERATOR_LINE`] bytes | answered with an error, discarded up to its newline |

pub mod console;
mod feed;
pub mod link;
pub mod operator;
pub mod transport;

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use base_console::{ConsoleConfig, ConsoleError};
use base_core::coordinator::{
    Coordinator, CoordinatorConfig, MissionSummary, OperatorCommand, PlanTicket, ResumeError,
};
use base_core::journal::{CorruptPolicy, Journal, JournalError};
use base_core::load::LoadError;
use base_core::monitor::{Level, MonitorSink, describe_output};
use base_core::plan::{Plan, PlanError, TeamPlanner};
use base_core::station::{BaseLink, LINK_WINDOW, Output, Station};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::nvstore::{FileStore, next_session};
use tokio::sync::mpsc;

pub use link::{LinkSpec, LinkSpecError};
pub use operator::{OPERATOR_HELP, OperatorGate, OperatorInput, parse_operator};
pub use transport::TransportSpec;

/// How long, after the mission ends, the daemon waits for the last messages
/// (final controls, acks) to be acknowledged before exiting.
pub const FLUSH_TIMEOUT: Duration = Duration::from_secs(3);
/// Received chunks queued from the link tasks to the station task; when full
/// a link task waits until there is room (it then stops reading its
/// transport, whose own queue is bounded too).
pub const EVENT_QUEUE: usize = 256;
/// Longest single sleep of a task (far deadlines are re-checked after it).
pub const MAX_SLEEP: Duration = Duration::from_secs(3600);

/// The tokio instant `deadline_ms` (on the clock `now_ms` reads) stands for, capped at [`MAX_SLEEP`].
pub fn deadline_instant(deadline_ms: u64, now_ms: u64) -> tokio::time::Instant {
    tokio::time::Instant::now()
        + Duration::from_millis(deadline_ms.saturating_sub(now_ms)).min(MAX_SLEEP)
}

/// Everything `base_daemon run` was asked to do.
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
    /// Serve the live web console ([`base_console`]).
    pub console: Option<ConsoleConfig>,
    /// More consumers of the mission's monitor (e.g. a recorder), fed with
    /// the console's sink from one [`Feed`]; a sink that fails is logged
    /// once and dropped, and the mission goes on.
    pub sinks: Vec<Box<dyn MonitorSink + Send>>,
}

impl std::fmt::Debug for RunConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunConfig")
            .field("mission", &self.mission)
            .field("links", &self.links)
            .field("key_dir", &self.key_dir)
            .field("journal", &self.journal)
            .field("journal_truncate_corrupt", &self.journal_truncate_corrupt)
            .field("control", &self.control)
            .field("state_dir", &self.state_dir)
            .field("planner", &self.planner)
            .field("coordinator", &self.coordinator)
            .field("status_interval", &self.status_interval)
            .field("stdin", &self.stdin)
            .field("console", &self.console)
            .field(
                "sinks",
                &self.sinks.iter().map(|s| s.name()).collect::<Vec<_>>(),
            )
            .finish()
    }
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
    Key(#[from] link::AgentKeyError),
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
    #[error(transparent)]
    Console(#[from] ConsoleError),
}

/// The station's clock: monotonic, on the Unix-epoch scale.
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    start_wall_ms: u64,
    start: Instant,
}

impl Clock {
    pub fn start() -> Self {
        Clock {
            start_wall_ms: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| u64::try_from(d.as_millis()).unwrap_or(u64::MAX))
                .unwrap_or(0),
            start: Instant::now(),
        }
    }
    pub fn now(&self) -> u64 {
        self.start_wall_ms
            .saturating_add(u64::try_from(self.start.elapsed().as_millis()).unwrap_or(u64::MAX))
    }
}

/// A plan running on a blocking thread: the planner comes back with the
/// answer and the wall time it took (ms).
type PlanTask = tokio::task::JoinHandle<(
    Box<dyn TeamPlanner>,
    PlanTicket,
    Result<Plan, PlanError>,
    f64,
)>;

/// Console notes (accepted commands) queued toward the station task.
const NOTE_QUEUE: usize = 16;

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
pub async fn run(mut cfg: RunConfig) -> Result<MissionSummary, RunError> {
    let mission = base_core::load::load_any(&cfg.mission)?;
    let planner_name = cfg
        .planner
        .clone()
        .unwrap_or_else(|| mission.planner.kind.clone());
    let planner = base_core::planner::by_name(&planner_name, &mission.planner)?;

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
    let clock = Clock::start();
    let coord = Coordinator::open(
        mission.clone(),
        planner.name(),
        cfg.coordinator.clone(),
        &records,
        clock.now(),
    )?;
    if resuming {
        tracing::info!(
            mission = %mission.name,
            records = records.len(),
            epoch = %coord.epoch(),
            "resuming from the journal"
        );
    }

    // Links: the sessions go to the station, the transports to IO tasks.
    let (in_tx, mut in_rx) = mpsc::channel(EVENT_QUEUE);
    let mut handles = Vec::new();
    let mut links = Vec::new();
    for (i, (spec, key)) in specs.into_iter().zip(keys).enumerate() {
        let Some(spec) = spec else { continue };
        let agent = Coordinator::agent_id(i);
        let transport = transport::Transport::open(&spec.transport)
            .await
            .map_err(|source| RunError::Transport {
                agent: spec.agent.clone(),
                source,
            })?;
        let (tx, rx) = mpsc::channel(link::LINK_TX_QUEUE);
        // A UDP link bound to port 0 names the port it got, so a caller (or a
        // test) hands over a socket address nobody else can take in between.
        match transport.local_addr() {
            Some(bound) => tracing::info!(
                agent = %spec.agent, id = %agent, link = %spec.transport, %bound, "link open"
            ),
            None => {
                tracing::info!(agent = %spec.agent, id = %agent, link = %spec.transport, "link open")
            }
        }
        let entropy = shared_msgs::session::entropy::os().map_err(RunError::Entropy)?;
        links.push(BaseLink::<LINK_WINDOW>::new(
            agent,
            key,
            entropy,
            session_id,
            clock.now(),
        ));
        tokio::spawn(
            link::LinkIo {
                agent,
                name: spec.agent.clone(),
                transport,
                inbound: in_tx.clone(),
                outbound: rx,
            }
            .run(),
        );
        handles.push(LinkHandle {
            agent,
            name: spec.agent,
            tx,
            pending: Arc::new(AtomicUsize::new(0)),
        });
    }
    drop(in_tx);
    let mut station = Station::new(coord, links);
    let mut viewers =
        feed::Viewers::start(&mission, cfg.console.take(), std::mem::take(&mut cfg.sinks))?;

    // Operator input.
    let status_text = Arc::new(Mutex::new(String::new()));
    let (op_tx, mut op_rx) = mpsc::channel::<OperatorCommand>(operator::OPERATOR_QUEUE);
    let gate = operator::OperatorGate::new(
        op_tx,
        handles.iter().map(|h| h.pending.clone()).collect(),
        Arc::new(station.coordinator().mission().graph.clone()),
    );
    if viewers.has_console() {
        viewers.set_gate(gate.clone());
    }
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

    let mut status_tick = cfg.status_interval.map(|d| {
        let mut t = tokio::time::interval(d.max(Duration::from_millis(100)));
        t.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        t
    });
    let mut operator_open = true;
    let mut planner: Option<Box<dyn TeamPlanner>> = Some(planner);
    let mut plan_task: Option<PlanTask> = None;
    let mut frame = vec![0u8; MAX_WIRE_FRAME];
    let mut done: Option<MissionSummary> = None;
    let mut links_open = true;
    station.poll(clock.now());
    loop {
        // Perform the station's effects in order: journal before send.
        while let Some(out) = station.poll_output() {
            viewers.output(clock.now(), &out);
            match out {
                Output::Journal(r) => {
                    if let Some(j) = journal.as_mut() {
                        j.append(&r)?;
                    }
                }
                Output::Plan(job) => match planner.take() {
                    Some(mut p) => {
                        plan_task = Some(tokio::task::spawn_blocking(move || {
                            let started = Instant::now();
                            let outcome = job.run(p.as_mut());
                            let ms = started.elapsed().as_secs_f64() * 1000.0;
                            (p, job.ticket, outcome, ms)
                        }));
                    }
                    None => tracing::error!("a plan was asked for while one is running"),
                },
                Output::Complete(summary) => done = Some(summary),
                other => log_output(station.coordinator(), &other),
            }
        }
        let now = clock.now();
        transmit(&mut station, &handles, now, &mut frame);
        if let Ok(mut s) = status_text.lock() {
            *s = console::status_lines(&station.coordinator().status(now));
        }
        if done.is_some() {
            break;
        }
        let deadline = station.poll_timeout().map(|t| deadline_instant(t, now));
        tokio::select! {
            m = in_rx.recv(), if links_open => match m {
                Some(m) => receive(&mut station, &handles, &clock, m),
                None => {
                    tracing::error!("every link task ended");
                    links_open = false;
                    operate(&mut station, clock.now(), OperatorCommand::Abort);
                }
            },
            cmd = op_rx.recv(), if operator_open => match cmd {
                Some(c) => {
                    tracing::info!(command = ?c, "operator");
                    operate(&mut station, clock.now(), c);
                }
                None => operator_open = false,
            },
            r = async {
                match plan_task.as_mut() {
                    Some(t) => t.await,
                    None => std::future::pending().await,
                }
            } => {
                plan_task = None;
                match r {
                    Ok((p, ticket, outcome, ms)) => {
                        planner = Some(p);
                        viewers.decision(clock.now(), ms);
                        if let Err(e) = station.handle_plan(clock.now(), ticket, outcome) {
                            tracing::error!("{e}");
                        }
                    }
                    Err(e) => {
                        // The planner panicked: the mission cannot go on without it.
                        tracing::error!(error = %e, "the planner failed");
                        operate(&mut station, clock.now(), OperatorCommand::Abort);
                    }
                }
            },
            () = sleep_until_opt(deadline) => station.poll(clock.now()),
            ev = viewers.next() => viewers.handle(clock.now(), ev, &station),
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
    }
    let summary = done.unwrap_or_else(|| station.coordinator().summary());

    // Let the last messages (final controls, acks) reach the agents.
    let flush_until = tokio::time::Instant::now() + FLUSH_TIMEOUT;
    while tokio::time::Instant::now() < flush_until
        && station.links().iter().any(|l| l.pending() > 0)
    {
        let now = clock.now();
        transmit(&mut station, &handles, now, &mut frame);
        while let Some(out) = station.poll_output() {
            viewers.output(clock.now(), &out);
            log_output(station.coordinator(), &out);
        }
        tokio::select! {
            m = in_rx.recv(), if links_open => match m {
                Some(m) => receive(&mut station, &handles, &clock, m),
                None => links_open = false,
            },
            () = tokio::time::sleep(Duration::from_millis(20)) => station.poll(clock.now()),
        }
    }
    viewers.finish(clock.now(), &station);
    Ok(summary)
}

/// What the station task holds of a link task.
struct LinkHandle {
    agent: shared_msgs::AgentId,
    name: String,
    tx: mpsc::Sender<link::ToLink>,
    /// Reliable messages not yet acknowledged (for the operator's busy gate).
    pending: Arc<AtomicUsize>,
}

/// Hands an operator command to the station; a refusal (a report naming an
/// edge not in the graph, which the parser already refuses) is logged.
fn operate(station: &mut Station, now: u64, command: OperatorCommand) {
    if let Err(e) = station.handle_operator(now, command) {
        tracing::error!("operator command refused: {e}");
    }
}

/// Feeds received bytes to the station; tells a UDP link what was accepted.
fn receive(station: &mut Station, handles: &[LinkHandle], clock: &Clock, m: link::FromLink) {
    let now = clock.now();
    let r = if m.datagram {
        station.handle_datagram(now, m.agent, &m.bytes)
    } else {
        station.handle_bytes(now, m.agent, &m.bytes)
    };
    match r {
        Ok(received) => {
            if let (Some(from), Some(h)) = (m.from, handles.iter().find(|h| h.agent == m.agent)) {
                let _ = h.tx.try_send(link::ToLink::Accepted { from, received });
            }
        }
        Err(e) => tracing::error!("{e}"),
    }
    station.poll(now);
}

/// Hands every frame the sessions have to their link tasks.
fn transmit(station: &mut Station, handles: &[LinkHandle], now: u64, frame: &mut [u8]) {
    for h in handles {
        while let Some((n, kind)) = station.poll_transmit(now, h.agent, frame) {
            let Some(bytes) = frame.get(..n) else { break };
            let msg = link::ToLink::Frame {
                bytes: bytes.to_vec(),
                kind,
            };
            if h.tx.try_send(msg).is_err() {
                tracing::debug!(agent = %h.name, "link writer behind: frame dropped");
            }
        }
        let pending = station
            .links()
            .iter()
            .find(|l| l.agent() == h.agent)
            .map_or(0, |l| l.pending());
        h.pending.store(pending, Ordering::Relaxed);
    }
}

async fn sleep_until_opt(deadline: Option<tokio::time::Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d).await,
        None => std::future::pending().await,
    }
}

/// Logs a station output with the text the console and the recordings show
/// (`base_core::monitor::describe_output`), at its level.
fn log_output(coord: &Coordinator, out: &Output) {
    let name = |a: shared_msgs::AgentId| {
        coord
            .agent_name(a)
            .map(str::to_string)
            .unwrap_or_else(|| a.to_string())
    };
    let Some((level, text)) = describe_output(&coord.mission().graph, &name, out) else {
        return;
    };
    match level {
        Level::Debug => tracing::debug!("{text}"),
        Level::Info => tracing::info!("{text}"),
        Level::Warn => tracing::warn!("{text}"),
        Level::Error => tracing::error!("{text}"),
    }
}
