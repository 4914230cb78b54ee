//! The navigation primitive and the bundle the executor drives.
//!
//! [`Navigator`]: grid plan on the local cost layer (re-planned every
//! `replan_period_ms`, or at once when the path ahead becomes blocked), MPPI tracking
//! toward a carrot along the path (`lookahead_m`, or beyond the MPPI horizon's reach at
//! the current speed if that is further: [`carrot_distance`]), and the failure monitors — no path after
//! `no_path_limit` consecutive attempts → `NoPath`; less than `stall_distance_m` of motion
//! for `stall_timeout_ms` while outside the goal region → `Stalled`; the whole attempt
//! longer than `attempt_timeout_ms` (or `attempt_time_slack` × the straight drive at top
//! speed, if longer) → `Timeout`. Inside the goal region → `Reached`.
//! A terminal status is sticky until the next start.
//!
//! [`NavStack`]: occupancy grid + grid planner + navigator + sense configuration,
//! implementing [`Primitives`]. The grid is exposed (`grid_mut`) so the estimator side can
//! insert scans; `nav_step` and `sense` also recentre the rolling window on the pose.

use shared_msgs::Enu;

use crate::nav::gridplan::{
    GridPlanner, OPEN_LIST_CAPACITY, Path, PlanResult, PlannerConfig, Waypoint,
};
use crate::nav::limits::VehicleLimits;
use crate::nav::mppi::{MPPI_HORIZON, MPPI_SAMPLES, Mppi, MppiConfig, MppiOutput, project};
use crate::nav::sense::{SenseConfig, SenseOutcome, sense_edge};
use crate::perception::map::raycast::line_clear;
use crate::perception::map::{
    COST_INSCRIBED, COST_LETHAL, COST_UNKNOWN, CostMap, GRID_DIM, GRID_RESOLUTION_M, OccupancyGrid,
};
use crate::primitives::Primitives;
use crate::types::{MotorCommand, NavFailure, NavStatus, Pose};

/// Navigator monitors and re-planning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavConfig {
    pub replan_period_ms: u64,
    pub stall_timeout_ms: u64,
    pub stall_distance_m: f32,
    /// Shortest time limit of one attempt, ms.
    pub attempt_timeout_ms: u64,
    /// The limit grows with the distance: at least this many times the straight-line
    /// drive at top speed (a slow heavy vehicle on a long edge needs minutes).
    pub attempt_time_slack: f32,
    /// Consecutive failed plans before `Failed(NoPath)` (at least 1).
    pub no_path_limit: u8,
    /// Shortest carrot distance along the path for MPPI's goal critic, m. The carrot is
    /// further out while the vehicle drives faster ([`carrot_distance`]).
    pub lookahead_m: f32,
}

