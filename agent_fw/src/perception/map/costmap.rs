//! The inflated traversal-cost layer derived from the occupancy grid: one `u8` code per
//! cell (Nav2's convention), read by the grid planner and by MPPI's obstacle critic.
//!
//! Occupied cells are [`COST_LETHAL`]; cells within the vehicle's inflation radius of one
//! are [`COST_INSCRIBED`] (the footprint would touch the obstacle); cells up to the halo
//! radius get a cost falling linearly from [`COST_HALO_MAX`] to 1; unknown cells are
//! [`COST_UNKNOWN`]; free cells [`COST_FREE`]. Rebuilding is skipped when neither the grid
//! revision nor the configuration changed.

use super::{FREE_THRESHOLD, GRID_RESOLUTION_M, OCCUPIED_THRESHOLD, OccupancyGrid};

pub const COST_FREE: u8 = 0;
/// Highest graded (halo) cost; graded costs are 1..=COST_HALO_MAX.
pub const COST_HALO_MAX: u8 = 252;
/// Within the inflation radius of an obstacle: the footprint collides.
pub const COST_INSCRIBED: u8 = 253;
/// The cell itself is occupied.
pub const COST_LETHAL: u8 = 254;
/// Never observed (or inconclusive).
pub const COST_UNKNOWN: u8 = 255;
/// Largest inflation/halo reach in cells (radii are clamped to it; bounds the kernel).
pub const MAX_INFLATION_CELLS: usize = 12;
const KERNEL_DIM: usize = 2 * MAX_INFLATION_CELLS + 1;

/// Footprint inflation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CostConfig {
    /// Cells whose centre is within this distance of an occupied cell's centre are
    /// [`COST_INSCRIBED`] (the vehicle's inscribed radius plus a safety margin).
    pub inflation_radius_m: f32,
    /// Graded cost reaches out to this distance (≤ inflation radius: no halo).
    pub halo_radius_m: f32,
}

impl Default for CostConfig {
    fn default() -> Self {
        CostConfig {
            inflation_radius_m: 0.5,
            halo_radius_m: 1.0,
        }
    }
}

/// The cost layer, same window as the grid it was built from. RAM: `W × H + 640` bytes.
#[derive(Clone)]
pub struct CostMap<const W: usize, const H: usize> {
    cells: [[u8; W]; H],
    origin: (i32, i32),
    built_from: Option<(u32, (i32, i32))>,
    cfg: CostConfig,
    kernel: [[u8; KERNEL_DIM]; KERNEL_DIM],
    kernel_reach: usize,
}

impl<const W: usize, const H: usize> Default for CostMap<W, H> {
    fn default() -> Self {
        Self::new(CostConfig::default())
    }
}

impl<const W: usize, const H: usize> CostMap<W, H> {
    /// An all-unknown layer; built on the first [`CostMap::rebuild`].
    pub fn new(cfg: CostConfig) -> Self {
        let mut m = CostMap {
            cells: [[COST_UNKNOWN; W]; H],
            origin: (0, 0),
            built_from: None,
            cfg,
            kernel: [[0; KERNEL_DIM]; KERNEL_DIM],
            kernel_reach: 0,
        };
        m.set_config(cfg);
        m
    }

    pub fn config(&self) -> CostConfig {
        self.cfg
    }

