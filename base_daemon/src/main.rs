//! `base_daemon`: the operator's program. Subcommands live in `base_daemon::cli`.
use clap::Parser;
use std::process::ExitCode;

use base_daemon::cli;

#[derive(Parser)]
#[command(
    name = "base_daemon",
    version,
    about = "Outrider base station: plan and coordinate a robot team on a stochastic navigation graph"
)]
enum Command {
    /// Check a mission file and print a summary.
    Validate(cli::validate::Args),
    /// Evaluate planners offline over sampled weathers.
    Eval(cli::eval::Args),
    /// Run a mission over real serial/UDP links.
    Run(cli::run::Args),
    /// Work with a mission's journal (export it as an MCAP recording).
    Journal(cli::journal::Args),
    /// Generate a seeded team mission (GeoJSON graph + mission TOML).
    #[command(name = "gen")]
    Gen(cli::generate::Args),
}

fn main() -> ExitCode {
    let command = outrider_cli::parse::<Command>();
    outrider_cli::init_tracing();
    match command {
        Command::Validate(a) => cli::validate::main(a),
        Command::Eval(a) => cli::eval::main(a),
        Command::Run(a) => cli::run::main(a),
        Command::Journal(a) => cli::journal::main(a),
        Command::Gen(a) => cli::generate::main(a),
    }
}
