//! The onboard program for a Linux computer:
//! `agent_fw --config agent.toml --link serial:/dev/ttyX@115200 | udp:HOST:PORT
//! [--bind ADDR] --robot sim:ADDR | none | ros1:http://MASTER:11311 | ros2[:DOMAIN]
//! [--key FILE] [--nv PATH] [--gps serial:/dev/ttyACM0@9600]` (`--sensors` is the
//! older name of `--robot`).
//!
//! Runs the sans-IO `Agent` against the link and the sensor source
//! (`agent_fw::host::run`). Exit status: 0 after SIGINT/SIGTERM or a simulator
//! shutdown, 1 on a runtime failure, 2 on a setup error (bad arguments, config,
//! key file, missing serial port), each with a message naming what is wrong.

use std::path::PathBuf;
use std::process::ExitCode;

use agent_fw::host::config;
use agent_fw::host::gps::{GpsSpec, SerialGps};
use agent_fw::host::key::load_key;
use agent_fw::host::link::{HostLink, LinkSpec};
use agent_fw::host::run::{HEALTH_FILE_ENV, RunOptions, run};
use agent_fw::host::sensors::SensorSpec;
use agent_fw::host::signals::stop_flag;
use clap::Parser;

/// Stack of the thread that owns the agent (the agent itself is boxed; this leaves
/// room for debug builds' temporaries while it is constructed).
const AGENT_THREAD_STACK: usize = 64 << 20;

#[derive(Parser, Debug)]
#[command(name = "agent_fw", about = "Outrider onboard agent", version)]
struct Args {
    /// Agent configuration file (TOML).
    #[arg(long)]
    config: PathBuf,
    /// Radio link: serial:/dev/ttyX@BAUD or udp:HOST:PORT.
    #[arg(long)]
    link: String,
    /// Local address to bind for a UDP link (default: any port).
    #[arg(long)]
    bind: Option<String>,
    /// The robot: sim:HOST:PORT (hil_sim), none (no sensors; --gps for a serial
    /// receiver), ros1:http://MASTER:11311 (a ROS 1 robot; topics in agent.toml's
    /// [ros] table), or ros2[:DOMAIN_ID].
    #[arg(long, value_name = "ROBOT", required_unless_present = "sensors")]
    robot: Option<String>,
    /// The older name of --robot.
    #[arg(long, value_name = "ROBOT", conflicts_with = "robot")]
    sensors: Option<String>,
    /// Link key file (overrides the config's key_file).
    #[arg(long)]
    key: Option<PathBuf>,
    /// NV store directory (overrides the config's nv_path).
    #[arg(long)]
    nv: Option<PathBuf>,
    /// A real NMEA GPS receiver, serial:/dev/ttyACM0@9600 (with --sensors none).
    #[arg(long)]
    gps: Option<String>,
}

fn setup(args: Args) -> Result<RunOptions, String> {
    let mut cfg = config::load(&args.config).map_err(|e| e.to_string())?;
    if let Some(k) = args.key {
        cfg.key_file = k;
    }
    if let Some(nv) = args.nv {
        cfg.nv_path = nv;
    }
    let robot = args.robot.or(args.sensors).unwrap_or_default();
    let sensors = SensorSpec::parse(&robot).map_err(|e| e.to_string())?;
    let key = load_key(&cfg.key_file).map_err(|e| e.to_string())?;
    let spec = LinkSpec::parse(&args.link).map_err(|e| e.to_string())?;
    let link = HostLink::open(&spec, args.bind.as_deref()).map_err(|e| e.to_string())?;
    let gps = match args.gps.as_deref() {
        None => None,
        Some(_) if matches!(sensors, SensorSpec::Sim { .. } | SensorSpec::Ros2 { .. }) => {
            return Err(
                "--gps needs --robot none or ros1 (the simulator serves its own GPS)".into(),
            );
        }
        Some(spec) => {
            let spec = GpsSpec::parse(spec).map_err(|e| e.to_string())?;
            Some(SerialGps::open(&spec).map_err(|e| e.to_string())?)
        }
    };
    let stop = stop_flag().map_err(|e| format!("installing signal handlers: {e}"))?;
    Ok(RunOptions {
        config: cfg,
        key,
        link,
        sensors,
        health_file: std::env::var_os(HEALTH_FILE_ENV).map(PathBuf::from),
        stop,
        gps,
    })
}

fn main() -> ExitCode {
    let args = outrider_cli::parse::<Args>();
    outrider_cli::init_tracing();
    let opts = match setup(args) {
        Ok(o) => o,
        Err(msg) => {
            eprintln!("agent_fw: {msg}");
            return ExitCode::from(2);
        }
    };
    let worker = std::thread::Builder::new()
        .name("agent".into())
        .stack_size(AGENT_THREAD_STACK)
        .spawn(move || run(opts));
    match worker.map(|h| h.join()) {
        Ok(Ok(Ok(reason))) => {
            tracing::info!("stopped: {reason:?}");
            ExitCode::SUCCESS
        }
        Ok(Ok(Err(e))) => {
            eprintln!("agent_fw: {e}");
            ExitCode::from(1)
        }
        Ok(Err(_)) => {
            eprintln!("agent_fw: the agent thread panicked");
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("agent_fw: cannot start the agent thread: {e}");
            ExitCode::from(1)
        }
    }
}
