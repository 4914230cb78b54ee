//! The lockstep runner: the base coordinator, one onboard `Agent` per robot and
//! the world, in one process on one simulated clock.
//!
//! Every 10 ms tick: the vehicles move; the GPS (5 Hz NMEA bytes), IMU and
//! odometry (100 Hz) and LIDAR (10 Hz) stand-ins measure them; each firmware
//! `Agent` steps and its motor command goes to its vehicle (after the actuation
//! latency); frames cross the radio in both directions through the
//! `shared_msgs` fault injector into the base's link sessions; the coordinator
//! consumes results and sends macro-actions and interrupts. Everything random
//! is seeded, and nothing reads the wall clock, so a seed gives the same run
//! bit for bit (planning wall time is measured, but kept out of the report).

use std::time::{Duration, Instant};

use agent_fw::agent::{Agent, AgentConfig, SensorInputs};
use agent_fw::nav::limits::VehicleLimits;
use agent_fw::nav::mppi::MPPI_HORIZON;
use agent_fw::perception::map::GRID_DIM;
use agent_fw::types::Pose;
use base_core::coordinator::OperatorCommand;
use base_core::coordinator::{Coordinator, CoordinatorConfig, FinishReason, MissionSummary};
use base_core::graph::PlannerSettings;
use base_core::monitor::{
    Feed, Level, MonitorSink, VIEW_PERIOD_MS, describe_command, describe_result, describe_send,
};
use base_core::plan::PlanError;
use base_core::planner;
use base_core::speeds::{SpeedEstimate, SpeedModel, SpeedPrior};
use base_core::station::{BaseLink, Output, Station};
use serde::Serialize;
use shared_msgs::fault::{FaultConfig, FaultyChannel};
use shared_msgs::frame::LinkKey;
use shared_msgs::geo::LocalFrame;
use shared_msgs::nvstore::{NvBlobStore, NvKey, RamStore};
use shared_msgs::session::entropy;
use shared_msgs::{AgentId, Message, NodeId, PrimitiveKind, VehicleClass};

use crate::hardware::{Hardware, Measured};
use crate::scenario::{FaultKind, FaultSpec, FaultTimeline};
use crate::setup::Setup;
use crate::vehicle::VehicleParams;

/// Simulation tick, ms (the IMU rate).
pub const TICK_MS: u64 = 10;
/// How often a trajectory point is recorded, ms.
pub const TRACE_PERIOD_MS: u64 = 500;
/// MPPI samples per control update in simulation (the flight default is 2000; the
/// batch is a const generic, so the same code runs, only smaller). 512 since the
/// batched rollout (issue #16; it was 64): MPPI is then about two thirds of a run.
pub const SIM_MPPI_SAMPLES: usize = 512;
/// The firmware as the simulator runs it.
pub type SimFirmware = Agent<GRID_DIM, GRID_DIM, SIM_MPPI_SAMPLES, MPPI_HORIZON>;
/// A robot stops once its *estimate* is inside the goal region; its true position
/// may lie further out by the estimator's error (GPS noise is correlated over tens of
/// seconds). A final true position within the region plus this margin counts as arrived.
pub const GOAL_TRUTH_TOLERANCE_M: f64 = 1.0;

/// Knobs of one run.
pub struct RunSettings {
    /// Team planner name (`base_core::planner::by_name`).
    pub planner: String,
    /// Give up after this much simulated time.
    pub max_sim_s: f64,
    /// Consumers of the run's operator model (`base_core::monitor`): a
    /// recorder, a live console. With none the run builds no monitor at all.
    /// Each sees every station output and, every [`VIEW_PERIOD_MS`] of
    /// simulated time, the team view; none of them changes the run.
    pub sinks: Vec<Box<dyn MonitorSink + Send>>,
    /// Simulated seconds per wall second: the run sleeps to keep this pace
    /// (for a live console). `None` runs as fast as it can.
    pub time_scale: Option<f64>,
    /// Operator commands from outside the run (the live console), taken
    /// every tick, as the daemon takes its control socket's.
    pub operator: Option<Box<dyn OperatorInbox + Send>>,
    /// The speeds the base plans with (`base_core::speeds`).
    pub speeds: SpeedModel,
    /// Their priors per agent (a speed profile's; none: the nominal speeds).
    pub speed_priors: Vec<Option<SpeedPrior>>,
}

