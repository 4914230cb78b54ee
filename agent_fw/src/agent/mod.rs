//! The whole onboard agent as one sans-IO state machine.
//!
//! [`Agent`] composes the link [`Session`] to the base, the level-2 [`MacroRunner`],
//! the GPS receiver and [`Estimator`], and the [`NavStack`] (occupancy grid, grid
//! planner, MPPI) the runner drives as its primitives. It owns no IO, no clock and
//! no heap: the caller (the host program, `hil_sim`'s lockstep runner, or an MCU main
//! loop) feeds it link bytes, sensor data and the time, and takes out frames, motor
//! commands, the next deadline and the NV record to persist.
//!
//! Driving contract, every tick (e.g. 100 Hz):
//! 1. [`Agent::handle_link_bytes`] with whatever the link received;
//! 2. [`Agent::step`] with the sensor data since the last tick → apply
//!    [`Actuation::motor`], write [`Actuation::persist`] when `Some`;
//! 3. [`Agent::poll_transmit`] until `None`, writing each frame to the link;
//! 4. sleep until the next tick or [`Agent::poll_timeout`], whichever is first.
//!
//! Link behaviour:
//! - Boot: the persisted boot counter is bumped (session id); the runner's
//!   [`PersistedState`] is restored; a `Hello` carries `AgentState` (node, last
//!   command, first unacknowledged result).
//! - A `Welcome` of another protocol version or schema is refused (kept in
//!   [`Agent::handshake_error`]); a matching one completes the handshake
//!   ([`Agent::is_healthy`]) and acknowledges `result_accepted`.
//! - Results go out reliable and stay pending in the runner until acknowledged:
//!   the session has delivered every reliable message queued (nothing in flight),
//!   the base's `Welcome.result_accepted` names it, or a `MacroAction` with a higher
//!   command id arrives (the base replans only after every result).
//! - Link `Lost` → the runner finishes its primitive and holds; `Ok` again after a
//!   loss, or the base restarting → `Hello` again with the state. The hold is
//!   released when the base re-sends the running command or sends `Resume`.
//!
//! Memory: `Agent` is large (the NavStack's grid, cost layer, planner and MPPI
//! batch; 373 464 B for the flight defaults, of which the NavStack is 366 336 B and
//! the session 4 096 B; MPPI rolls samples out one at a time, so the batch costs time,
//! not RAM; see [`Agent::new_in`]). The std host
//! boxes it; an MCU places it in a `static` `MaybeUninit` through [`Agent::new_in`].
//! Tests and the simulator pick a smaller MPPI batch or grid through the const
//! parameters.

pub mod config;
pub mod io;

use core::fmt;
use core::mem::MaybeUninit;

use heapless::{Deque, Vec};
use shared_msgs::frame::{LinkKey, RejectReason};
use shared_msgs::geo::LocalFrame;
use shared_msgs::nvstore::{NvBlobStore, NvKey, SessionIdError, next_session};
use shared_msgs::schema::{HandshakeError, SCHEMA_HASH, check_welcome};
use shared_msgs::session::{Event, LINK_WINDOW, LinkState, SendError, Session, SessionStats};
use shared_msgs::{
    AgentId, CommandId, Enu, Hello, MacroAction, MacroResult, Message, PROTOCOL_VERSION,
    PrimitiveKind, Telemetry,
};

pub use config::{AgentConfig, ConfigError};
pub use io::{Actuation, PersistRecord, SensorInputs};

use crate::executor::persist::{PERSIST_CAPACITY, PersistError};
use crate::executor::{MAX_PENDING_RESULTS, MacroRunner, PersistedState, Reject};
use crate::nav::mppi::{MPPI_HORIZON, MPPI_SAMPLES};
use crate::nav::navigator::NavStack;
use crate::perception::estimator::{Estimator, EstimatorHealth, EstimatorPhase};
use crate::perception::gps::GpsReceiver;
use crate::perception::map::GRID_DIM;
use crate::types::{MotorCommand, Pose};

/// Results waiting for a free reliable slot before they go to the session.
pub const RESULT_OUTBOX: usize = MAX_PENDING_RESULTS + 1;

/// The agent's link session type, with the deployed window ([`LINK_WINDOW`]).
pub type AgentSession = Session<LINK_WINDOW>;

