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
    /// `probe` is the edge's [`probe_point`] (the executor computes it).
    fn sense(&mut self, pose: &Pose, probe: Enu) -> bool;
}

/// A `toward` point closer than this to its node gives no probe direction, metres.
pub const MIN_PROBE_BASE_M: f32 = 0.01;

/// The sense probe of the edge from `node` toward `toward`: the point `distance_m`
/// from `node` in the direction of `toward`, but never past `toward`. The base sends
/// `SenseTarget.toward` as the point 20 m along the edge's polyline, or the far node
/// of a shorter edge, so a short edge is probed at its far node. `None` when there is
/// no direction (`toward` within [`MIN_PROBE_BASE_M`] of `node`) or an input is not
/// finite. The one definition of the probe: the executor places every sense with it.
pub fn probe_point(node: Enu, toward: Enu, distance_m: f32) -> Option<Enu> {
    let (de, dn) = (toward.e - node.e, toward.n - node.n);
    let len = libm::hypotf(de, dn);
    if !(len.is_finite() && len >= MIN_PROBE_BASE_M && distance_m.is_finite()) {
        return None;
    }
    // `len` is finite and positive, so the clamp's bounds are ordered.
    let k = distance_m.clamp(0.0, len) / len;
    let p = Enu::new(node.e + de * k, node.n + dn * k);
    (p.e.is_finite() && p.n.is_finite()).then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probe_is_the_sense_distance_along_a_long_edge() {
        let p = probe_point(Enu::new(10.0, 10.0), Enu::new(22.0, 26.0), 5.0);
        let p = p.expect("direction exists");
        assert!(
            (p.e - 13.0).abs() < 1e-4 && (p.n - 14.0).abs() < 1e-4,
            "{p:?}"
        );
    }

    #[test]
    fn probe_of_an_edge_shorter_than_the_sense_distance_is_its_far_end() {
        // toward is 5 m from the node: the probe stops there, never past it.
        let p = probe_point(Enu::new(10.0, 10.0), Enu::new(13.0, 14.0), 20.0);
        let p = p.expect("direction exists");
        assert!(
            (p.e - 13.0).abs() < 1e-4 && (p.n - 14.0).abs() < 1e-4,
            "{p:?}"
        );
    }

    #[test]
    fn probe_without_direction_is_none() {
        assert_eq!(
            probe_point(Enu::new(1.0, 1.0), Enu::new(1.0, 1.0), 20.0),
            None
        );
        assert_eq!(
            probe_point(Enu::new(0.0, 0.0), Enu::new(f32::NAN, 1.0), 20.0),
            None
        );
        assert_eq!(
            probe_point(Enu::new(0.0, 0.0), Enu::new(1.0, 1.0), f32::NAN),
            None
        );
    }
}
