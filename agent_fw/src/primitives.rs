//! The interface between the macro-action executor and the primitives under it.
//!
//! The executor (level 2) drives navigation and sensing only through this trait,
//! so it can be tested against scripted primitives and run unchanged on the real
//! navigation stack (grid planner + MPPI, `nav`) in the firmware and the simulator.

use shared_msgs::Enu;

use crate::types::{NavStatus, Pose};

/// Navigation and observation primitives (the wait primitive needs only time).
pub trait Primitives {
    /// Begins navigating to the goal region (`goal`, `radius_m`), replacing any current goal.
    fn nav_start(&mut self, now_ms: u64, pose: &Pose, goal: Enu, radius_m: f32);
    /// One control tick of the current navigation.
    fn nav_step(&mut self, now_ms: u64, pose: &Pose) -> NavStatus;
    /// Abandons the current navigation (the vehicle should stop).
    fn nav_cancel(&mut self);
    /// The sense test (DESIGN.md): is the edge toward `probe` traversable from `pose`?
    /// `probe` is the point the sense distance along the edge (the executor computes it).
    fn sense(&mut self, pose: &Pose, probe: Enu) -> bool;
}
