//! `hil_sim`: run Outrider missions on simulated hardware (see `--help`).
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use hil_sim::{demo, setup::Setup};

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
    /// Give up after this much simulated time, seconds.
    #[arg(long, default_value_t = 3600.0)]
    max_sim_s: f64,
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
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let (common, planners) = match cli.cmd {
        Cmd::Demo { common, planners } => (common, planners),
        Cmd::Run { common, planner } => (common, vec![planner]),
    };
    let scenario = common
        .scenario
        .clone()
        .or_else(|| (common.mission.is_none()).then(|| PathBuf::from("examples/fig1/demo.toml")));
    let setup = match Setup::load(scenario.as_deref(), common.mission.as_deref(), common.seed) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("hil_sim: {e}");
            return ExitCode::FAILURE;
        }
    };
    let (report, timings) =
        match demo::run(&setup, &planners, common.max_sim_s, |m| eprintln!("{m}")) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("hil_sim: {e}");
                return ExitCode::FAILURE;
            }
        };
    println!("{}", demo::table(&report, &timings));
    if let Err(e) = demo::write_outputs(&common.out, &setup, &report, &timings) {
        eprintln!("hil_sim: writing {}: {e}", common.out.display());
        return ExitCode::FAILURE;
    }
    println!(
        "wrote {}/report.json, timing.json, demo.svg",
        common.out.display()
    );
    if report.runs.iter().all(|r| r.complete) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    }
}
