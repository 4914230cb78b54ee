//! Global planner for the navigation and sense primitives: A* on the local cost layer.
//!
//! 8-connected moves (no corner cutting), octile heuristic, edge cost
//! `step length × factor(destination cell)` where the factor is 1 on free cells,
//! `1 + unknown_cost` on unknown cells (optimistic: unknown is traversable),
//! `1 + halo_cost × code / 252` in the inflation halo; occupied and inscribed (inflated)
//! cells are impassable. When the start itself lies in the inscribed zone (the vehicle
//! brushed an obstacle) inscribed cells become passable at `1 + inscribed_escape_cost`
//! so the robot can plan its way out; occupied cells never are.
//!
//! The goal is a region: any cell whose centre is within `radius` of the goal (and the
//! goal's own cell). If the goal lies outside the grid window, the planner plans to an
//! intermediate subgoal instead: the point where the segment start → goal leaves the
//! window (half a cell inside), with a region radius of at least [`SUBGOAL_RADIUS_M`];
//! [`PlanResult::goal_in_grid`] is then false and the caller re-plans as the window rolls.
//!
//! All scratch (g-costs, parents, closed flags, open list, cost layer) lives in the
//! planner, sized by the const generics: RAM ≈ `W·H·6` bytes (g-cost f32, flags u8, cost
//! layer u8) + `OPEN·8` + 1 KiB — 307 264 B for the default 200 × 200 with 8192 entries.

mod path;

use heapless::binary_heap::{BinaryHeap, Min};

use crate::perception::map::{
    COST_FREE, COST_HALO_MAX, COST_INSCRIBED, COST_LETHAL, COST_UNKNOWN, CostConfig, CostMap,
    GRID_RESOLUTION_M, OccupancyGrid,
};

/// Default open-list capacity (entries of 8 bytes: 64 KiB).
pub const OPEN_LIST_CAPACITY: usize = 8192;
/// Waypoints kept of a simplified path.
pub const MAX_PATH_WAYPOINTS: usize = 64;
/// A simplified path segment spans at most this many cells (bounds the line-of-sight walk).
pub const MAX_SEGMENT_CELLS: i32 = 40;
/// Region radius used for an out-of-grid goal's subgoal, metres.
pub const SUBGOAL_RADIUS_M: f32 = 2.0;

/// A point in the local ENU frame, metres.
pub type Waypoint = (f32, f32);
/// A simplified path: start cell centre, corners, end cell centre.
pub type Path = heapless::Vec<Waypoint, MAX_PATH_WAYPOINTS>;

/// Planner cost model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerConfig {
    /// Footprint inflation of the cost layer.
    pub cost: CostConfig,
    /// Extra cost factor for an unknown cell.
    pub unknown_cost: f32,
    /// Extra cost factor at the inner edge of the halo (falls linearly to 0 at its edge).
    pub halo_cost: f32,
    /// Extra cost factor of an inscribed cell when escaping from one.
    pub inscribed_escape_cost: f32,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            cost: CostConfig::default(),
            unknown_cost: 0.05,
            halo_cost: 0.5,
            inscribed_escape_cost: 4.0,
        }
    }
}

/// Why a plan failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanError {
    /// A start or goal coordinate or the radius is not finite.
    NonFiniteInput,
    /// The start position is outside the grid window.
    StartOutsideGrid,
    /// No cell of the goal region is reachable.
    NoPath,
    /// The open list reached its capacity (the search was abandoned).
    OpenListFull { capacity: usize },
}

impl core::fmt::Display for PlanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlanError::NonFiniteInput => f.write_str("grid plan: start, goal or radius not finite"),
            PlanError::StartOutsideGrid => f.write_str("grid plan: start outside the grid window"),
            PlanError::NoPath => f.write_str("grid plan: no path to the goal region"),
            PlanError::OpenListFull { capacity } => {
                write!(f, "grid plan: open list full ({capacity} entries)")
            }
        }
    }
}

