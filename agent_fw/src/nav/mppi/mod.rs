//! MPPI local controller (Nav2-style) for a unicycle / skid-steer vehicle.
//!
//! Each update samples `K` control sequences of `T` steps around the warm-started nominal
//! sequence (Gaussian noise on v and ω), rolls each out through the unicycle model with
//! speed and acceleration limits, scores it with the critics (obstacle cost along the
//! rollout — a collision ends the rollout with a huge cost —, distance of the end state to
//! the goal, distance to the grid-planner path, control effort, reversing), and replaces
//! the nominal sequence by the softmax-weighted (temperature λ) average of the sampled
//! sequences — each sample's speeds as requested within the acceleration limit, before the
//! speed limit clips them (below) — clipped to the speed limits. The first control is the
//! command; the sequence is shifted one step for the
//! next update (warm start). `K × T` are const generics, so an update's work is fixed at
//! compile time: the control deadline holds by construction.
//!
//! Layout: the samples are rolled out [`MPPI_LANES`] at a time, all lanes step by step
//! together, structure of arrays (`[step][lane]`), so the per-lane loops vectorise (SSE2
//! on the default x86-64 target; `-C target-cpu=native` lets the same loops use AVX2's
//! eight lanes and FMA-free wider vectors). The noise of a block is drawn before its
//! rollout, one seeded generator per lane ([`NormalSource::fill_block`]); the heading
//! turns by a Taylor rotation (`rotate`), no `sin`/`cos` in the rollout. Per lane the
//! arithmetic is the one-sample rollout's, in the same order, and the softmax takes the
//! samples in order, so the result is that of the one-sample implementation kept in
//! `reference.rs` (checked there by a test).
//!
//! RAM: the softmax is computed in one streaming pass (running minimum, rescaled
//! accumulators, as in online softmax), so no `K × T` buffer exists: the controller holds
//! two `T × 2` f32 sequences, one `T × MPPI_LANES × 2` block (3.5 KiB), a 16 KiB noise
//! table and the path samples — `size_of::<Mppi<2000, 56>>()` ≈ 21 KiB, independent of
//! `K`.
//!
//! Escape: when every sample collides, [`escape`] tries a few fixed manoeuvres (reverse,
//! rotate in place, reverse-turn) for one second and returns the safest, and the nominal
//! sequence is reset; [`MppiOutput::all_blocked`] tells the caller.

mod escape;
mod noise;

/// What an update starts from once [`begin`] let it through.
struct Update {
    env: Envelope,
    /// The current (v, ω), clamped into the envelope.
    v0w0: (f32, f32),
    lut: [f32; 256],
    /// Softmax temperature (at least 1e-6).
    lambda: f32,
    cos_yaw: f32,
    sin_yaw: f32,
}

/// The start every update shares (the batched one and its test-only
/// reference): a non-finite pose or goal stops; the warm start shifts; the
/// turn-in-place shim may answer alone (`Err`: the output to return); else
/// the path is sampled and the rollout's constants are set.
#[allow(clippy::too_many_arguments)]
fn begin<const T: usize, const W: usize, const H: usize>(
    cfg: &MppiConfig,
    limits: &VehicleLimits,
    nominal: &mut [[f32; 2]; T],
    samples: &mut PathSamples,
    pose: &Pose,
    current: MotorCommand,
    costmap: &CostMap<W, H>,
    path: &[Waypoint],
    goal: Waypoint,
) -> Result<Update, MppiOutput> {
    let env = envelope(cfg, limits);
    let finite = [pose.x, pose.y, pose.yaw, goal.0, goal.1];
    if finite.iter().any(|v| !v.is_finite()) {
        return Err(MppiOutput {
            cmd: MotorCommand::STOP,
            all_blocked: false,
            best_cost: f32::INFINITY,
        });
    }
    let v0 = clampf(finite_or(current.v, 0.0), env.min_v, env.max_v);
    let w0 = clampf(finite_or(current.omega, 0.0), -env.max_omega, env.max_omega);
    shift_nominal(nominal);
    if let Some(cmd) = rotation_shim(cfg, pose, (v0, w0), &env, goal) {
        *nominal = [[0.0, cmd.omega]; T];
        return Err(MppiOutput {
            cmd,
            all_blocked: false,
            best_cost: 0.0,
        });
    }
    samples.sample(pose, path, env.max_v * env.dt * T as f32 + 1.0);
    let start_code = costmap.code_at(pose.x, pose.y);
    let lethal_only = start_code == COST_INSCRIBED || start_code == COST_LETHAL;
    let lambda = if cfg.temperature.is_finite() && cfg.temperature > 1e-6 {
        cfg.temperature
    } else {
        1e-6
    };
    let (sin_yaw, cos_yaw) = libm::sincosf(pose.yaw);
    Ok(Update {
        lut: obstacle_lut(cfg, lethal_only, env.dt),
        env,
        v0w0: (v0, w0),
        lambda,
        cos_yaw,
        sin_yaw,
    })
}

