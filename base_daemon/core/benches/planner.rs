//! Planning time per decision of the collaborative planner (criterion): the
//! speed targets (2 agents / 20 nodes; 5 agents / 60 nodes at its 200 ms
//! budget; 8 agents / 100 nodes within the 1 s budget) and how time grows with agents, nodes and unknown edges, on seeded
//! random planar-ish missions (`sim::random`). Each sample is the team's first
//! decision from scratch (fresh search tree).
//!
//! Each case's throughput is the tree-search iterations of that decision
//! (counted by a run before measuring), so criterion also prints iterations
//! per second (`thrpt`); a case the wall-time budget cuts short counts the
//! iterations of that first run, and a decision that needs no search (one
//! candidate, or information of no value) has none.

use std::hint::black_box;
use std::time::Duration;

use base_core::graph::Mission;
use base_core::plan::PlanRequest;
use base_core::plan::TeamPlanner;
use base_core::planner::collab::Collab;
use base_core::sim::random::random_mission;
use base_core::sim::{SimLimits, TeamSim, Weather};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

/// Benchmarks one first decision on `m` with the planner budget `budget_ms`.
fn bench_decision(c: &mut Criterion, group: &str, label: &str, m: &Mission, budget_ms: u64) {
    let weather = Weather::all_open(&m.graph);
    let sim = TeamSim::new(
        &m.graph,
        &weather,
        &m.agents,
        SimLimits::for_problem(&m.graph, &m.agents),
    );
    let views = sim.views();
    let mut settings = m.planner.clone();
    settings.budget_ms = budget_ms;
    let mut planner = Collab::new(&settings);
    let req = PlanRequest {
        graph: &m.graph,
        belief: &sim.belief,
        agents: &views,
        now_s: 0.0,
    };
    planner.new_trial(1);
    let _ = planner.plan(&req);
    let iterations = planner.last_iterations() as u64;
    let mut g = c.benchmark_group(group);
    g.sample_size(10);
    // No throughput for a decision that returned without searching.
    if iterations > 0 {
        g.throughput(Throughput::Elements(iterations));
    }
    g.bench_function(label, |b| {
        b.iter(|| {
            planner.new_trial(1);
            black_box(planner.plan(&req).ok())
        })
    });
    g.finish();
}

fn targets(c: &mut Criterion) {
    bench_decision(
        c,
        "target",
        "2_agents_20_nodes",
        &random_mission(20, 2, 0.5, 11),
        200,
    );
    bench_decision(
        c,
        "target",
        "5_agents_60_nodes",
        &random_mission(60, 5, 0.5, 11),
        200,
    );
    bench_decision(
        c,
        "target",
        "8_agents_100_nodes",
        &random_mission(100, 8, 0.5, 11),
        1000,
    );
    // The anytime cap: the same decision with a 100 ms budget.
    let m = random_mission(100, 8, 0.5, 11);
    bench_decision(c, "target", "8_agents_100_nodes_budget_100ms", &m, 100);
}

/// The shared CTP benchmark directory (as the tests find it), if present.
fn ctp_dir() -> Option<std::path::PathBuf> {
    if let Some(d) = std::env::var_os("OUTRIDER_CTP_DIR") {
        return Some(d.into());
    }
    let beside =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/benchmarks/ctp");
    [beside, "/work/shared/benchmarks/ctp".into()]
        .into_iter()
        .find(|d| d.is_dir())
}

/// The first decision on the standard 20-node CTP instances (one agent), at
/// the default settings (64 rollouts, 200 ms): skipped without the instances.
fn ctp(c: &mut Criterion) {
    let Some(dir) = ctp_dir() else {
        eprintln!("planner bench: no CTP benchmark directory, `ctp` group skipped");
        return;
    };
    for k in [0, 3] {
        let path = dir.join(format!("aaai/test0{k}_20_T.graph"));
        let Ok(m) = base_core::load::load_ctp(&path) else {
            eprintln!("planner bench: cannot load {}", path.display());
            continue;
        };
        let budget = m.planner.budget_ms;
        bench_decision(c, "ctp", &format!("aaai_test0{k}_20"), &m, budget);
    }
}

fn scaling(c: &mut Criterion) {
    for agents in [1, 2, 4, 8] {
        bench_decision(
            c,
            "agents_50_nodes",
            &format!("{agents}_agents"),
            &random_mission(50, agents, 0.5, 12),
            1000,
        );
    }
    for nodes in [20, 50, 100] {
        bench_decision(
            c,
            "nodes_2_agents",
            &format!("{nodes}_nodes"),
            &random_mission(nodes, 2, 0.5, 13),
            1000,
        );
    }
    for frac in [0.2, 0.5, 0.9] {
        let m = random_mission(50, 2, frac, 14);
        let unknown = m.graph.edges.iter().filter(|e| e.p_blocked > 0.0).count();
        bench_decision(
            c,
            "unknown_50_nodes_2_agents",
            &format!("{unknown}_unknown"),
            &m,
            1000,
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    targets = targets, ctp, scaling
}
criterion_main!(benches);