/// The flight configuration: 200 × 200 grid, 2000 × 56 MPPI batch.
pub type FlightAgent = Agent<GRID_DIM, GRID_DIM, MPPI_SAMPLES, MPPI_HORIZON>;
/// MPPI samples of [`LightAgent`].
pub const LIGHT_MPPI_SAMPLES: usize = 256;
/// The flight grid with a smaller MPPI batch (simulation on small hosts, debug builds).
pub type LightAgent = Agent<GRID_DIM, GRID_DIM, LIGHT_MPPI_SAMPLES, MPPI_HORIZON>;

/// Why an [`Agent`] could not boot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AgentError<E> {
    Config(ConfigError),
    /// The boot counter could not be bumped (no session id without it).
    BootCounter(SessionIdError<E>),
    /// The executor record could not be read from the NV store.
    NvRead(E),
    /// The Hello could not be queued.
    Hello(SendError),
}

impl<E: fmt::Display> fmt::Display for AgentError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AgentError::Config(e) => write!(f, "{e}"),
            AgentError::BootCounter(e) => write!(f, "{e}"),
            AgentError::NvRead(e) => write!(f, "reading the executor record: {e}"),
            AgentError::Hello(e) => write!(f, "queueing the Hello: {e}"),
        }
    }
}

#[cfg(feature = "std")]
impl<E: fmt::Debug + fmt::Display> std::error::Error for AgentError<E> {}

/// What happened at boot besides success.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct BootReport {
    /// The boot counter of this boot (a hint carried in the handshake; the
    /// session's keys come from fresh nonces, never from this counter).
    pub session_id: u32,
    /// A record was found and restored.
    pub restored: bool,
    /// A record was found but not trusted (torn write, other version): started fresh.
    pub record_error: Option<PersistError>,
}

/// Counters of what the agent did with its inputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AgentStats {
    pub steps: u32,
    pub control_ticks: u32,
    pub gps_fixes: u32,
    pub scans_inserted: u32,
    pub hellos_sent: u32,
    pub welcomes: u32,
    /// Welcomes refused for a version or schema mismatch.
    pub welcomes_refused: u32,
    pub commands_received: u32,
    /// Commands refused (duplicates included).
    pub commands_refused: u32,
    pub duplicates: u32,
    pub results_sent: u32,
    pub results_acked: u32,
    pub telemetry_sent: u32,
    /// Reliable sends refused by the session (window full): retried later.
    pub send_deferred: u32,
    /// Persist records that failed to encode (never expected).
    pub persist_errors: u32,
}

/// The onboard agent (see the module documentation). `GW × GH` is the occupancy grid,
/// `K × T` the MPPI batch.
pub struct Agent<
    const GW: usize = GRID_DIM,
    const GH: usize = GRID_DIM,
    const K: usize = MPPI_SAMPLES,
    const T: usize = MPPI_HORIZON,
> {
    cfg: AgentConfig,
    frame: LocalFrame,
    session: AgentSession,
    boot: BootReport,
    runner: MacroRunner,
    estimator: Estimator,
    gps: GpsReceiver,
    nav: NavStack<GW, GH, K, T>,
    motor: MotorCommand,
    primitive: PrimitiveKind,
    next_control_ms: u64,
    next_telemetry_ms: u64,
    /// Results the session refused for lack of slots, oldest first.
    outbox: Deque<MacroResult, RESULT_OUTBOX>,
    /// Results handed to the session and not yet known delivered.
    in_session: Vec<CommandId, RESULT_OUTBOX>,
    welcomed: bool,
    handshake_error: Option<HandshakeError>,
    /// The link was reported Lost since the last Hello: say Hello when it is back.
    rehello_on_ok: bool,
    /// A Hello is owed but the reliable window was full: retried every tick.
    hello_due: bool,
    stats: AgentStats,
}

