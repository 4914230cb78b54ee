//! `base_daemon gen`: write a seeded team mission (GeoJSON graph + mission
//! TOML, see [`base_core::generator`]) and check it by loading it back, as
//! `validate` would.
//!
//! Exit status: 0 the files were written and load, 1 the spec cannot be met
//! (too many unknown edges for the graph) or a file cannot be written, 2 a
//! usage error.

use std::path::PathBuf;
use std::process::ExitCode;

use base_core::generator::{self, GenSpec};
use base_core::load;

#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example: base_daemon gen --nodes 60 --agents 5 --unknown 12 --seed 1 \
--out examples/large\nwrites examples/large/team5-60n-s1.geojson and .toml.\n\n\
Exit status: 0 written and loaded back, 1 the spec cannot be met or a file not written, \
2 a usage error."
)]
pub struct Args {
    /// Nodes, 2 to 2000.
    #[arg(long)]
    pub nodes: usize,
    /// Agents, 1 to 64; they cycle through scout (2 m/s), other (1 m/s) and heavy (0.25 m/s).
    #[arg(long)]
    pub agents: usize,
    /// Uncertain edges, exactly (p_blocked uniform in [0.2, 0.8)).
    #[arg(long)]
    pub unknown: usize,
    /// Seed of the layout, the weather priors and the agents.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Directory to write into (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Mission and file name (default team<AGENTS>-<NODES>n-s<SEED>).
    #[arg(long)]
    pub name: Option<String>,
}

pub fn main(args: Args) -> ExitCode {
    let mut spec = GenSpec::new(args.nodes, args.agents, args.unknown, args.seed);
    spec.name = args.name;
    let mission = match generator::generate(&spec) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("gen: {e}");
            return ExitCode::from(1);
        }
    };
    if let Err(e) = std::fs::create_dir_all(&args.out) {
        eprintln!("gen: cannot create {}: {e}", args.out.display());
        return ExitCode::from(1);
    }
    let path = match generator::write(&args.out, &mission, Some(&spec)) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("gen: {e}");
            return ExitCode::from(1);
        }
    };
    // What was written must load as written.
    match load::load_any_checked(&path) {
        Ok(l) if l.warnings.is_empty() => {
            let m = l.value;
            let unknown = m.graph.edges.iter().filter(|e| e.p_blocked > 0.0).count();
            println!(
                "{}: {} nodes, {} edges ({unknown} uncertain), {} agents",
                path.display(),
                m.graph.nodes.len(),
                m.graph.edges.len(),
                m.agents.len()
            );
            ExitCode::SUCCESS
        }
        Ok(l) => {
            for w in &l.warnings {
                eprintln!("gen: {}: loads with a warning: {w}", path.display());
            }
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("gen: the written mission does not load: {e}");
            ExitCode::from(1)
        }
    }
}
