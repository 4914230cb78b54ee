//! `base_daemon eval`: evaluate planners offline over sampled good weathers
//! (see [`crate::eval`]) and print a table per planner, or the JSON report
//! (`--json`) from which anyone can recheck each trial.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use crate::eval::{EvalConfig, EvalReport, evaluate_with};
use crate::load;

/// Trials from which on a progress bar is drawn.
pub const PROGRESS_MIN_TRIALS: usize = 20;

#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["mission", "ctp"])))]
pub struct Args {
    /// Mission file (`.toml`).
    #[arg(long)]
    pub mission: Option<PathBuf>,
    /// CTP benchmark (`.graph`): one agent of speed 1 from node 1 to node N.
    #[arg(long)]
    pub ctp: Option<PathBuf>,
    /// Comma-separated planner names.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "collab,baseline,clairvoyant"
    )]
    pub planners: Vec<String>,
    /// Number of good-weather trials.
    #[arg(long, default_value_t = 100)]
    pub trials: usize,
    /// Seed of the weather stream (and of the planners).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Planner wall-time safety cap per decision, ms (overrides the mission).
    #[arg(long)]
    pub budget_ms: Option<u64>,
    /// Rollouts per candidate joint action of `collab` (overrides the mission).
    #[arg(long)]
    pub rollouts: Option<u32>,
    /// Worker threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Print the JSON report instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn main(args: Args) -> ExitCode {
    let loaded = match (&args.mission, &args.ctp) {
        (Some(m), _) => load::load_mission(m),
        (None, Some(c)) => load::load_ctp(c),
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
    let planners: Vec<String> = args
        .planners
        .iter()
        .map(|p| p.trim().to_string())
        .filter(|p| !p.is_empty())
        .collect();
    let config = EvalConfig {
        planners,
        trials: args.trials,
        seed: args.seed,
        budget_ms: args.budget_ms,
        rollouts: args.rollouts,
        threads: args.threads,
    };
    let bar = (args.trials >= PROGRESS_MIN_TRIALS).then(|| {
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(args.trials as u64),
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
    let _ = writeln!(
        s,
        "{:<12} {:>14} {:>10} {:>12} {:>12}",
        "planner", "mean makespan", "stderr", "mean plan ms", "max plan ms"
    );
    for p in &r.planners {
        let _ = writeln!(
            s,
            "{:<12} {:>14.3} {:>10.3} {:>12.3} {:>12.3}",
            p.name, p.mean_makespan, p.stderr, p.mean_plan_ms, p.max_plan_ms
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