    /// Changes the inflation (forces the next rebuild). Non-finite radii count as 0.
    pub fn set_config(&mut self, cfg: CostConfig) {
        let fin = |v: f32| if v.is_finite() { v.max(0.0) } else { 0.0 };
        let infl = fin(cfg.inflation_radius_m);
        let halo = fin(cfg.halo_radius_m).max(infl);
        self.cfg = CostConfig {
            inflation_radius_m: infl,
            halo_radius_m: halo,
        };
        let reach_cells = libm::ceilf(halo / GRID_RESOLUTION_M) as usize;
        self.kernel_reach = reach_cells.min(MAX_INFLATION_CELLS);
        let r = MAX_INFLATION_CELLS as i32;
        for (ky, row) in self.kernel.iter_mut().enumerate() {
            for (kx, k) in row.iter_mut().enumerate() {
                let d = libm::hypotf((kx as i32 - r) as f32, (ky as i32 - r) as f32)
                    * GRID_RESOLUTION_M;
                *k = if d <= infl + 1e-4 {
                    COST_INSCRIBED
                } else if d < halo {
                    let frac = (halo - d) / (halo - infl);
                    (libm::roundf(frac * f32::from(COST_HALO_MAX)) as u8).clamp(1, COST_HALO_MAX)
                } else {
                    COST_FREE
                };
            }
        }
        self.built_from = None;
    }

    /// Brings the layer up to date with `grid` (no work if it is unchanged).
    ///
    /// Pass 1 stamps the inflation kernel (max) around every occupied cell on an
    /// obstacle's boundary into a zeroed layer; pass 2 folds in the cell states (occupied
    /// → lethal; unknown stays unknown unless inscribed; free takes the inflation).
    pub fn rebuild(&mut self, grid: &OccupancyGrid<W, H>) {
        let stamp = (grid.revision(), grid.origin_cell());
        if self.built_from == Some(stamp) {
            return;
        }
        self.origin = grid.origin_cell();
        let rows = grid.rows();
        for row in self.cells.iter_mut() {
            row.fill(COST_FREE);
        }
        if self.kernel_reach > 0 {
            for (cy, grow) in rows.iter().enumerate() {
                // Most rows have few occupied cells: skip them in one vectorised test.
                if grow.iter().all(|&lo| lo < OCCUPIED_THRESHOLD) {
                    continue;
                }
                for (cx, &lo) in grow.iter().enumerate() {
                    if lo >= OCCUPIED_THRESHOLD && is_boundary(rows, cx, cy) {
                        self.stamp(cx, cy);
                    }
                }
            }
        }
        for (row, grow) in self.cells.iter_mut().zip(rows.iter()) {
            for (c, &lo) in row.iter_mut().zip(grow.iter()) {
                *c = if lo >= OCCUPIED_THRESHOLD {
                    COST_LETHAL
                } else if lo <= FREE_THRESHOLD || *c == COST_INSCRIBED {
                    *c
                } else {
                    COST_UNKNOWN
                };
            }
        }
        self.built_from = Some(stamp);
    }

    /// Max-stamps the inflation kernel centred on `(cx, cy)` (row slices: vectorised).
    fn stamp(&mut self, cx: usize, cy: usize) {
        let r = self.kernel_reach;
        let x0 = cx.saturating_sub(r);
        let y0 = cy.saturating_sub(r);
        let x1 = (cx + r).min(W.saturating_sub(1));
        let y1 = (cy + r).min(H.saturating_sub(1));
        if x1 < x0 {
            return;
        }
        let n = x1 - x0 + 1;
        let kx0 = x0 + MAX_INFLATION_CELLS - cx;
        for y in y0..=y1 {
            let ky = y + MAX_INFLATION_CELLS - cy;
            let dst = self
                .cells
                .get_mut(y)
                .and_then(|row| row.get_mut(x0..x0 + n));
            let src = self.kernel.get(ky).and_then(|k| k.get(kx0..kx0 + n));
            if let (Some(dst), Some(src)) = (dst, src) {
                for (d, &k) in dst.iter_mut().zip(src.iter()) {
                    *d = (*d).max(k);
                }
            }
        }
    }

    /// Every cell's code, row after row (`cy * W + cx`): for callers that index the
    /// layer themselves (MPPI's batched rollout).
    #[inline]
    pub fn codes(&self) -> &[u8] {
        self.cells.as_flattened()
    }

    /// Cost code of a cell (`None` outside).
    #[inline]
    pub fn code(&self, cx: usize, cy: usize) -> Option<u8> {
        self.cells.get(cy).and_then(|row| row.get(cx)).copied()
    }

