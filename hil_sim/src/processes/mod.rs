//! The process runner (`hil_sim run --processes`): the shipped binaries in the
//! loop. It starts the real `base_daemon run` and one real `agent_fw` per robot as
//! child processes, links each robot to the daemon over pseudo-terminal serial
//! ports (two pty pairs bridged through the radio fault injector, see [`bridge`]),
//! serves each `agent_fw` its sensor data over TCP from the same world, vehicle
//! and sensor stand-ins the lockstep runner uses (see [`robot`]), and ends when the
//! daemon exits.
//!
//! Faults: the scenario's whole timeline, with the lockstep runner's meaning.
//! Radio faults (loss, latency, `link_outage`…) are applied in the bridge on
//! simulated time; the hardware faults (GPS glitch, dropout and fix loss, motor
//! stall, and a reboot, which kills `agent_fw` and starts it again from its NV
//! store) by [`faults`], one call per robot per tick. The firmware's fault
//! counters (`onboard` in the report) are read back from the agents' logs.
//!
//! Clocks: the daemon runs on the wall clock, the agents on the simulated clock of
//! the ticks. Simulated time advances at `time_scale` × real time (default 1.0), or
//! slower when the agents cannot keep up (each tick waits for every agent's motor
//! answer). The base's heartbeats come every wall second, i.e. every `time_scale`
//! simulated seconds, so the agents' link timeouts (degraded, lost) are stretched
//! by the scale in their `agent.toml`; the daemon's own timeouts are not (the
//! agents' heartbeats reach it more often than it expects). Scales below 1 slow
//! the agents' heartbeats in wall time: the scale is kept within [`MIN_TIME_SCALE`, `MAX_TIME_SCALE`] (default 1).
//! The daemon's Table I times (wait, finish, makespan) are wall seconds.

pub mod bridge;
pub mod children;
pub mod faults;
pub mod files;
pub mod robot;
pub mod ros_io;

use std::io::Read;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use base_core::coordinator::{Coordinator, CoordinatorConfig, MissionOutcome, MissionSummary};
use base_core::journal::Journal;
use base_core::speeds::{SpeedEstimate, SpeedModel};
use shared_msgs::geo::LocalFrame;

use crate::demo::DemoReport;
use crate::hardware::{Hardware, Measured};
use crate::lockstep::{
    self, AgentReport, GOAL_TRUTH_TOLERANCE_M, RunReport, TICK_MS, Timing, Track, round3,
};
use crate::scenario::FaultTimeline;
use crate::setup::Setup;
use bridge::Bridge;
use children::{AgentLaunch, ChildGuard, find_or_build_children};
use faults::RobotFaults;
use robot::{SensorLink, encode_tick};
pub use ros_io::RobotIoKind;

/// Default ratio of simulated to wall time.
pub const DEFAULT_TIME_SCALE: f64 = 1.0;
/// Smallest accepted time scale (below it the agents' heartbeats reach the daemon
/// more than its 3 s degraded threshold apart).
pub const MIN_TIME_SCALE: f64 = 0.25;
/// Largest accepted time scale (beyond it the agents' view of the base's
/// heartbeats stretches past their link timeouts).
pub const MAX_TIME_SCALE: f64 = 4.0;
/// Serial rate the pseudo-terminals are opened at (a pty ignores it).
pub const PTY_BAUD: u32 = 115_200;
/// How long the agents get to stop after `Shutdown`.
const AGENT_STOP: Duration = Duration::from_secs(5);

#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    #[error(
        "cannot find `{name}` (looked at {looked}); build them with `cargo build -p base_daemon -p agent_fw`"
    )]
    MissingBinary { name: String, looked: String },
    #[error("cannot start {name} ({}): {source}", bin.display())]
    Spawn {
        name: String,
        bin: PathBuf,
        source: std::io::Error,
    },
    #[error("writing {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("pseudo-terminal for `{agent}`: {why}")]
    Pty { agent: String, why: String },
    #[error("simulator link of `{agent}`: {why}")]
    Protocol { agent: String, why: String },
    #[error("{name} exited early ({status}); its log {}:\n{tail}", log.display())]
    ChildExited {
        name: String,
        status: String,
        log: PathBuf,
        tail: String,
    },
    #[error("time scale {0} is not in [{MIN_TIME_SCALE}, {MAX_TIME_SCALE}]")]
    TimeScale(f64),
    #[error("interrupted (SIGINT/SIGTERM); all children stopped")]
    Interrupted,
    #[error("mission journal {}: {why}", path.display())]
    Journal { path: PathBuf, why: String },
    #[error("{0}")]
    Setup(String),
}

