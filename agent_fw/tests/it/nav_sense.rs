//! The sense test on hand-built grids: open corridor → traversable, wall →
//! untraversable, a detour of 1.19× and of exactly 1.20× → traversable, 1.21× →
//! untraversable.

use crate::support::nav::{free_grid, geometric_planner, set_cell};
use agent_fw::executor::ExecutorConfig;
use agent_fw::nav::gridplan::{GridPlanner, PlannerConfig};
use agent_fw::nav::sense::{SenseConfig, sense_edge};
use agent_fw::perception::map::{CellState, OccupancyGrid};
use agent_fw::primitives::probe_point;
use shared_msgs::Enu;

/// All occupied except the corridor rows `rows` between columns `x0..=x1`.
fn corridor_grid(rows: std::ops::RangeInclusive<usize>) -> Box<OccupancyGrid<200, 200>> {
    let mut g = Box::new(OccupancyGrid::<200, 200>::new((0.0, 0.0)));
    for cy in 0..200 {
        for cx in 0..200 {
            let state = if rows.contains(&cy) && (40..=160).contains(&cx) {
                CellState::Free
            } else {
                CellState::Occupied
            };
            set_cell(&mut g, cx, cy, state);
        }
    }
    g
}

#[test]
fn open_corridor_is_traversable_with_default_config() {
    // 2 m wide corridor: its two centre rows are 1 m from the walls (outside the halo).
    let g = corridor_grid(96..=103);
    let mut p: Box<GridPlanner<200, 200>> = Box::new(GridPlanner::new(PlannerConfig::default()));
    let from = g.cell_to_world(50, 100);
    let probe = probe_point(
        Enu::new(from.0, from.1),
        Enu::new(from.0 + 100.0, from.1),
        ExecutorConfig::default().sense_distance_m,
    )
    .map(|p| (p.e, p.n))
    .expect("the edge has a direction");
    let out = sense_edge(&mut p, &g, from, probe, &SenseConfig::default());
    assert!(out.traversable, "{out:?}");
    assert!((out.euclid - 20.0).abs() < 1e-4);
    assert!((out.plan_cost.unwrap() - 20.0).abs() < 1e-3, "{out:?}");
}

#[test]
fn wall_across_the_edge_is_untraversable() {
    let mut g = free_grid::<200, 200>();
    for cy in 0..200 {
        set_cell(&mut g, 120, cy, CellState::Occupied);
    }
    let mut p: Box<GridPlanner<200, 200>> = Box::new(GridPlanner::new(PlannerConfig::default()));
    let from = g.cell_to_world(100, 100);
    let probe = g.cell_to_world(180, 100);
    let out = sense_edge(&mut p, &g, from, probe, &SenseConfig::default());
    assert!(!out.traversable);
    assert_eq!(out.plan_cost, None);
}

#[test]
fn wall_with_a_far_gap_is_untraversable_but_has_a_plan() {
    let mut g = free_grid::<200, 200>();
    for cy in 0..190 {
        set_cell(&mut g, 120, cy, CellState::Occupied);
    }
    let mut p: Box<GridPlanner<200, 200>> = Box::new(GridPlanner::new(PlannerConfig::default()));
    let from = g.cell_to_world(100, 100);
    let probe = g.cell_to_world(180, 100);
    let out = sense_edge(&mut p, &g, from, probe, &SenseConfig::default());
    assert!(!out.traversable, "{out:?}");
    assert!(out.plan_cost.unwrap() > 1.2 * out.euclid);
}