/// The rollouts' softmax, kept finite by rescaling the sums whenever a
/// cheaper rollout appears.
struct Softmax {
    lambda: f32,
    min_cost: f32,
    norm: f32,
}

impl Softmax {
    fn new(lambda: f32) -> Self {
        Softmax {
            lambda,
            min_cost: f32::INFINITY,
            norm: 0.0,
        }
    }

    /// Adds a rollout of `cost` whose controls at step `t` are `control(t)`
    /// into the weighted sums `acc` (a non-finite cost adds nothing).
    #[inline]
    fn add<const T: usize>(
        &mut self,
        acc: &mut [[f32; 2]; T],
        cost: f32,
        control: impl Fn(usize) -> (f32, f32),
    ) {
        if !cost.is_finite() {
            return;
        }
        if cost < self.min_cost {
            if self.min_cost.is_finite() {
                let scale = libm::expf(-(self.min_cost - cost) / self.lambda);
                self.norm *= scale;
                for a in acc.iter_mut() {
                    a[0] *= scale;
                    a[1] *= scale;
                }
            }
            self.min_cost = cost;
        }
        let w = libm::expf(-(cost - self.min_cost) / self.lambda);
        if w < 1e-12 {
            return;
        }
        self.norm += w;
        for (t, a) in acc.iter_mut().enumerate() {
            let (v, om) = control(t);
            a[0] += w * v;
            a[1] += w * om;
        }
    }
}

/// The end every update shares: every rollout blocked (or no weight) → the
/// escape manoeuvre; else the weighted mean is the new nominal and its first
/// step, within the acceleration limits, the command.
#[allow(clippy::too_many_arguments)]
fn settle<const T: usize, const W: usize, const H: usize>(
    nominal: &mut [[f32; 2]; T],
    acc: &[[f32; 2]; T],
    softmax: &Softmax,
    u: &Update,
    cfg: &MppiConfig,
    pose: &Pose,
    costmap: &CostMap<W, H>,
    goal: Waypoint,
) -> MppiOutput {
    let (env, (v0, w0), min_cost) = (&u.env, u.v0w0, softmax.min_cost);
    let blocked = min_cost.partial_cmp(&cfg.collision_cost) != Some(Ordering::Less);
    if blocked || softmax.norm <= 0.0 {
        *nominal = [[0.0; 2]; T];
        let cmd = escape::escape(pose, (v0, w0), env, costmap, goal, &u.lut);
        return MppiOutput {
            cmd,
            all_blocked: true,
            best_cost: min_cost,
        };
    }
    let inv = 1.0 / softmax.norm;
    for (n, a) in nominal.iter_mut().zip(acc.iter()) {
        n[0] = clampf(a[0] * inv, env.min_v, env.max_v);
        n[1] = a[1] * inv;
    }
    let first = nominal.first().copied().unwrap_or([0.0, 0.0]);
    MppiOutput {
        cmd: MotorCommand {
            v: clampf(first[0], v0 - env.dv, v0 + env.dv),
            omega: clampf(first[1], w0 - env.dw, w0 + env.dw),
        },
        all_blocked: false,
        best_cost: min_cost,
    }
}