impl<const GW: usize, const GH: usize, const K: usize, const T: usize> Agent<GW, GH, K, T> {
    /// Boots the agent: bumps the boot counter in `nv` (the session id), restores the
    /// executor record, places the agent at the start node on a first boot, queues
    /// the Hello. `Agent` is large: prefer [`Self::new_in`] or `Box::new` on the host.
    ///
    /// `entropy` is 32 bytes from a real random source, fresh at every boot:
    /// the OS RNG on Linux, the board's TRNG on a microcontroller. It seeds the
    /// link handshake's nonces; a board that cannot supply it cannot run this
    /// firmware securely (the boot counter in `nv` is only a hint).
    pub fn new<S: NvBlobStore>(
        config: AgentConfig,
        key: LinkKey,
        entropy: [u8; 32],
        nv: &mut S,
        now_ms: u64,
    ) -> Result<Self, AgentError<S::Error>> {
        let mut cfg = config;
        cfg.validate().map_err(AgentError::Config)?;
        cfg.session.local = cfg.agent;
        cfg.session.peer = AgentId::BASE;
        // A slow vehicle (the heavy one cruises at 0.25 m/s) must still be able to learn
        // its heading from motion after a reboot: scale the estimator's speed gates to it.
        let top = cfg.nav.limits.max_v;
        if top.is_finite() && top > 0.0 {
            cfg.estimator.init_min_speed_mps = cfg.estimator.init_min_speed_mps.min(0.5 * top);
            cfg.estimator.course_min_speed_mps = cfg.estimator.course_min_speed_mps.min(0.8 * top);
        }

        let session_id = next_session(nv).map_err(AgentError::BootCounter)?;
        let mut boot = BootReport {
            session_id,
            ..BootReport::default()
        };
        let mut runner = MacroRunner::new(cfg.executor);
        let mut buf = [0u8; PERSIST_CAPACITY];
        if let Some(len) = nv
            .read(NvKey::ExecutorState, &mut buf)
            .map_err(AgentError::NvRead)?
        {
            match PersistedState::decode(buf.get(..len).unwrap_or(&[])) {
                Ok(state) => {
                    runner.restore(state);
                    boot.restored = true;
                }
                Err(e) => boot.record_error = Some(e),
            }
        }
        if runner.current_node().is_none() {
            runner.set_node(cfg.start_node);
        }

        let frame = LocalFrame::new(cfg.datum);
        let mut estimator = Estimator::new(cfg.estimator, frame);
        let centre = match cfg.initial_pose {
            Some(p) => {
                estimator.init_pose(
                    now_ms,
                    p,
                    cfg.initial_pose_sigma_m,
                    cfg.initial_yaw_sigma_rad,
                );
                (p.x, p.y)
            }
            None => (0.0, 0.0),
        };
        cfg.session.boot_hint = session_id;
        let session = Session::new(cfg.session, key, entropy, now_ms);
        let mut agent = Agent {
            frame,
            session,
            boot,
            runner,
            estimator,
            gps: GpsReceiver::new(),
            nav: NavStack::new(&cfg.nav, centre),
            motor: MotorCommand::STOP,
            primitive: PrimitiveKind::Idle,
            next_control_ms: now_ms,
            next_telemetry_ms: now_ms,
            outbox: Deque::new(),
            in_session: Vec::new(),
            welcomed: false,
            handshake_error: None,
            rehello_on_ok: false,
            hello_due: false,
            stats: AgentStats::default(),
            cfg,
        };
        agent.send_hello(now_ms).map_err(AgentError::Hello)?;
        Ok(agent)
    }

