//! The onboard program's main loop around the sans-IO [`Agent`]: a fixed-rate tick
//! that reads the link, gathers sensor data, steps the agent, applies the motor
//! command, writes the NV record when it changed and sends the agent's frames.
//!
//! Also: the health file (`OUTRIDER_HEALTH_FILE`, created once the base answered
//! the Hello), the wrong-key warning (frames from the base that all fail
//! authentication), and a clean stop on SIGINT/SIGTERM or a simulator `Shutdown`
//! (motors stopped, NV record flushed).
//!
//! The firmware's fault counters (GPS fixes refused as outliers, relocations,
//! failed navigation attempts and goal-adjustment retries) are logged as an
//! `onboard counts` line whenever one changes, so they survive a power cut:
//! `hil_sim --processes` reads them back from the log for its report.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use shared_msgs::frame::LinkKey;
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::nvstore::{FileStore, FileStoreError, NvBlobStore, NvKey};
use shared_msgs::session::LinkState;

use super::config::{HostConfig, MppiBatch};
use super::gps::SerialGps;
use super::link::{HostLink, LinkError};
use super::robot::{
    AgentView, RobotError, RobotEvent, RobotIo, SensorTick, SimRobot, ViewWants, WallRobot,
};
use super::sensors::SensorSpec;
use crate::agent::{Agent, AgentError, LIGHT_MPPI_SAMPLES, PersistRecord, SensorInputs};
use crate::executor::runner::NavCounts;
use crate::nav::mppi::{MPPI_HORIZON, MPPI_SAMPLES};
use crate::perception::map::GRID_DIM;
use crate::types::MotorCommand;

/// Authentication failures, with no frame accepted, before the wrong-key warning.
pub const WRONG_KEY_REJECTS: u32 = 5;
/// Unanswered handshake initiations before the no-answer warning (with the
/// handshake's backoff, 3 attempts take about 3 s).
pub const UNANSWERED_HANDSHAKES: u32 = 3;
/// Link reads per loop iteration (each up to one buffer).
const MAX_READS_PER_TICK: usize = 16;
/// The environment variable naming the health file.
pub const HEALTH_FILE_ENV: &str = "OUTRIDER_HEALTH_FILE";

/// The exact warning logged for a wrong key (tests look for it).
pub const WRONG_KEY_WARNING: &str = "frames from the base fail authentication: wrong key?";
/// The exact warning logged while no handshake is answered (tests look for it).
/// A base holding another key stays silent, like a base that is not running.
pub const NO_ANSWER_WARNING: &str =
    "the base answers no handshake: is it running, and does it hold this agent's link key?";

/// What the loop needs.
pub struct RunOptions {
    pub config: HostConfig,
    pub key: LinkKey,
    pub link: HostLink,
    pub sensors: SensorSpec,
    /// Created once the base answered the Hello.
    pub health_file: Option<PathBuf>,
    /// Set by the signal handler: stop at the next tick.
    pub stop: Arc<AtomicBool>,
    /// A real GPS receiver (only with `SensorSpec::None`; the simulator serves GPS).
    pub gps: Option<SerialGps>,
}

/// Why the onboard program's loop ended abnormally.
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    #[error("NV store {path}: {source}")]
    Nv {
        path: PathBuf,
        source: FileStoreError,
    },
    #[error("agent boot: {0}")]
    Boot(#[from] AgentError<FileStoreError>),
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error("{0}")]
    Unsupported(String),
    #[error("cannot seed the link handshake: {0}")]
    Entropy(std::io::Error),
    #[error("health file {path}: {source}")]
    Health {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// How the loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    Signal,
    SimShutdown,
}

/// Runs until a signal or a simulator shutdown.
pub fn run(opts: RunOptions) -> Result<StopReason, HostError> {
    match opts.config.mppi_batch {
        MppiBatch::Flight => run_with::<GRID_DIM, GRID_DIM, MPPI_SAMPLES, MPPI_HORIZON>(opts),
        MppiBatch::Light => run_with::<GRID_DIM, GRID_DIM, LIGHT_MPPI_SAMPLES, MPPI_HORIZON>(opts),
    }
}

struct Loop<const GW: usize, const GH: usize, const K: usize, const T: usize> {
    agent: Box<Agent<GW, GH, K, T>>,
    nv: FileStore,
    link: HostLink,
    health_file: Option<PathBuf>,
    health_written: bool,
    warned_key: bool,
    warned_handshake: bool,
    link_state: LinkState,
    onboard: OnboardCounts,
    rx: Vec<u8>,
}

/// The firmware's fault counters, as last logged (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct OnboardCounts {
    gps_rejected: u32,
    gps_relocations: u32,
    nav: NavCounts,
}