/// A successful plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanResult {
    /// Path cost in metres (length weighted by the cell factors).
    pub cost_m: f32,
    /// False when the goal was outside the window and a subgoal was planned to.
    pub goal_in_grid: bool,
    /// Centre of the cell where the path ends (in the goal region or subgoal region).
    pub end: Waypoint,
    /// Cells expanded (closed) by the search.
    pub expanded: u32,
    /// The simplified path did not fit [`MAX_PATH_WAYPOINTS`]; it ends early.
    pub truncated: bool,
}

const FLAG_DIR_MASK: u8 = 0b0000_0111;
const FLAG_HAS_PARENT: u8 = 0b0000_1000;
const FLAG_SEEN: u8 = 0b0001_0000;
const FLAG_CLOSED: u8 = 0b0010_0000;
const SQRT2: f32 = core::f32::consts::SQRT_2;
/// Neighbour offsets; index = direction code (diagonals odd).
const DIRS: [(i32, i32); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];
/// Octile distance ≤ this × Euclidean distance (worst at 22.5°).
const OCTILE_OVER_EUCLID: f32 = 1.082_393;

/// A* over a `W × H` window with an open list of `OPEN` entries. Owns all its scratch.
pub struct GridPlanner<const W: usize, const H: usize, const OPEN: usize = OPEN_LIST_CAPACITY> {
    cfg: PlannerConfig,
    costmap: CostMap<W, H>,
    g: [[f32; W]; H],
    flags: [[u8; W]; H],
    open: BinaryHeap<u64, Min, OPEN>,
    /// Cost factor per code; infinite = impassable (index by code).
    factor: [f32; 256],
}

impl<const W: usize, const H: usize, const OPEN: usize> GridPlanner<W, H, OPEN> {
    pub fn new(cfg: PlannerConfig) -> Self {
        let mut p = GridPlanner {
            cfg,
            costmap: CostMap::new(cfg.cost),
            g: [[0.0; W]; H],
            flags: [[0; W]; H],
            open: BinaryHeap::new(),
            factor: [1.0; 256],
        };
        p.set_config(cfg);
        p
    }

    pub fn config(&self) -> PlannerConfig {
        self.cfg
    }

    /// Replaces the cost model (the cost layer is rebuilt on the next plan).
    pub fn set_config(&mut self, cfg: PlannerConfig) {
        let fin = |v: f32| if v.is_finite() { v.max(0.0) } else { 0.0 };
        self.cfg = cfg;
        self.costmap.set_config(cfg.cost);
        for (code, f) in self.factor.iter_mut().enumerate() {
            let code = code as u8;
            *f = match code {
                COST_FREE => 1.0,
                COST_UNKNOWN => 1.0 + fin(cfg.unknown_cost),
                COST_INSCRIBED => 1.0 + fin(cfg.inscribed_escape_cost),
                COST_LETHAL => f32::INFINITY,
                c => 1.0 + fin(cfg.halo_cost) * f32::from(c) / f32::from(COST_HALO_MAX),
            };
        }
    }

    /// The cost layer of the last [`GridPlanner::update_costmap`] / plan (MPPI reads it).
    pub fn costmap(&self) -> &CostMap<W, H> {
        &self.costmap
    }

    /// Mutable cost layer (tests: hand-built cost codes; call plans with `plan_on_costmap`).
    pub fn costmap_mut(&mut self) -> &mut CostMap<W, H> {
        &mut self.costmap
    }

    /// Rebuilds the cost layer from `grid` if it changed.
    pub fn update_costmap(&mut self, grid: &OccupancyGrid<W, H>) {
        self.costmap.rebuild(grid);
    }

    /// Updates the cost layer from `grid`, then plans (see [`GridPlanner::plan_on_costmap`]).
    pub fn plan(
        &mut self,
        grid: &OccupancyGrid<W, H>,
        start: Waypoint,
        goal: Waypoint,
        radius_m: f32,
        path: &mut Path,
    ) -> Result<PlanResult, PlanError> {
        self.update_costmap(grid);
        self.plan_on_costmap(start, goal, radius_m, path)
    }