/// A source of operator commands for a run (e.g. the live console's queue).
pub trait OperatorInbox {
    /// Hands every waiting command to `apply` and answers it with the result.
    fn poll(&mut self, apply: &mut dyn FnMut(OperatorCommand) -> Result<(), String>);
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            planner: "collab".into(),
            max_sim_s: 3600.0,
            sinks: Vec::new(),
            time_scale: None,
            operator: None,
            speeds: SpeedModel::default(),
            speed_priors: Vec::new(),
        }
    }
}

impl std::fmt::Debug for RunSettings {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunSettings")
            .field("planner", &self.planner)
            .field("max_sim_s", &self.max_sim_s)
            .field("sinks", &self.sinks.len())
            .field("time_scale", &self.time_scale)
            .field("operator", &self.operator.is_some())
            .field("speeds", &self.speeds)
            .field("speed_priors", &self.speed_priors)
            .finish()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LockstepError {
    #[error("planner: {0}")]
    Planner(#[from] PlanError),
    #[error("agent `{agent}` failed to boot: {why}")]
    Boot { agent: String, why: String },
    /// A monitor sink (e.g. a recorder) could not be set up.
    #[error("{0}")]
    Sink(std::io::Error),
}

/// One sample of a driven trajectory: when (simulated time) and where.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackPoint {
    /// Simulated seconds since the start of the run.
    pub t_s: f64,
    /// True position, ENU metres.
    pub enu: (f64, f64),
}

impl TrackPoint {
    /// The sample at simulated millisecond `now_ms`.
    pub fn at(now_ms: u64, enu: (f64, f64)) -> TrackPoint {
        TrackPoint {
            t_s: now_ms as f64 / 1000.0,
            enu,
        }
    }

    /// The sample as the report keeps it: position rounded to the millimetre.
    pub fn rounded(self) -> TrackPoint {
        TrackPoint {
            t_s: round3(self.t_s),
            enu: (round3(self.enu.0), round3(self.enu.1)),
        }
    }
}

/// `report.json` keeps its `[x, y]` pairs: the times are for the plots (the
/// samples are `TRACE_PERIOD_MS` apart, the last one at the end of the run).
impl Serialize for TrackPoint {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.enu.serialize(s)
    }
}

/// A robot's trajectory as it is recorded: the start, a sample every
/// `TRACE_PERIOD_MS`, and the final pose (both runners share it).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Track(Vec<TrackPoint>);

impl Track {
    pub(crate) fn new(start: (f64, f64)) -> Track {
        Track(vec![TrackPoint::at(0, start)])
    }

    /// Records the position at tick `now_ms` if a sample is due.
    pub(crate) fn tick(&mut self, now_ms: u64, enu: (f64, f64)) {
        if now_ms.is_multiple_of(TRACE_PERIOD_MS) {
            self.0.push(TrackPoint::at(now_ms, enu));
        }
    }

    /// The report's copy: the samples and the final pose at `now_ms`, rounded.
    pub(crate) fn report(&self, now_ms: u64, last: (f64, f64)) -> Vec<TrackPoint> {
        self.0
            .iter()
            .copied()
            .chain([TrackPoint::at(now_ms, last)])
            .map(TrackPoint::rounded)
            .collect()
    }
}

/// Where a robot waited or held, from when and for how long.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaitSpan {
    /// Simulated seconds since the start of the run.
    pub start_s: f64,
    /// True position, ENU metres.
    pub at: (f64, f64),
    pub duration_s: f64,
}

/// `report.json` keeps its `[[x, y], seconds]` pairs (the start is for the
/// GIS export).
impl Serialize for WaitSpan {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        (self.at, self.duration_s).serialize(s)
    }
}

impl WaitSpan {
    /// The wait from `since` to `now` (ms) at `at`.
    fn between(since: u64, now: u64, at: (f64, f64)) -> WaitSpan {
        WaitSpan {
            start_s: since as f64 / 1000.0,
            at,
            duration_s: now.saturating_sub(since) as f64 / 1000.0,
        }
    }
}

