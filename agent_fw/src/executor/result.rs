//! Result folding: the outcomes of a macro-action's primitives become one
//! `MacroResult` (outcome, final node, observations, elapsed and waited time,
//! odometric distance, failure and its edge).

use heapless::Vec;
use shared_msgs::limits::MAX_OBSERVATIONS;
use shared_msgs::{CommandId, Epoch, Failure, MacroResult, NodeId, Observation, Outcome};

use crate::types::Pose;

/// Decimetres per metre.
const DM_PER_M: f32 = 10.0;

/// Running totals of one macro-action.
#[derive(Clone, Debug, PartialEq)]
pub struct ResultFolder {
    command: CommandId,
    epoch: Epoch,
    started_ms: u64,
    last_ms: u64,
    last_pose: Pose,
    distance_m: f32,
    waited_ms: u64,
    /// Whether the interval since the last tick was spent waiting or holding.
    holding: bool,
    observations: Vec<Observation, MAX_OBSERVATIONS>,
}

fn saturate_u32(v: u64) -> u32 {
    u32::try_from(v).unwrap_or(u32::MAX)
}

impl ResultFolder {
    pub fn new(command: CommandId, epoch: Epoch, now_ms: u64, pose: &Pose) -> Self {
        ResultFolder {
            command,
            epoch,
            started_ms: now_ms,
            last_ms: now_ms,
            last_pose: *pose,
            distance_m: 0.0,
            waited_ms: 0,
            holding: false,
            observations: Vec::new(),
        }
    }

    /// Advances the clock (attributing the interval to waiting if the runner was
    /// holding) and integrates the pose change; a non-finite pose or a change above
    /// `max_jump_m` (an estimator jump) adds no distance.
    pub fn tick(&mut self, now_ms: u64, pose: &Pose, max_jump_m: f32) {
        self.advance_clock(now_ms);
        let d = libm::hypotf(pose.x - self.last_pose.x, pose.y - self.last_pose.y);
        if d.is_finite() {
            if d <= max_jump_m {
                self.distance_m += d;
            }
            self.last_pose = *pose;
        }
    }

    fn advance_clock(&mut self, now_ms: u64) {
        if now_ms > self.last_ms {
            if self.holding {
                self.waited_ms = self.waited_ms.saturating_add(now_ms - self.last_ms);
            }
            self.last_ms = now_ms;
        }
    }

    /// Whether the time until the next tick counts as waiting / holding.
    pub fn set_holding(&mut self, holding: bool) {
        self.holding = holding;
    }

    pub fn is_full(&self) -> bool {
        self.observations.is_full()
    }

    /// Records an observation; gives it back if the buffer is full (check
    /// [`Self::is_full`] before sensing so this never happens).
    pub fn observe(&mut self, obs: Observation) -> Result<(), Observation> {
        self.observations.push(obs)
    }

    pub fn observations(&self) -> &[Observation] {
        &self.observations
    }

    /// Time of the last tick.
    pub fn last_ms(&self) -> u64 {
        self.last_ms
    }

    /// The result as of `now_ms` (also used to snapshot a running macro-action for
    /// the NV store); a `now_ms` before the last tick counts as the last tick.
    pub fn fold(
        &self,
        now_ms: u64,
        outcome: Outcome,
        final_node: NodeId,
        failure: Option<Failure>,
    ) -> MacroResult {
        let end = now_ms.max(self.last_ms);
        let waited = if self.holding {
            self.waited_ms.saturating_add(end - self.last_ms)
        } else {
            self.waited_ms
        };
        let dm = libm::roundf(self.distance_m * DM_PER_M);
        MacroResult {
            command: self.command,
            epoch: self.epoch,
            outcome,
            final_node,
            observations: self.observations.clone(),
            elapsed_ms: saturate_u32(end.saturating_sub(self.started_ms)),
            waited_ms: saturate_u32(waited),
            // `as` saturates float → int (and maps NaN to 0).
            distance_dm: dm as u32,
            failure,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f32, y: f32) -> Pose {
        Pose { x, y, yaw: 0.0 }
    }

    #[test]
    fn folds_distance_time_and_waiting() {
        let mut f = ResultFolder::new(CommandId(7), Epoch(2), 1_000, &pose(0.0, 0.0));
        f.tick(1_100, &pose(3.0, 4.0), 5.0); // 5 m driven
        f.set_holding(true);
        f.tick(1_600, &pose(3.0, 4.0), 5.0); // 500 ms holding
        f.set_holding(false);
        f.tick(1_700, &pose(100.0, 4.0), 5.0); // a jump: not driven
        f.tick(1_800, &pose(f32::NAN, 4.0), 5.0); // garbage pose: ignored
        f.tick(1_900, &pose(100.0, 5.5), 5.0); // 1.5 m
        let r = f.fold(2_000, Outcome::Succeeded, NodeId(3), None);
        assert_eq!(r.command, CommandId(7));
        assert_eq!(r.epoch, Epoch(2));
        assert_eq!(r.elapsed_ms, 1_000);
        assert_eq!(r.waited_ms, 500);
        assert_eq!(r.distance_dm, 65);
        assert_eq!(r.final_node, NodeId(3));
    }

    #[test]
    fn a_clock_going_backwards_does_not_underflow() {
        let mut f = ResultFolder::new(CommandId(1), Epoch(1), 5_000, &pose(0.0, 0.0));
        f.set_holding(true);
        f.tick(4_000, &pose(0.0, 0.0), 5.0);
        let r = f.fold(3_000, Outcome::Interrupted, NodeId(0), None);
        assert_eq!((r.elapsed_ms, r.waited_ms), (0, 0));
    }

    #[test]
    fn observation_buffer_refuses_rather_than_drops() {
        let mut f = ResultFolder::new(CommandId(1), Epoch(1), 0, &pose(0.0, 0.0));
        for i in 0..MAX_OBSERVATIONS {
            let obs = Observation {
                edge: shared_msgs::EdgeId(i as u16),
                traversable: true,
            };
            assert!(f.observe(obs).is_ok());
        }
        assert!(f.is_full());
        let extra = Observation {
            edge: shared_msgs::EdgeId(99),
            traversable: false,
        };
        assert_eq!(f.observe(extra), Err(extra));
        assert_eq!(f.observations().len(), MAX_OBSERVATIONS);
    }
}