    /// [`Self::new`] into caller-provided storage (e.g. a `static` on an MCU, so the
    /// agent lives outside the stack). Returns the initialised agent.
    ///
    /// Note: the NavStack is built by value and moved into place; on a target with a
    /// stack smaller than `size_of::<Self>()` use a smaller grid/batch or construct
    /// it before the RTOS starts (on the main stack).
    pub fn new_in<'a, S: NvBlobStore>(
        slot: &'a mut MaybeUninit<Self>,
        config: AgentConfig,
        key: LinkKey,
        entropy: [u8; 32],
        nv: &mut S,
        now_ms: u64,
    ) -> Result<&'a mut Self, AgentError<S::Error>> {
        let agent = Self::new(config, key, entropy, nv, now_ms)?;
        Ok(slot.write(agent))
    }

    // --- link -------------------------------------------------------------------

    /// Bytes received from the link (any chunking). Events are processed at once.
    pub fn handle_link_bytes(&mut self, now_ms: u64, bytes: &[u8]) {
        self.session.handle_bytes(now_ms, bytes);
        self.drain_events(now_ms);
        self.flush_outbox(now_ms);
        self.check_delivered();
    }

    /// The next frame to send (give it `shared_msgs::limits::MAX_WIRE_FRAME` bytes).
    pub fn poll_transmit(&mut self, now_ms: u64, out: &mut [u8]) -> Option<usize> {
        self.session.poll_transmit(now_ms, out)
    }

    /// The next instant `step` must run even without new input (link timers, the next
    /// control tick, the next telemetry).
    pub fn poll_timeout(&self) -> Option<u64> {
        let control = Some(self.next_control_ms);
        let telemetry = self.welcomed.then_some(self.next_telemetry_ms);
        [self.session.poll_timeout(), control, telemetry]
            .into_iter()
            .flatten()
            .min()
    }

    // --- the tick -----------------------------------------------------------------

    /// One tick: session timers and events, sensors into the estimator and the map, the
    /// macro runner at the control period, results and telemetry to the session.
    pub fn step(&mut self, now_ms: u64, inputs: &SensorInputs<'_>) -> Actuation {
        self.stats.steps = self.stats.steps.saturating_add(1);
        self.session.handle_timeout(now_ms);
        self.drain_events(now_ms);

        self.feed_sensors(now_ms, inputs);

        if now_ms >= self.next_control_ms {
            self.control_tick(now_ms);
            let period = self.cfg.control_period_ms;
            let next = self.next_control_ms.saturating_add(period);
            // After a stall (long gap), do not run a burst of catch-up ticks.
            self.next_control_ms = if next <= now_ms {
                now_ms.saturating_add(period)
            } else {
                next
            };
        }
        self.flush_outbox(now_ms);
        if self.welcomed && now_ms >= self.next_telemetry_ms {
            self.send_telemetry(now_ms);
            self.next_telemetry_ms = now_ms.saturating_add(self.cfg.telemetry_period_ms);
        }
        self.check_delivered();

        Actuation {
            motor: self.motor,
            primitive: self.primitive,
            persist: self.take_persist(),
        }
    }

    /// The NV record, if the durable state changed since it was last taken (`step`
    /// takes it too; call this after `handle_link_bytes` to persist an accepted
    /// command before the next step).
    pub fn take_persist(&mut self) -> Option<PersistRecord> {
        if !self.runner.is_dirty() {
            return None;
        }
        match PersistRecord::encode(&self.runner.persisted()) {
            Ok(r) => {
                self.runner.clear_dirty();
                Some(r)
            }
            Err(_) => {
                self.stats.persist_errors = self.stats.persist_errors.saturating_add(1);
                None
            }
        }
    }

    fn feed_sensors(&mut self, now_ms: u64, inputs: &SensorInputs<'_>) {
        // IMU and odometry first: they carry their own (earlier) sample times, and a
        // fix stamped `now` would make them look out of order.
        if let Some(s) = inputs.imu {
            self.estimator.on_imu(&s);
        }
        if let Some(s) = inputs.odom {
            self.estimator.on_odom(&s);
        }
        if !inputs.gps_bytes.is_empty() {
            let est = &mut self.estimator;
            let fixes = &mut self.stats.gps_fixes;
            self.gps.push_bytes_each(now_ms, inputs.gps_bytes, |fix| {
                est.on_gps(fix);
                *fixes = fixes.saturating_add(1);
            });
        }
        if let Some(fix) = &inputs.gps_fix {
            self.estimator.on_gps(fix);
            self.stats.gps_fixes = self.stats.gps_fixes.saturating_add(1);
        }
        if let Some(scan) = inputs.scan
            && self.estimator.phase() != EstimatorPhase::Uninitialised
        {
            let pose = self.estimator.pose();
            let grid = self.nav.grid_mut();
            grid.recentre((pose.x, pose.y));
            if grid.insert_scan(&pose, scan) > 0 {
                self.stats.scans_inserted = self.stats.scans_inserted.saturating_add(1);
            }
        }
    }

    fn control_tick(&mut self, now_ms: u64) {
        self.stats.control_ticks = self.stats.control_ticks.saturating_add(1);
        let pose = self.estimator.pose();
        let lost = self.estimator.health(now_ms) == EstimatorHealth::Lost;
        self.runner.estimator_lost(now_ms, lost);
        let out = self.runner.step(now_ms, &pose, &mut self.nav);
        self.motor = out.motor;
        self.primitive = out.primitive;
        if let Some(result) = out.result {
            self.queue_result(result);
        }
    }

    // --- session events -------------------------------------------------------------

    fn drain_events(&mut self, now_ms: u64) {
        // Bounded: the session holds at most a window of messages plus a few events.
        for _ in 0..(4 * LINK_WINDOW + shared_msgs::session::EVENT_CAPACITY) {
            let Some(event) = self.session.poll_event() else {
                break;
            };
            self.on_event(now_ms, event);
        }
    }

    fn on_event(&mut self, now_ms: u64, event: Event) {
        match event {
            Event::Message(msg) => self.on_message(now_ms, msg),
            Event::LinkState(LinkState::Lost) => {
                self.runner.link_lost(true);
                self.rehello_on_ok = true;
            }
            Event::LinkState(LinkState::Ok) => {
                self.runner.link_lost(false);
                if self.rehello_on_ok {
                    self.rehello_on_ok = false;
                    self.hello_due = true;
                }
            }
            Event::LinkState(LinkState::Degraded) => {}
            Event::PeerRestarted { .. } => self.hello_due = true,
            Event::Telemetry(_) | Event::PeerHeartbeat(_) => {}
        }
    }

    fn on_message(&mut self, now_ms: u64, msg: Message) {
        match msg {
            Message::Welcome(w) => {
                if let Err(e) = check_welcome(&w) {
                    self.handshake_error = Some(e);
                    self.stats.welcomes_refused = self.stats.welcomes_refused.saturating_add(1);
                    return;
                }
                self.handshake_error = None;
                self.welcomed = true;
                self.stats.welcomes = self.stats.welcomes.saturating_add(1);
                if let Some(c) = w.result_accepted {
                    self.ack(c);
                }
            }
            Message::MacroAction(action) => self.on_macro_action(now_ms, &action),
            Message::Interrupt(i) => self.runner.interrupt(now_ms, &i),
            Message::Control(c) => self.runner.control(c),
            // Agent → base messages, or session-owned ones: nothing to do.
            Message::Hello(_)
            | Message::Ack(_)
            | Message::Heartbeat(_)
            | Message::HandshakeInit(_)
            | Message::HandshakeResponse(_)
            | Message::HandshakeRequest(_)
            | Message::Telemetry(_)
            | Message::MacroResult(_) => {}
        }
    }

    fn on_macro_action(&mut self, now_ms: u64, action: &MacroAction) {
        self.stats.commands_received = self.stats.commands_received.saturating_add(1);
        // The base sends a newer command only after it has every result: implicit ack.
        let mut older: Vec<CommandId, MAX_PENDING_RESULTS> = Vec::new();
        for r in self.runner.pending_results() {
            if r.command < action.command {
                let _ = older.push(r.command);
            }
        }
        for c in older {
            self.ack(c);
        }
        let pose = self.estimator.pose();
        match self.runner.accept(now_ms, action, &self.frame, &pose) {
            Ok(()) => {}
            Err(reject) => {
                self.stats.commands_refused = self.stats.commands_refused.saturating_add(1);
                if matches!(reject, Reject::Duplicate(_)) {
                    self.stats.duplicates = self.stats.duplicates.saturating_add(1);
                }
            }
        }
    }

    fn ack(&mut self, command: CommandId) {
        if self.runner.ack_result(command) {
            self.stats.results_acked = self.stats.results_acked.saturating_add(1);
        }
        self.in_session.retain(|c| *c != command);
        self.outbox.retain(|r| r.command != command);
    }

    // --- outgoing -------------------------------------------------------------------

    fn send_hello(&mut self, now_ms: u64) -> Result<(), SendError> {
        let hello = Hello {
            protocol_version: PROTOCOL_VERSION,
            schema_hash: SCHEMA_HASH,
            agent: self.cfg.agent,
            vehicle: self.cfg.vehicle,
            boot: self.boot.session_id,
            state: self.runner.state(),
        };
        self.session.send(now_ms, Message::Hello(hello))?;
        self.stats.hellos_sent = self.stats.hellos_sent.saturating_add(1);
        Ok(())
    }

    fn queue_result(&mut self, result: MacroResult) {
        // A re-report of a result already waiting replaces it.
        self.outbox.retain(|r| r.command != result.command);
        if self.outbox.is_full() {
            // Oldest first: the runner keeps it pending and re-reports it on demand.
            self.outbox.pop_front();
        }
        let _ = self.outbox.push_back(result);
    }

    fn flush_outbox(&mut self, now_ms: u64) {
        if self.hello_due && self.send_hello(now_ms).is_ok() {
            self.hello_due = false;
        }
        for _ in 0..RESULT_OUTBOX {
            if !self.session.can_send() {
                if !self.outbox.is_empty() {
                    self.stats.send_deferred = self.stats.send_deferred.saturating_add(1);
                }
                return;
            }
            let Some(result) = self.outbox.pop_front() else {
                return;
            };
            let command = result.command;
            match self
                .session
                .send(now_ms, Message::MacroResult(result.clone()))
            {
                Ok(()) => {
                    self.stats.results_sent = self.stats.results_sent.saturating_add(1);
                    if !self.in_session.contains(&command) {
                        if self.in_session.is_full() {
                            self.in_session.remove(0);
                        }
                        let _ = self.in_session.push(command);
                    }
                }
                Err(SendError::Full) => {
                    let _ = self.outbox.push_front(result);
                    self.stats.send_deferred = self.stats.send_deferred.saturating_add(1);
                    return;
                }
                // Cannot happen for a result (it always fits a frame); it stays pending
                // in the runner and goes out again with the next Hello.
                Err(_) => {}
            }
        }
    }

    /// The session delivered everything queued: every result handed to it arrived.
    fn check_delivered(&mut self) {
        if self.in_session.is_empty() || self.session.pending_reliable() != 0 {
            return;
        }
        let delivered = core::mem::take(&mut self.in_session);
        for c in delivered {
            if self.runner.ack_result(c) {
                self.stats.results_acked = self.stats.results_acked.saturating_add(1);
            }
        }
    }

    fn send_telemetry(&mut self, now_ms: u64) {
        let pose = self.estimator.pose();
        let t = Telemetry {
            pos: Enu::new(pose.x, pose.y),
            heading: pose.yaw,
            speed_mps: self.estimator.speed(),
            primitive: self.primitive,
            command: self.runner.active_command(),
            path_index: self.runner.path_index(),
            health: self.estimator.health(now_ms),
        };
        if self.session.send(now_ms, Message::Telemetry(t)).is_ok() {
            self.stats.telemetry_sent = self.stats.telemetry_sent.saturating_add(1);
        }
    }

    // --- accessors --------------------------------------------------------------------

    /// The base answered the Hello with a matching Welcome (since boot; sticky).
    pub fn is_healthy(&self) -> bool {
        self.welcomed
    }
    /// The last Welcome refused for a version or schema mismatch (cleared by a good one).
    pub fn handshake_error(&self) -> Option<HandshakeError> {
        self.handshake_error
    }
    pub fn config(&self) -> &AgentConfig {
        &self.cfg
    }
    pub fn boot_report(&self) -> BootReport {
        self.boot
    }
    pub fn stats(&self) -> AgentStats {
        self.stats
    }
    pub fn link_state(&self) -> LinkState {
        self.session.link_state()
    }
    pub fn link_stats(&self) -> SessionStats {
        self.session.stats()
    }
    /// Frames that failed authentication (a wrong key shows up here).
    pub fn auth_failures(&self) -> u32 {
        self.session.stats().rejects.get(RejectReason::Auth)
    }
    /// Frames from the base that were accepted (authenticated, fresh).
    pub fn frames_accepted(&self) -> u32 {
        self.session.stats().link.frames_received
    }
    pub fn session(&self) -> &AgentSession {
        &self.session
    }
    pub fn runner(&self) -> &MacroRunner {
        &self.runner
    }
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }
    pub fn gps(&self) -> &GpsReceiver {
        &self.gps
    }
    pub fn nav(&self) -> &NavStack<GW, GH, K, T> {
        &self.nav
    }
    /// The navigation stack, e.g. to prime the grid in tests or the simulator.
    pub fn nav_mut(&mut self) -> &mut NavStack<GW, GH, K, T> {
        &mut self.nav
    }
    pub fn frame(&self) -> &LocalFrame {
        &self.frame
    }
    pub fn pose(&self) -> Pose {
        self.estimator.pose()
    }
    pub fn health(&self, now_ms: u64) -> EstimatorHealth {
        self.estimator.health(now_ms)
    }
    /// The motor command of the last control tick.
    pub fn motor(&self) -> MotorCommand {
        self.motor
    }
    pub fn primitive(&self) -> PrimitiveKind {
        self.primitive
    }
    /// Results handed to the session and not yet known delivered, plus those waiting.
    pub fn results_unconfirmed(&self) -> usize {
        self.in_session.len() + self.outbox.len()
    }
}