/// One robot's part of the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AgentReport {
    pub id: String,
    /// Table I: graph distance travelled (sum of edge lengths), m.
    pub graph_distance_m: f64,
    /// Table I: time standing still while not at its goal (waiting, holding,
    /// or between a result and the next command), s.
    pub wait_s: f64,
    /// Table I as the paper reports it: the Wait durations the planner gave, s.
    pub planned_wait_s: f64,
    /// Distance the simulated vehicle really drove, m.
    pub driven_m: f64,
    /// When the robot reached its goal, s.
    pub finished_at_s: Option<f64>,
    /// How it finished as the base saw it (`AtGoal`, `Failed(..)`, `LinkLost`, …).
    pub finish: String,
    /// Distance from the final pose to the goal node, m.
    pub final_goal_distance_m: f64,
    pub reached_goal_region: bool,
    /// Graph nodes visited, in order (names).
    pub route: Vec<String>,
    /// Driven trajectory, every `TRACE_PERIOD_MS` and at the end of the run.
    pub trajectory: Vec<TrackPoint>,
    /// Where it waited or held, and for how long (s).
    pub waits: Vec<WaitSpan>,
    pub commands: u32,
    /// The mission's `speed_mps`.
    pub nominal_speed_mps: f64,
    /// Its effective speed as the base learned it from its results
    /// (`base_core::speeds`; the prior if it never completed a drive).
    pub effective_speed_mps: f64,
    /// The estimate behind it, with its observations (for a speed profile).
    #[serde(skip)]
    pub speed: SpeedEstimate,
    /// What its firmware counted (a process run reads it back from the
    /// agent's log: `processes::faults::onboard_from_log`); not in report.json.
    #[serde(skip)]
    pub onboard: OnboardCounts,
}

/// [`RunReport::outcome`] of a run that hit `max_sim_s` before the mission ended.
pub const TIMED_OUT: &str = "TimedOut";

/// The result of one run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunReport {
    pub planner: String,
    pub complete: bool,
    /// The mission's outcome (`Completed`, `Aborted`, `PlannerFailed(..)`),
    /// or [`TIMED_OUT`] when the simulation cap stopped the run first.
    pub outcome: String,
    /// Time until the last robot reached its goal, s.
    pub makespan_s: Option<f64>,
    /// The speeds the base planned with: `nominal` or `learned`.
    pub speeds: SpeedModel,
    /// The planner's expected makespan at its first decision, s (if it gives one).
    pub expected_makespan_s: Option<f64>,
    pub sim_time_s: f64,
    pub epochs: u32,
    pub decisions: u32,
    pub stale_results: u32,
    pub duplicate_results: u32,
    pub agents: Vec<AgentReport>,
    /// Final belief: per edge "open" / "blocked" / "unknown".
    pub belief: Vec<String>,
    /// Radio: frames lost or corrupted by the fault injector (both directions).
    pub radio_dropped: u32,
    pub radio_corrupted: u32,
    /// What happened, with simulated time: plans, results, interrupts.
    pub events: Vec<String>,
}

/// Planning wall time of a run (not deterministic, so not in the report).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timing {
    pub plan_ms: Vec<f64>,
    pub wall_s: f64,
    /// Errors of the monitor sinks (a recorder that could not write), in
    /// order, each once: a sink's failure never changes or stops the run.
    pub sink_errors: Vec<String>,
}

impl Timing {
    pub fn mean_plan_ms(&self) -> f64 {
        if self.plan_ms.is_empty() {
            0.0
        } else {
            self.plan_ms.iter().sum::<f64>() / self.plan_ms.len() as f64
        }
    }
    pub fn max_plan_ms(&self) -> f64 {
        self.plan_ms.iter().copied().fold(0.0, f64::max)
    }
}

