//! Grid planner: optimal costs on known geometry, agreement with an independent Dijkstra,
//! goal-region and out-of-grid semantics, failure modes.

use crate::support::nav::{free_grid, geometric_planner, reference_cost, set_cell};
use agent_fw::nav::gridplan::{GridPlanner, MAX_SEGMENT_CELLS, Path, PlanError, PlannerConfig};
use agent_fw::perception::map::{CellState, OccupancyGrid};
use proptest::prelude::*;

type Planner = GridPlanner<200, 200>;

fn planner(cfg: PlannerConfig) -> Box<Planner> {
    Box::new(GridPlanner::new(cfg))
}

const SQRT2: f32 = std::f32::consts::SQRT_2;

#[test]
fn straight_plan_on_empty_grid_costs_its_length() {
    let g = free_grid::<200, 200>();
    let mut p = planner(geometric_planner());
    let mut path = Path::new();
    let (s, e) = (g.cell_to_world(50, 100), g.cell_to_world(150, 100));
    let r = p.plan(&g, s, e, 0.0, &mut path).unwrap();
    assert!((r.cost_m - 25.0).abs() < 1e-3, "cost {}", r.cost_m);
    assert!(r.goal_in_grid && !r.truncated);
    // Collinear waypoints only, each segment at most MAX_SEGMENT_CELLS long.
    assert_eq!(path.first(), Some(&s));
    assert_eq!(path.last(), Some(&e));
    assert!(path.iter().all(|w| w.1 == s.1), "{path:?}");
    let max_seg = MAX_SEGMENT_CELLS as f32 * 0.25 + 1e-4;
    assert!(
        path.windows(2)
            .all(|w| (w[1].0 - w[0].0) > 0.0 && (w[1].0 - w[0].0) <= max_seg)
    );
}

#[test]
fn diagonal_and_mixed_plans_cost_the_octile_distance() {
    let g = free_grid::<200, 200>();
    let mut p = planner(geometric_planner());
    let mut path = Path::new();
    let r = p
        .plan(
            &g,
            g.cell_to_world(50, 50),
            g.cell_to_world(130, 130),
            0.0,
            &mut path,
        )
        .unwrap();
    assert!(
        (r.cost_m - 80.0 * 0.25 * SQRT2).abs() < 1e-3,
        "{}",
        r.cost_m
    );
    let r = p
        .plan(
            &g,
            g.cell_to_world(50, 50),
            g.cell_to_world(150, 80),
            0.0,
            &mut path,
        )
        .unwrap();
    let octile = (70.0 + 30.0 * SQRT2) * 0.25;
    assert!((r.cost_m - octile).abs() < 1e-3, "{} vs {octile}", r.cost_m);
    // The simplified path needs few waypoints (line of sight in free space).
    assert!(path.len() <= 5, "{path:?}");
}

fn wall_grid() -> Box<OccupancyGrid<200, 200>> {
    let mut g = free_grid::<200, 200>();
    for cy in 0..=120 {
        set_cell(&mut g, 100, cy, CellState::Occupied);
    }
    g
}

#[test]
fn plan_around_a_wall_is_optimal_and_clear() {
    let g = wall_grid();
    for cfg in [geometric_planner(), PlannerConfig::default()] {
        let mut p = planner(cfg);
        let mut path = Path::new();
        let (s, e) = (g.cell_to_world(90, 100), g.cell_to_world(110, 100));
        let r = p.plan(&g, s, e, 0.0, &mut path).unwrap();
        let reference = reference_cost(p.costmap(), &cfg, (90, 100), e, 0.0).unwrap();
        assert!(
            (f64::from(r.cost_m) - reference).abs() < 1e-3,
            "A* {} vs Dijkstra {reference}",
            r.cost_m
        );
        assert!(r.cost_m > 10.0, "must go round the wall's end (row 120)");
        // Every path vertex is free and the path passes above the wall.
        assert!(path.iter().all(|w| !g.is_occupied(w.0, w.1)));
        assert!(path.iter().any(|w| w.1 > g.cell_to_world(0, 120).1));
        assert_eq!(path.first(), Some(&s));
        assert_eq!(path.last(), Some(&e));
    }
}

#[test]
fn wall_across_the_grid_means_no_path() {
    let mut g = free_grid::<200, 200>();
    for cy in 0..200 {
        set_cell(&mut g, 100, cy, CellState::Occupied);
    }
    let mut p = planner(PlannerConfig::default());
    let mut path = Path::new();
    let r = p.plan(
        &g,
        g.cell_to_world(90, 100),
        g.cell_to_world(110, 100),
        1.0,
        &mut path,
    );
    assert_eq!(r, Err(PlanError::NoPath));
    assert!(path.is_empty());
}

#[test]
fn goal_region_reaches_near_an_occupied_goal() {
    let mut g = free_grid::<200, 200>();
    for cy in 98..=102 {
        for cx in 148..=152 {
            set_cell(&mut g, cx, cy, CellState::Occupied);
        }
    }
    let goal = g.cell_to_world(150, 100);
    let start = g.cell_to_world(50, 100);
    let mut p = planner(PlannerConfig::default());
    let mut path = Path::new();
    // The goal cell itself is occupied: a point goal fails, a 3 m region succeeds.
    assert_eq!(
        p.plan(&g, start, goal, 0.0, &mut path),
        Err(PlanError::NoPath)
    );
    let r = p.plan(&g, start, goal, 3.0, &mut path).unwrap();
    let d = (r.end.0 - goal.0).hypot(r.end.1 - goal.1);
    assert!(d <= 3.0 + 1e-4, "end {d} m from the goal");
    assert!(
        d > 2.5,
        "the first region cell reached is on the near rim, got {d}"
    );
    // Optimal to the region: the reference agrees.
    let reference = reference_cost(p.costmap(), &p.config(), (50, 100), goal, 3.0).unwrap();
    assert!((f64::from(r.cost_m) - reference).abs() < 1e-3);
    // Starting inside the region costs nothing.
    let r = p
        .plan(&g, g.cell_to_world(141, 100), goal, 3.0, &mut path)
        .unwrap();
    assert_eq!(r.cost_m, 0.0);
    assert_eq!(path.len(), 1);
}

