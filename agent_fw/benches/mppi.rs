//! One MPPI control update on the benchmark world (issue #16: 2000 × 56 in ≤ 1 ms
//! on one core), swept over the batch size K = 500 … 8000 at T = 56 to find the largest
//! batch that fits 20 ms. Also a whole navigation tick and a scan insertion.

mod nav_support;

use std::hint::black_box;

use agent_fw::nav::gridplan::{GridPlanner, Path, PlannerConfig};
use agent_fw::nav::limits::VehicleLimits;
use agent_fw::nav::mppi::{MPPI_HORIZON, Mppi, MppiConfig};
use agent_fw::nav::navigator::{DefaultNavStack, NavConfig, NavStack, NavStackConfig, carrot};
use agent_fw::perception::map::GRID_DIM;
use agent_fw::primitives::Primitives;
use agent_fw::types::{LidarScan, MAX_BEAMS, MotorCommand, NavStatus, Pose};
use criterion::{Criterion, criterion_group, criterion_main};
use nav_support::{GOAL, START, world};
use shared_msgs::Enu;

fn update<const K: usize>(c: &mut Criterion, name: &str) {
    let g = world(7);
    let mut p: Box<GridPlanner<GRID_DIM, GRID_DIM>> =
        Box::new(GridPlanner::new(PlannerConfig::default()));
    let mut path = Path::new();
    p.plan(&g, START, GOAL, 3.0, &mut path)
        .expect("benchmark plan");
    let heading = (path[1].1 - path[0].1).atan2(path[1].0 - path[0].0);
    let pose = Pose {
        x: START.0,
        y: START.1,
        yaw: heading,
    };
    let goal = carrot(&path, START, 3.0, GOAL);
    let mut m: Box<Mppi<K, MPPI_HORIZON>> =
        Box::new(Mppi::new(MppiConfig::default(), VehicleLimits::default()));
    let current = MotorCommand { v: 0.8, omega: 0.0 };
    c.bench_function(name, |b| {
        b.iter(|| black_box(m.compute(&pose, current, p.costmap(), &path, goal)))
    });
}

/// A whole navigation tick of the default stack: a 360-beam scan inserted (so the cost
/// layer is rebuilt), the periodic re-plan every 20th tick, and the 2000 × 56 update.
fn nav_tick(c: &mut Criterion) {
    let g = world(7);
    // The pose never moves here: switch off the stall and time monitors.
    let cfg = NavStackConfig {
        nav: NavConfig {
            stall_timeout_ms: u64::MAX,
            attempt_timeout_ms: u64::MAX,
            ..NavConfig::default()
        },
        ..NavStackConfig::default()
    };
    let mut s: Box<DefaultNavStack> = Box::new(NavStack::new(&cfg, (0.0, 0.0)));
    *s.grid_mut() = (*g).clone();
    let pose = Pose {
        x: START.0,
        y: START.1,
        yaw: 0.2,
    };
    let mut ranges = heapless::Vec::new();
    for i in 0..MAX_BEAMS {
        let _ = ranges.push(if i < 90 { 8.0 } else { f32::INFINITY }); // a wall behind
    }
    let scan = LidarScan {
        t_ms: 0,
        angle_min: -std::f32::consts::PI,
        angle_increment: std::f32::consts::TAU / MAX_BEAMS as f32,
        range_max: 15.0,
        ranges,
    };
    s.nav_start(0, &pose, Enu::new(GOAL.0, GOAL.1), 3.0);
    let mut now = 0u64;
    c.bench_function("navstack_tick_scan_plus_2000x56", |b| {
        b.iter(|| {
            now += 50;
            s.grid_mut().insert_scan(&pose, &scan);
            let status = s.nav_step(now, &pose);
            assert!(matches!(status, NavStatus::Driving(_)), "{status:?}");
            black_box(status)
        })
    });
    c.bench_function("insert_scan_360_beams_15m", |b| {
        b.iter(|| black_box(s.grid_mut().insert_scan(&pose, &scan)))
    });
}

fn bench(c: &mut Criterion) {
    update::<500>(c, "mppi_update_500x56");
    update::<1000>(c, "mppi_update_1000x56");
    update::<2000>(c, "mppi_update_2000x56");
    update::<4000>(c, "mppi_update_4000x56");
    update::<8000>(c, "mppi_update_8000x56");
}

criterion_group!(benches, bench, nav_tick);
criterion_main!(benches);