/// One simulated robot: vehicle, sensors, radio, firmware.
struct Robot {
    name: String,
    id: AgentId,
    cfg: AgentConfig,
    key: [u8; 32],
    agent: Box<SimFirmware>,
    nv: RamStore,
    hw: Hardware,
    up: FaultyChannel,
    down: FaultyChannel,
    goal: (f64, f64),
    route: Vec<NodeId>,
    trajectory: Track,
    waits: Vec<WaitSpan>,
    wait_since: Option<u64>,
    /// Its hardware faults (the radio's are in `up` and `down`).
    faults: FaultTimeline,
    /// What earlier boots of the firmware counted (a reboot starts from zero).
    onboard_before: OnboardCounts,
}

/// What the firmware did with its inputs, over all its boots: for tests that
/// check a fault's effect, not only that the mission survived it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OnboardCounts {
    /// GPS fixes the estimator refused as outliers (a glitch).
    pub gps_rejected: u32,
    /// Times consistent refused fixes made the estimator relocate to GPS.
    pub gps_relocations: u32,
    /// Failed navigation attempts by kind, and goal-adjustment retries.
    pub nav: agent_fw::executor::runner::NavCounts,
}

impl OnboardCounts {
    fn of(agent: &SimFirmware) -> Self {
        let e = agent.estimator().stats();
        OnboardCounts {
            gps_rejected: e.gps_rejected,
            gps_relocations: e.gps_relocations,
            nav: agent.runner().nav_counts(),
        }
    }

    pub(crate) fn plus(self, o: OnboardCounts) -> Self {
        let mut nav = self.nav;
        nav.add(o.nav);
        OnboardCounts {
            gps_rejected: self.gps_rejected.saturating_add(o.gps_rejected),
            gps_relocations: self.gps_relocations.saturating_add(o.gps_relocations),
            nav,
        }
    }
}

/// A simulated agent's boot entropy: reproducible from the run's seed (its
/// link key is derived from it) and distinct for every boot of the robot.
fn agent_entropy(key: &[u8; 32], id: AgentId, nv: &RamStore) -> [u8; 32] {
    use shared_msgs::nvstore::NvStore;
    let boot = nv.clone().load_boot_counter().unwrap_or(0);
    let mut seed = [0u8; 8];
    seed.copy_from_slice(&key[..8]);
    entropy::simulated(u64::from_le_bytes(seed), u32::from(id.0), boot)
}

pub(crate) fn link_key(seed: u64, agent: u8) -> [u8; 32] {
    let mut k = [0u8; 32];
    let mut x = base_core::sim::weather::derive_seed(seed, 0x11_4B_00 + agent as u64);
    for chunk in k.chunks_mut(8) {
        x = base_core::sim::weather::derive_seed(x, 1);
        chunk.copy_from_slice(&x.to_le_bytes());
    }
    k
}

pub(crate) fn vehicle_params(kind: VehicleClass, speed_mps: f64) -> VehicleParams {
    let mut p = match kind {
        VehicleClass::Scout => VehicleParams::scout(),
        VehicleClass::Heavy | VehicleClass::Other => VehicleParams::heavy(),
    };
    // The planner's speed is the vehicle's cruise speed; leave headroom for turning.
    p.max_track_speed = speed_mps * 1.15;
    p
}

pub(crate) fn radio_config(
    setup: &Setup,
    seed: u64,
    faults: &[FaultSpec],
    agent: &str,
) -> FaultConfig {
    let r = &setup.scenario.radio;
    let mut c = FaultConfig {
        seed,
        ..FaultConfig::default()
    };
    c.loss = r.loss as f32;
    c.duplicate = r.duplicate as f32;
    c.reorder = r.reorder as f32;
    c.corrupt = r.corrupt as f32;
    c.latency_ms = r.latency_ms as u32;
    c.jitter_ms = r.jitter_ms as u32;
    c.baud = r.baud;
    for f in faults
        .iter()
        .filter(|f| f.agent == agent && f.kind == FaultKind::LinkOutage)
    {
        c.add_outage((f.at_s * 1000.0) as u64, (f.duration_s * 1000.0) as u64);
    }
    c
}

