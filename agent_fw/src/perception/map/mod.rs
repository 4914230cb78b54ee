//! Mapping: a rolling, fixed-size log-odds occupancy grid built from 2-D LIDAR scans.
//!
//! The grid is a `W × H` window of square cells anchored to a global integer lattice
//! (cell `(i, j)` of the lattice covers `[i·res, (i+1)·res) × [j·res, (j+1)·res)` in the
//! local ENU frame), so content stays world-anchored when [`OccupancyGrid::recentre`]
//! shifts the window under a moving robot. Cells hold clamped `i8` log-odds (scaled:
//! 10 units ≈ 1 nat); 0 means unknown. [`costmap`] derives the inflated traversal cost
//! layer the grid planner and MPPI read.

pub mod costmap;
pub(crate) mod raycast;

pub use costmap::{
    COST_FREE, COST_HALO_MAX, COST_INSCRIBED, COST_LETHAL, COST_UNKNOWN, CostConfig, CostMap,
};

use crate::types::{LidarScan, MAX_BEAMS, Pose};

/// Cells along each side of the default grid (200 × 0.25 m = 50 m square: the 20 m
/// sense reach plus the recentre margin and the inflation radius fit in every direction).
pub const GRID_DIM: usize = 200;
/// Cell edge length, metres.
pub const GRID_RESOLUTION_M: f32 = 0.25;
/// `1 / GRID_RESOLUTION_M`.
pub const GRID_INV_RESOLUTION: f32 = 1.0 / GRID_RESOLUTION_M;
/// The window is recentred when the robot is farther than this from its centre (per axis).
pub const RECENTRE_MARGIN_M: f32 = 2.5;
/// Log-odds clamp (keeps cells able to change their mind within a few scans).
pub const LOG_ODDS_MIN: i8 = -40;
pub const LOG_ODDS_MAX: i8 = 40;
/// Log-odds added at a beam's return (p ≈ 0.77).
pub const LOG_ODDS_HIT: i8 = 12;
/// Log-odds added to each cell a beam passes through (p ≈ 0.43).
pub const LOG_ODDS_MISS: i8 = -3;
/// A cell with log-odds ≥ this is occupied.
pub const OCCUPIED_THRESHOLD: i8 = 18;
/// A cell with log-odds ≤ this is free (between the two thresholds: unknown).
pub const FREE_THRESHOLD: i8 = -5;
/// Log-odds written by [`OccupancyGrid::set_occupied`] / [`OccupancyGrid::set_free`].
pub const LOG_ODDS_SET_OCCUPIED: i8 = LOG_ODDS_MAX;
pub const LOG_ODDS_SET_FREE: i8 = LOG_ODDS_MIN;
/// Beams are cast at most this far (bounds every ray loop).
pub const MAX_RAY_RANGE_M: f32 = 40.0;
/// Returns closer than this are the vehicle itself or noise and are skipped.
pub const MIN_VALID_RANGE_M: f32 = 0.05;
/// World coordinates beyond ±this (metres) are rejected as garbage.
pub const MAX_WORLD_COORD_M: f32 = 1.0e6;

/// What a cell is believed to be.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellState {
    Free,
    Unknown,
    Occupied,
}

impl CellState {
    /// Classifies a log-odds value with [`OCCUPIED_THRESHOLD`] / [`FREE_THRESHOLD`].
    pub fn of(log_odds: i8) -> CellState {
        if log_odds >= OCCUPIED_THRESHOLD {
            CellState::Occupied
        } else if log_odds <= FREE_THRESHOLD {
            CellState::Free
        } else {
            CellState::Unknown
        }
    }
}

/// The rolling log-odds occupancy grid. `cells[row][col]`, row = y (north), col = x (east).
/// RAM: `W × H` bytes plus 12 (40 012 B for the default 200 × 200).
#[derive(Clone)]
pub struct OccupancyGrid<const W: usize, const H: usize> {
    cells: [[i8; W]; H],
    /// Global lattice index of cell (0, 0) (its south-west corner is `origin × res`).
    origin: (i32, i32),
    /// Bumped on every change, so derived layers know when to rebuild.
    revision: u32,
}

