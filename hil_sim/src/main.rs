//! `hil_sim`: run Outrider missions on simulated hardware (see `--help`).
use std::path::PathBuf;
use std::process::ExitCode;

use base_core::monitor::MissionMap;
use base_core::speeds::SpeedModel;
use base_core::speeds::profile::SpeedProfile;
use base_recorder::McapRecorder;
use clap::{Parser, Subcommand};
use hil_sim::console::LiveConsole;
use hil_sim::demo;
use hil_sim::gis::GisExports;
use hil_sim::lockstep::{LockstepError, RunSettings};
use hil_sim::setup::{CAP_FACTOR, Setup};

#[derive(Parser)]
#[command(
    name = "hil_sim",
    version,
    about = "Outrider host-in-the-loop simulator: the whole hierarchy on simulated GPS, IMU, LIDAR, motors and radio"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Args, Clone)]
struct Common {
    /// Scenario file (mission, weather, obstacles, radio, fault timeline).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Mission file (overrides the scenario's).
    #[arg(long)]
    mission: Option<PathBuf>,
    /// Seed of every random choice (overrides the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Output folder for report.json, timing.json and demo.svg.
    #[arg(long, default_value = "outrider-demo")]
    out: PathBuf,
    /// Give up after this much simulated time, seconds (the run then
    /// reports outcome TimedOut and the program exits 3). Default: 4× the
    /// longest agent's route time at its nominal speed (its guaranteed route,
    /// or the optimistic one if it has none), at least 300 s.
    #[arg(long)]
    max_sim_s: Option<f64>,
    /// Speeds the base plans with: `learned` (each robot's effective speed,
    /// learned from its results, starting from the mission's `speed_mps`) or
    /// `nominal` (the mission's `speed_mps` throughout).
    #[arg(long, default_value = "learned")]
    speeds: SpeedModel,
    /// Speed profile: each robot's effective speed learned by earlier runs,
    /// read as the priors of this one (a missing file is empty) and written
    /// back with this run's drives folded in (every planner's, in lockstep;
    /// with --processes the daemon updates it).
    #[arg(long, value_name = "FILE.toml")]
    speed_profile: Option<PathBuf>,
    /// Record the run as MCAP (opens in Foxglove or Lichtblick as it is:
    /// robots on the map, poses, graph and belief, plans, sense results, log,
    /// link and planner figures). With several planners the first one's run
    /// goes to FILE and each other's to FILE-<planner>.mcap; with --processes
    /// the daemon records it (`base_daemon run --record`).
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// Write the run as GeoJSON (RFC 7946, WGS84; opens in QGIS and
    /// geojson.io): each robot's true track (`times_s` per vertex, mission
    /// seconds), waits, sense results at their probe points, the final belief
    /// of every edge, the driven routes along the edges, the nodes; `planner`
    /// on every feature. With several planners the first one's run goes to
    /// FILE and each other's to FILE-<planner>.geojson. Lockstep only.
    #[arg(long, value_name = "FILE.geojson")]
    export_geojson: Option<PathBuf>,
    /// Refuse a mission that loads with any warning (an ignored feature or
    /// property, a parallel edge, a snapped polyline end); without it each is logged.
    #[arg(long)]
    strict: bool,
}

#[derive(Subcommand)]
enum Cmd {
    /// The paper's Fig. 1 mission, collaborative vs non-collaborative, in lockstep.
    Demo {
        #[command(flatten)]
        common: Common,
        /// Planners to compare, comma-separated.
        #[arg(long, default_value = "collab,baseline", value_delimiter = ',')]
        planners: Vec<String>,
    },
    /// Run one mission with one planner.
    Run {
        #[command(flatten)]
        common: Common,
        #[arg(long, default_value = "collab")]
        planner: String,
        /// Run the real `base_daemon` and `agent_fw` binaries as child processes,
        /// linked by pseudo-terminal serial pairs (instead of in lockstep).
        #[arg(long)]
        processes: bool,
        /// With --processes: how the agents reach their simulated robots.
        /// `sim`: the simulator protocol. `ros1` (a roscore of its own on
        /// loopback) or `ros1:http://HOST:PORT`, `ros2` or `ros2:DOMAIN_ID`:
        /// each robot's drivers (odometry, IMU, NavSatFix, LaserScan,
        /// cmd_vel) under `/<robot>`, each agent_fw on `--robot ros1|ros2`, in
        /// real time. Needs a hil_sim built with `--features ros1,ros2`.
        #[arg(long, value_name = "IO", default_value = "sim")]
        robot_io: hil_sim::processes::RobotIoKind,
        /// Simulated seconds per wall second. With --processes: 0.25 to 4
        /// (default 1; the daemon runs on the wall clock, the agents on the
        /// simulated one). In lockstep: the run sleeps to keep this pace
        /// (default: as fast as it can, or 1 with --console).
        #[arg(long)]
        time_scale: Option<f64>,
        /// Serve the base station's live web console at ADDR (alone:
        /// 127.0.0.1:8080; port 0 picks one), paced by --time-scale. Off
        /// loopback it needs --console-token.
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8080")]
        console: Option<std::net::SocketAddr>,
        /// Tokens of the console (TOML: `read = "..."`, `command = "..."`).
        #[arg(long, value_name = "FILE")]
        console_token: Option<PathBuf>,
        /// With --console: keep serving the final state this long after the
        /// mission ends, seconds.
        #[arg(long, default_value_t = 30.0)]
        linger_s: f64,
    },
}

