//! The vehicle's motion limits, read by the navigator (attempt time limits) and MPPI
//! (rollout model). A leaf: it imports nothing from the navigation stack.

/// Vehicle motion limits (the onboard configuration fills them per vehicle).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleLimits {
    /// Top forward speed, m/s.
    pub max_v: f32,
    /// Top yaw rate, rad/s.
    pub max_omega: f32,
    /// Linear acceleration limit, m/s².
    pub max_accel: f32,
    /// Yaw acceleration limit, rad/s².
    pub max_alpha: f32,
    /// Distance between the left and right tracks, m (for `MotorCommand::to_sides`).
    pub track_width: f32,
}

impl Default for VehicleLimits {
    /// A Husky-class skid-steer vehicle.
    fn default() -> Self {
        VehicleLimits {
            max_v: 1.0,
            max_omega: 1.5,
            max_accel: 1.0,
            max_alpha: 3.0,
            track_width: 0.55,
        }
    }
}