/// Global lattice index of a world coordinate (`None` if not finite or absurdly far).
fn lattice_index(v: f32) -> Option<i32> {
    if !v.is_finite() || v.abs() > MAX_WORLD_COORD_M {
        return None;
    }
    Some(libm::floorf(v * GRID_INV_RESOLUTION) as i32)
}

impl<const W: usize, const H: usize> OccupancyGrid<W, H> {
    /// An all-unknown grid centred (to the nearest cell) on `centre` (ENU metres);
    /// a non-finite centre means the datum.
    pub fn new(centre: (f32, f32)) -> Self {
        let mut g = OccupancyGrid {
            cells: [[0; W]; H],
            origin: (0, 0),
            revision: 0,
        };
        g.origin = Self::origin_for(centre);
        g
    }

    fn origin_for(centre: (f32, f32)) -> (i32, i32) {
        let cx = lattice_index(centre.0).unwrap_or(0);
        let cy = lattice_index(centre.1).unwrap_or(0);
        (
            cx.saturating_sub((W / 2) as i32),
            cy.saturating_sub((H / 2) as i32),
        )
    }

    /// Cells along x (east).
    pub const fn width(&self) -> usize {
        W
    }
    /// Cells along y (north).
    pub const fn height(&self) -> usize {
        H
    }
    /// Cell edge, metres.
    pub const fn resolution(&self) -> f32 {
        GRID_RESOLUTION_M
    }
    /// Changes on every modification of the grid (wrapping counter).
    pub fn revision(&self) -> u32 {
        self.revision
    }
    /// Global lattice index of cell (0, 0).
    pub fn origin_cell(&self) -> (i32, i32) {
        self.origin
    }
    /// ENU coordinates of the south-west corner of cell (0, 0).
    pub fn origin_world(&self) -> (f32, f32) {
        (
            self.origin.0 as f32 * GRID_RESOLUTION_M,
            self.origin.1 as f32 * GRID_RESOLUTION_M,
        )
    }
    /// ENU coordinates of the window's centre.
    pub fn centre_world(&self) -> (f32, f32) {
        let (ox, oy) = self.origin_world();
        (
            ox + W as f32 * 0.5 * GRID_RESOLUTION_M,
            oy + H as f32 * 0.5 * GRID_RESOLUTION_M,
        )
    }

    /// The cell containing world point `(x, y)`, if it is inside the window.
    pub fn world_to_cell(&self, x: f32, y: f32) -> Option<(usize, usize)> {
        let gx = i64::from(lattice_index(x)?) - i64::from(self.origin.0);
        let gy = i64::from(lattice_index(y)?) - i64::from(self.origin.1);
        if gx < 0 || gy < 0 || gx >= W as i64 || gy >= H as i64 {
            return None;
        }
        Some((gx as usize, gy as usize))
    }

    /// World coordinates of the centre of cell `(cx, cy)` (no bounds check needed: pure maths).
    pub fn cell_to_world(&self, cx: usize, cy: usize) -> (f32, f32) {
        let (ox, oy) = self.origin_world();
        (
            ox + (cx as f32 + 0.5) * GRID_RESOLUTION_M,
            oy + (cy as f32 + 0.5) * GRID_RESOLUTION_M,
        )
    }

    /// All cells, `rows()[cy][cx]` (read-only: derived layers scan it).
    pub fn rows(&self) -> &[[i8; W]; H] {
        &self.cells
    }

    /// Log-odds of a cell (`None` outside the grid).
    pub fn log_odds(&self, cx: usize, cy: usize) -> Option<i8> {
        self.cells.get(cy).and_then(|row| row.get(cx)).copied()
    }

    /// Belief about a cell (`None` outside the grid).
    pub fn cell_state(&self, cx: usize, cy: usize) -> Option<CellState> {
        self.log_odds(cx, cy).map(CellState::of)
    }

    /// Belief about the cell at world `(x, y)`: outside the window is unknown.
    pub fn state_at(&self, x: f32, y: f32) -> CellState {
        self.world_to_cell(x, y)
            .and_then(|(cx, cy)| self.cell_state(cx, cy))
            .unwrap_or(CellState::Unknown)
    }

    /// Is the cell at world `(x, y)` believed occupied?
    pub fn is_occupied(&self, x: f32, y: f32) -> bool {
        self.state_at(x, y) == CellState::Occupied
    }

