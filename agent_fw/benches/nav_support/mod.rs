//! A realistic benchmark world shared by the navigation benches: a 200 × 200 (50 m) grid,
//! free with ~80 seeded rectangular obstacles (0.5–3 m), a strip of unknown cells, and
//! the start/goal areas kept clear.
#![allow(dead_code)]

use agent_fw::perception::map::{CellState, GRID_DIM, OccupancyGrid};

pub type Grid = OccupancyGrid<GRID_DIM, GRID_DIM>;

/// Start and goal of the 40 m benchmark plan.
pub const START: (f32, f32) = (-20.0, -4.0);
pub const GOAL: (f32, f32) = (19.0, 5.0);

fn lcg(state: &mut u64) -> f32 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 40) as f32) / ((1u64 << 24) as f32)
}

pub fn world(seed: u64) -> Box<Grid> {
    let mut g: Box<Grid> = Box::new(OccupancyGrid::new((0.0, 0.0)));
    g.fill_rect((-30.0, -30.0), (30.0, 30.0), CellState::Free);
    g.fill_rect((-25.0, 15.0), (25.0, 20.0), CellState::Unknown);
    let mut s = seed;
    let mut placed = 0;
    for _ in 0..400 {
        if placed == 80 {
            break;
        }
        let x = -24.0 + 48.0 * lcg(&mut s);
        let y = -24.0 + 48.0 * lcg(&mut s);
        let w = 0.5 + 2.5 * lcg(&mut s);
        let h = 0.5 + 2.5 * lcg(&mut s);
        let near = |p: (f32, f32)| (p.0 - x).abs() < 3.0 + w && (p.1 - y).abs() < 3.0 + h;
        if near(START) || near(GOAL) {
            continue;
        }
        g.fill_rect((x, y), (x + w, y + h), CellState::Occupied);
        placed += 1;
    }
    g
}