/// The dynamic envelope of one update step.
fn envelope(cfg: &MppiConfig, l: &VehicleLimits) -> Envelope {
    let dt = if cfg.model_dt.is_finite() && cfg.model_dt > 0.0 {
        cfg.model_dt
    } else {
        0.05
    };
    let max_v = finite_or(l.max_v, 0.0).max(0.0);
    Envelope {
        max_v,
        min_v: clampf(finite_or(cfg.min_v, 0.0), -max_v, 0.0),
        max_omega: finite_or(l.max_omega, 0.0).max(0.0),
        dv: finite_or(l.max_accel, 0.0).max(0.0) * dt,
        dw: finite_or(l.max_alpha, 0.0).max(0.0) * dt,
        dt,
    }
}

/// Turn in place toward `goal` when it is far off the heading and the vehicle slow.
fn rotation_shim(
    cfg: &MppiConfig,
    pose: &Pose,
    (v0, w0): (f32, f32),
    env: &Envelope,
    goal: Waypoint,
) -> Option<MotorCommand> {
    let (dx, dy) = (goal.0 - pose.x, goal.1 - pose.y);
    let thr = cfg.rotate_threshold_rad;
    if !(thr.is_finite() && thr < core::f32::consts::PI)
        || dx * dx + dy * dy < 0.25
        || v0.abs() > finite_or(cfg.rotate_max_v, 0.0)
    {
        return None;
    }
    let err = wrap_angle(libm::atan2f(dy, dx) - pose.yaw);
    if err.abs() <= thr {
        return None;
    }
    let target = env.max_omega * clampf(err.abs(), 0.3, 1.0) * err.signum();
    Some(MotorCommand {
        v: clampf(0.0, v0 - env.dv, v0 + env.dv),
        omega: clampf(target, w0 - env.dw, w0 + env.dw),
    })
}

/// Warm start: drop the step just executed, repeat the last.
fn shift_nominal<const T: usize>(nominal: &mut [[f32; 2]; T]) {
    if T > 1 {
        nominal.copy_within(1..T, 0);
        nominal[T - 1] = nominal[T - 2];
    }
}

/// The reference path as the path critic sees it: points every
/// [`PATH_SAMPLE_SPACING_M`] from the one nearest the robot.
#[derive(Clone, Debug)]
struct PathSamples {
    pts: [Waypoint; PATH_POINTS],
    n: usize,
}

impl PathSamples {
    const fn new() -> Self {
        PathSamples {
            pts: [(0.0, 0.0); PATH_POINTS],
            n: 0,
        }
    }

    fn points(&self) -> &[Waypoint] {
        &self.pts[..self.n.min(PATH_POINTS)]
    }

    /// Samples `path` from the point nearest the robot, as far as `reach` metres.
    fn sample(&mut self, pose: &Pose, path: &[Waypoint], reach: f32) {
        self.n = 0;
        let finite = |p: &Waypoint| p.0.is_finite() && p.1.is_finite();
        if path.is_empty() || !path.iter().all(finite) {
            return;
        }
        // Nearest segment to the robot.
        let mut best = (0usize, 0.0f32, f32::INFINITY);
        for (i, seg) in path.windows(2).enumerate() {
            let (t, d2) = project(seg[0], seg[1], (pose.x, pose.y));
            if d2 < best.2 {
                best = (i, t, d2);
            }
        }
        if path.len() == 1 {
            self.pts[0] = path[0];
            self.n = 1;
            return;
        }
        let seg_len = |i: usize| match (path.get(i), path.get(i + 1)) {
            (Some(a), Some(b)) => Some(libm::hypotf(b.0 - a.0, b.1 - a.1)),
            _ => None,
        };
        let mut i = best.0;
        let mut along = best.1 * seg_len(i).unwrap_or(0.0);
        let mut travelled = 0.0;
        for _ in 0..(PATH_POINTS + path.len()) {
            if self.n >= PATH_POINTS || travelled > reach {
                return;
            }
            let Some(len) = seg_len(i) else {
                break;
            };
            if along > len {
                along -= len;
                i += 1;
                continue;
            }
            let (a, b) = (path[i], path[i + 1]);
            let t = if len > 1e-6 { along / len } else { 0.0 };
            self.pts[self.n] = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            self.n += 1;
            along += PATH_SAMPLE_SPACING_M;
            travelled += PATH_SAMPLE_SPACING_M;
        }
        if let (true, Some(&last)) = (self.n < PATH_POINTS, path.last()) {
            self.pts[self.n] = last;
            self.n += 1;
        }
    }
}