/// A 1-cell-wide corridor from column 10 to 210 on row 2 that climbs `h` rows between
/// columns 60 and 160: the only path is axis-aligned, 200 + 2h cells long (no diagonal
/// move is allowed past a wall corner), so its cost is exactly (200 + 2h) × 0.25 m while
/// the Euclidean distance is 50 m.
fn detour_grid(h: usize) -> Box<OccupancyGrid<220, 32>> {
    let mut g = Box::new(OccupancyGrid::<220, 32>::new((0.0, 0.0)));
    for cy in 0..32 {
        for cx in 0..220 {
            set_cell(&mut g, cx, cy, CellState::Occupied);
        }
    }
    let top = 2 + h;
    for cx in 10..=60 {
        set_cell(&mut g, cx, 2, CellState::Free);
    }
    for cy in 2..=top {
        set_cell(&mut g, 60, cy, CellState::Free);
        set_cell(&mut g, 160, cy, CellState::Free);
    }
    for cx in 60..=160 {
        set_cell(&mut g, cx, top, CellState::Free);
    }
    for cx in 160..=210 {
        set_cell(&mut g, cx, 2, CellState::Free);
    }
    g
}

fn detour_outcome(h: usize) -> agent_fw::nav::sense::SenseOutcome {
    let g = detour_grid(h);
    let mut p: Box<GridPlanner<220, 32>> = Box::new(GridPlanner::new(geometric_planner()));
    let from = g.cell_to_world(10, 2);
    let probe = g.cell_to_world(210, 2);
    sense_edge(&mut p, &g, from, probe, &SenseConfig::default())
}

#[test]
fn detour_of_1_19_is_traversable() {
    let out = detour_outcome(19);
    assert!((out.euclid - 50.0).abs() < 1e-4);
    let cost = out.plan_cost.unwrap();
    assert!(
        (cost / out.euclid - 1.19).abs() < 1e-4,
        "ratio {}",
        cost / out.euclid
    );
    assert!(out.traversable);
}

#[test]
fn detour_of_exactly_1_20_is_traversable() {
    let out = detour_outcome(20);
    let cost = out.plan_cost.unwrap();
    assert!(
        (cost / out.euclid - 1.20).abs() < 1e-4,
        "ratio {}",
        cost / out.euclid
    );
    assert!(
        out.traversable,
        "the rule is `cost > 1.2 × euclid`: 1.2 is open"
    );
}

#[test]
fn the_default_is_the_papers_plain_rule() {
    use agent_fw::nav::sense::{NAV_UNSEEN_COST, PESSIMISTIC_UNSEEN_COST};
    let d = SenseConfig::default();
    assert_eq!(d.detour_ratio, 1.2);
    assert_eq!(d.unknown_cost, NAV_UNSEEN_COST);
    assert_eq!(d.unknown_cost, PlannerConfig::default().unknown_cost);
    assert_eq!(
        SenseConfig::pessimistic().unknown_cost,
        PESSIMISTIC_UNSEEN_COST
    );
    // An open corridor nobody has seen: the plain rule reads it open, the
    // pessimistic one (every cell 1.5) blocked.
    let g = Box::new(OccupancyGrid::<220, 32>::new((0.0, 0.0)));
    let mut p: Box<GridPlanner<220, 32>> = Box::new(GridPlanner::new(geometric_planner()));
    let from = g.cell_to_world(10, 16);
    let probe = g.cell_to_world(90, 16);
    assert!(sense_edge(&mut p, &g, from, probe, &d).traversable);
    assert!(!sense_edge(&mut p, &g, from, probe, &SenseConfig::pessimistic()).traversable);
}

#[test]
fn detour_of_1_21_is_untraversable() {
    let out = detour_outcome(21);
    let cost = out.plan_cost.unwrap();
    assert!(
        (cost / out.euclid - 1.21).abs() < 1e-4,
        "ratio {}",
        cost / out.euclid
    );
    assert!(!out.traversable);
}

#[test]
fn the_ratio_is_configuration() {
    let g = detour_grid(21);
    let mut p: Box<GridPlanner<220, 32>> = Box::new(GridPlanner::new(geometric_planner()));
    let cfg = SenseConfig {
        detour_ratio: 1.25,
        ..SenseConfig::default()
    };
    let out = sense_edge(
        &mut p,
        &g,
        g.cell_to_world(10, 2),
        g.cell_to_world(210, 2),
        &cfg,
    );
    assert!(out.traversable);
}

