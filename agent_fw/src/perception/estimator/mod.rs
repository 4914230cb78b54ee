//! Pose estimation: an EKF fusing IMU, wheel odometry and GPS into the pose the
//! navigation stack and telemetry use, with a health flag.
//!
//! - [`fusion`]: the [`Estimator`] the executor drives (initialisation, gating, relocation).
//! - [`ekf`]: the 5-state filter arithmetic on nalgebra fixed-size matrices.
//! - [`health`]: Ok / Degraded / Lost from fix age and covariance.
//! - [`config`]: every tuning number.

pub mod config;
pub mod ekf;
pub mod fusion;
pub mod health;

pub use config::EstimatorConfig;
pub use fusion::{Estimator, EstimatorPhase, EstimatorStats};
pub use shared_msgs::msg::EstimatorHealth;

/// Wraps an angle to (-π, π]; non-finite input gives 0.
pub fn wrap_angle(a: f32) -> f32 {
    use core::f32::consts::{PI, TAU};
    if !a.is_finite() {
        return 0.0;
    }
    let r = libm::remainderf(a, TAU);
    if r <= -PI { r + TAU } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::PI;

    #[test]
    fn wrap_angle_lands_in_the_half_open_interval() {
        for (a, want) in [
            (0.0, 0.0),
            (PI, PI),
            (-PI, PI),
            (3.0 * PI, PI),
            (2.5 * PI, 0.5 * PI),
            (-2.5 * PI, -0.5 * PI),
        ] {
            assert!(
                (wrap_angle(a) - want).abs() < 1e-5,
                "{a} -> {}",
                wrap_angle(a)
            );
        }
        assert_eq!(wrap_angle(f32::NAN), 0.0);
    }
}