    /// Occupancy probability-like cost in `[0, 1]` at world `(x, y)` (0.5 outside / unknown),
    /// the logistic of the cell's log-odds.
    pub fn cost(&self, x: f32, y: f32) -> f32 {
        let lo = self
            .world_to_cell(x, y)
            .and_then(|(cx, cy)| self.log_odds(cx, cy))
            .unwrap_or(0);
        1.0 / (1.0 + libm::expf(-f32::from(lo) * 0.1))
    }

    /// Writes a cell's log-odds (clamped); out-of-grid cells are ignored. Returns whether written.
    pub fn set_log_odds(&mut self, cx: usize, cy: usize, log_odds: i8) -> bool {
        let v = log_odds.clamp(LOG_ODDS_MIN, LOG_ODDS_MAX);
        match self.cells.get_mut(cy).and_then(|row| row.get_mut(cx)) {
            Some(c) => {
                *c = v;
                self.revision = self.revision.wrapping_add(1);
                true
            }
            None => false,
        }
    }

    /// Marks the cell at world `(x, y)` surely occupied (tests, simulator priming).
    pub fn set_occupied(&mut self, x: f32, y: f32) -> bool {
        self.set_world(x, y, LOG_ODDS_SET_OCCUPIED)
    }

    /// Marks the cell at world `(x, y)` surely free.
    pub fn set_free(&mut self, x: f32, y: f32) -> bool {
        self.set_world(x, y, LOG_ODDS_SET_FREE)
    }

    fn set_world(&mut self, x: f32, y: f32, lo: i8) -> bool {
        match self.world_to_cell(x, y) {
            Some((cx, cy)) => self.set_log_odds(cx, cy, lo),
            None => false,
        }
    }

    /// Sets every cell whose centre lies in the world rectangle `[x0, x1] × [y0, y1]`.
    pub fn fill_rect(&mut self, (x0, y0): (f32, f32), (x1, y1): (f32, f32), state: CellState) {
        let lo = match state {
            CellState::Occupied => LOG_ODDS_SET_OCCUPIED,
            CellState::Free => LOG_ODDS_SET_FREE,
            CellState::Unknown => 0,
        };
        for cy in 0..H {
            for cx in 0..W {
                let (x, y) = self.cell_to_world(cx, cy);
                if x >= x0 && x <= x1 && y >= y0 && y <= y1 {
                    self.set_log_odds(cx, cy, lo);
                }
            }
        }
    }

    /// Every cell back to unknown.
    pub fn clear(&mut self) {
        self.cells = [[0; W]; H];
        self.revision = self.revision.wrapping_add(1);
    }

    /// Adds `delta` to a cell's log-odds with clamping (bounds-checked).
    fn update_cell(&mut self, cx: i32, cy: i32, delta: i8) {
        if cx < 0 || cy < 0 {
            return;
        }
        if let Some(c) = self
            .cells
            .get_mut(cy as usize)
            .and_then(|row| row.get_mut(cx as usize))
        {
            *c = c.saturating_add(delta).clamp(LOG_ODDS_MIN, LOG_ODDS_MAX);
        }
    }

    /// Ray-casts a scan taken at `pose`: every cell a beam crosses becomes more free, the
    /// cell of a return more occupied. Non-finite or ≥ `range_max` ranges are "no return"
    /// (free up to `range_max`); ranges below [`MIN_VALID_RANGE_M`] are skipped. Rays stop
    /// at the grid edge and at [`MAX_RAY_RANGE_M`]. A non-finite pose or a pose outside
    /// the window changes nothing. Returns the number of beams used.
    pub fn insert_scan(&mut self, pose: &Pose, scan: &LidarScan) -> usize {
        if !(pose.x.is_finite() && pose.y.is_finite() && pose.yaw.is_finite()) {
            return 0;
        }
        if !(scan.angle_min.is_finite() && scan.angle_increment.is_finite()) {
            return 0;
        }
        let range_max = if scan.range_max.is_finite() && scan.range_max > 0.0 {
            scan.range_max.min(MAX_RAY_RANGE_M)
        } else {
            return 0;
        };
        let Some(start) = self.world_to_cell(pose.x, pose.y) else {
            return 0;
        };
        let (ox, oy) = self.origin_world();
        let mut used = 0;
        for (i, &r) in scan.ranges.iter().enumerate().take(MAX_BEAMS) {
            let (hit, len) = if r.is_finite() && r < range_max {
                if r < MIN_VALID_RANGE_M {
                    continue;
                }
                (true, r)
            } else if r.is_nan() || r > 0.0 {
                (false, range_max)
            } else {
                continue; // -inf: garbage
            };
            let a = pose.yaw + scan.angle_min + i as f32 * scan.angle_increment;
            if !a.is_finite() {
                continue;
            }
            let (s, c) = libm::sincosf(a);
            let ex = (pose.x + len * c - ox) * GRID_INV_RESOLUTION;
            let ey = (pose.y + len * s - oy) * GRID_INV_RESOLUTION;
            let end = (libm::floorf(ex) as i32, libm::floorf(ey) as i32);
            let start_i = (start.0 as i32, start.1 as i32);
            raycast::bresenham(start_i, end, W as i32, H as i32, |cx, cy, is_end| {
                let delta = if is_end && hit {
                    LOG_ODDS_HIT
                } else {
                    LOG_ODDS_MISS
                };
                self.update_cell(cx, cy, delta);
            });
            used += 1;
        }
        if used > 0 {
            self.revision = self.revision.wrapping_add(1);
        }
        used
    }

