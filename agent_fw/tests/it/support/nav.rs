//! Shared fixtures for the navigation tests: hand-built grids, a unicycle simulator and
//! an independent Dijkstra reference for the planner's cost model.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use agent_fw::nav::gridplan::PlannerConfig;
use agent_fw::perception::map::{
    COST_FREE, COST_HALO_MAX, COST_INSCRIBED, COST_LETHAL, COST_UNKNOWN, CellState, CostConfig,
    CostMap, GRID_RESOLUTION_M, OccupancyGrid,
};
use agent_fw::types::{MotorCommand, Pose};

/// A grid centred on the datum with every cell free.
pub fn free_grid<const W: usize, const H: usize>() -> Box<OccupancyGrid<W, H>> {
    let mut g = Box::new(OccupancyGrid::<W, H>::new((0.0, 0.0)));
    for cy in 0..H {
        for cx in 0..W {
            g.set_log_odds(cx, cy, agent_fw::perception::map::LOG_ODDS_SET_FREE);
        }
    }
    g
}

/// Sets cell `(cx, cy)` to `state`.
pub fn set_cell<const W: usize, const H: usize>(
    g: &mut OccupancyGrid<W, H>,
    cx: usize,
    cy: usize,
    state: CellState,
) {
    let lo = match state {
        CellState::Occupied => agent_fw::perception::map::LOG_ODDS_SET_OCCUPIED,
        CellState::Free => agent_fw::perception::map::LOG_ODDS_SET_FREE,
        CellState::Unknown => 0,
    };
    assert!(g.set_log_odds(cx, cy, lo));
}

/// A planner configuration whose cost is pure geometry (no inflation, no halo).
pub fn geometric_planner() -> PlannerConfig {
    PlannerConfig {
        cost: CostConfig {
            inflation_radius_m: 0.0,
            halo_radius_m: 0.0,
        },
        ..PlannerConfig::default()
    }
}

/// Exact unicycle integration of `cmd` for `dt` seconds.
pub fn integrate(p: Pose, cmd: MotorCommand, dt: f32) -> Pose {
    let yaw = p.yaw + cmd.omega * dt;
    let (x, y) = if cmd.omega.abs() < 1e-6 {
        (
            p.x + cmd.v * dt * p.yaw.cos(),
            p.y + cmd.v * dt * p.yaw.sin(),
        )
    } else {
        let r = cmd.v / cmd.omega;
        (
            p.x + r * (yaw.sin() - p.yaw.sin()),
            p.y - r * (yaw.cos() - p.yaw.cos()),
        )
    };
    Pose { x, y, yaw }
}

/// Independent Dijkstra over a cost layer with the planner's documented model (start not
/// in the inflation): cost in metres to the cheapest cell within `radius` of `goal`.
pub fn reference_cost<const W: usize, const H: usize>(
    cm: &CostMap<W, H>,
    cfg: &PlannerConfig,
    start: (usize, usize),
    goal: (f32, f32),
    radius: f32,
) -> Option<f64> {
    let factor = |c: u8| -> Option<f64> {
        match c {
            COST_FREE => Some(1.0),
            COST_UNKNOWN => Some(1.0 + f64::from(cfg.unknown_cost)),
            COST_INSCRIBED | COST_LETHAL => None,
            c => Some(1.0 + f64::from(cfg.halo_cost) * f64::from(c) / f64::from(COST_HALO_MAX)),
        }
    };
    let passable = |x: i64, y: i64| -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < W
            && (y as usize) < H
            && factor(cm.code(x as usize, y as usize).unwrap()).is_some()
    };
    let goal_cell = cm.world_to_cell(goal.0, goal.1);
    let in_region = |x: usize, y: usize| {
        let (wx, wy) = cm.cell_to_world(x, y);
        (wx - goal.0).hypot(wy - goal.1) <= radius + 1e-4 || goal_cell == Some((x, y))
    };
    let res = f64::from(GRID_RESOLUTION_M);
    let mut dist = vec![f64::INFINITY; W * H];
    let mut heap = BinaryHeap::new();
    dist[start.1 * W + start.0] = 0.0;
    heap.push(Reverse(((0.0f64).to_bits(), start.0, start.1)));
    while let Some(Reverse((bits, x, y))) = heap.pop() {
        let d = f64::from_bits(bits);
        if d > dist[y * W + x] {
            continue;
        }
        if in_region(x, y) {
            return Some(d);
        }
        for (dx, dy) in [
            (1i64, 0i64),
            (1, 1),
            (0, 1),
            (-1, 1),
            (-1, 0),
            (-1, -1),
            (0, -1),
            (1, -1),
        ] {
            let (nx, ny) = (x as i64 + dx, y as i64 + dy);
            if !passable(nx, ny) {
                continue;
            }
            let diag = dx != 0 && dy != 0;
            if diag && (!passable(x as i64 + dx, y as i64) || !passable(x as i64, y as i64 + dy)) {
                continue;
            }
            let step = if diag { res * 2f64.sqrt() } else { res };
            let f = factor(cm.code(nx as usize, ny as usize).unwrap()).unwrap();
            let nd = d + step * f;
            let i = ny as usize * W + nx as usize;
            if nd < dist[i] {
                dist[i] = nd;
                heap.push(Reverse((nd.to_bits(), nx as usize, ny as usize)));
            }
        }
    }
    None
}
