//! The sense primitive's test (paper III-E, DESIGN.md level 3): plan on the local grid
//! from the agent to the probe point (the executor's sense distance along the unknown
//! edge, never past the edge's `toward` point: [`crate::primitives::probe_point`]);
//! the edge is untraversable when the plan cost exceeds `detour_ratio` × the Euclidean
//! distance (exactly `detour_ratio` × is still traversable), or when no plan exists.
//! A pure function of the grid and the inputs.
//!
//! The plan cost is the grid planner's own metric (8-connected octile length weighted by
//! the cell factors; see [`crate::nav::gridplan`]). By default (the paper's rule) a cell
//! the LIDAR has not seen costs what it costs navigation: `1 + unknown_cost` with
//! [`NAV_UNSEEN_COST`] (5 %). In open free space at an angle between the axes and the
//! diagonals octile length exceeds Euclidean by up to 8.2 %, so an unobstructed, fully
//! seen edge scores at most ≈ 1.08, and one whose corridor is entirely unseen ≈ 1.14,
//! both below the 1.2 threshold.
//!
//! The pessimistic option ([`PESSIMISTIC_UNSEEN_COST`], `[sense] unseen_cost = 0.5` in
//! `agent.toml`) prices unseen cells at 1.5: a robot standing at the rim of its goal
//! region, 2.9 m short of the node, sees a barrier but not the ground behind its end,
//! and the plain rule then takes a cheap detour through unseen cells for a way past:
//! it reads the barred fig. 1 shortcut as open from there (`hil_sim`'s
//! `sense_in_world` test shows both). The price: an open edge whose corridor is more
//! than about 40 % unseen reads blocked. The simulator's robots sense from the rim, so
//! `hil_sim` sets it. If the probe lies outside the grid window the cost is the plan to
//! the window's edge plus the straight remainder (unknown: optimistic).

use crate::nav::gridplan::{GridPlanner, Path, PlannerConfig, Waypoint};
use crate::perception::map::OccupancyGrid;

/// Sense-test configuration. The probe's distance along the edge is the executor's
/// (`ExecutorConfig::sense_distance_m`): the test itself only sees the probe point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SenseConfig {
    /// Untraversable when plan cost > this × Euclidean distance.
    pub detour_ratio: f32,
    /// Extra cost factor of a cell the LIDAR has not seen, in the sense plan:
    /// [`NAV_UNSEEN_COST`] by default (the paper's rule: the plan navigation
    /// would make), [`PESSIMISTIC_UNSEEN_COST`] for a robot that senses from
    /// where it sees the corridor only in part (see the module documentation).
    pub unknown_cost: f32,
}

/// The sense plan's unseen-cell cost under the paper's rule: navigation's own
/// (`gridplan::PlannerConfig::default().unknown_cost`).
pub const NAV_UNSEEN_COST: f32 = 0.05;
/// The pessimistic option's unseen-cell cost.
pub const PESSIMISTIC_UNSEEN_COST: f32 = 0.5;

impl Default for SenseConfig {
    fn default() -> Self {
        SenseConfig {
            detour_ratio: 1.2,
            unknown_cost: NAV_UNSEEN_COST,
        }
    }
}

impl SenseConfig {
    /// The default ratio with the pessimistic unseen-cell cost.
    pub fn pessimistic() -> Self {
        SenseConfig {
            unknown_cost: PESSIMISTIC_UNSEEN_COST,
            ..Self::default()
        }
    }
}

/// What the sense test found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SenseOutcome {
    pub traversable: bool,
    /// Plan cost in metres (`None`: no plan).
    pub plan_cost: Option<f32>,
    /// Euclidean distance from the agent to the probe, metres.
    pub euclid: f32,
}

impl SenseOutcome {
    const BLOCKED: SenseOutcome = SenseOutcome {
        traversable: false,
        plan_cost: None,
        euclid: f32::NAN,
    };
}

/// Runs the sense test from `from` to `probe` on `grid` (the planner's scratch is reused;
/// its goal region is the probe's cell).
pub fn sense_edge<const W: usize, const H: usize, const O: usize>(
    planner: &mut GridPlanner<W, H, O>,
    grid: &OccupancyGrid<W, H>,
    from: Waypoint,
    probe: Waypoint,
    cfg: &SenseConfig,
) -> SenseOutcome {
    let euclid = libm::hypotf(probe.0 - from.0, probe.1 - from.1);
    if !euclid.is_finite() || !cfg.detour_ratio.is_finite() {
        return SenseOutcome::BLOCKED;
    }
    let mut path = Path::new();
    let nav_cfg = planner.config();
    planner.set_config(PlannerConfig {
        unknown_cost: cfg.unknown_cost,
        ..nav_cfg
    });
    let plan_cost = match planner.plan(grid, from, probe, 0.0, &mut path) {
        Ok(r) if r.goal_in_grid => Some(r.cost_m),
        Ok(r) => Some(r.cost_m + libm::hypotf(probe.0 - r.end.0, probe.1 - r.end.1)),
        Err(_) => None,
    };
    planner.set_config(nav_cfg);
    let traversable = plan_cost.is_some_and(|c| c <= cfg.detour_ratio * euclid + 1e-4);
    SenseOutcome {
        traversable,
        plan_cost,
        euclid,
    }
}
