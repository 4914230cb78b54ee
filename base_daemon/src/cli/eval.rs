//! `base_daemon eval`: evaluate planners offline over sampled good weathers
//! (see [`base_core::eval`]) and print a table per planner, or the JSON report
//! (`--json`) from which anyone can recheck each trial.
//!
//! Numeric flags are checked against their ranges ([`EvalConfig::TRIALS`],
//! [`EvalConfig::THREADS`], [`PlannerSettings::ROLLOUTS`],
//! [`PlannerSettings::BUDGET_MS`]) when the command line is parsed, before
//! anything is loaded or allocated; out-of-range values are usage errors (exit 2).
//! The input's loader warnings are logged once at start; with `--strict` any
//! of them is an error (exit 1, as for an invalid file).
//!
//! Exit status: 0 the report was printed, 1 an input or setup error, 2 a usage
//! error (tested at the binary level in `tests/it/exit_codes.rs`).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use base_core::eval::{EvalConfig, EvalReport, evaluate_with};
use base_core::graph::{Mission, PlannerSettings};
use base_core::load;
use base_core::load::bounds::int_flag;
use base_core::sim::PaceModel;
use base_core::speeds::SpeedModel;

/// Trials from which on a progress bar is drawn.
pub const PROGRESS_MIN_TRIALS: usize = 20;

#[derive(clap::Args, Debug)]
#[command(
    after_help = "Exit status: 0 the report was printed, 1 an input or setup error \
(named; with --strict also a loader warning), 2 a usage error (a missing input, an unknown \
flag, a number out of its range)."
)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["mission", "ctp"])))]
pub struct Args {
    /// Mission file (`.toml`).
    #[arg(long)]
    pub mission: Option<PathBuf>,
    /// CTP benchmark (`.graph`): one agent of speed 1 from node 1 to node N.
    #[arg(long)]
    pub ctp: Option<PathBuf>,
    /// Comma-separated planner names: collab, exact, baseline (asynchronous
    /// optimistic: each agent replans itself at each node, nobody waits),
    /// clairvoyant (the true bound: fastest routes in the true weather, no
    /// waits), and the synchronous variants under the paper's interrupt rule,
    /// baseline-sync (the coordinator's baseline) and clairvoyant-sync.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "collab,baseline,clairvoyant"
    )]
    pub planners: Vec<String>,
    /// Number of good-weather trials (1 to 100000).
    #[arg(long, default_value_t = 100, value_parser = int_flag::<u64>(EvalConfig::TRIALS))]
    pub trials: u64,
    /// Seed of the weather stream (and of the planners).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Planner wall-time safety cap per decision, ms, 1 to 600000 (overrides the mission).
    #[arg(long, value_parser = int_flag::<u64>(PlannerSettings::BUDGET_MS))]
    pub budget_ms: Option<u64>,
    /// Rollouts per candidate joint action of `collab`, 1 to 4096 (overrides the mission).
    #[arg(long, value_parser = int_flag::<u32>(PlannerSettings::ROLLOUTS))]
    pub rollouts: Option<u32>,
    /// Worker threads, 0 to 256 (0 = one per core).
    #[arg(long, default_value_t = 0, value_parser = int_flag::<u32>(EvalConfig::THREADS))]
    pub threads: u32,
    /// Print the JSON report instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Speeds the planners are shown: `nominal` (the mission's `speed_mps`)
    /// or `learned` (each agent's effective speed, learned from its drives in
    /// the trial, as the coordinator learns it).
    #[arg(long, default_value = "nominal")]
    pub speeds: SpeedModel,
    /// An agent's true speed as a fraction of its `speed_mps` (the planners
    /// are not told), e.g. `husky=0.87`; repeat per agent. Others: 1.
    #[arg(long = "true-speed", value_name = "AGENT=FACTOR", value_parser = agent_factor)]
    pub true_speed: Vec<(String, f64)>,
    /// Per-edge noise of the true speeds: the standard deviation of the log
    /// of each traversal's speed factor, 0 to 1 (0.1: about ±10%).
    #[arg(long, default_value_t = 0.0)]
    pub speed_noise: f64,
    /// Refuse an input that loads with any warning (an ignored feature or
    /// property, a parallel edge, a snapped polyline end).
    #[arg(long)]
    pub strict: bool,
}

/// `AGENT=FACTOR`.
fn agent_factor(s: &str) -> Result<(String, f64), String> {
    let (agent, factor) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: expected AGENT=FACTOR, e.g. husky=0.87"))?;
    let factor: f64 = factor
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: the factor `{factor}` is not a number"))?;
    Ok((agent.trim().to_string(), factor))
}