/// Knobs of a process run.
#[derive(Clone, Debug, PartialEq)]
pub struct ProcessSettings {
    /// Team planner the daemon runs (`--planner`).
    pub planner: String,
    /// Give up after this much simulated time.
    pub max_sim_s: f64,
    /// Simulated seconds per wall second (an upper bound: slow agents slow it down).
    pub time_scale: f64,
    /// Where the children's logs go (kept after the run).
    pub log_dir: PathBuf,
    /// The daemon records the mission here (`base_daemon run --record`).
    pub record: Option<PathBuf>,
    /// The speeds the daemon plans with (`base_daemon run --speeds`).
    pub speeds: SpeedModel,
    /// The daemon's speed profile (`base_daemon run --speed-profile`): it
    /// reads and updates it.
    pub speed_profile: Option<PathBuf>,
    /// How the agents reach their robots (`--robot-io`): the simulator
    /// protocol, or the robots' drivers over ROS 1 or ROS 2 (see [`ros_io`]).
    pub robot_io: RobotIoKind,
}

/// What one agent cost and, over ROS, what went between it and its robot.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AgentLoad {
    pub agent: String,
    /// CPU seconds the agent process used (user + system), if measured.
    pub cpu_s: Option<f64>,
    /// Over ROS: messages the robot's drivers published, per sensor
    /// (odometry, IMU, fix, scan), and twists received on `cmd_vel`.
    pub published: [u64; 4],
    pub cmd_vel: u64,
}

/// The result of a process run.
#[derive(Clone, Debug)]
pub struct ProcessRun {
    /// One run, in the demo's report format.
    pub report: DemoReport,
    pub timing: Timing,
    /// The daemon's exit code (`None`: killed, e.g. the simulated time ran out).
    pub daemon_exit: Option<i32>,
    /// The daemon's stdout: its final Table-I summary.
    pub daemon_stdout: String,
    /// The daemon's summary as its journal records it.
    pub summary: Option<MissionSummary>,
    /// Simulated seconds per wall second actually achieved.
    pub achieved_scale: f64,
    /// Per agent: its CPU use and its ROS traffic.
    pub load: Vec<AgentLoad>,
}

/// How a robot's agent gets its sensors and commands its motors.
enum Port {
    /// The simulator protocol over TCP: each tick answered.
    Sim(SensorLink),
    /// The robot's drivers over ROS, in real time.
    #[cfg(any(feature = "ros1", feature = "ros2"))]
    Ros(Box<ros_io::RosRobot>),
}

/// One robot during the run.
struct Robot {
    name: String,
    hw: Hardware,
    measured: Measured,
    port: Port,
    bridge: Bridge,
    goal: (f64, f64),
    goal_radius_m: f64,
    route: Vec<usize>,
    trajectory: Track,
    commands: u32,
    faults: RobotFaults,
}

/// Checks that no agent process has exited.
fn agents_alive(agents: &mut [ChildGuard]) -> Result<(), ProcessError> {
    for a in agents.iter_mut() {
        if let Some(s) = a.try_wait() {
            return Err(exited(a, s.to_string()));
        }
    }
    Ok(())
}

fn exited(c: &ChildGuard, status: String) -> ProcessError {
    ProcessError::ChildExited {
        name: c.name.clone(),
        status,
        log: c.log.clone(),
        tail: c.log_tail(4000),
    }
}

fn mkdir(p: &Path) -> Result<(), ProcessError> {
    std::fs::create_dir_all(p).map_err(|source| ProcessError::Write {
        path: p.to_path_buf(),
        source,
    })
}

