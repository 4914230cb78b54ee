//! Everything one agent is configured with, as a plain `no_std` struct: identity,
//! vehicle limits, executor / estimator / navigation tuning, the mission datum and
//! start node, and the rates the [`super::Agent`] runs at. The host fills it from a
//! TOML file (`crate::host::config`); a microcontroller build fills it in code.

use core::fmt;

use shared_msgs::session::SessionConfig;
use shared_msgs::{AgentId, GeoPoint, NodeId, VehicleClass};

use crate::executor::ExecutorConfig;
use crate::nav::navigator::NavStackConfig;
use crate::perception::estimator::EstimatorConfig;
use crate::types::Pose;

/// Default control period: one MPPI update per model step (`MppiConfig::model_dt` 0.05 s).
pub const DEFAULT_CONTROL_PERIOD_MS: u64 = 50;
/// Default telemetry period (2 Hz).
pub const DEFAULT_TELEMETRY_PERIOD_MS: u64 = 500;

/// Configuration of one [`super::Agent`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AgentConfig {
    /// This agent's link address (never [`AgentId::BASE`]).
    pub agent: AgentId,
    pub vehicle: VehicleClass,
    /// Vehicle limits, navigator, MPPI, planner and sense tuning (the sense distance is
    /// `executor.sense_distance_m`: the executor places the probe).
    pub nav: NavStackConfig,
    /// Goal radius (3 m), δ (0.5 m), sense distance (20 m).
    pub executor: ExecutorConfig,
    pub estimator: EstimatorConfig,
    /// Link timing (heartbeats, Degraded/Lost thresholds, RTO). `local` and `peer`
    /// are overwritten with `agent` and [`AgentId::BASE`].
    pub session: SessionConfig,
    /// The mission datum: origin of the local ENU frame.
    pub datum: GeoPoint,
    /// How often the macro runner (and MPPI) runs, ms.
    pub control_period_ms: u64,
    /// How often telemetry is queued (latest-value class), ms.
    pub telemetry_period_ms: u64,
    /// The mission start node: where the agent is on a first boot.
    pub start_node: NodeId,
    /// Where the agent is on a first boot, ENU metres (`None`: wait for GPS).
    pub initial_pose: Option<Pose>,
    /// 1-σ of `initial_pose`: position (m) and heading (rad).
    pub initial_pose_sigma_m: f32,
    pub initial_yaw_sigma_rad: f32,
}

impl AgentConfig {
    /// Defaults for everything but identity, datum and start node.
    pub fn new(agent: AgentId, vehicle: VehicleClass, datum: GeoPoint, start_node: NodeId) -> Self {
        AgentConfig {
            agent,
            vehicle,
            nav: NavStackConfig::default(),
            executor: ExecutorConfig::default(),
            estimator: EstimatorConfig::default(),
            session: SessionConfig::new(agent, AgentId::BASE),
            datum,
            control_period_ms: DEFAULT_CONTROL_PERIOD_MS,
            telemetry_period_ms: DEFAULT_TELEMETRY_PERIOD_MS,
            start_node,
            initial_pose: None,
            initial_pose_sigma_m: 2.0,
            initial_yaw_sigma_rad: 0.5,
        }
    }

    /// Checks the numbers a wrong value of would make the agent misbehave.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.agent == AgentId::BASE {
            return Err(ConfigError::new("agent", "0 is the base station's address"));
        }
        if self.control_period_ms == 0 {
            return Err(ConfigError::new("control_period_ms", "must be at least 1"));
        }
        if self.telemetry_period_ms == 0 {
            return Err(ConfigError::new(
                "telemetry_period_ms",
                "must be at least 1",
            ));
        }
        let positive = [
            ("executor.goal_radius_m", self.executor.goal_radius_m),
            ("executor.sense_distance_m", self.executor.sense_distance_m),
            ("limits.max_v", self.nav.limits.max_v),
            ("limits.max_omega", self.nav.limits.max_omega),
            ("limits.max_accel", self.nav.limits.max_accel),
            ("limits.max_alpha", self.nav.limits.max_alpha),
            ("limits.track_width", self.nav.limits.track_width),
            ("sense.detour_ratio", self.nav.sense.detour_ratio),
            ("initial_pose.sigma_m", self.initial_pose_sigma_m),
            ("initial_pose.yaw_sigma_rad", self.initial_yaw_sigma_rad),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::new(field, "must be a positive finite number"));
            }
        }
        if !(self.executor.goal_offset_m.is_finite() && self.executor.goal_offset_m >= 0.0) {
            return Err(ConfigError::new(
                "executor.goal_offset_m",
                "must be a finite number ≥ 0",
            ));
        }
        if let Some(p) = self.initial_pose
            && !(p.x.is_finite() && p.y.is_finite() && p.yaw.is_finite())
        {
            return Err(ConfigError::new("initial_pose", "must be finite"));
        }
        Ok(())
    }
}

/// A configuration value that cannot work, named by its field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConfigError {
    pub field: &'static str,
    pub problem: &'static str,
}

impl ConfigError {
    pub const fn new(field: &'static str, problem: &'static str) -> Self {
        ConfigError { field, problem }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "agent config field `{}`: {}", self.field, self.problem)
    }
}