impl Default for NavConfig {
    fn default() -> Self {
        NavConfig {
            replan_period_ms: 1000,
            stall_timeout_ms: 8000,
            stall_distance_m: 0.3,
            attempt_timeout_ms: 180_000,
            attempt_time_slack: 3.0,
            no_path_limit: 3,
            lookahead_m: 3.0,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum NavState {
    Idle,
    Active {
        goal: Waypoint,
        radius: f32,
        started_ms: u64,
        timeout_ms: u64,
    },
    Done(NavStatus),
}

/// Grid plan + MPPI tracking + failure monitors for one goal at a time.
pub struct Navigator<const K: usize = MPPI_SAMPLES, const T: usize = MPPI_HORIZON> {
    cfg: NavConfig,
    /// Top speed, for the attempt time limit.
    max_v: f32,
    mppi: Mppi<K, T>,
    state: NavState,
    path: Path,
    last_plan_ms: Option<u64>,
    last_plan: Option<PlanResult>,
    failed_plans: u8,
    stall_anchor: (Waypoint, u64),
    last_step_ms: Option<u64>,
    last_cmd: MotorCommand,
    last_output: Option<MppiOutput>,
}

fn finite_pose(p: &Pose) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.yaw.is_finite()
}

impl<const K: usize, const T: usize> Navigator<K, T> {
    pub fn new(cfg: NavConfig, mppi: MppiConfig, limits: VehicleLimits) -> Self {
        Navigator {
            cfg,
            max_v: limits.max_v,
            mppi: Mppi::new(mppi, limits),
            state: NavState::Idle,
            path: Path::new(),
            last_plan_ms: None,
            last_plan: None,
            failed_plans: 0,
            stall_anchor: ((0.0, 0.0), 0),
            last_step_ms: None,
            last_cmd: MotorCommand::STOP,
            last_output: None,
        }
    }

    /// The time limit of an attempt from `pose` to `goal`, ms.
    fn attempt_timeout(&self, pose: &Pose, goal: Waypoint) -> u64 {
        let d = libm::hypotf(goal.0 - pose.x, goal.1 - pose.y);
        let drive_s = d / self.max_v.max(0.01) * self.cfg.attempt_time_slack;
        let drive_ms = if drive_s.is_finite() {
            (drive_s.clamp(0.0, 1.0e7) * 1000.0) as u64
        } else {
            0
        };
        self.cfg.attempt_timeout_ms.max(drive_ms)
    }

    /// Begins navigating to the region of `radius_m` around `goal` (replaces any goal).
    pub fn start(&mut self, now_ms: u64, pose: &Pose, goal: Waypoint, radius_m: f32) {
        self.mppi.reset();
        self.path.clear();
        self.last_plan_ms = None;
        self.last_plan = None;
        self.failed_plans = 0;
        self.stall_anchor = ((pose.x, pose.y), now_ms);
        self.last_step_ms = None;
        self.last_output = None;
        let radius = if radius_m.is_finite() {
            radius_m.max(0.0)
        } else {
            0.0
        };
        self.state = NavState::Active {
            goal,
            radius,
            started_ms: now_ms,
            timeout_ms: self.attempt_timeout(pose, goal),
        };
    }

    /// Abandons the goal; the next step commands a stop.
    pub fn cancel(&mut self) {
        self.state = NavState::Idle;
        self.path.clear();
        self.last_cmd = MotorCommand::STOP;
    }

    /// Driving toward a goal (not idle, not finished)?
    pub fn is_active(&self) -> bool {
        matches!(self.state, NavState::Active { .. })
    }

    /// The current simplified path (start first).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The last successful plan.
    pub fn last_plan(&self) -> Option<PlanResult> {
        self.last_plan
    }

    /// The last MPPI output (e.g. `all_blocked` for telemetry).
    pub fn last_mppi(&self) -> Option<MppiOutput> {
        self.last_output
    }

    /// The last command issued (used as MPPI's current velocity).
    pub fn last_command(&self) -> MotorCommand {
        self.last_cmd
    }

    pub fn config(&self) -> &NavConfig {
        &self.cfg
    }

    fn finish(&mut self, status: NavStatus) -> NavStatus {
        self.state = NavState::Done(status);
        self.last_cmd = MotorCommand::STOP;
        status
    }

    /// One control tick. Call once per MPPI model step; `grid` is the current map.
    pub fn step<const W: usize, const H: usize, const O: usize>(
        &mut self,
        now_ms: u64,
        pose: &Pose,
        grid: &OccupancyGrid<W, H>,
        planner: &mut GridPlanner<W, H, O>,
    ) -> NavStatus {
        let (goal, radius, started_ms, timeout_ms) = match self.state {
            NavState::Idle => return NavStatus::Driving(MotorCommand::STOP),
            NavState::Done(s) => return s,
            NavState::Active {
                goal,
                radius,
                started_ms,
                timeout_ms,
            } => (goal, radius, started_ms, timeout_ms),
        };
        if now_ms.saturating_sub(started_ms) > timeout_ms {
            return self.finish(NavStatus::Failed(NavFailure::Timeout));
        }
        if !finite_pose(pose) {
            self.last_cmd = MotorCommand::STOP;
            return NavStatus::Driving(MotorCommand::STOP);
        }
        let here = (pose.x, pose.y);
        if libm::hypotf(goal.0 - here.0, goal.1 - here.1) <= radius {
            return self.finish(NavStatus::Reached);
        }
        planner.update_costmap(grid);

        let due = self
            .last_plan_ms
            .is_none_or(|t| now_ms.saturating_sub(t) >= self.cfg.replan_period_ms);
        if self.path.is_empty() || due || path_blocked(planner.costmap(), &self.path, here) {
            self.last_plan_ms = Some(now_ms);
            match planner.plan_on_costmap(here, goal, radius, &mut self.path) {
                Ok(r) => {
                    self.failed_plans = 0;
                    self.last_plan = Some(r);
                }
                Err(_) => {
                    self.failed_plans = self.failed_plans.saturating_add(1);
                    if self.failed_plans >= self.cfg.no_path_limit.max(1) {
                        return self.finish(NavStatus::Failed(NavFailure::NoPath));
                    }
                    self.path.clear();
                    self.last_plan_ms = None; // try again next tick
                    self.last_cmd = MotorCommand::STOP;
                    return NavStatus::Driving(MotorCommand::STOP);
                }
            }
        }

        // Warm start: MPPI shifts one step per call; skip any extra elapsed steps.
        if let Some(prev) = self.last_step_ms {
            let dt_ms = (self.mppi.config().model_dt * 1000.0).max(1.0);
            let steps = (now_ms.saturating_sub(prev) as f32 / dt_ms + 0.5) as usize;
            self.mppi.skip_steps(steps.saturating_sub(1));
        }
        self.last_step_ms = Some(now_ms);
        let reach = self.mppi.reach_at_m(self.last_cmd.v);
        let lookahead = carrot_distance(self.cfg.lookahead_m, reach);
        let carrot = aim_point(planner.costmap(), &self.path, here, lookahead, goal, radius);
        let out = self
            .mppi
            .compute(pose, self.last_cmd, planner.costmap(), &self.path, carrot);
        self.last_output = Some(out);

        let (anchor, anchor_ms) = self.stall_anchor;
        if libm::hypotf(here.0 - anchor.0, here.1 - anchor.1) >= self.cfg.stall_distance_m {
            self.stall_anchor = (here, now_ms);
        } else if now_ms.saturating_sub(anchor_ms) >= self.cfg.stall_timeout_ms {
            return self.finish(NavStatus::Failed(NavFailure::Stalled));
        }
        self.last_cmd = out.cmd;
        NavStatus::Driving(out.cmd)
    }
}

/// The carrot distance as a multiple of the horizon's reach at the current speed (when
/// that is further than `lookahead_m`): the carrot lies beyond what the horizon reaches.
pub const CARROT_REACH_LEAD: f32 = 1.5;

/// The carrot distance for a controller whose horizon reaches `reach_m` at the current
/// speed: `lookahead_m`, or [`CARROT_REACH_LEAD`] × `reach_m` if that is further.
///
/// Why (issue #18): MPPI scores the state at the end of its horizon against the carrot.
/// A fixed carrot makes "end on the carrot" the best plan, i.e. a speed of carrot
/// distance / horizon whatever the vehicle could do (a 3 m carrot and a 2.8 s horizon
/// held a 2 m/s scout at ~1.1 m/s). A carrot beyond the reach at the current speed makes
/// going faster score better, so the speed grows (by up to the lead factor per horizon)
/// to the vehicle's limit on a clear path; where the robot must slow (round an obstacle,
/// a sharp turn) the carrot comes back to `lookahead_m`, so it does not aim across the
/// obstacle at a point far along the path. Near the goal the carrot is the path's end
/// ([`carrot`]), so the controller slows to end its horizon there and stops in the goal
/// region. (`carrot` sanitises a non-finite result.)
pub fn carrot_distance(lookahead_m: f32, reach_m: f32) -> f32 {
    lookahead_m.max(CARROT_REACH_LEAD * reach_m)
}

/// Where MPPI's goal critic aims: the [`carrot`], or — once the carrot is the end of a
/// path that ends inside the goal region of `radius` around `goal`, and `goal` itself
/// lies on a cell seen passable — the goal.
///
/// Why: the grid planner's path ends at the nearest cell of the goal region, i.e. on its
/// rim. Aimed at the rim, MPPI ends its horizon there and creeps up to it (distance /
/// horizon), so the robot stops on the rim and its true position, off the estimate by
/// the estimator's error, is often outside the region. Aimed at the goal, it enters the
/// region at a finite speed and the navigator's `Reached` stops it inside, short of the
/// goal (no overshoot). A goal on an obstacle or not yet seen (the inside of a bush that
/// covers the node is never seen) would pull MPPI into it: then, as for a path that ends
/// elsewhere (the window's edge), the path's end stays.
pub fn aim_point<const W: usize, const H: usize>(
    costmap: &CostMap<W, H>,
    path: &Path,
    here: Waypoint,
    lookahead: f32,
    goal: Waypoint,
    radius: f32,
) -> Waypoint {
    let c = carrot(path, here, lookahead, goal);
    let ends_in_region = path.last().is_some_and(|&end| {
        c == end && libm::hypotf(end.0 - goal.0, end.1 - goal.1) <= radius + GRID_RESOLUTION_M
    });
    let code = costmap.code_at(goal.0, goal.1);
    if ends_in_region && !matches!(code, COST_LETHAL | COST_INSCRIBED | COST_UNKNOWN) {
        goal
    } else {
        c
    }
}

/// The point `lookahead` along `path` past the robot's projection on it (the path's end
/// when it ends sooner; `goal` when the path is empty). MPPI's goal critic aims at it.
pub fn carrot(path: &Path, here: Waypoint, lookahead: f32, goal: Waypoint) -> Waypoint {
    let Some(&last) = path.last() else {
        return goal;
    };
    let mut best = (0usize, 0.0f32, f32::INFINITY);
    for (i, seg) in path.windows(2).enumerate() {
        let (t, d2) = project(seg[0], seg[1], here);
        if d2 < best.2 {
            best = (i, t, d2);
        }
    }
    let mut left = if lookahead.is_finite() {
        lookahead.max(0.0)
    } else {
        0.0
    };
    let mut t = best.1;
    for seg in path.windows(2).skip(best.0) {
        let (a, b) = (seg[0], seg[1]);
        let len = libm::hypotf(b.0 - a.0, b.1 - a.1);
        let rest = (1.0 - t) * len;
        if rest >= left && len > 1e-6 {
            let u = t + left / len;
            return (a.0 + u * (b.0 - a.0), a.1 + u * (b.1 - a.1));
        }
        left -= rest;
        t = 0.0;
    }
    last
}

/// Does the path ahead of the robot (from its projection on) cross an impassable cell?
fn path_blocked<const W: usize, const H: usize>(
    costmap: &CostMap<W, H>,
    path: &Path,
    here: Waypoint,
) -> bool {
    if path.len() < 2 {
        return false;
    }
    let here_code = costmap.code_at(here.0, here.1);
    let escape = here_code == COST_INSCRIBED || here_code == COST_LETHAL;
    let pass = |x: usize, y: usize| {
        costmap
            .code(x, y)
            .is_some_and(|c| c != COST_LETHAL && (escape || c != COST_INSCRIBED))
    };
    let mut best = (0usize, f32::INFINITY);
    for (i, seg) in path.windows(2).enumerate() {
        let (_, d2) = project(seg[0], seg[1], here);
        if d2 < best.1 {
            best = (i, d2);
        }
    }
    let cell = |p: Waypoint| {
        costmap
            .world_to_cell(p.0, p.1)
            .map(|(x, y)| (x as i32, y as i32))
    };
    let mut from = cell(here);
    for &p in path.iter().skip(best.0 + 1) {
        let to = cell(p);
        if let (Some(a), Some(b)) = (from, to) {
            // The robot's own cell may be inside the inflation: check from the next cell on.
            if !line_clear(a, b, W as i32, H as i32, |x, y| {
                (x as i32, y as i32) == a || pass(x, y)
            }) {
                return true;
            }
        }
        from = to;
    }
    false
}

/// Everything the navigation stack needs configured.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct NavStackConfig {
    pub limits: VehicleLimits,
    pub nav: NavConfig,
    pub mppi: MppiConfig,
    pub planner: PlannerConfig,
    pub sense: SenseConfig,
}

/// Grid + planner + navigator + sense configuration: the real [`Primitives`].
/// RAM (`size_of`, defaults): 366 336 B = grid 40 012 + planner 307 264 (cost layer,
/// scratch, open list) + navigator 19 032 (MPPI 18 352) — place it in a static or a
/// `Box`, not on a small stack.
pub struct NavStack<
    const W: usize = GRID_DIM,
    const H: usize = GRID_DIM,
    const K: usize = MPPI_SAMPLES,
    const T: usize = MPPI_HORIZON,
> {
    grid: OccupancyGrid<W, H>,
    planner: GridPlanner<W, H, OPEN_LIST_CAPACITY>,
    navigator: Navigator<K, T>,
    sense_cfg: SenseConfig,
    last_sense: Option<SenseOutcome>,
}

/// The stack with the default grid (200 × 200 at 0.25 m) and MPPI (2000 × 56).
pub type DefaultNavStack = NavStack<GRID_DIM, GRID_DIM, MPPI_SAMPLES, MPPI_HORIZON>;

impl<const W: usize, const H: usize, const K: usize, const T: usize> NavStack<W, H, K, T> {
    /// A stack with an all-unknown grid centred on `centre` (ENU metres).
    pub fn new(cfg: &NavStackConfig, centre: Waypoint) -> Self {
        NavStack {
            grid: OccupancyGrid::new(centre),
            planner: GridPlanner::new(cfg.planner),
            navigator: Navigator::new(cfg.nav, cfg.mppi, cfg.limits),
            sense_cfg: cfg.sense,
            last_sense: None,
        }
    }