/// The agent configuration the simulator flashes into a robot.
pub(crate) fn agent_config(
    setup: &Setup,
    i: usize,
    params: &VehicleParams,
    kind: VehicleClass,
) -> AgentConfig {
    let m = &setup.loaded.mission;
    let spec = &m.agents[i];
    let graph = &m.graph;
    let id = AgentId(i as u8 + 1);
    let mut cfg = AgentConfig::new(id, kind, graph.datum, spec.start);
    // The simulated robots sense from the rim of their goal region, where the
    // paper's plain rule reads a barred edge as open (`sense_in_world`): they
    // take the pessimistic unseen-cell cost.
    cfg.nav.sense = agent_fw::nav::sense::SenseConfig::pessimistic();
    let start = graph.node(spec.start).enu;
    let yaw = graph
        .incident(spec.start)
        .first()
        .map(|e| {
            let far = graph.node(graph.edge(*e).other(spec.start)).enu;
            (far.1 - start.1).atan2(far.0 - start.0)
        })
        .unwrap_or(0.0);
    cfg.initial_pose = Some(Pose {
        x: start.0 as f32,
        y: start.1 as f32,
        yaw: yaw as f32,
    });
    cfg.initial_pose_sigma_m = 0.5;
    cfg.initial_yaw_sigma_rad = 0.1;
    cfg.nav.limits = VehicleLimits {
        max_v: spec.speed_mps as f32,
        max_omega: (2.0 * params.max_track_speed / params.track_width).min(1.5) as f32,
        max_accel: (params.max_track_accel as f32).min(1.0),
        max_alpha: 3.0,
        track_width: params.track_width as f32,
    };
    cfg
}

impl Robot {
    fn boot(&mut self, now: u64, initial: bool) -> Result<(), LockstepError> {
        let mut cfg = self.cfg;
        if !initial {
            // After a reboot the robot knows only what GPS tells it.
            cfg.initial_pose = None;
        }
        if !initial {
            self.onboard_before = self.onboard_before.plus(OnboardCounts::of(&self.agent));
        }
        let entropy = agent_entropy(&self.key, cfg.agent, &self.nv);
        let agent = SimFirmware::new(cfg, LinkKey::new(self.key), entropy, &mut self.nv, now)
            .map_err(|e| LockstepError::Boot {
                agent: self.name.clone(),
                why: format!("{e:?}"),
            })?;
        *self.agent = agent;
        Ok(())
    }
}

/// Stack for the simulation thread: a firmware `Agent` is ~370 KiB and is built by
/// value, more than the 2 MiB a test harness thread has.
pub const SIM_STACK_BYTES: usize = 64 << 20;

/// Runs one mission in lockstep with the given planner; returns the report and timing.
/// The simulation runs on a thread of its own with [`SIM_STACK_BYTES`] of stack.
pub fn run(setup: &Setup, settings: RunSettings) -> Result<(RunReport, Timing), LockstepError> {
    std::thread::scope(|scope| {
        std::thread::Builder::new()
            .name("lockstep".into())
            .stack_size(SIM_STACK_BYTES)
            .spawn_scoped(scope, || run_here(setup, settings))
            .map_err(|e| LockstepError::Boot {
                agent: "simulator".into(),
                why: format!("cannot start the simulation thread: {e}"),
            })?
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    })
}