#[test]
fn goal_outside_the_grid_plans_to_the_window_edge() {
    let g = free_grid::<200, 200>();
    let mut p = planner(geometric_planner());
    let mut path = Path::new();
    let r = p
        .plan(&g, (0.0, 0.0), (1000.0, 0.0), 3.0, &mut path)
        .unwrap();
    assert!(!r.goal_in_grid);
    assert!(r.end.0 > 22.0 && r.end.0 < 25.0, "end {:?}", r.end);
    assert!(r.end.1.abs() < 2.5);
}

#[test]
fn open_list_overflow_is_an_error() {
    let g = free_grid::<200, 200>();
    let mut p: Box<GridPlanner<200, 200, 16>> = Box::new(GridPlanner::new(geometric_planner()));
    let mut path = Path::new();
    let r = p.plan(
        &g,
        g.cell_to_world(20, 20),
        g.cell_to_world(180, 150),
        0.0,
        &mut path,
    );
    assert_eq!(r, Err(PlanError::OpenListFull { capacity: 16 }));
}

#[test]
fn start_outside_and_non_finite_inputs_are_errors() {
    let g = free_grid::<200, 200>();
    let mut p = planner(PlannerConfig::default());
    let mut path = Path::new();
    assert_eq!(
        p.plan(&g, (100.0, 0.0), (0.0, 0.0), 1.0, &mut path),
        Err(PlanError::StartOutsideGrid)
    );
    assert_eq!(
        p.plan(&g, (f32::NAN, 0.0), (0.0, 0.0), 1.0, &mut path),
        Err(PlanError::NonFiniteInput)
    );
    assert_eq!(
        p.plan(&g, (0.0, 0.0), (1.0, 0.0), f32::INFINITY, &mut path),
        Err(PlanError::NonFiniteInput)
    );
}

#[test]
fn start_inside_the_inflation_can_plan_out() {
    let mut g = free_grid::<200, 200>();
    for cy in 0..200 {
        set_cell(&mut g, 100, cy, CellState::Occupied);
    }
    let mut p = planner(PlannerConfig::default());
    let mut path = Path::new();
    // One cell from the wall: inside the 0.5 m inflation, yet a plan away exists.
    let r = p.plan(
        &g,
        g.cell_to_world(99, 100),
        g.cell_to_world(60, 100),
        0.0,
        &mut path,
    );
    assert!(r.is_ok(), "{r:?}");
}

/// Tolerance on the goal region's rim, metres.
const RIM_M: f32 = 1e-3;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// On random obstacle fields A* returns exactly the Dijkstra optimum (or both fail).
    #[test]
    fn astar_matches_dijkstra(
        seed_cells in prop::collection::vec((0usize..64, 0usize..64), 0..300),
        unknown in prop::collection::vec((0usize..64, 0usize..64), 0..300),
        sx in 0usize..64, sy in 0usize..64, gx in 0usize..64, gy in 0usize..64,
        radius in 0.0f32..3.0,
    ) {
        let mut g = free_grid::<64, 64>();
        for &(x, y) in &unknown { set_cell(&mut g, x, y, CellState::Unknown); }
        for &(x, y) in &seed_cells { set_cell(&mut g, x, y, CellState::Occupied); }
        let cfg = PlannerConfig::default();
        let mut p: Box<GridPlanner<64, 64>> = Box::new(GridPlanner::new(cfg));
        p.update_costmap(&g);
        let start_code = p.costmap().code(sx, sy).unwrap();
        prop_assume!(start_code < agent_fw::perception::map::COST_INSCRIBED);
        let goal = g.cell_to_world(gx, gy);
        let mut path = Path::new();
        let r = p.plan(&g, g.cell_to_world(sx, sy), goal, radius, &mut path);
        // A cell centre on the region's rim (to float rounding) may count on
        // either side: the cost must lie between the references for a region
        // a hair larger and a hair smaller.
        let lo = reference_cost(p.costmap(), &cfg, (sx, sy), goal, radius + RIM_M);
        let hi = reference_cost(p.costmap(), &cfg, (sx, sy), goal, (radius - RIM_M).max(0.0));
        match (r, lo, hi) {
            (Ok(r), Some(lo), hi) => {
                let c = f64::from(r.cost_m);
                prop_assert!(c >= lo - 1e-3 * (1.0 + lo), "{c} below the optimum {lo}");
                if let Some(hi) = hi {
                    prop_assert!(c <= hi + 1e-3 * (1.0 + hi), "{c} above the optimum {hi}");
                }
                prop_assert!(!path.is_empty());
            }
            (Err(PlanError::NoPath), _, None) => {}
            (r, lo, hi) => prop_assert!(false, "planner {r:?}, reference {lo:?}..{hi:?}"),
        }
    }
}