    /// Plans on the current cost layer from `start` to the region of `radius_m` around
    /// `goal`; on success `path` holds the simplified path (start first).
    pub fn plan_on_costmap(
        &mut self,
        start: Waypoint,
        goal: Waypoint,
        radius_m: f32,
        path: &mut Path,
    ) -> Result<PlanResult, PlanError> {
        path.clear();
        let inputs = [start.0, start.1, goal.0, goal.1, radius_m];
        if inputs.iter().any(|v| !v.is_finite()) {
            return Err(PlanError::NonFiniteInput);
        }
        let radius = radius_m.max(0.0);
        let s = self
            .costmap
            .world_to_cell(start.0, start.1)
            .ok_or(PlanError::StartOutsideGrid)?;
        let (target, radius, goal_in_grid) = match self.costmap.world_to_cell(goal.0, goal.1) {
            Some(_) => (goal, radius, true),
            None => (
                self.subgoal(start, goal),
                radius.max(SUBGOAL_RADIUS_M),
                false,
            ),
        };
        let (end, cost, expanded) = self.search(s, target, radius)?;
        let truncated = path::simplify(self, s, end, path);
        Ok(PlanResult {
            cost_m: cost,
            goal_in_grid,
            end: self.costmap.cell_to_world(end.0, end.1),
            expanded,
            truncated,
        })
    }

    /// Where the segment `start → goal` leaves the window of cell centres (Liang–Barsky).
    fn subgoal(&self, start: Waypoint, goal: Waypoint) -> Waypoint {
        let (ox, oy) = self.costmap.origin_world();
        let half = 0.5 * GRID_RESOLUTION_M;
        let lo = (ox + half, oy + half);
        let hi = (
            ox + (W as f32 - 0.5) * GRID_RESOLUTION_M,
            oy + (H as f32 - 0.5) * GRID_RESOLUTION_M,
        );
        let d = (goal.0 - start.0, goal.1 - start.1);
        let mut t_max: f32 = 1.0;
        for (p, dp, l, h) in [(start.0, d.0, lo.0, hi.0), (start.1, d.1, lo.1, hi.1)] {
            if dp > 0.0 {
                t_max = t_max.min((h - p) / dp);
            } else if dp < 0.0 {
                t_max = t_max.min((l - p) / dp);
            }
        }
        let t = t_max.clamp(0.0, 1.0);
        (start.0 + t * d.0, start.1 + t * d.1)
    }

    fn passable(&self, code: u8, escape: bool) -> bool {
        code != COST_LETHAL && (escape || code != COST_INSCRIBED)
    }

    fn code(&self, x: i32, y: i32) -> Option<u8> {
        if x < 0 || y < 0 {
            return None;
        }
        self.costmap.code(x as usize, y as usize)
    }