/// How a lockstep run is watched live.
#[derive(Default)]
struct LiveOptions {
    time_scale: Option<f64>,
    console: Option<std::net::SocketAddr>,
    console_token: Option<PathBuf>,
    linger_s: f64,
}

/// The shipped Fig. 1 demo scenario: relative to the working directory (the repo
/// root, as the README runs it), else to this crate's source tree.
fn default_scenario() -> PathBuf {
    let here = PathBuf::from("examples/fig1/demo.toml");
    if here.exists() {
        return here;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1/demo.toml")
}

fn main() -> ExitCode {
    let cli = outrider_cli::parse::<Cli>();
    outrider_cli::init_tracing();
    let (common, planners, live) = match cli.cmd {
        Cmd::Demo { common, planners } => (common, planners, LiveOptions::default()),
        Cmd::Run {
            common,
            planner,
            processes: true,
            time_scale,
            console,
            robot_io,
            ..
        } => {
            if console.is_some() {
                eprintln!(
                    "hil_sim: --console serves the lockstep run; with --processes use base_daemon's own --console"
                );
                return ExitCode::from(2);
            }
            if common.export_geojson.is_some() {
                eprintln!(
                    "hil_sim: --export-geojson exports a lockstep run; with --processes export the daemon's journal (base_daemon journal export --geojson)"
                );
                return ExitCode::from(2);
            }
            let scale = time_scale.unwrap_or(hil_sim::processes::DEFAULT_TIME_SCALE);
            if robot_io.is_ros() {
                // The robots' drivers run in this process: they stay on
                // loopback too unless the environment chose otherwise.
                for (k, v) in hil_sim::processes::ros_io::loopback_env() {
                    // SAFETY: no other thread runs yet (nothing has been
                    // spawned; tracing's subscriber starts none).
                    unsafe { std::env::set_var(k, v) };
                }
            }
            return run_processes(&common, planner, scale, robot_io);
        }
        Cmd::Run {
            common,
            planner,
            time_scale,
            console,
            console_token,
            linger_s,
            robot_io,
            ..
        } => {
            if robot_io.is_ros() {
                eprintln!(
                    "hil_sim: --robot-io {robot_io} serves the real agent_fw processes: add --processes"
                );
                return ExitCode::from(2);
            }
            let live = LiveOptions {
                time_scale: time_scale.or(console.map(|_| 1.0)),
                console,
                console_token,
                linger_s,
            };
            if let Some(s) = live.time_scale
                && !(s > 0.0 && s.is_finite())
            {
                eprintln!("hil_sim: --time-scale must be a positive number, not {s}");
                return ExitCode::from(2);
            }
            (common, vec![planner], live)
        }
    };
    let scenario = common
        .scenario
        .clone()
        .or_else(|| common.mission.is_none().then(default_scenario));
    let setup = match Setup::load_checked(
        scenario.as_deref(),
        common.mission.as_deref(),
        common.seed,
        common.strict,
    ) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("hil_sim: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut profile = match common
        .speed_profile
        .as_deref()
        .map(|p| SpeedProfile::open_for(p, &setup.loaded.mission))
        .transpose()
    {
        Ok(p) => p,
        Err(e) => {
            eprintln!("hil_sim: {e}");
            return ExitCode::FAILURE;
        }
    };
    let map = MissionMap::new(&setup.loaded.mission);
    let mut recordings = Vec::new();
    let mut consoles: Vec<LiveConsole> = Vec::new();
    let mission = &setup.loaded.mission;
    let mut gis = common.export_geojson.as_deref().map(GisExports::new);
    let mut attach = |i: usize, planner: &str, settings: &mut RunSettings| {
        if let Some(g) = gis.as_mut() {
            g.attach(&setup, i, planner, settings);
        }
        if let Some(file) = &common.record {
            let path = demo::recording_path(file, i, planner);
            let rec =
                McapRecorder::create(&path, &map).map_err(|e| LockstepError::Sink(e.into()))?;
            recordings.push(path);
            settings.sinks.push(Box::new(rec));
        }
        if let Some(addr) = live.console {
            let c = LiveConsole::attach(addr, live.console_token.as_deref(), mission, settings)
                .map_err(|e| LockstepError::Sink(std::io::Error::other(e.to_string())))?;
            eprintln!(
                "console: {} (time scale {}x; Ctrl-C stops)",
                c.url(),
                live.time_scale.unwrap_or(1.0)
            );
            consoles.push(c);
        }
        settings.time_scale = live.time_scale;
        settings.speeds = common.speeds;
        if let Some((_, priors)) = &profile {
            settings.speed_priors = priors.clone();
        }
        Ok(())
    };
    let cap_s = sim_cap(&common, &setup);
    let (report, timings) =
        match demo::run(&setup, &planners, cap_s, &mut attach, |m| eprintln!("{m}")) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("hil_sim: {e}");
                return ExitCode::FAILURE;
            }
        };
    if let Some(c) = consoles.last()
        && live.linger_s > 0.0
    {
        eprintln!(
            "console: mission over; serving its final state at {} for {:.0} s",
            c.url(),
            live.linger_s
        );
        std::thread::sleep(std::time::Duration::from_secs_f64(live.linger_s));
    }
    for e in timings.iter().flat_map(|t| &t.sink_errors) {
        eprintln!("hil_sim: warning: {e}");
    }
    for r in &recordings {
        println!("recorded {}", r.display());
    }
    if let (Some((p, _)), Some(path)) = (profile.as_mut(), &common.speed_profile) {
        let agents = report.runs.iter().flat_map(|r| &r.agents);
        match p.learn_all_and_save(path, agents.map(|a| (a.id.as_str(), &a.speed))) {
            Ok(()) => println!("speed profile updated: {}", path.display()),
            Err(e) => eprintln!("hil_sim: warning: {e}"),
        }
    }
    // A failed export is reported once the run's own outputs are written.
    let exported = gis.as_ref().map(|g| g.write(&setup, &report));
    for f in exported.iter().flat_map(|r| r.iter().flatten()) {
        println!("exported {}", f.display());
    }
    println!("{}", demo::table(&report, &timings));
    if let Err(e) = demo::write_outputs(&common.out, &setup, &report, &timings) {
        eprintln!("hil_sim: writing {}: {e}", common.out.display());
        return ExitCode::FAILURE;
    }
    println!(
        "wrote {}/report.json, timing.json, demo.svg",
        common.out.display()
    );
    if let Some(Err(e)) = exported {
        eprintln!("hil_sim: {e}");
        return ExitCode::FAILURE;
    }
    if report.runs.iter().all(|r| r.complete) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    }
}