/// The true pace the flags describe (`None`: agents drive as planned), or
/// the error naming an agent the mission does not have.
fn pace_model(args: &Args, mission: &Mission) -> Result<Option<PaceModel>, String> {
    let mut model = PaceModel::exact(mission.agents.len());
    model.edge_noise = args.speed_noise;
    for (agent, factor) in &args.true_speed {
        let i = mission
            .agents
            .iter()
            .position(|a| &a.id == agent)
            .ok_or_else(|| {
                let known: Vec<&str> = mission.agents.iter().map(|a| a.id.as_str()).collect();
                format!(
                    "--true-speed: the mission has no agent `{agent}` (agents: {})",
                    known.join(", ")
                )
            })?;
        model.agent_factor[i] = *factor;
    }
    Ok((!model.is_exact()).then_some(model))
}

pub fn main(args: Args) -> ExitCode {
    let loaded = match (&args.mission, &args.ctp) {
        (Some(m), _) => load::load_mission_checked(m),
        (None, Some(c)) => load::load_ctp_checked(c),
        (None, None) => {
            eprintln!("eval: give --mission M.toml or --ctp FILE.graph");
            return ExitCode::from(2);
        }
    };
    let mission = match loaded {
        Ok(m) => m,
        Err(e) => {
            eprintln!("eval: {e}");
            return ExitCode::from(1);
        }
    };
    if let Err(e) = load::report_warnings(&mission.warnings, args.strict) {
        eprintln!("eval: {e}");
        return ExitCode::from(1);
    }
    let mission = mission.value;
    let planners: Vec<String> = args
        .planners
        .iter()
        .map(|p| p.trim().to_string())
        .filter(|p| !p.is_empty())
        .collect();
    // In range (checked by the parsers), so both fit a usize.
    let trials = usize::try_from(args.trials).unwrap_or(usize::MAX);
    let pace = match pace_model(&args, &mission) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("eval: {e}");
            return ExitCode::from(1);
        }
    };
    let config = EvalConfig {
        planners,
        trials,
        seed: args.seed,
        budget_ms: args.budget_ms,
        rollouts: args.rollouts,
        threads: args.threads as usize,
        pace,
        speeds: args.speeds,
    };
    if let Err(e) = config.validate() {
        eprintln!("eval: {e}");
        return ExitCode::from(1);
    }
    let bar = (trials >= PROGRESS_MIN_TRIALS).then(|| {
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(args.trials),
            indicatif::ProgressDrawTarget::stderr(),
        );
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} trials ({eta} left)")
        {
            bar.set_style(style);
        }
        bar
    });
    let result = evaluate_with(&mission, &config, |done| {
        if let Some(b) = &bar {
            b.set_position(done as u64);
        }
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    match result {
        Ok(report) => {
            if args.json {
                match serde_json::to_string(&report) {
                    Ok(s) => println!("{s}"),
                    Err(e) => {
                        eprintln!("eval: cannot encode the report: {e}");
                        return ExitCode::from(1);
                    }
                }
            } else {
                print!("{}", table(&report));
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("eval: {e}");
            ExitCode::from(1)
        }
    }
}

/// The human-readable report: one block per planner.
pub fn table(r: &EvalReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "instance {}: {} good-weather trials, bad-weather fraction {:.4}",
        r.instance, r.trials, r.bad_weather_fraction
    );
    // With the true bound among the planners, each mean as a multiple of it.
    let bound = r
        .planners
        .iter()
        .find(|p| p.name == "clairvoyant")
        .map(|p| p.mean_makespan)
        .filter(|b| *b > 0.0);
    let _ = writeln!(
        s,
        "{:<17} {:>14} {:>10} {:>9} {:>12} {:>12}",
        "planner", "mean makespan", "stderr", "x bound", "mean plan ms", "max plan ms"
    );
    for p in &r.planners {
        let ratio = bound.map_or_else(
            || "-".to_string(),
            |b| format!("{:.4}", p.mean_makespan / b),
        );
        let _ = writeln!(
            s,
            "{:<17} {:>14.3} {:>10.3} {:>9} {:>12.3} {:>12.3}",
            p.name, p.mean_makespan, p.stderr, ratio, p.mean_plan_ms, p.max_plan_ms
        );
        for a in &p.agents {
            let _ = writeln!(
                s,
                "    agent {:<10} mean distance {:>10.2} m   mean wait {:>9.2} s",
                a.id, a.mean_distance_m, a.mean_wait_s
            );
        }
    }
    s
}
