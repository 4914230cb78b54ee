//! Grid plan on the default 200 × 200 grid (target ≤ 2 ms): a 40 m plan through
//! ~80 obstacles, search only (cost layer unchanged) and with the cost layer rebuilt
//! (the grid changed since the last plan, the usual case while driving).

mod nav_support;

use std::hint::black_box;

use agent_fw::nav::gridplan::{GridPlanner, Path, PlannerConfig};
use agent_fw::perception::map::GRID_DIM;
use criterion::{Criterion, criterion_group, criterion_main};
use nav_support::{GOAL, START, world};

fn bench(c: &mut Criterion) {
    let mut g = world(7);
    let mut p: Box<GridPlanner<GRID_DIM, GRID_DIM>> =
        Box::new(GridPlanner::new(PlannerConfig::default()));
    let mut path = Path::new();
    let r = p
        .plan(&g, START, GOAL, 3.0, &mut path)
        .expect("benchmark plan");
    eprintln!(
        "plan: cost {:.1} m, {} waypoints, {} expansions",
        r.cost_m,
        path.len(),
        r.expanded
    );
    c.bench_function("gridplan_40m_search_only", |b| {
        b.iter(|| black_box(p.plan(&g, START, GOAL, 3.0, &mut path)))
    });
    c.bench_function("gridplan_40m_with_costmap_rebuild", |b| {
        let mut flip = 0i8;
        b.iter(|| {
            flip = -flip - 1;
            g.set_log_odds(0, 0, flip); // bumps the revision: the cost layer is rebuilt
            black_box(p.plan(&g, START, GOAL, 3.0, &mut path))
        })
    });
    c.bench_function("costmap_rebuild_only", |b| {
        let mut flip = 0i8;
        b.iter(|| {
            flip = -flip - 1;
            g.set_log_odds(0, 0, flip);
            p.update_costmap(&g);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