    /// Cost code at world `(x, y)`; outside the window is [`COST_UNKNOWN`].
    #[inline]
    pub fn code_at(&self, x: f32, y: f32) -> u8 {
        match self.world_to_cell(x, y) {
            Some((cx, cy)) => self.code(cx, cy).unwrap_or(COST_UNKNOWN),
            None => COST_UNKNOWN,
        }
    }

    /// Global lattice index of cell (0, 0) (same as the grid it was built from).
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

    /// The cell containing world `(x, y)`, if inside.
    #[inline]
    pub fn world_to_cell(&self, x: f32, y: f32) -> Option<(usize, usize)> {
        let (ox, oy) = self.origin_world();
        let fx = (x - ox) * super::GRID_INV_RESOLUTION;
        let fy = (y - oy) * super::GRID_INV_RESOLUTION;
        // NaN fails both comparisons; the upper bound also rejects ±inf.
        if fx >= 0.0 && fy >= 0.0 && fx < W as f32 && fy < H as f32 {
            Some((fx as usize, fy as usize))
        } else {
            None
        }
    }

    /// World coordinates of the centre of cell `(cx, cy)`.
    pub fn cell_to_world(&self, cx: usize, cy: usize) -> (f32, f32) {
        let (ox, oy) = self.origin_world();
        (
            ox + (cx as f32 + 0.5) * GRID_RESOLUTION_M,
            oy + (cy as f32 + 0.5) * GRID_RESOLUTION_M,
        )
    }

    /// Direct write (tests of the planner on hand-built cost layers).
    pub fn set_code(&mut self, cx: usize, cy: usize, code: u8) {
        if let Some(c) = self.cells.get_mut(cy).and_then(|row| row.get_mut(cx)) {
            *c = code;
        }
    }
}

fn is_occupied<const W: usize, const H: usize>(rows: &[[i8; W]; H], x: usize, y: usize) -> bool {
    rows.get(y)
        .and_then(|r| r.get(x))
        .is_some_and(|&lo| lo >= OCCUPIED_THRESHOLD)
}

/// An occupied cell with a non-occupied 4-neighbour or on the window edge (interior cells
/// of an obstacle need no stamp: their neighbours' stamps cover the same ring).
fn is_boundary<const W: usize, const H: usize>(rows: &[[i8; W]; H], x: usize, y: usize) -> bool {
    if x == 0 || y == 0 || x + 1 >= W || y + 1 >= H {
        return true;
    }
    !(is_occupied(rows, x - 1, y)
        && is_occupied(rows, x + 1, y)
        && is_occupied(rows, x, y - 1)
        && is_occupied(rows, x, y + 1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::map::CellState;

    #[test]
    fn inflation_rings() {
        let mut g: OccupancyGrid<40, 40> = OccupancyGrid::new((0.0, 0.0));
        g.set_occupied(0.1, 0.1);
        g.fill_rect((-5.0, -5.0), (-0.1, 5.0), CellState::Free);
        let mut m: CostMap<40, 40> = CostMap::new(CostConfig {
            inflation_radius_m: 0.5,
            halo_radius_m: 1.0,
        });
        m.rebuild(&g);
        let (cx, cy) = g.world_to_cell(0.1, 0.1).unwrap();
        assert_eq!(m.code(cx, cy), Some(COST_LETHAL));
        assert_eq!(m.code(cx + 2, cy), Some(COST_INSCRIBED));
        assert_eq!(m.code(cx + 3, cy), Some(COST_UNKNOWN)); // halo does not overwrite unknown
        // West of the obstacle (free in the grid): 0.5 m inscribed, 0.75 m graded (half
        // way through the halo), 1.0 m free.
        assert_eq!(m.code(cx - 2, cy), Some(COST_INSCRIBED));
        assert_eq!(m.code(cx - 3, cy), Some(126));
        assert_eq!(m.code(cx - 4, cy), Some(COST_FREE));
    }
}