#[cfg(test)]
mod reference;

use core::cmp::Ordering;

pub use noise::{NORMAL_TABLE_BITS, NORMAL_TABLE_SIZE, NormalSource};

use crate::nav::gridplan::Waypoint;
use crate::nav::limits::VehicleLimits;
use crate::perception::map::{COST_HALO_MAX, COST_INSCRIBED, COST_LETHAL, COST_UNKNOWN, CostMap};
use crate::types::{MotorCommand, Pose};

/// Default number of sampled sequences.
pub const MPPI_SAMPLES: usize = 2000;
/// Default horizon, steps (56 × 0.05 s = 2.8 s, as Nav2).
pub const MPPI_HORIZON: usize = 56;
/// Path points kept for the path critic (spaced [`PATH_SAMPLE_SPACING_M`]).
pub const PATH_POINTS: usize = 64;
/// Spacing of the path critic's points, metres.
pub const PATH_SAMPLE_SPACING_M: f32 = 0.25;
/// The path critic looks at every this-many rollout steps.
pub const PATH_CRITIC_STRIDE: usize = 4;
/// Samples rolled out together, one per lane (structure of arrays: the compiler turns
/// each per-lane loop into SIMD: two SSE2 vectors, one AVX vector).
pub const MPPI_LANES: usize = 8;

/// Controller tuning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MppiConfig {
    /// Model time step, s (the controller expects to be called once per step).
    pub model_dt: f32,
    /// Noise standard deviation on v (m/s) and ω (rad/s).
    pub v_std: f32,
    pub omega_std: f32,
    /// Softmax temperature λ (cost units).
    pub temperature: f32,
    /// Lowest (reverse) speed, m/s, ≤ 0.
    pub min_v: f32,
    /// Obstacle critic: weight × (halo code / 252) per second.
    pub w_obstacle: f32,
    /// Cost per second spent on unknown cells.
    pub w_unknown: f32,
    /// Goal critic: weight × distance (m) from the end state to the goal.
    pub w_goal: f32,
    /// Path critic: weight × mean distance (m) of the rollout to the path.
    pub w_path: f32,
    /// Effort: weight × ∫ω² dt.
    pub w_effort: f32,
    /// Reversing: weight × ∫max(0, −v) dt.
    pub w_reverse: f32,
    /// Cost of a colliding rollout (plus up to the same again for an early collision).
    pub collision_cost: f32,
    /// Rotation shim (as Nav2's RotationShimController): when the goal is more than this
    /// far off the heading (rad) and the vehicle is slower than `rotate_max_v`, turn in
    /// place toward it instead of sampling (MPPI's average of "turn left" and "turn right"
    /// cancels out for a goal behind). ≥ π disables.
    pub rotate_threshold_rad: f32,
    /// The shim engages only below this forward speed, m/s.
    pub rotate_max_v: f32,
    /// Noise seed (same seed ⇒ same commands).
    pub seed: u64,
}

impl Default for MppiConfig {
    fn default() -> Self {
        MppiConfig {
            model_dt: 0.05,
            v_std: 0.3,
            omega_std: 0.8,
            temperature: 0.25,
            min_v: -0.35,
            w_obstacle: 4.0,
            w_unknown: 0.2,
            w_goal: 3.0,
            w_path: 2.0,
            w_effort: 0.05,
            w_reverse: 3.0,
            collision_cost: 1.0e6,
            rotate_threshold_rad: 1.0,
            rotate_max_v: 0.25,
            seed: 0x5EED_0F00_7E1D,
        }
    }
}