fn run_with<const GW: usize, const GH: usize, const K: usize, const T: usize>(
    mut opts: RunOptions,
) -> Result<StopReason, HostError> {
    let nv_path = opts.config.nv_path.clone();
    let mut nv = FileStore::open(&nv_path).map_err(|source| HostError::Nv {
        path: nv_path.clone(),
        source,
    })?;
    let agent_id = opts.config.agent.agent.0;
    let mut robot = open_robot(&mut opts)?;
    let entropy = shared_msgs::session::entropy::os().map_err(HostError::Entropy)?;
    let agent = Box::new(Agent::<GW, GH, K, T>::new(
        opts.config.agent,
        opts.key,
        entropy,
        &mut nv,
        0,
    )?);
    let boot = agent.boot_report();
    tracing::info!(
        agent = agent_id,
        boot = boot.session_id,
        restored = boot.restored,
        link = opts.link.name(),
        "agent booted, saying Hello"
    );
    if let Some(e) = boot.record_error {
        tracing::warn!("executor record in {} not used: {e}", nv_path.display());
    }
    let mut lp = Loop {
        agent,
        nv,
        link: opts.link,
        health_file: opts.health_file,
        health_written: false,
        warned_key: false,
        warned_handshake: false,
        link_state: LinkState::Lost,
        onboard: OnboardCounts::default(),
        rx: vec![0u8; 4096],
    };
    let mut now_ms = 0u64;
    let reason = loop {
        if opts.stop.load(Ordering::Relaxed) {
            break StopReason::Signal;
        }
        let tick = match robot.poll() {
            Ok(Some(RobotEvent::Tick(t))) => Some(t),
            Ok(Some(RobotEvent::Shutdown)) => break StopReason::SimShutdown,
            Ok(None) => None,
            Err(e) => {
                robot.stop(now_ms);
                lp.shutdown(now_ms);
                return Err(e.into());
            }
        };
        if let Some(t) = &tick {
            now_ms = now_ms.max(t.now_ms);
        }
        let mut step = lp.service_link(now_ms);
        if step.is_ok()
            && let Some(t) = tick
        {
            let motor = lp.step(now_ms, &t);
            step = robot.command(now_ms, motor).map_err(HostError::from);
            let wants = robot.wants_view(now_ms);
            if wants.state {
                robot.show(&lp.view(now_ms, motor, wants));
            }
        }
        if let Err(e) = step
            .and_then(|()| lp.transmit(now_ms))
            .and_then(|()| lp.watch())
        {
            robot.stop(now_ms);
            lp.shutdown(now_ms);
            return Err(e);
        }
    };
    robot.stop(now_ms);
    lp.shutdown(now_ms);
    Ok(reason)
}

/// The robot source `--robot` names.
fn open_robot(opts: &mut RunOptions) -> Result<Box<dyn RobotIo>, HostError> {
    let agent_id = opts.config.agent.agent.0;
    match &opts.sensors {
        SensorSpec::Sim { addr } => Ok(Box::new(SimRobot::connect(addr, agent_id)?)),
        SensorSpec::None => Ok(Box::new(WallRobot::new(opts.gps.take()))),
        #[cfg(feature = "ros1")]
        SensorSpec::Ros1 { master } => Ok(Box::new(super::ros::ros1::Ros1Robot::connect(
            master,
            &opts.config.ros,
            agent_id,
            opts.config.agent.estimator.gps_uere_m,
            opts.gps.take(),
        )?)),
        #[cfg(not(feature = "ros1"))]
        SensorSpec::Ros1 { .. } => Err(HostError::Unsupported(
            "--robot ros1: this agent_fw was built without ROS 1 support (cargo build -p agent_fw --features ros1)".into(),
        )),
        #[cfg(feature = "ros2")]
        SensorSpec::Ros2 { domain } => Ok(Box::new(super::ros::ros2::Ros2Robot::connect(
            u16::from(*domain),
            &opts.config.ros,
            agent_id,
            opts.config.agent.estimator.gps_uere_m,
            opts.gps.take(),
        )?)),
        #[cfg(not(feature = "ros2"))]
        SensorSpec::Ros2 { .. } => Err(HostError::Unsupported(
            "--robot ros2: this agent_fw was built without ROS 2 support (cargo build -p agent_fw --features ros2)".into(),
        )),
    }
}

impl<const GW: usize, const GH: usize, const K: usize, const T: usize> Loop<GW, GH, K, T> {
    fn service_link(&mut self, now_ms: u64) -> Result<(), HostError> {
        for _ in 0..MAX_READS_PER_TICK {
            let n = self.link.read(&mut self.rx)?;
            if n == 0 {
                break;
            }
            if let Some(bytes) = self.rx.get(..n) {
                self.agent.handle_link_bytes(now_ms, bytes);
            }
        }
        // An accepted command is persisted before the step that executes it.
        if let Some(record) = self.agent.take_persist() {
            self.persist(&record);
        }
        Ok(())
    }