    pub fn grid(&self) -> &OccupancyGrid<W, H> {
        &self.grid
    }
    /// The map, for `insert_scan` / `recentre` / priming.
    pub fn grid_mut(&mut self) -> &mut OccupancyGrid<W, H> {
        &mut self.grid
    }
    pub fn planner(&self) -> &GridPlanner<W, H, OPEN_LIST_CAPACITY> {
        &self.planner
    }
    pub fn navigator(&self) -> &Navigator<K, T> {
        &self.navigator
    }
    pub fn sense_config(&self) -> &SenseConfig {
        &self.sense_cfg
    }
    /// The outcome of the last `sense` call (cost and distance, for logs and tests).
    pub fn last_sense(&self) -> Option<SenseOutcome> {
        self.last_sense
    }

    /// The sense test from `from` to `probe` on the current grid (no side effects on
    /// navigation).
    pub fn sense_at(&mut self, from: Waypoint, probe: Waypoint) -> SenseOutcome {
        let out = sense_edge(&mut self.planner, &self.grid, from, probe, &self.sense_cfg);
        self.last_sense = Some(out);
        out
    }
}

impl<const W: usize, const H: usize, const K: usize, const T: usize> Primitives
    for NavStack<W, H, K, T>
{
    fn nav_start(&mut self, now_ms: u64, pose: &Pose, goal: Enu, radius_m: f32) {
        self.grid.recentre((pose.x, pose.y));
        self.navigator
            .start(now_ms, pose, (goal.e, goal.n), radius_m);
    }

    fn nav_step(&mut self, now_ms: u64, pose: &Pose) -> NavStatus {
        self.grid.recentre((pose.x, pose.y));
        self.navigator
            .step(now_ms, pose, &self.grid, &mut self.planner)
    }

    fn nav_cancel(&mut self) {
        self.navigator.cancel();
    }

    fn sense(&mut self, pose: &Pose, probe: Enu) -> bool {
        self.grid.recentre((pose.x, pose.y));
        self.sense_at((pose.x, pose.y), (probe.e, probe.n))
            .traversable
    }
}