/// One update's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MppiOutput {
    /// The command to apply now.
    pub cmd: MotorCommand,
    /// Every sample collided: `cmd` is an escape manoeuvre.
    pub all_blocked: bool,
    /// Lowest sample cost (∞ for invalid input).
    pub best_cost: f32,
}

/// Limits after sanitising (finite, ordered), shared with [`escape`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct Envelope {
    pub max_v: f32,
    pub min_v: f32,
    pub max_omega: f32,
    pub dv: f32,
    pub dw: f32,
    pub dt: f32,
}

#[inline]
pub(crate) fn clampf(v: f32, lo: f32, hi: f32) -> f32 {
    v.max(lo).min(hi)
}

/// `clampf` for finite operands (then the same value, up to the sign of a zero) as
/// plain comparisons, which vectorise to one min and one max (`f32::max`'s NaN rule
/// costs several instructions per vector).
#[inline(always)]
fn clamp_finite(v: f32, lo: f32, hi: f32) -> f32 {
    min_finite(max_finite(v, lo), hi)
}

#[inline(always)]
fn min_finite(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

#[inline(always)]
fn max_finite(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// `⌊f⌋` for `f` in `[0, 2²²)` (the cell index `f as usize` takes there), without a
/// float-to-int conversion, which does not vectorise with Rust's saturating `as`:
/// adding 2²³ rounds to an integer held in the mantissa bits; one less where that
/// rounded up. Outside that range the value is meaningless (callers mask it).
#[inline(always)]
fn floor_small(f: f32) -> i32 {
    const MAGIC: f32 = 8_388_608.0; // 2²³
    let f = clamp_finite(f, 0.0, 4_194_304.0);
    let big = f + MAGIC;
    let rounded = (big.to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32);
    rounded.wrapping_sub(i32::from(big - MAGIC > f))
}

fn finite_or(v: f32, d: f32) -> f32 {
    if v.is_finite() { v } else { d }
}

/// Rotates the unit heading `(c, s)` by `a` (small: |a| ≤ ω·dt) with Taylor
/// polynomials, renormalised with one Newton step — no `sin`/`cos` in the rollout.
#[inline]
pub(crate) fn rotate(c: f32, s: f32, a: f32) -> (f32, f32) {
    let a2 = a * a;
    let ca = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0));
    let sa = a * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0)));
    let (nc, ns) = (c * ca - s * sa, s * ca + c * sa);
    let k = 1.5 - 0.5 * (nc * nc + ns * ns);
    (nc * k, ns * k)
}

/// Per-code obstacle cost per step (NaN = collision), built for the current collision rule.
fn obstacle_lut(cfg: &MppiConfig, lethal_only: bool, dt: f32) -> [f32; 256] {
    let mut lut = [0.0f32; 256];
    for (code, v) in lut.iter_mut().enumerate() {
        let code = code as u8;
        *v = match code {
            COST_UNKNOWN => cfg.w_unknown * dt,
            COST_LETHAL => f32::NAN,
            COST_INSCRIBED if !lethal_only => f32::NAN,
            COST_INSCRIBED => cfg.w_obstacle * 2.0 * dt,
            c => cfg.w_obstacle * f32::from(c) / f32::from(COST_HALO_MAX) * dt,
        };
    }
    lut
}

/// The controller. `K` samples × `T` steps per update.
pub struct Mppi<const K: usize = MPPI_SAMPLES, const T: usize = MPPI_HORIZON> {
    cfg: MppiConfig,
    limits: VehicleLimits,
    noise: NormalSource,
    /// Nominal control sequence `[v, ω]` (warm start).
    nominal: [[f32; 2]; T],
    /// Softmax accumulator.
    acc: [[f32; 2]; T],
    /// The block of [`MPPI_LANES`] samples being rolled out together, structure of
    /// arrays (`[step][lane]`): before the rollout each lane's scaled noise on v and ω,
    /// which the rollout overwrites step by step with the speed the sample requested
    /// within the acceleration limit (before the speed limit clips it: see
    /// `rollout_block`) and the applied yaw rate.
    block_v: [[f32; MPPI_LANES]; T],
    block_w: [[f32; MPPI_LANES]; T],
    path: PathSamples,
}