/// Runs `setup`'s mission with the real binaries; see the module docs.
pub fn run(setup: &Setup, settings: &ProcessSettings) -> Result<ProcessRun, ProcessError> {
    let scale = settings.time_scale;
    if !(scale.is_finite() && (MIN_TIME_SCALE..=MAX_TIME_SCALE).contains(&scale)) {
        return Err(ProcessError::TimeScale(scale));
    }
    let io = &settings.robot_io;
    io.check_built()?;
    if io.is_ros() && scale != 1.0 {
        return Err(ProcessError::Setup(format!(
            "--robot-io {io} runs in real time (ROS time is the wall clock): --time-scale must be 1, not {scale}"
        )));
    }
    let (daemon_bin, agent_bin) = find_or_build_children()?;
    let stop = agent_fw::host::signals::stop_flag()
        .map_err(|e| ProcessError::Setup(format!("installing signal handlers: {e}")))?;
    let work = tempfile::tempdir().map_err(|source| ProcessError::Write {
        path: std::env::temp_dir(),
        source,
    })?;
    let logs = &settings.log_dir;
    mkdir(logs)?;
    let key_dir = work.path().join("keys");
    let journal = work.path().join("mission.journal");
    let m = &setup.loaded.mission;
    let seed = setup.scenario.seed;
    let frame = LocalFrame::new(m.graph.datum);
    let clock = Arc::new(AtomicU64::new(0));

    // Robots: files, radio bridge, sensor listener, fault timeline, hardware.
    let master = match io {
        RobotIoKind::Ros1(given) => Some(ros_io::master(given.as_deref(), logs)?),
        _ => None,
    };
    let ros_env = if io.is_ros() {
        ros_io::loopback_env()
    } else {
        Vec::new()
    };
    let mut pending = Vec::new();
    for (i, spec) in m.agents.iter().enumerate() {
        let kind = setup
            .loaded
            .vehicles
            .get(i)
            .copied()
            .unwrap_or(shared_msgs::VehicleClass::Other);
        let params = lockstep::vehicle_params(kind, spec.speed_mps);
        let cfg = lockstep::agent_config(setup, i, &params, kind);
        let key = lockstep::link_key(seed, cfg.agent.0);
        let f = files::write_agent(work.path(), &key_dir, &spec.id, &cfg, kind, &key, scale)?;
        if io.is_ros() {
            // Both boots' configs: a rebooted agent drives the same robot.
            for c in [&f.config, &f.reboot_config] {
                files::append(c, &ros_io::agent_ros_table(&spec.id))?;
            }
        }
        let stream = 100 * (i as u64 + 1);
        let faults = &setup.scenario.faults;
        let bridge = Bridge::start(
            &spec.id,
            lockstep::radio_config(setup, seed ^ (stream + 4), faults, &spec.id),
            lockstep::radio_config(setup, seed ^ (stream + 5), faults, &spec.id),
            clock.clone(),
        )?;
        let listener = TcpListener::bind("127.0.0.1:0").map_err(|e| ProcessError::Protocol {
            agent: spec.id.clone(),
            why: format!("cannot listen on 127.0.0.1: {e}"),
        })?;
        let sensors = listener.local_addr().map_err(|e| ProcessError::Protocol {
            agent: spec.id.clone(),
            why: e.to_string(),
        })?;
        let launch = AgentLaunch {
            name: format!("agent_fw ({})", spec.id),
            bin: agent_bin.clone(),
            link_port: bridge.agent_port.clone(),
            robot: match (io, &master) {
                (RobotIoKind::Ros1(_), Some(m)) => format!("ros1:{}", m.url),
                (RobotIoKind::Ros2(d), _) => format!("ros2:{d}"),
                _ => format!("sim:{sensors}"),
            },
            key: f.key.clone(),
            nv: f.nv.clone(),
            log: logs.join(format!("agent_fw-{}.log", spec.id)),
            env: ros_env.clone(),
        };
        let timeline = FaultTimeline::for_agent(faults, &spec.id);
        let robot_faults = RobotFaults::new(&spec.id, cfg.agent.0, timeline, listener, launch, &f)?;
        let start = m.graph.node(spec.start).enu;
        let yaw = cfg.initial_pose.map_or(0.0, |p| f64::from(p.yaw));
        let hw = Hardware::new(params, (start.0, start.1, yaw), frame, seed, stream);
        pending.push((cfg, f, bridge, robot_faults, hw, start));
    }

    // The daemon, then the agents.
    let mut dargs: Vec<String> = [
        "run",
        "--mission",
        &setup.scenario.mission.display().to_string(),
        "--key-dir",
        &key_dir.display().to_string(),
        "--journal",
        &journal.display().to_string(),
        "--planner",
        &settings.planner,
        "--no-stdin",
        "--status-interval-s",
        "0",
        "--speeds",
        settings.speeds.name(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    if let Some(r) = &settings.record {
        dargs.push("--record".into());
        dargs.push(r.display().to_string());
    }
    if let Some(p) = &settings.speed_profile {
        dargs.push("--speed-profile".into());
        dargs.push(p.display().to_string());
    }
    for (spec, p) in m.agents.iter().zip(&pending) {
        dargs.push("--link".into());
        dargs.push(format!("{}=serial:{}@{PTY_BAUD}", spec.id, p.2.daemon_port));
    }
    let mut daemon = ChildGuard::spawn(
        "base_daemon",
        &daemon_bin,
        &dargs,
        &logs.join("base_daemon.log"),
        true,
    )?;
    let stdout = daemon.take_stdout();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(mut o) = stdout {
            let _ = o.read_to_string(&mut s);
        }
        s
    });
    let mut agents = Vec::new();
    for p in &pending {
        agents.push(p.3.launch().spawn(&p.1.config)?);
    }
    let mut robots = Vec::new();
    for (spec, (cfg, _, bridge, faults, hw, start)) in m.agents.iter().zip(pending) {
        let port = match io {
            RobotIoKind::Sim => Port::Sim(SensorLink::accept(
                faults.listener(),
                &spec.id,
                cfg.agent.0,
                || {
                    if let Some(s) = daemon.try_wait() {
                        return Err(exited(&daemon, s.to_string()));
                    }
                    agents_alive(&mut agents)
                },
            )?),
            #[cfg(any(feature = "ros1", feature = "ros2"))]
            _ => Port::Ros(Box::new(ros_io::RosRobot::connect(
                io,
                master.as_ref().map(|m| m.url.as_str()),
                &spec.id,
                cfg.estimator.gps_uere_m,
            )?)),
            #[cfg(not(any(feature = "ros1", feature = "ros2")))]
            _ => {
                return Err(ProcessError::Setup(format!(
                    "--robot-io {io}: this hil_sim was built without ROS"
                )));
            }
        };
        let goal = m.graph.node(spec.goal).enu;
        robots.push(Robot {
            name: spec.id.clone(),
            hw,
            measured: Measured::default(),
            port,
            bridge,
            goal,
            goal_radius_m: f64::from(cfg.executor.goal_radius_m),
            route: vec![spec.start.0 as usize],
            trajectory: Track::new(start),
            commands: 0,
            faults,
        });
    }

    // The loop: one tick of physics and sensors, every agent's answer, pacing.
    let wall = Instant::now();
    let max_ms = (settings.max_sim_s * 1000.0) as u64;
    let dt = TICK_MS as f64 / 1000.0;
    let mut now = 0u64;
    let status = loop {
        if stop.load(Ordering::Relaxed) {
            return Err(ProcessError::Interrupted);
        }
        if let Some(s) = daemon.try_wait() {
            break Some(s);
        }
        if now > max_ms {
            break None;
        }
        clock.store(now, Ordering::Relaxed);
        for (r, agent) in robots.iter_mut().zip(agents.iter_mut()) {
            let link = match &mut r.port {
                Port::Sim(link) => Some(link),
                #[cfg(any(feature = "ros1", feature = "ros2"))]
                Port::Ros(_) => None,
            };
            let gps = r.faults.tick(now, &mut r.hw, link, agent)?;
            match &mut r.port {
                Port::Sim(link) => {
                    let out = link.outbox();
                    encode_tick(&mut r.hw, now, dt, &setup.world, gps, &mut r.measured, out)
                        .map_err(|e| match e {
                            ProcessError::Protocol { why, .. } => ProcessError::Protocol {
                                agent: r.name.clone(),
                                why,
                            },
                            e => e,
                        })?;
                    link.flush()?;
                }
                #[cfg(any(feature = "ros1", feature = "ros2"))]
                Port::Ros(ros) => {
                    r.hw.step(now, dt, &setup.world, gps, &mut r.measured);
                    let stamp = agent_fw::host::ros::wall_ns();
                    ros.publish(&r.name, now, stamp, &r.measured)?;
                }
            }
        }
        if io.is_ros() {
            agents_alive(&mut agents)?;
        }
        for r in robots.iter_mut() {
            let cmd = match &mut r.port {
                Port::Sim(link) => link.motor(now, || agents_alive(&mut agents))?,
                #[cfg(any(feature = "ros1", feature = "ros2"))]
                Port::Ros(ros) => ros.motor(now),
            };
            if cmd.v != 0.0 || cmd.omega != 0.0 {
                r.commands += 1;
            }
            r.hw.vehicle.command(now, cmd);
            let st = r.hw.vehicle.state;
            r.trajectory.tick(now, (st.x, st.y));
            // A node counts as visited once the vehicle is inside its goal region.
            let visit_m = r.goal_radius_m + GOAL_TRUTH_TOLERANCE_M;
            if let Some(n) = m
                .graph
                .nodes
                .iter()
                .position(|n| (n.enu.0 - st.x).hypot(n.enu.1 - st.y) <= visit_m)
                && r.route.last() != Some(&n)
            {
                r.route.push(n);
            }
        }
        now += TICK_MS;
        let due = Duration::from_secs_f64(now as f64 / 1000.0 / scale);
        if let Some(ahead) = due.checked_sub(wall.elapsed()) {
            std::thread::sleep(ahead);
        }
    };
    let wall_s = wall.elapsed().as_secs_f64();
    let daemon_exit = match status {
        Some(s) => s.code(),
        None => {
            daemon.kill();
            None
        }
    };
    let load = robots
        .iter()
        .zip(agents.iter())
        .map(|(r, a)| agent_load(r, a))
        .collect();
    for r in robots.iter_mut() {
        match &mut r.port {
            Port::Sim(link) => link.shutdown(),
            #[cfg(any(feature = "ros1", feature = "ros2"))]
            Port::Ros(_) => {}
        }
    }
    for a in agents.iter_mut() {
        a.wait_or_kill(AGENT_STOP);
    }
    let daemon_stdout = reader.join().unwrap_or_default();
    let summary = journal_summary(setup, &settings.planner, &journal)?;
    let report = build_report(setup, settings, &robots, summary.as_ref(), daemon_exit, now);
    let achieved_scale = now as f64 / 1000.0 / wall_s.max(1e-9);
    let mut report = report;
    report.events = daemon_stdout.lines().map(str::to_string).collect();
    Ok(ProcessRun {
        report: DemoReport {
            mission: m.name.clone(),
            seed,
            blocked: setup.blocked_names(),
            runs: vec![report],
        },
        timing: Timing {
            plan_ms: Vec::new(),
            wall_s,
            sink_errors: Vec::new(),
        },
        daemon_exit,
        daemon_stdout,
        summary,
        achieved_scale,
        load,
    })
}