#[test]
fn probe_outside_the_window_counts_the_straight_remainder() {
    let g = free_grid::<200, 200>();
    let mut p: Box<GridPlanner<200, 200>> = Box::new(GridPlanner::new(geometric_planner()));
    let out = sense_edge(&mut p, &g, (0.0, 0.0), (40.0, 0.0), &SenseConfig::default());
    assert!(out.traversable, "{out:?}");
    let cost = out.plan_cost.unwrap();
    assert!((cost - 40.0).abs() < 0.5, "{cost}");
}

#[test]
fn probe_point_places_the_point() {
    let p = probe_point(Enu::new(1.0, 1.0), Enu::new(7.0, 9.0), 5.0).expect("direction");
    assert!((p.e - 4.0).abs() < 1e-5 && (p.n - 5.0).abs() < 1e-5);
    // Never past the point given: a short edge is probed at its far end.
    let p = probe_point(Enu::new(1.0, 1.0), Enu::new(4.0, 5.0), 20.0).expect("direction");
    assert!((p.e - 4.0).abs() < 1e-5 && (p.n - 5.0).abs() < 1e-5);
    assert_eq!(
        probe_point(Enu::new(1.0, 1.0), Enu::new(1.0, 1.0), 10.0),
        None
    );
    assert_eq!(
        probe_point(Enu::new(1.0, 1.0), Enu::new(f32::NAN, 1.0), 10.0),
        None
    );
}

#[test]
fn probe_outside_the_window_off_the_axes_counts_the_straight_remainder() {
    // Both coordinates of the remainder matter: the probe is up and to the right.
    let g = free_grid::<200, 200>();
    let mut p: Box<GridPlanner<200, 200>> = Box::new(GridPlanner::new(geometric_planner()));
    let probe = (30.0, 25.0);
    let out = sense_edge(&mut p, &g, (0.0, 0.0), probe, &SenseConfig::default());
    let euclid = 30.0f32.hypot(25.0);
    assert!((out.euclid - euclid).abs() < 1e-4, "{out:?}");
    // No shorter than the straight line; an 8-connected plan to the window's
    // edge is a little longer (here 1.8%).
    let cost = out.plan_cost.unwrap();
    assert!(
        cost >= euclid - 0.05 && cost <= 1.03 * euclid,
        "{cost} vs {euclid}"
    );
    assert!(out.traversable);
}

#[test]
fn a_probe_inside_the_window_costs_the_plan_to_its_cell() {
    // Two probes in one cell: the same plan, the same cost (nothing is added
    // for the offset within the goal cell).
    let g = free_grid::<200, 200>();
    let mut p: Box<GridPlanner<200, 200>> = Box::new(GridPlanner::new(geometric_planner()));
    let from = g.cell_to_world(100, 100);
    let centre = g.cell_to_world(160, 130);
    let off = (
        centre.0 + 0.3 * g.resolution(),
        centre.1 - 0.4 * g.resolution(),
    );
    let a = sense_edge(&mut p, &g, from, centre, &SenseConfig::default());
    let b = sense_edge(&mut p, &g, from, off, &SenseConfig::default());
    assert!(a.traversable && b.traversable);
    assert_eq!(a.plan_cost, b.plan_cost);
    assert_ne!(a.euclid, b.euclid);
}

#[test]
fn a_non_finite_detour_ratio_reads_blocked_without_planning() {
    let g = free_grid::<200, 200>();
    let mut p: Box<GridPlanner<200, 200>> = Box::new(GridPlanner::new(geometric_planner()));
    let cfg = SenseConfig {
        detour_ratio: f32::NAN,
        ..SenseConfig::default()
    };
    let out = sense_edge(&mut p, &g, (0.0, 0.0), (5.0, 0.0), &cfg);
    assert!(!out.traversable);
    assert_eq!(out.plan_cost, None, "planned with a NaN ratio: {out:?}");
    let out = sense_edge(
        &mut p,
        &g,
        (0.0, 0.0),
        (f32::NAN, 0.0),
        &SenseConfig::default(),
    );
    assert!(!out.traversable);
    assert_eq!(out.plan_cost, None);
}