impl<const K: usize, const T: usize> Mppi<K, T> {
    pub fn new(cfg: MppiConfig, limits: VehicleLimits) -> Self {
        Mppi {
            cfg,
            limits,
            noise: NormalSource::new(cfg.seed),
            nominal: [[0.0; 2]; T],
            acc: [[0.0; 2]; T],
            block_v: [[0.0; MPPI_LANES]; T],
            block_w: [[0.0; MPPI_LANES]; T],
            path: PathSamples::new(),
        }
    }

    pub fn config(&self) -> &MppiConfig {
        &self.cfg
    }

    /// How far the horizon (`model_dt × T`, 2.8 s with the defaults) reaches at forward
    /// speed `v` (clamped to `[0, max_v]`; a non-finite `v` counts as 0), m. The
    /// navigator keeps its carrot beyond the reach at the current speed, so that going
    /// faster is the way to get closer to it.
    pub fn reach_at_m(&self, v: f32) -> f32 {
        let env = self.envelope();
        clampf(finite_or(v, 0.0), 0.0, env.max_v) * env.dt * T as f32
    }

    /// Forgets the warm start and restarts the noise stream (a new navigation goal).
    pub fn reset(&mut self) {
        self.nominal = [[0.0; 2]; T];
        self.noise.reseed(self.cfg.seed);
    }

    /// The current nominal sequence (after the last update), `[v, ω]` per step.
    pub fn nominal(&self) -> &[[f32; 2]; T] {
        &self.nominal
    }