/// The agents' CPU use and, over ROS, the message rates, as printed lines.
pub fn load_table(run: &ProcessRun, io: &RobotIoKind) -> String {
    let wall = run.timing.wall_s.max(1e-9);
    let mut s = String::new();
    for l in &run.load {
        let cpu = l.cpu_s.map_or("CPU not measured".into(), |c| {
            format!("CPU {c:.1} s = {:.1} % of one core", 100.0 * c / wall)
        });
        s += &format!("agent_fw ({}): {cpu}", l.agent);
        if io.is_ros() {
            let hz = |n: u64| n as f64 / wall;
            let [o, i, f, sc] = l.published;
            s += &format!(
                "; robot published odom {:.1} Hz, imu {:.1} Hz, fix {:.1} Hz, scan {:.1} Hz; cmd_vel received {:.1} Hz",
                hz(o),
                hz(i),
                hz(f),
                hz(sc),
                hz(l.cmd_vel)
            );
        }
        s.push('\n');
    }
    s
}

/// Robot `r`'s agent's CPU so far and its ROS traffic.
fn agent_load(r: &Robot, agent: &ChildGuard) -> AgentLoad {
    let (agent, cpu_s) = (r.name.clone(), agent.cpu_s());
    match &r.port {
        Port::Sim(_) => AgentLoad {
            agent,
            cpu_s,
            ..AgentLoad::default()
        },
        #[cfg(any(feature = "ros1", feature = "ros2"))]
        Port::Ros(ros) => {
            let c = ros.counts();
            AgentLoad {
                agent,
                cpu_s,
                published: [c.odom, c.imu, c.fix, c.scan],
                cmd_vel: c.cmd_vel,
            }
        }
    }
}