fn run_here(setup: &Setup, settings: RunSettings) -> Result<(RunReport, Timing), LockstepError> {
    let wall = Instant::now();
    let RunSettings {
        planner: planner_name,
        max_sim_s,
        sinks,
        time_scale,
        mut operator,
        speeds,
        speed_priors,
    } = settings;
    let m = &setup.loaded.mission;
    // The operator's model, only if someone consumes it.
    let mut feed = (!sinks.is_empty()).then(|| {
        let mut f = Feed::new(m, VIEW_PERIOD_MS);
        for s in sinks {
            f.add(s);
        }
        f
    });
    let seed = setup.scenario.seed;
    let frame = LocalFrame::new(m.graph.datum);
    let mut plan_ms: Vec<f64> = Vec::new();
    let mut psettings = m.planner.clone();
    psettings.seed = seed;
    // Simulated time stands still while the base plans, and a wall-time cap
    // would make a decision depend on the machine's load: the simulated base
    // plans to its iteration count alone, so a seed gives the same run under
    // any load (the real daemon keeps the mission's cap).
    psettings.budget_ms = PlannerSettings::BUDGET_MS.max as u64;
    let mut team_planner = planner::by_name(&planner_name, &psettings)?;
    let ccfg = CoordinatorConfig {
        wait_for_hello: true,
        speeds,
        speed_priors,
        ..CoordinatorConfig::default()
    };
    let coord = Coordinator::new(m.clone(), team_planner.name(), ccfg, 0);
    let mut links: Vec<BaseLink> = Vec::new();

    let faults = &setup.scenario.faults;
    let mut robots = Vec::new();
    for (i, spec) in m.agents.iter().enumerate() {
        let kind = setup
            .loaded
            .vehicles
            .get(i)
            .copied()
            .unwrap_or(VehicleClass::Other);
        let params = vehicle_params(kind, spec.speed_mps);
        let cfg = agent_config(setup, i, &params, kind);
        let id = cfg.agent;
        let start = m.graph.node(spec.start).enu;
        let yaw = cfg.initial_pose.map(|p| p.yaw as f64).unwrap_or(0.0);
        let key = link_key(seed, id.0);
        let mut nv = RamStore::new();
        let entropy = agent_entropy(&key, id, &nv);
        let agent = SimFirmware::new(cfg, LinkKey::new(key), entropy, &mut nv, 0).map_err(|e| {
            LockstepError::Boot {
                agent: spec.id.clone(),
                why: format!("{e:?}"),
            }
        })?;
        let stream = 100 * (i as u64 + 1);
        links.push(BaseLink::new(
            id,
            LinkKey::new(key),
            entropy::simulated(seed, 0x100 + u32::from(id.0), 1),
            0,
            0,
        ));
        robots.push(Robot {
            name: spec.id.clone(),
            id,
            cfg,
            key,
            agent: Box::new(agent),
            nv,
            hw: Hardware::new(params, (start.0, start.1, yaw), frame, seed, stream),
            up: FaultyChannel::new(radio_config(setup, seed ^ (stream + 4), faults, &spec.id)),
            down: FaultyChannel::new(radio_config(setup, seed ^ (stream + 5), faults, &spec.id)),
            goal: m.graph.node(spec.goal).enu,
            route: vec![spec.start],
            trajectory: Track::new(start),
            waits: Vec::new(),
            wait_since: None,
            faults: FaultTimeline::for_agent(faults, &spec.id),
            onboard_before: OnboardCounts::default(),
        });
    }

    let mut station = Station::new(coord, links);
    let max_ms = (max_sim_s * 1000.0) as u64;
    let mut delivered: Vec<u8> = Vec::new();
    let mut buf = [0u8; 512];
    let mut measured = Measured::default();
    let mut summary: Option<MissionSummary> = None;
    let mut now = 0u64;
    let mut events: Vec<String> = Vec::new();
    let mut sink_errors: Vec<String> = Vec::new();
    let names: Vec<String> = m.agents.iter().map(|a| a.id.clone()).collect();
    let name_of = |a: AgentId| {
        names
            .get((a.0 as usize).wrapping_sub(1))
            .cloned()
            .unwrap_or_else(|| a.to_string())
    };
    while now <= max_ms && summary.is_none() {
        let t_s = now as f64 / 1000.0;
        for r in robots.iter_mut() {
            // Faults of this instant.
            let fault = r.faults.at(t_s);
            r.hw.vehicle.stalled = fault.stalled;
            if fault.reboot {
                r.hw.vehicle
                    .command(now, agent_fw::types::MotorCommand::STOP);
                r.boot(now, false)?;
            }
            // Physics and sensors.
            r.hw.step(
                now,
                TICK_MS as f64 / 1000.0,
                &setup.world,
                fault.gps,
                &mut measured,
            );
            let st = r.hw.vehicle.state;
            let inputs = SensorInputs {
                gps_bytes: &measured.gps,
                gps_fix: None,
                imu: measured.imu,
                odom: measured.odom,
                scan: measured.scan.as_ref(),
            };
            let act = r.agent.step(now, &inputs);
            r.hw.vehicle.command(now, act.motor);
            if let Some(rec) = act.persist {
                let _ = r.nv.write(NvKey::ExecutorState, rec.bytes());
            }
            // Bookkeeping for the report.
            let waiting = matches!(act.primitive, PrimitiveKind::Wait | PrimitiveKind::Hold);
            match (waiting, r.wait_since) {
                (true, None) => r.wait_since = Some(now),
                (false, Some(since)) => {
                    r.waits.push(WaitSpan::between(since, now, (st.x, st.y)));
                    r.wait_since = None;
                }
                _ => {}
            }
            if let Some(n) = r.agent.runner().current_node()
                && r.route.last() != Some(&n)
                && (n.0 as usize) < m.graph.nodes.len()
            {
                r.route.push(n);
            }
            r.trajectory.tick(now, (st.x, st.y));
            // Radio, agent → base.
            while let Some(n) = r.agent.poll_transmit(now, &mut buf) {
                r.up.push(now, &buf[..n]);
            }
            delivered.clear();
            while let Some(n) = r.up.poll_deliver(now, &mut buf) {
                delivered.extend_from_slice(&buf[..n]);
            }
            // Every robot has a link, so this cannot be refused.
            let _ = station.handle_bytes(now, r.id, &delivered);
        }
        station.poll(now);
        if let Some(op) = operator.as_mut() {
            op.poll(&mut |c| {
                station.handle_operator(now, c).map_err(|e| e.to_string())?;
                if let Some(f) = feed.as_mut() {
                    let text = describe_command(&m.graph, &c);
                    f.monitor_mut().handle_note(
                        now,
                        Level::Info,
                        format!("operator (console): {text}"),
                    );
                }
                Ok(())
            });
        }
        while let Some(out) = station.poll_output() {
            if let Some(f) = feed.as_mut() {
                f.handle_output(now, &out);
            }
            match out {
                Output::Plan(job) => {
                    let t = Instant::now();
                    let outcome = job.run(team_planner.as_mut());
                    let ms = t.elapsed().as_secs_f64() * 1e3;
                    plan_ms.push(ms);
                    // The ticket is the one just polled, so it is always expected.
                    let _ = station.handle_plan(now, job.ticket, outcome);
                    if let Some(f) = feed.as_mut() {
                        f.monitor_mut().handle_decision(now, ms);
                    }
                }
                Output::Received {
                    agent,
                    message: Message::MacroResult(res),
                } => events.push(format!(
                    "{:>8.2} s  {} → base: {}",
                    now as f64 / 1000.0,
                    name_of(agent),
                    describe_result(&m.graph, &res)
                )),
                Output::Sent { agent, message } => {
                    if let Some(e) = describe_send(&m.graph, &message) {
                        events.push(format!(
                            "{:>8.2} s  base → {}: {e}",
                            now as f64 / 1000.0,
                            name_of(agent)
                        ));
                    }
                }
                Output::Complete(s) => summary = Some(s),
                _ => {}
            }
        }
        if let Some(f) = feed.as_mut()
            && f.view_due(now)
        {
            let r = f.handle_view(now, station.view(now), station.coordinator().belief());
            note_sink_error(&mut sink_errors, r);
        }
        for r in robots.iter_mut() {
            while let Some((n, _)) = station.poll_transmit(now, r.id, &mut buf) {
                r.down.push(now, &buf[..n]);
            }
            while let Some(n) = r.down.poll_deliver(now, &mut buf) {
                r.agent.handle_link_bytes(now, &buf[..n]);
            }
        }
        now += TICK_MS;
        if let Some(scale) = time_scale {
            pace(wall, now, scale);
        }
    }

    if let Some(f) = feed.as_mut() {
        let r = f.finish(now, station.view(now), station.coordinator().belief());
        note_sink_error(&mut sink_errors, r);
    }
    let ended = summary.is_some();
    let summary = summary.unwrap_or_else(|| station.coordinator().summary());
    // Complete = the mission ended with every robot at its goal (an agent the base
    // gave up on also "finishes", but that is not success).
    let complete = ended
        && summary
            .agents
            .iter()
            .all(|a| matches!(a.finish, Some(FinishReason::AtGoal)));
    let end_s = now as f64 / 1000.0;
    let mut agents = Vec::new();
    let (mut dropped, mut corrupted) = (0, 0);
    for (r, s) in robots.iter_mut().zip(&summary.agents) {
        if let Some(since) = r.wait_since.take() {
            let st = r.hw.vehicle.state;
            r.waits.push(WaitSpan::between(since, now, (st.x, st.y)));
        }
        let st = r.hw.vehicle.state;
        for c in [&r.up, &r.down] {
            let cs = c.stats();
            dropped += cs.dropped();
            corrupted += cs.corrupted;
        }
        let d = (st.x - r.goal.0).hypot(st.y - r.goal.1);
        agents.push(AgentReport {
            id: r.name.clone(),
            graph_distance_m: round3(s.graph_distance_m),
            wait_s: round3(s.wait_s),
            planned_wait_s: round3(s.planned_wait_s),
            driven_m: round3(r.hw.vehicle.odometer),
            finished_at_s: s
                .finished_at_s
                .filter(|_| matches!(s.finish, Some(FinishReason::AtGoal)))
                .map(round3),
            finish: s
                .finish
                .map_or_else(|| "running".to_string(), |f| format!("{f:?}")),
            final_goal_distance_m: round3(d),
            reached_goal_region: d <= r.cfg.executor.goal_radius_m as f64 + GOAL_TRUTH_TOLERANCE_M,
            route: r
                .route
                .iter()
                .map(|n| m.graph.node(*n).name.clone())
                .collect(),
            trajectory: r.trajectory.report(now, (st.x, st.y)),
            onboard: r.onboard_before.plus(OnboardCounts::of(&r.agent)),
            waits: r
                .waits
                .iter()
                .filter(|w| w.duration_s >= 0.5)
                .map(|w| WaitSpan {
                    start_s: round3(w.start_s),
                    at: (round3(w.at.0), round3(w.at.1)),
                    duration_s: round3(w.duration_s),
                })
                .collect(),
            nominal_speed_mps: s.speed.nominal_mps(),
            effective_speed_mps: round3(s.speed.speed_mps()),
            speed: s.speed,
            commands: s.commands,
        });
    }
    let report = RunReport {
        planner: planner_name.clone(),
        complete,
        // A run stopped by the simulation cap did not end: say so.
        outcome: if ended {
            format!("{:?}", summary.outcome)
        } else {
            TIMED_OUT.to_string()
        },
        makespan_s: summary.makespan_s.filter(|_| complete).map(round3),
        speeds,
        expected_makespan_s: summary.first_expected_makespan_s.map(round3),
        sim_time_s: round3(end_s),
        epochs: summary.epochs,
        decisions: plan_ms.len() as u32,
        stale_results: summary.stale_results,
        duplicate_results: summary.duplicate_results,
        agents,
        belief: summary
            .belief
            .edges
            .iter()
            .map(|s| format!("{s:?}").to_lowercase())
            .collect(),
        radio_dropped: dropped,
        radio_corrupted: corrupted,
        events,
    };
    Ok((
        report,
        Timing {
            plan_ms,
            wall_s: wall.elapsed().as_secs_f64(),
            sink_errors,
        },
    ))
}

/// Keeps a sink error, once (a sink that keeps failing says the same thing).
fn note_sink_error(errors: &mut Vec<String>, r: std::io::Result<()>) {
    if let Err(e) = r {
        let text = e.to_string();
        if !errors.contains(&text) {
            errors.push(text);
        }
    }
}

/// Sleeps until `now` (simulated ms) is due on the wall clock at `scale`
/// simulated seconds per wall second since `start`.
fn pace(start: Instant, now: u64, scale: f64) {
    let due = Duration::from_secs_f64(now as f64 / 1000.0 / scale);
    if let Some(ahead) = due.checked_sub(start.elapsed())
        && ahead >= Duration::from_millis(2)
    {
        std::thread::sleep(ahead);
    }
}

pub(crate) fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}
