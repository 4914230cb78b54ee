//! `base_daemon validate FILE`: load a mission (`.toml`) or a CTP benchmark
//! (`.graph`), and print what an operator checks before a run — graph size,
//! the unknown edges with their priors (and the `e<N>` index an operator's
//! `report` may name them by), and per agent whether a route over known-open
//! edges exists (and how long it and the optimistic route are).
//!
//! Exit 0 when the file is valid, 1 with the loader's message (file, line or
//! feature, what is wrong) when not. A goal unreachable even with every edge
//! open also makes the mission invalid: no weather can make it feasible.
//! What the loaders ignored or changed (`base_core::load::Warning`) is printed
//! on stderr, one `warning: …` line each; the file stays valid unless
//! `--strict`, which makes any warning an error (exit 1).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use base_core::graph::Mission;
use base_core::load;

/// Unknown edges listed one per line before the list is cut short.
pub const MAX_LISTED_UNKNOWN: usize = 20;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Mission file (`.toml`) or CTP benchmark (`.graph`).
    pub file: PathBuf,
    /// Treat every warning (an ignored feature or property, a parallel edge,
    /// a snapped polyline end) as an error.
    #[arg(long)]
    pub strict: bool,
}

pub fn main(args: Args) -> ExitCode {
    let mission = match load::load_any_checked(&args.file) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("invalid: {e}");
            return ExitCode::from(1);
        }
    };
    if args.strict && !mission.warnings.is_empty() {
        for w in &mission.warnings {
            eprintln!("invalid: {w} (--strict)");
        }
        return ExitCode::from(1);
    }
    for w in &mission.warnings {
        eprintln!("warning: {w}");
    }
    let mission = mission.value;
    let (text, problems) = summary(&mission);
    print!("{text}");
    if problems.is_empty() {
        println!("valid");
        ExitCode::SUCCESS
    } else {
        for p in &problems {
            eprintln!("invalid: {}: {p}", args.file.display());
        }
        ExitCode::from(1)
    }
}

/// The human summary of a loaded mission, and the problems that make it
/// unusable (agents whose goal no weather makes reachable).
pub fn summary(m: &Mission) -> (String, Vec<String>) {
    let g = &m.graph;
    let mut out = String::new();
    let mut problems = Vec::new();
    let name = |n: shared_msgs::NodeId| g.nodes.get(n.0 as usize).map_or("?", |x| x.name.as_str());
    let unknown: Vec<_> = g
        .edges
        .iter()
        .enumerate()
        .filter(|(_, e)| e.is_uncertain())
        .collect();

    let _ = writeln!(out, "mission {}", m.name);
    let _ = writeln!(
        out,
        "graph: {} nodes, {} edges, {} unknown",
        g.nodes.len(),
        g.edges.len(),
        unknown.len()
    );
    if !unknown.is_empty() {
        let _ = writeln!(out, "unknown edges:");
        for (i, e) in unknown.iter().take(MAX_LISTED_UNKNOWN) {
            let _ = writeln!(
                out,
                "  {} -- {}  p_blocked {:.3}  {:.1} m  (e{i})",
                name(e.a),
                name(e.b),
                e.p_blocked,
                e.length_m
            );
        }
        if unknown.len() > MAX_LISTED_UNKNOWN {
            let _ = writeln!(out, "  ... and {} more", unknown.len() - MAX_LISTED_UNKNOWN);
        }
    }
    let _ = writeln!(out, "agents:");
    for (a, bounds) in m.agents.iter().zip(m.route_bounds()) {
        let route = match bounds.guaranteed_m {
            Some(d) => format!("guaranteed route {d:.1} m"),
            None => "no guaranteed route".to_string(),
        };
        let opt = match bounds.optimistic_m {
            Some(d) => format!("optimistic {d:.1} m"),
            None => {
                problems.push(format!(
                    "agent `{}`: goal `{}` is unreachable from `{}` even if every edge is open",
                    a.id,
                    name(a.goal),
                    name(a.start)
                ));
                "unreachable".to_string()
            }
        };
        let _ = writeln!(
            out,
            "  {}  speed {:.2} m/s  {} -> {}  {route}  {opt}",
            a.id,
            a.speed_mps,
            name(a.start),
            name(a.goal)
        );
    }
    let p = &m.planner;
    let _ = writeln!(
        out,
        "planner: {}, {} rollouts, {} ms budget, seed {}",
        p.kind, p.rollouts, p.budget_ms, p.seed
    );
    (out, problems)
}
