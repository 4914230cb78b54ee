//! One sense evaluation (target ≤ 1 ms): plan 20 m along an edge on the
//! benchmark world and compare with 1.2 × the straight distance; with the cost layer
//! current and with it rebuilt first.

mod nav_support;

use std::hint::black_box;

use agent_fw::executor::ExecutorConfig;
use agent_fw::nav::gridplan::{GridPlanner, PlannerConfig};
use agent_fw::nav::sense::{SenseConfig, sense_edge};
use agent_fw::perception::map::GRID_DIM;
use agent_fw::primitives::probe_point;
use criterion::{Criterion, criterion_group, criterion_main};
use nav_support::{GOAL, START, world};
use shared_msgs::Enu;

fn bench(c: &mut Criterion) {
    let mut g = world(7);
    let mut p: Box<GridPlanner<GRID_DIM, GRID_DIM>> =
        Box::new(GridPlanner::new(PlannerConfig::default()));
    let cfg = SenseConfig::default();
    let probe = probe_point(
        Enu::new(START.0, START.1),
        Enu::new(GOAL.0, GOAL.1),
        ExecutorConfig::default().sense_distance_m,
    )
    .map_or(START, |p| (p.e, p.n));
    let out = sense_edge(&mut p, &g, START, probe, &cfg);
    eprintln!("sense: {out:?}");
    c.bench_function("sense_20m", |b| {
        b.iter(|| black_box(sense_edge(&mut p, &g, START, probe, &cfg)))
    });
    c.bench_function("sense_20m_with_costmap_rebuild", |b| {
        let mut flip = 0i8;
        b.iter(|| {
            flip = -flip - 1;
            g.set_log_odds(0, 0, flip);
            black_box(sense_edge(&mut p, &g, START, probe, &cfg))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