    fn step(&mut self, now_ms: u64, t: &SensorTick) -> MotorCommand {
        let inputs = SensorInputs {
            gps_bytes: &t.gps,
            gps_fix: t.gps_fix,
            imu: t.imu,
            odom: t.odom,
            scan: t.scan.as_ref(),
        };
        let act = self.agent.step(now_ms, &inputs);
        if let Some(record) = &act.persist {
            self.persist(record);
        }
        act.motor
    }

    /// What operators' tools are shown (see [`AgentView`]).
    fn view(&self, now_ms: u64, motor: MotorCommand, wants: ViewWants) -> AgentView {
        let path = self.agent.nav().navigator().path();
        AgentView {
            now_ms,
            pose: self.agent.pose(),
            path: path.iter().copied().collect(),
            goal: path.last().copied(),
            primitive: self.agent.primitive(),
            estimator: self.agent.health(now_ms),
            link: self.agent.link_state(),
            motor,
            grid: wants
                .grid
                .then(|| super::ros::convert::grid_view(self.agent.nav().grid())),
        }
    }

    fn transmit(&mut self, now_ms: u64) -> Result<(), HostError> {
        let mut frame = [0u8; MAX_WIRE_FRAME];
        // Bounded: a session produces at most a window of frames plus control frames.
        for _ in 0..64 {
            let Some(n) = self.agent.poll_transmit(now_ms, &mut frame) else {
                break;
            };
            if let Some(bytes) = frame.get(..n) {
                self.link.write_frame(bytes)?;
            }
        }
        Ok(())
    }

    fn persist(&mut self, record: &PersistRecord) {
        if let Err(e) = self.nv.write(NvKey::ExecutorState, record.bytes()) {
            tracing::error!("writing the executor record: {e}");
        }
    }

    /// Health file, wrong key, handshake refusals, link state changes.
    fn watch(&mut self) -> Result<(), HostError> {
        if self.agent.is_healthy() && !self.health_written {
            self.health_written = true;
            tracing::info!("the base answered the Hello: handshake complete");
            if let Some(path) = &self.health_file {
                write_health_file(path, self.agent.config().agent.0)?;
            }
        }
        if !self.warned_key && self.agent.frames_accepted() == 0 {
            let stats = self.agent.session().stats();
            if self.agent.auth_failures() >= WRONG_KEY_REJECTS {
                self.warned_key = true;
                tracing::warn!(rejected = self.agent.auth_failures(), "{WRONG_KEY_WARNING}");
            } else if stats.handshakes == 0 && stats.handshake_frames_sent >= UNANSWERED_HANDSHAKES
            {
                self.warned_key = true;
                tracing::warn!(
                    attempts = stats.handshake_frames_sent,
                    "{NO_ANSWER_WARNING}"
                );
            }
        }
        match self.agent.handshake_error() {
            Some(e) if !self.warned_handshake => {
                self.warned_handshake = true;
                tracing::error!("the base's Welcome was refused: {e}");
            }
            None => self.warned_handshake = false,
            Some(_) => {}
        }
        let state = self.agent.link_state();
        if state != self.link_state {
            tracing::info!("link {}", state);
            self.link_state = state;
        }
        let e = self.agent.estimator().stats();
        let onboard = OnboardCounts {
            gps_rejected: e.gps_rejected,
            gps_relocations: e.gps_relocations,
            nav: self.agent.runner().nav_counts(),
        };
        if onboard != self.onboard {
            self.onboard = onboard;
            let n = onboard.nav;
            tracing::info!(
                gps_rejected = onboard.gps_rejected,
                gps_relocations = onboard.gps_relocations,
                nav_no_path = n.no_path,
                nav_stalled = n.stalled,
                nav_timeout = n.timeout,
                nav_retries = n.retries,
                "onboard counts"
            );
        }
        Ok(())
    }

    /// Stops the motors (the caller tells the simulator) and flushes the NV record.
    fn shutdown(&mut self, now_ms: u64) {
        match PersistRecord::encode(&self.agent.runner().persisted()) {
            Ok(record) => self.persist(&record),
            Err(e) => tracing::error!("encoding the executor record: {e}"),
        }
        let s = self.agent.stats();
        tracing::info!(
            now_ms,
            steps = s.steps,
            commands = s.commands_received,
            results = s.results_sent,
            gps_fixes = s.gps_fixes,
            acked = s.results_acked,
            "agent stopped"
        );
    }
}

fn write_health_file(path: &Path, agent: u8) -> Result<(), HostError> {
    std::fs::write(path, format!("agent {agent} healthy\n")).map_err(|source| HostError::Health {
        path: path.to_path_buf(),
        source,
    })
}