    pub(crate) fn envelope(&self) -> Envelope {
        envelope(&self.cfg, &self.limits)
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
        let u = match begin(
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
        let (env, (v0, w0), lut) = (u.env, u.v0w0, &u.lut);
        let (c_yaw, s_yaw) = (u.cos_yaw, u.sin_yaw);

        let (sv, sw) = (
            finite_or(self.cfg.v_std, 0.0).abs(),
            finite_or(self.cfg.omega_std, 0.0).abs(),
        );

        let mut softmax = Softmax::new(u.lambda);
        self.acc = [[0.0; 2]; T];
        for k0 in (0..K).step_by(MPPI_LANES) {
            let lanes = (K - k0).min(MPPI_LANES);
            // This block's noise, scaled (sample 0 is the nominal itself: no noise; nor
            // have the lanes past K).
            let (mut scale_v, mut scale_w) = ([sv; MPPI_LANES], [sw; MPPI_LANES]);
            for l in 0..MPPI_LANES {
                if k0 + l == 0 || l >= lanes {
                    (scale_v[l], scale_w[l]) = (0.0, 0.0);
                }
            }
            self.noise
                .fill_block((&mut self.block_v, &scale_v), (&mut self.block_w, &scale_w));
            let costs = self.rollout_block(
                (pose.x, pose.y, c_yaw, s_yaw),
                (v0, w0),
                &env,
                costmap,
                lut,
                goal,
            );
            for (l, &cost) in costs.iter().enumerate().take(lanes) {
                let (bv, bw) = (&self.block_v, &self.block_w);
                softmax.add(&mut self.acc, cost, |t| (bv[t][l], bw[t][l]));
            }
        }
        settle(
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

    /// Advances the warm start by `n` extra steps (calls further apart than `model_dt`).
    pub fn skip_steps(&mut self, n: usize) {
        for _ in 0..n.min(T) {
            self.shift_nominal();
        }
    }

    /// Warm start: drop the step just executed, repeat the last.
    fn shift_nominal(&mut self) {
        shift_nominal(&mut self.nominal);
    }

    /// Rolls out the block of [`MPPI_LANES`] samples whose scaled noise is in
    /// `block_v`/`block_w`, all lanes step by step together, leaving each lane's controls
    /// in their place (speeds as requested, yaw rates as applied); returns each lane's
    /// cost. Per lane the arithmetic is the one-sample rollout's, in the same order
    /// (`reference::RefMppi::rollout`): the loops over lanes are what vectorises. A lane
    /// that collides keeps being stepped (its values unused) until every lane has.
    #[inline]
    fn rollout_block<const W: usize, const H: usize>(
        &mut self,
        (x0, y0, c0, s0): (f32, f32, f32, f32),
        (v0, w0): (f32, f32),
        env: &Envelope,
        costmap: &CostMap<W, H>,
        lut: &[f32; 256],
        goal: Waypoint,
    ) -> [f32; MPPI_LANES] {
        const L: usize = MPPI_LANES;
        let (ox, oy) = costmap.origin_world();
        let inv_res = crate::perception::map::GRID_INV_RESOLUTION;
        let cells = costmap.codes();
        let dt = env.dt;
        let (dv, dw) = (env.dv, env.dw);
        let (min_v, max_v, max_w) = (env.min_v, env.max_v, env.max_omega);
        let (mut x, mut y, mut c, mut s) = ([x0; L], [y0; L], [c0; L], [s0; L]);
        let (mut pv, mut pw) = ([v0; L], [w0; L]);
        let mut cost = [0.0f32; L];
        let mut effort = [0.0f32; L];
        let mut reverse = [0.0f32; L];
        let mut path_sum = [0.0f32; L];
        let mut path_n = 0u32;
        // Step of each lane's collision (`T`: none).
        let never = T as u32;
        let mut hit_at = [never; L];
        let n_pts = self.path.points().len();
        let (mut px, mut py) = ([0.0f32; PATH_POINTS], [0.0f32; PATH_POINTS]);
        for (i, p) in self.path.points().iter().enumerate() {
            px[i] = p.0;
            py[i] = p.1;
        }
        let (px, py) = (&px[..n_pts], &py[..n_pts]);
        let no_cell = u32::MAX;
        let start_idx = costmap
            .world_to_cell(x0, y0)
            .map_or(no_cell, |(cx, cy)| (cy * W + cx) as u32);
        let lethal_only = lut[usize::from(COST_INSCRIBED)].is_finite();
        let inscribed_cost = lut[usize::from(COST_INSCRIBED)];
        for t in 0..T {
            let [nom_v, nom_w] = self.nominal[t];
            let (bv, bw) = (&mut self.block_v[t], &mut self.block_w[t]);
            let mut idx = [no_cell; L];
            for l in 0..L {
                // The average keeps the request, not the clipped speed (issue #18): at
                // top speed the applied samples can only lie at or below the limit, so
                // their average — and with it the next command — sat one acceleration
                // step under it. Requests either side of the limit average to it; the
                // nominal is clipped.
                let v_req = clamp_finite(nom_v + bv[l], pv[l] - dv, pv[l] + dv);
                let v = clamp_finite(v_req, min_v, max_v);
                let w = clamp_finite(
                    clamp_finite(nom_w + bw[l], pw[l] - dw, pw[l] + dw),
                    -max_w,
                    max_w,
                );
                bv[l] = v_req;
                bw[l] = w;
                pv[l] = v;
                pw[l] = w;
                let (nc, ns) = rotate(c[l], s[l], w * dt);
                c[l] = nc;
                s[l] = ns;
                x[l] += v * nc * dt;
                y[l] += v * ns * dt;
                let fx = (x[l] - ox) * inv_res;
                let fy = (y[l] - oy) * inv_res;
                let inside = (fx >= 0.0) & (fy >= 0.0) & (fx < W as f32) & (fy < H as f32);
                let cell = floor_small(fy)
                    .wrapping_mul(W as i32)
                    .wrapping_add(floor_small(fx));
                idx[l] = if inside { cell as u32 } else { no_cell };
                effort[l] += w * w * dt;
                reverse[l] += max_finite(-v, 0.0) * dt;
            }
            // The cost codes: a gather, one lane at a time.
            let mut step_cost = [0.0f32; L];
            for l in 0..L {
                let i = idx[l];
                let code = cells.get(i as usize).copied().unwrap_or(COST_UNKNOWN);
                step_cost[l] = if lethal_only && code == COST_LETHAL && i == start_idx {
                    // Still on the (occupied) start cell: not a collision, just costly.
                    inscribed_cost
                } else {
                    lut[usize::from(code)]
                };
            }
            let mut alive = 0u32;
            for l in 0..L {
                // Collision (NaN): the lane's cost is settled by when it happened.
                let hit = step_cost[l].is_nan() & (hit_at[l] == never);
                hit_at[l] = if hit { t as u32 } else { hit_at[l] };
                cost[l] += step_cost[l];
                alive |= u32::from(hit_at[l] == never);
            }
            if alive == 0 {
                break;
            }
            if n_pts > 0 && t % PATH_CRITIC_STRIDE == PATH_CRITIC_STRIDE - 1 {
                let mut d2 = [f32::INFINITY; L];
                for (&qx, &qy) in px.iter().zip(py) {
                    for l in 0..L {
                        let (dx, dy) = (qx - x[l], qy - y[l]);
                        d2[l] = min_finite(d2[l], dx * dx + dy * dy);
                    }
                }
                for l in 0..L {
                    path_sum[l] += libm::sqrtf(d2[l]);
                }
                path_n += 1;
            }
        }
        let mut out = [0.0f32; L];
        for l in 0..L {
            let t = hit_at[l] as usize;
            out[l] = if t < T {
                // Earlier is worse; the remaining steps hold the last control.
                let (hv, hw) = (self.block_v[t][l], self.block_w[t][l]);
                for r in t + 1..T {
                    self.block_v[r][l] = hv;
                    self.block_w[r][l] = hw;
                }
                let early = 1.0 - t as f32 / T as f32;
                self.cfg.collision_cost * (1.0 + early)
            } else {
                let mut total = cost[l];
                total += self.cfg.w_goal * libm::hypotf(goal.0 - x[l], goal.1 - y[l]);
                if path_n > 0 {
                    total += self.cfg.w_path * path_sum[l] / path_n as f32;
                }
                total + self.cfg.w_effort * effort[l] + self.cfg.w_reverse * reverse[l]
            };
        }
        out
    }
}

/// `a` wrapped into (−π, π].
pub(crate) fn wrap_angle(a: f32) -> f32 {
    use core::f32::consts::PI;
    let w = libm::remainderf(a, 2.0 * PI);
    if w <= -PI { w + 2.0 * PI } else { w }
}

/// Projection of `p` on segment `a→b`: (parameter in [0, 1], squared distance).
pub(crate) fn project(a: Waypoint, b: Waypoint, p: Waypoint) -> (f32, f32) {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 1e-12 {
        clampf(((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2, 0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a.0 + t * dx - p.0, a.1 + t * dy - p.1);
    (t, qx * qx + qy * qy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_small_is_the_cell_index() {
        for f in [
            0.0f32,
            0.49,
            0.5,
            0.51,
            1.0,
            1.5,
            2.5,
            2.999_999_8,
            3.0,
            199.99,
            4_194_303.0,
        ] {
            assert_eq!(floor_small(f), f as i32, "{f}");
        }
        let mut f = 0.0f32;
        while f < 256.0 {
            assert_eq!(floor_small(f), f as i32, "{f}");
            f += 0.003_7;
        }
    }

    #[test]
    fn rotate_matches_trig() {
        let (mut c, mut s) = (1.0f32, 0.0f32);
        for _ in 0..100 {
            (c, s) = rotate(c, s, 0.1);
        }
        assert!((c - libm::cosf(10.0)).abs() < 1e-3, "{c}");
        assert!((s - libm::sinf(10.0)).abs() < 1e-3, "{s}");
    }
}
