//! Goal adjustment (paper III-F): a navigation primitive tries the node's own goal
//! region, then the alternatives (x + δ, y), (x − δ, y), (x, y + δ), (x, y − δ); it
//! fails only when all [`GOAL_ATTEMPTS`] attempts failed.

use shared_msgs::{Enu, FailureReason};

use crate::types::NavFailure;

/// The original goal and its four alternatives.
pub const GOAL_ATTEMPTS: usize = 5;

/// Unit offsets of the attempts, in the order the paper lists them.
const OFFSETS: [(f32, f32); GOAL_ATTEMPTS] =
    [(0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)];

/// The goal of attempt `attempt` (0 = the node itself) around `base`; `None` past the last.
pub fn alternative_goal(base: Enu, attempt: usize, offset_m: f32) -> Option<Enu> {
    OFFSETS
        .get(attempt)
        .map(|(de, dn)| Enu::new(base.e + de * offset_m, base.n + dn * offset_m))
}

/// Attempts of one navigation primitive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct GoalAttempts {
    attempt: usize,
    last_failure: Option<NavFailure>,
    /// Some attempt failed other than by finding no path in the map.
    not_only_no_path: bool,
}

impl GoalAttempts {
    pub fn new() -> Self {
        Self::default()
    }

    /// Index of the current attempt (0 = the original goal).
    pub fn attempt(&self) -> usize {
        self.attempt
    }

    /// Goal of the current attempt.
    pub fn goal(&self, base: Enu, offset_m: f32) -> Option<Enu> {
        alternative_goal(base, self.attempt, offset_m)
    }

    /// Records a failure of the current attempt; `true` if another attempt remains
    /// (and is now current).
    pub fn fail(&mut self, failure: NavFailure) -> bool {
        self.last_failure = Some(failure);
        self.not_only_no_path |= failure != NavFailure::NoPath;
        if self.attempt + 1 < GOAL_ATTEMPTS {
            self.attempt += 1;
            true
        } else {
            false
        }
    }

    /// The reason reported once every attempt failed: `PathBlocked` if every
    /// attempt found no path in the map (a barrier: evidence the edge is
    /// blocked), else `Stalled` if the last one stalled, else
    /// `NavigationFailed` (a timeout: no evidence about the edge).
    pub fn failure_reason(&self) -> FailureReason {
        match self.last_failure {
            Some(NavFailure::NoPath) if !self.not_only_no_path => FailureReason::PathBlocked,
            Some(NavFailure::Stalled) => FailureReason::Stalled,
            _ => FailureReason::NavigationFailed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alternatives_follow_the_paper_order() {
        let b = Enu::new(10.0, 20.0);
        let goals: [Option<Enu>; 6] = core::array::from_fn(|i| alternative_goal(b, i, 0.5));
        assert_eq!(goals[0], Some(b));
        assert_eq!(goals[1], Some(Enu::new(10.5, 20.0)));
        assert_eq!(goals[2], Some(Enu::new(9.5, 20.0)));
        assert_eq!(goals[3], Some(Enu::new(10.0, 20.5)));
        assert_eq!(goals[4], Some(Enu::new(10.0, 19.5)));
        assert_eq!(goals[5], None);
    }

    #[test]
    fn five_failures_exhaust_and_the_last_one_names_the_reason() {
        let mut a = GoalAttempts::new();
        for _ in 0..GOAL_ATTEMPTS - 1 {
            assert!(a.fail(NavFailure::NoPath));
        }
        assert_eq!(a.attempt(), GOAL_ATTEMPTS - 1);
        assert!(!a.fail(NavFailure::Stalled));
        assert_eq!(a.failure_reason(), FailureReason::Stalled);
        let mut b = GoalAttempts::new();
        b.fail(NavFailure::Stalled);
        b.fail(NavFailure::Timeout);
        assert_eq!(b.failure_reason(), FailureReason::NavigationFailed);
    }

    #[test]
    fn only_a_barrier_on_every_attempt_says_the_edge_is_blocked() {
        let mut a = GoalAttempts::new();
        for _ in 0..GOAL_ATTEMPTS {
            a.fail(NavFailure::NoPath);
        }
        assert_eq!(a.failure_reason(), FailureReason::PathBlocked);
        assert!(a.failure_reason().is_blockage());
        // One stall or timeout among them, and it is only a failed attempt.
        let mut b = GoalAttempts::new();
        b.fail(NavFailure::Timeout);
        for _ in 1..GOAL_ATTEMPTS {
            b.fail(NavFailure::NoPath);
        }
        assert_eq!(b.failure_reason(), FailureReason::NavigationFailed);
        assert!(!b.failure_reason().is_blockage());
        assert!(!FailureReason::Stalled.is_blockage());
    }
}
