//! The MPPI update as it was before the batched, structure-of-arrays rollout (one
//! sample at a time, array-of-structs), kept as the reference the batched one is checked
//! against (`tests` below). Test-only.
//!
//! One change from the original: the noise. The original drew each sample's pairs from
//! one stream as it went and stopped at a collision, so every later sample's noise
//! depended on where the samples before it collided, which a batched rollout cannot
//! reproduce. Here, as in the batched update, the noise is drawn a block of
//! [`MPPI_LANES`] samples at a time (`NormalSource::fill_block`) and sample `k` takes
//! lane `k % MPPI_LANES` of its block.

use super::noise::NormalSource;
use super::{
    Envelope, MPPI_LANES, MppiConfig, MppiOutput, PATH_CRITIC_STRIDE, clampf, finite_or, rotate,
};
use crate::nav::gridplan::Waypoint;
use crate::nav::limits::VehicleLimits;
use crate::perception::map::{COST_INSCRIBED, COST_LETHAL, COST_UNKNOWN, CostMap};
use crate::types::{MotorCommand, Pose};

/// The controller as it was before the batched rollout (one sample at a time).
pub(super) struct RefMppi<const K: usize, const T: usize> {
    cfg: MppiConfig,
    limits: VehicleLimits,
    noise: NormalSource,
    /// The noise of the current block of `MPPI_LANES` samples (`[step][lane]`): the
    /// batched update draws it a block at a time, and sample `k` takes lane `k % L`.
    noise_v: [[f32; MPPI_LANES]; T],
    noise_w: [[f32; MPPI_LANES]; T],
    /// Nominal control sequence `[v, ω]` (warm start).
    nominal: [[f32; 2]; T],
    /// Softmax accumulator.
    acc: [[f32; 2]; T],
    /// The sample being rolled out: per step the speed it requested within the
    /// acceleration limit (before the speed limit clips it: see `rollout`) and the
    /// applied yaw rate.
    sample: [[f32; 2]; T],
    path: super::PathSamples,
}

impl<const K: usize, const T: usize> RefMppi<K, T> {
    pub fn new(cfg: MppiConfig, limits: VehicleLimits) -> Self {
        RefMppi {
            cfg,
            limits,
            noise: NormalSource::new(cfg.seed),
            noise_v: [[0.0; MPPI_LANES]; T],
            noise_w: [[0.0; MPPI_LANES]; T],
            nominal: [[0.0; 2]; T],
            acc: [[0.0; 2]; T],
            sample: [[0.0; 2]; T],
            path: super::PathSamples::new(),
        }
    }

    /// The current nominal sequence (after the last update), `[v, ω]` per step.
    pub fn nominal(&self) -> &[[f32; 2]; T] {
        &self.nominal
    }

    /// One control update from `pose` with the vehicle currently at `current` (v, ω),
    /// tracking `path` (waypoints from the grid planner) toward `goal`.
    /// Non-finite pose: stop. Non-finite current velocity counts as zero.
    pub fn compute<const W: usize, const H: usize>(
        &mut self,
        pose: &Pose,
        current: MotorCommand,
        costmap: &CostMap<W, H>,
        path: &[Waypoint],
        goal: Waypoint,
    ) -> MppiOutput {
        let u = match super::begin(
            &self.cfg,
            &self.limits,
            &mut self.nominal,
            &mut self.path,
            pose,
            current,
            costmap,
            path,
            goal,
        ) {
            Ok(u) => u,
            Err(out) => return out,
        };
        let mut softmax = super::Softmax::new(u.lambda);
        self.acc = [[0.0; 2]; T];
        for k in 0..K {
            if k % MPPI_LANES == 0 {
                let one = [1.0; MPPI_LANES];
                self.noise
                    .fill_block((&mut self.noise_v, &one), (&mut self.noise_w, &one));
            }
            let cost = self.rollout(
                k,
                (pose.x, pose.y, u.cos_yaw, u.sin_yaw),
                u.v0w0,
                &u.env,
                costmap,
                &u.lut,
                goal,
            );
            let sample = &self.sample;
            softmax.add(&mut self.acc, cost, |t| (sample[t][0], sample[t][1]));
        }
        super::settle(
            &mut self.nominal,
            &self.acc,
            &softmax,
            &u,
            &self.cfg,
            pose,
            costmap,
            goal,
        )
    }