/// The daemon's mission as its journal holds it (`None` if it journaled nothing).
fn journal_summary(
    setup: &Setup,
    planner_name: &str,
    path: &Path,
) -> Result<Option<MissionSummary>, ProcessError> {
    if !path.exists() {
        return Ok(None);
    }
    let jerr = |why: String| ProcessError::Journal {
        path: path.to_path_buf(),
        why,
    };
    let (_, records) = Journal::open(path).map_err(|e| jerr(e.to_string()))?;
    if records.is_empty() {
        return Ok(None);
    }
    let m = &setup.loaded.mission;
    let c = Coordinator::open(
        m.clone(),
        planner_name,
        CoordinatorConfig::default(),
        &records,
        0,
    )
    .map_err(|e| jerr(format!("{e:?}")))?;
    Ok(Some(c.summary()))
}

fn build_report(
    setup: &Setup,
    settings: &ProcessSettings,
    robots: &[Robot],
    summary: Option<&MissionSummary>,
    daemon_exit: Option<i32>,
    now: u64,
) -> RunReport {
    let g = setup.graph();
    let complete =
        daemon_exit == Some(0) && summary.is_some_and(|s| s.outcome == MissionOutcome::Completed);
    let agents = robots
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let s = summary.and_then(|s| s.agents.get(i));
            let st = r.hw.vehicle.state;
            let d = (st.x - r.goal.0).hypot(st.y - r.goal.1);
            let trajectory = r.trajectory.report(now, (st.x, st.y));
            let speed = s.map_or_else(
                || {
                    SpeedEstimate::new(
                        setup
                            .loaded
                            .mission
                            .agents
                            .get(i)
                            .map_or(0.0, |a| a.speed_mps),
                    )
                },
                |s| s.speed,
            );
            AgentReport {
                id: r.name.clone(),
                graph_distance_m: s.map_or(0.0, |s| round3(s.graph_distance_m)),
                wait_s: s.map_or(0.0, |s| round3(s.wait_s)),
                planned_wait_s: s.map_or(0.0, |s| round3(s.planned_wait_s)),
                driven_m: round3(r.hw.vehicle.odometer),
                finished_at_s: s.and_then(|s| s.finished_at_s).map(round3),
                finish: s
                    .and_then(|s| s.finish)
                    .map_or_else(|| "running".to_string(), |f| format!("{f:?}")),
                final_goal_distance_m: round3(d),
                reached_goal_region: d <= r.goal_radius_m + GOAL_TRUTH_TOLERANCE_M,
                route: r
                    .route
                    .iter()
                    .filter_map(|&n| g.nodes.get(n).map(|n| n.name.clone()))
                    .collect(),
                trajectory,
                waits: Vec::new(),
                commands: s.map_or(r.commands, |s| s.commands),
                nominal_speed_mps: speed.nominal_mps(),
                effective_speed_mps: round3(speed.speed_mps()),
                speed,
                // The firmware runs in its own process: its counters are in its log.
                onboard: faults::onboard_from_log(
                    &std::fs::read_to_string(r.faults.log()).unwrap_or_default(),
                ),
            }
        })
        .collect();
    let (mut dropped, mut corrupted) = (0, 0);
    for r in robots {
        let b = r.bridge.stats();
        for c in [b.up, b.down] {
            dropped += c.dropped();
            corrupted += c.corrupted;
        }
    }
    RunReport {
        planner: settings.planner.clone(),
        complete,
        outcome: summary.map_or_else(|| "NoJournal".into(), |s| format!("{:?}", s.outcome)),
        makespan_s: summary.and_then(|s| s.makespan_s).map(round3),
        speeds: settings.speeds,
        expected_makespan_s: summary
            .and_then(|s| s.first_expected_makespan_s)
            .map(round3),
        sim_time_s: round3(now as f64 / 1000.0),
        epochs: summary.map_or(0, |s| s.epochs),
        decisions: 0,
        stale_results: summary.map_or(0, |s| s.stale_results),
        duplicate_results: summary.map_or(0, |s| s.duplicate_results),
        agents,
        belief: summary.map_or_else(Vec::new, |s| {
            s.belief
                .edges
                .iter()
                .map(|e| format!("{e:?}").to_lowercase())
                .collect()
        }),
        radio_dropped: dropped,
        radio_corrupted: corrupted,
        events: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_time_scale_is_refused_before_anything_starts() {
        let setup = Setup::load(None, Some(Path::new("../examples/fig1/fig1.toml")), Some(1))
            .expect("fig1 loads");
        for scale in [0.0, -1.0, 0.1, f64::NAN, MAX_TIME_SCALE * 2.0] {
            let s = ProcessSettings {
                planner: "collab".into(),
                max_sim_s: 1.0,
                time_scale: scale,
                log_dir: std::env::temp_dir().join("never-created"),
                record: None,
                speeds: SpeedModel::Learned,
                speed_profile: None,
                robot_io: RobotIoKind::Sim,
            };
            assert!(
                matches!(run(&setup, &s), Err(ProcessError::TimeScale(_))),
                "scale {scale}"
            );
        }
    }
}