    /// Runs A*; returns the end cell, its cost and the number of expansions.
    fn search(
        &mut self,
        s: (usize, usize),
        goal: Waypoint,
        radius: f32,
    ) -> Result<((usize, usize), f32, u32), PlanError> {
        for row in self.flags.iter_mut() {
            row.fill(0);
        }
        self.open.clear();
        let start_code = self.costmap.code(s.0, s.1).unwrap_or(COST_UNKNOWN);
        let escape = start_code == COST_INSCRIBED || start_code == COST_LETHAL;
        let (ox, oy) = self.costmap.origin_world();
        // Goal in continuous cell units (cell centres at integer + 0.5).
        let gx = (goal.0 - ox) / GRID_RESOLUTION_M - 0.5;
        let gy = (goal.1 - oy) / GRID_RESOLUTION_M - 0.5;
        let goal_cell = self.costmap.world_to_cell(goal.0, goal.1);
        let r_cells = radius / GRID_RESOLUTION_M;
        let r2 = r_cells * r_cells;
        let h_slack = r_cells * OCTILE_OVER_EUCLID;
        let res = GRID_RESOLUTION_M;
        let heuristic = |x: usize, y: usize| -> f32 {
            let dx = (x as f32 - gx).abs();
            let dy = (y as f32 - gy).abs();
            let (mx, mn) = if dx > dy { (dx, dy) } else { (dy, dx) };
            ((mx + (SQRT2 - 1.0) * mn) - h_slack).max(0.0) * res
        };
        let in_region = |x: usize, y: usize| -> bool {
            let dx = x as f32 - gx;
            let dy = y as f32 - gy;
            dx * dx + dy * dy <= r2 + 1e-6 || goal_cell == Some((x, y))
        };

        self.g[s.1][s.0] = 0.0;
        self.flags[s.1][s.0] = FLAG_SEEN;
        self.push(heuristic(s.0, s.1), s)?;
        let max_iterations = 8 * W * H + 1;
        let mut expanded = 0u32;
        for _ in 0..max_iterations {
            let Some(key) = self.open.pop() else {
                return Err(PlanError::NoPath);
            };
            let idx = (key & 0xFFFF_FFFF) as usize;
            let (cx, cy) = (idx % W, idx / W);
            let Some(fl) = self.flags.get(cy).and_then(|r| r.get(cx)).copied() else {
                continue;
            };
            if fl & FLAG_CLOSED != 0 {
                continue; // stale duplicate
            }
            self.flags[cy][cx] = fl | FLAG_CLOSED;
            expanded += 1;
            let gc = self.g[cy][cx];
            if in_region(cx, cy) {
                return Ok(((cx, cy), gc, expanded));
            }
            for (dir, &(dx, dy)) in DIRS.iter().enumerate() {
                let (nx, ny) = (cx as i32 + dx, cy as i32 + dy);
                let Some(code) = self.code(nx, ny) else {
                    continue;
                };
                if !self.passable(code, escape) {
                    continue;
                }
                let diagonal = dir % 2 == 1;
                if diagonal {
                    let side_a = self.code(cx as i32 + dx, cy as i32).unwrap_or(COST_LETHAL);
                    let side_b = self.code(cx as i32, cy as i32 + dy).unwrap_or(COST_LETHAL);
                    if !self.passable(side_a, escape) || !self.passable(side_b, escape) {
                        continue; // no corner cutting
                    }
                }
                let (nxu, nyu) = (nx as usize, ny as usize);
                let step = if diagonal { res * SQRT2 } else { res };
                let ng = gc + step * self.factor[usize::from(code)];
                let nfl = self.flags[nyu][nxu];
                if nfl & FLAG_CLOSED != 0 || (nfl & FLAG_SEEN != 0 && self.g[nyu][nxu] <= ng) {
                    continue;
                }
                self.g[nyu][nxu] = ng;
                self.flags[nyu][nxu] = FLAG_SEEN | FLAG_HAS_PARENT | (((dir as u8) + 4) % 8);
                self.push(ng + heuristic(nxu, nyu), (nxu, nyu))?;
            }
        }
        Err(PlanError::NoPath)
    }

    fn push(&mut self, f: f32, (x, y): (usize, usize)) -> Result<(), PlanError> {
        // f ≥ 0 and finite: its IEEE bits order like the value.
        let key = (u64::from(f.max(0.0).to_bits()) << 32) | (y * W + x) as u64;
        self.open
            .push(key)
            .map_err(|_| PlanError::OpenListFull { capacity: OPEN })
    }

    /// Parent direction of a cell (towards the start), if any.
    fn parent_dir(&self, x: usize, y: usize) -> Option<u8> {
        let fl = self.flags.get(y).and_then(|r| r.get(x)).copied()?;
        (fl & FLAG_HAS_PARENT != 0).then_some(fl & FLAG_DIR_MASK)
    }

    fn set_link(&mut self, x: usize, y: usize, dir: Option<u8>) {
        if let Some(fl) = self.flags.get_mut(y).and_then(|r| r.get_mut(x)) {
            *fl &= !(FLAG_HAS_PARENT | FLAG_DIR_MASK);
            if let Some(d) = dir {
                *fl |= FLAG_HAS_PARENT | (d & FLAG_DIR_MASK);
            }
        }
    }
}

/// Cell reached by moving one step in direction `dir` (`None` off the grid).
fn step_cell<const W: usize, const H: usize>(
    x: usize,
    y: usize,
    dir: u8,
) -> Option<(usize, usize)> {
    let (dx, dy) = DIRS[usize::from(dir & FLAG_DIR_MASK)];
    let nx = x as i32 + dx;
    let ny = y as i32 + dy;
    (nx >= 0 && ny >= 0 && (nx as usize) < W && (ny as usize) < H)
        .then_some((nx as usize, ny as usize))
}