/// The simulation cap: `--max-sim-s`, or the mission's default (said on stderr).
fn sim_cap(common: &Common, setup: &Setup) -> f64 {
    common.max_sim_s.unwrap_or_else(|| {
        let cap = setup.default_cap_s();
        eprintln!(
            "simulation cap {cap:.0} s ({CAP_FACTOR}x the longest route time; --max-sim-s to change)"
        );
        cap
    })
}

fn load_setup(common: &Common) -> Result<Setup, ExitCode> {
    let scenario = common
        .scenario
        .clone()
        .or_else(|| (common.mission.is_none()).then(|| PathBuf::from("examples/fig1/demo.toml")));
    Setup::load_checked(
        scenario.as_deref(),
        common.mission.as_deref(),
        common.seed,
        common.strict,
    )
    .map_err(|e| {
        eprintln!("hil_sim: {e}");
        ExitCode::FAILURE
    })
}

/// `hil_sim run --processes`: the shipped binaries in the loop.
fn run_processes(
    common: &Common,
    planner: String,
    time_scale: f64,
    robot_io: hil_sim::processes::RobotIoKind,
) -> ExitCode {
    use hil_sim::processes::{self, ProcessSettings};
    let setup = match load_setup(common) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let settings = ProcessSettings {
        planner,
        max_sim_s: sim_cap(common, &setup),
        time_scale,
        log_dir: common.out.join("logs"),
        record: common.record.clone(),
        speeds: common.speeds,
        speed_profile: common.speed_profile.clone(),
        robot_io,
    };
    eprintln!(
        "running {} with the real base_daemon and agent_fw over pty serial links, robots over {} (time scale {time_scale}) ...",
        setup.loaded.mission.name, settings.robot_io
    );
    let run = match processes::run(&setup, &settings) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("hil_sim: {e}");
            return ExitCode::FAILURE;
        }
    };
    println!(
        "base_daemon exited with {} after {:.1} s wall ({:.2} s simulated per wall second); its summary:",
        run.daemon_exit
            .map_or("no status (killed)".into(), |c| format!("status {c}")),
        run.timing.wall_s,
        run.achieved_scale
    );
    print!("{}", run.daemon_stdout);
    print!("{}", processes::load_table(&run, &settings.robot_io));
    println!(
        "{}",
        demo::table(&run.report, std::slice::from_ref(&run.timing))
    );
    if let Err(e) = demo::write_outputs(
        &common.out,
        &setup,
        &run.report,
        std::slice::from_ref(&run.timing),
    ) {
        eprintln!("hil_sim: writing {}: {e}", common.out.display());
        return ExitCode::FAILURE;
    }
    println!(
        "wrote {0}/report.json, timing.json, demo.svg; children's logs in {0}/logs/",
        common.out.display()
    );
    if run.report.runs.iter().all(|r| r.complete) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    }
}