    /// Rolls out sample `k` (the nominal itself when `k` is 0), leaving its controls
    /// in `self.sample` (speeds as requested, yaw rates as applied); returns its cost.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn rollout<const W: usize, const H: usize>(
        &mut self,
        k: usize,
        (x0, y0, c0, s0): (f32, f32, f32, f32),
        (v0, w0): (f32, f32),
        env: &Envelope,
        costmap: &CostMap<W, H>,
        lut: &[f32; 256],
        goal: Waypoint,
    ) -> f32 {
        let (ox, oy) = costmap.origin_world();
        let inv_res = crate::perception::map::GRID_INV_RESOLUTION;
        let (sv, sw) = (
            finite_or(self.cfg.v_std, 0.0).abs(),
            finite_or(self.cfg.omega_std, 0.0).abs(),
        );
        let dt = env.dt;
        let (mut x, mut y, mut c, mut s) = (x0, y0, c0, s0);
        let (mut pv, mut pw) = (v0, w0);
        let mut cost = 0.0f32;
        let mut effort = 0.0f32;
        let mut reverse = 0.0f32;
        let mut path_sum = 0.0f32;
        let mut path_n = 0u32;
        let pts = self.path.points();
        let start_cell = costmap.world_to_cell(x0, y0);
        let lethal_only = lut[usize::from(COST_INSCRIBED)].is_finite();
        for t in 0..T {
            let (ev, ew) = if k == 0 {
                (0.0, 0.0)
            } else {
                (
                    self.noise_v[t][k % MPPI_LANES],
                    self.noise_w[t][k % MPPI_LANES],
                )
            };
            let nom = self.nominal[t];
            // The average keeps the request, not the clipped speed (issue #18): at top
            // speed the applied samples can only lie at or below the limit, so their
            // average — and with it the next command — sat one acceleration step under
            // it (a heavy vehicle with a 0.025 m/s step per 50 ms cruised at 90 %).
            // Requests either side of the limit average to it; the nominal is clipped.
            let v_req = clampf(nom[0] + sv * ev, pv - env.dv, pv + env.dv);
            let v = clampf(v_req, env.min_v, env.max_v);
            let w = clampf(
                clampf(nom[1] + sw * ew, pw - env.dw, pw + env.dw),
                -env.max_omega,
                env.max_omega,
            );
            self.sample[t] = [v_req, w];
            pv = v;
            pw = w;
            (c, s) = rotate(c, s, w * dt);
            x += v * c * dt;
            y += v * s * dt;
            let fx = (x - ox) * inv_res;
            let fy = (y - oy) * inv_res;
            let code = if fx >= 0.0 && fy >= 0.0 && fx < W as f32 && fy < H as f32 {
                costmap
                    .code(fx as usize, fy as usize)
                    .unwrap_or(COST_UNKNOWN)
            } else {
                COST_UNKNOWN
            };
            let mut step_cost = lut[usize::from(code)];
            if step_cost.is_nan() && code == COST_LETHAL && lethal_only {
                // Still on the (occupied) start cell: not a collision, just costly.
                let (cx, cy) = (fx as usize, fy as usize);
                if Some((cx, cy)) == start_cell {
                    step_cost = lut[usize::from(COST_INSCRIBED)];
                }
            }
            if step_cost.is_nan() {
                // Collision: earlier is worse; the remaining steps hold the last control.
                for rest in self.sample.iter_mut().skip(t + 1) {
                    *rest = [v_req, w];
                }
                let early = 1.0 - t as f32 / T as f32;
                return self.cfg.collision_cost * (1.0 + early);
            }
            cost += step_cost;
            effort += w * w * dt;
            reverse += (-v).max(0.0) * dt;
            if !pts.is_empty() && t % PATH_CRITIC_STRIDE == PATH_CRITIC_STRIDE - 1 {
                let mut d2 = f32::INFINITY;
                for p in pts {
                    let (dx, dy) = (p.0 - x, p.1 - y);
                    d2 = d2.min(dx * dx + dy * dy);
                }
                path_sum += libm::sqrtf(d2);
                path_n += 1;
            }
        }
        let goal_d = libm::hypotf(goal.0 - x, goal.1 - y);
        cost += self.cfg.w_goal * goal_d;
        if path_n > 0 {
            cost += self.cfg.w_path * path_sum / path_n as f32;
        }
        cost + self.cfg.w_effort * effort + self.cfg.w_reverse * reverse
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::boxed::Box;

    use super::RefMppi;
    use crate::nav::gridplan::Waypoint;
    use crate::nav::limits::VehicleLimits;
    use crate::nav::mppi::{Mppi, MppiConfig, MppiOutput};
    use crate::perception::map::{CellState, CostConfig, CostMap, OccupancyGrid};
    use crate::types::{MotorCommand, Pose};

    /// Agreement asked of the batched update: the same arithmetic in the same order per
    /// sample, so in practice the outputs are bit-identical; the tolerance allows for
    /// a compiler contracting or reordering differently.
    const TOL: f32 = 1e-5;

    fn lcg(state: &mut u64) -> f32 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 40) as f32) / ((1u64 << 24) as f32)
    }

    /// A 50 m window, free, with `n` seeded boxes (none on the start), a strip of
    /// unknown cells and, with `boxed`, walls 0.9 m round the start.
    fn scene(seed: u64, n: usize, boxed: bool) -> Box<CostMap<200, 200>> {
        let mut g: Box<OccupancyGrid<200, 200>> = Box::new(OccupancyGrid::new((0.0, 0.0)));
        g.fill_rect((-30.0, -30.0), (30.0, 30.0), CellState::Free);
        g.fill_rect((-10.0, 6.0), (10.0, 8.0), CellState::Unknown);
        let mut s = seed;
        for _ in 0..n {
            let (x, y) = (-12.0 + 24.0 * lcg(&mut s), -12.0 + 24.0 * lcg(&mut s));
            let (w, h) = (0.3 + 2.0 * lcg(&mut s), 0.3 + 2.0 * lcg(&mut s));
            if x.abs() < 1.5 + w && y.abs() < 1.5 + h {
                continue;
            }
            g.fill_rect((x, y), (x + w, y + h), CellState::Occupied);
        }
        if boxed {
            // Cell centres lie at 0.125 + 0.25 k: these walls hold the rings at ±0.875 m.
            g.fill_rect((-1.0, 0.8), (1.0, 0.95), CellState::Occupied);
            g.fill_rect((-1.0, -0.95), (1.0, -0.8), CellState::Occupied);
            g.fill_rect((0.8, -1.0), (0.95, 1.0), CellState::Occupied);
            g.fill_rect((-0.95, -1.0), (-0.8, 1.0), CellState::Occupied);
        }
        let mut cm = Box::new(CostMap::new(CostConfig::default()));
        cm.rebuild(&g);
        cm
    }

    fn close(a: f32, b: f32) -> bool {
        a == b || (a - b).abs() <= TOL * (1.0 + a.abs().max(b.abs()))
    }

    fn agree(a: &MppiOutput, b: &MppiOutput) -> bool {
        a.all_blocked == b.all_blocked
            && close(a.cmd.v, b.cmd.v)
            && close(a.cmd.omega, b.cmd.omega)
            && (close(a.best_cost, b.best_cost) || a.best_cost == b.best_cost)
    }

    /// Closes the loop (unicycle at the commands) with both controllers side by side for
    /// `steps` updates; every output and nominal sequence must agree.
    fn compare<const K: usize>(
        cfg: MppiConfig,
        cm: &CostMap<200, 200>,
        start: Pose,
        v0: f32,
        path: &[Waypoint],
        goal: Waypoint,
        steps: usize,
    ) -> (usize, usize) {
        let limits = VehicleLimits::default();
        let mut new: Box<Mppi<K, 56>> = Box::new(Mppi::new(cfg, limits));
        let mut old: Box<RefMppi<K, 56>> = Box::new(RefMppi::new(cfg, limits));
        let (mut pose, mut cmd) = (start, MotorCommand { v: v0, omega: 0.0 });
        let (mut blocked, mut exact) = (0, 0);
        for step in 0..steps {
            let a = new.compute(&pose, cmd, cm, path, goal);
            let b = old.compute(&pose, cmd, cm, path, goal);
            assert!(
                agree(&a, &b),
                "K {K} step {step} at {pose:?}: batched {a:?}, reference {b:?}"
            );
            for (t, (p, q)) in new.nominal().iter().zip(old.nominal().iter()).enumerate() {
                assert!(
                    close(p[0], q[0]) && close(p[1], q[1]),
                    "K {K} step {step}: nominal[{t}] {p:?} against {q:?}"
                );
            }
            exact += usize::from(a == b);
            blocked += usize::from(a.all_blocked);
            cmd = b.cmd;
            let dt = cfg.model_dt;
            pose.yaw += cmd.omega * dt;
            pose.x += cmd.v * libm::cosf(pose.yaw) * dt;
            pose.y += cmd.v * libm::sinf(pose.yaw) * dt;
        }
        (blocked, exact)
    }

    #[test]
    fn batched_update_matches_the_one_sample_reference() {
        let path: [Waypoint; 3] = [(0.0, 0.0), (6.0, 2.0), (12.0, -3.0)];
        for seed in [1u64, 7, 0x5EED] {
            let cfg = MppiConfig {
                seed: seed.wrapping_mul(0x9E37_79B9),
                ..MppiConfig::default()
            };
            let clutter = scene(seed, 60, false);
            let start = Pose {
                x: 0.0,
                y: 0.0,
                yaw: 0.3,
            };
            // A full batch, a batch that is not a whole number of lanes, a tiny one.
            let (_, e1) = compare::<2000>(cfg, &clutter, start, 0.8, &path, (12.0, -3.0), 12);
            let (_, e2) = compare::<203>(cfg, &clutter, start, 0.0, &path, (12.0, -3.0), 40);
            let (_, e3) = compare::<5>(cfg, &clutter, start, 0.5, &[], (-8.0, 4.0), 30);
            assert!(e1 + e2 + e3 > 0, "bit-identical at least sometimes");
            // Open ground, no path: goal behind (rotation shim) then ahead.
            let open = scene(seed, 0, false);
            compare::<300>(
                cfg,
                &open,
                Pose {
                    x: 0.0,
                    y: 0.0,
                    yaw: 3.0,
                },
                0.0,
                &[],
                (10.0, 0.0),
                30,
            );
            // Boxed in at speed: every sample collides (escape), then at rest inside.
            let boxed = scene(seed, 0, true);
            let (blocked, _) = compare::<256>(
                cfg,
                &boxed,
                Pose {
                    x: 0.0,
                    y: 0.0,
                    yaw: 0.0,
                },
                1.0,
                &[],
                (5.0, 0.0),
                20,
            );
            assert!(blocked > 0, "the boxed scene exercises escape");
            // On an occupied cell (the start-cell rule).
            compare::<64>(
                cfg,
                &boxed,
                Pose {
                    x: 1.0,
                    y: 0.0,
                    yaw: 0.0,
                },
                0.0,
                &[],
                (5.0, 0.0),
                10,
            );
        }
    }
}