    /// Keeps the robot near the window centre: when `centre` is more than
    /// [`RECENTRE_MARGIN_M`] from the window centre along either axis, the window is moved
    /// (by whole cells) to centre on it. Content stays world-anchored; newly exposed
    /// cells are unknown. Returns whether the window moved. Non-finite input: no change.
    pub fn recentre(&mut self, centre: (f32, f32)) -> bool {
        if lattice_index(centre.0).is_none() || lattice_index(centre.1).is_none() {
            return false;
        }
        let (wx, wy) = self.centre_world();
        if (centre.0 - wx).abs() <= RECENTRE_MARGIN_M && (centre.1 - wy).abs() <= RECENTRE_MARGIN_M
        {
            return false;
        }
        let new_origin = Self::origin_for(centre);
        let dx = i64::from(new_origin.0) - i64::from(self.origin.0);
        let dy = i64::from(new_origin.1) - i64::from(self.origin.1);
        self.shift(dx, dy);
        self.origin = new_origin;
        self.revision = self.revision.wrapping_add(1);
        true
    }

    /// Moves content so that new cell `(c, r)` holds old cell `(c + dx, r + dy)`.
    fn shift(&mut self, dx: i64, dy: i64) {
        if dx.unsigned_abs() >= W as u64 || dy.unsigned_abs() >= H as u64 {
            self.cells = [[0; W]; H];
            return;
        }
        shift_slice(&mut self.cells, dy, [0; W]);
        if dx != 0 {
            for row in self.cells.iter_mut() {
                shift_slice(row, dx, 0);
            }
        }
    }
}

/// `new[i] = old[i + d]` within the slice; exposed entries become `fill`. `|d| < len`.
fn shift_slice<T: Copy>(s: &mut [T], d: i64, fill: T) {
    let n = s.len();
    let k = d.unsigned_abs() as usize;
    if k == 0 || k >= n {
        if k >= n {
            s.fill(fill);
        }
        return;
    }
    if d > 0 {
        s.copy_within(k..n, 0);
        s[n - k..].fill(fill);
    } else {
        s.copy_within(0..n - k, k);
        s[..k].fill(fill);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_cell_round_trip() {
        let g: OccupancyGrid<40, 40> = OccupancyGrid::new((0.0, 0.0));
        let (cx, cy) = g.world_to_cell(1.1, -2.3).unwrap();
        let (x, y) = g.cell_to_world(cx, cy);
        assert!((x - 1.125).abs() < 1e-5 && (y + 2.375).abs() < 1e-5);
        assert!(g.world_to_cell(5.0, 0.0).is_none());
        assert!(g.world_to_cell(f32::NAN, 0.0).is_none());
        assert!(g.world_to_cell(f32::INFINITY, 0.0).is_none());
    }

    #[test]
    fn shift_slice_both_ways() {
        let mut a = [1, 2, 3, 4];
        shift_slice(&mut a, 1, 0);
        assert_eq!(a, [2, 3, 4, 0]);
        shift_slice(&mut a, -2, 0);
        assert_eq!(a, [0, 0, 2, 3]);
    }
}
