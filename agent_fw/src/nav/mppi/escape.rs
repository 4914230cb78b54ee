//! Escape mode: when every MPPI sample collides, try a fixed set of short manoeuvres
//! (reverse straight, rotate in place either way, reverse while turning, creep forward
//! while turning) for [`ESCAPE_STEPS`] steps and return the first command of the one
//! with the lowest obstacle cost along it (ties broken toward the goal). Manoeuvres that
//! enter an occupied cell (other than the one the vehicle is on) are rejected; if all
//! are, the vehicle stops.

use super::{Envelope, clampf, rotate};
use crate::nav::gridplan::Waypoint;
use crate::perception::map::{COST_LETHAL, COST_UNKNOWN, CostMap};
use crate::types::{MotorCommand, Pose};

/// Length of a trial manoeuvre, steps of the model dt.
pub const ESCAPE_STEPS: usize = 20;
/// Weight of the remaining goal distance when choosing between safe manoeuvres.
const GOAL_TIE_WEIGHT: f32 = 0.01;

pub(crate) fn escape<const W: usize, const H: usize>(
    pose: &Pose,
    (v0, w0): (f32, f32),
    env: &Envelope,
    costmap: &CostMap<W, H>,
    goal: Waypoint,
    lut: &[f32; 256],
) -> MotorCommand {
    let rv = env.min_v; // ≤ 0
    let fw = 0.3 * env.max_v;
    let w = 0.6 * env.max_omega;
    let candidates = [
        (rv, 0.0),
        (0.0, w),
        (0.0, -w),
        (rv, w),
        (rv, -w),
        (fw, w),
        (fw, -w),
    ];
    let (s0, c0) = libm::sincosf(pose.yaw);
    let start_cell = costmap.world_to_cell(pose.x, pose.y);
    let mut best: Option<(f32, MotorCommand)> = None;
    for &(cv, cw) in candidates.iter() {
        let (mut x, mut y, mut c, mut s) = (pose.x, pose.y, c0, s0);
        let (mut pv, mut pw) = (v0, w0);
        let mut cost = 0.0f32;
        let mut rejected = false;
        for _ in 0..ESCAPE_STEPS {
            pv = clampf(cv, pv - env.dv, pv + env.dv);
            pw = clampf(cw, pw - env.dw, pw + env.dw);
            (c, s) = rotate(c, s, pw * env.dt);
            x += pv * c * env.dt;
            y += pv * s * env.dt;
            let code = costmap.code_at(x, y);
            if code == COST_LETHAL && costmap.world_to_cell(x, y) != start_cell {
                rejected = true;
                break;
            }
            // Inscribed counts as collision (NaN in the LUT) outside escape: weigh it heavily.
            let step = if code == COST_LETHAL {
                f32::NAN
            } else {
                lut[usize::from(code)]
            };
            cost += if step.is_nan() {
                1.0
            } else if code == COST_UNKNOWN {
                step * 0.5
            } else {
                step
            };
        }
        if rejected {
            continue;
        }
        cost += GOAL_TIE_WEIGHT * libm::hypotf(goal.0 - x, goal.1 - y);
        if best.is_none_or(|(b, _)| cost < b) {
            let first = MotorCommand {
                v: clampf(cv, v0 - env.dv, v0 + env.dv),
                omega: clampf(cw, w0 - env.dw, w0 + env.dw),
            };
            best = Some((cost, first));
        }
    }
    best.map_or(MotorCommand::STOP, |(_, cmd)| cmd)
}
