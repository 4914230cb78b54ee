//! Every tuning number of the estimator in one place, with defaults for a small
//! ground robot with a MEMS IMU, wheel odometry and a u-blox M8-class receiver.

/// Estimator tuning. Noise figures are 1-σ; `*_density` figures grow a variance
/// linearly with time (units per √s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// Heading random walk from gyro noise, rad/√s.
    pub gyro_noise_density: f32,
    /// Noise of one gyro reading, rad/s (compared with odometry's yaw rate).
    pub gyro_rate_sigma: f32,
    /// Speed random walk from accelerometer noise (and tilt), (m/s)/√s.
    pub accel_noise_density: f32,
    /// Heading random walk when odometry drives the prediction (no IMU), rad/√s.
    pub odom_yaw_noise_density: f32,
    /// Heading random walk when nothing measures the turn rate (GPS only), rad/√s.
    pub unmodelled_yaw_density: f32,
    /// Gyro bias random walk, (rad/s)/√s.
    pub gyro_bias_density: f32,
    /// Position random walk not explained by the model (slip), m/√s.
    pub position_noise_density: f32,
    /// Integrate the IMU's forward acceleration into the speed (else speed is a random walk).
    pub use_accel: bool,

    /// Wheel odometry speed noise, m/s.
    pub odom_speed_sigma: f32,
    /// Wheel odometry yaw-rate noise (skid-steer slip included), rad/s.
    pub odom_yaw_rate_sigma: f32,
    /// χ² gate for the 2-D odometry update (rejects wheel slip spikes).
    pub odom_gate_chi2: f32,
    /// After this many consecutive rejected odometry samples the next one is applied ungated.
    pub odom_force_after: u8,
    /// IMU older than this (ms) when odometry arrives: odometry drives the prediction.
    pub imu_timeout_ms: u64,

    /// User equivalent range error: GPS position σ = HDOP × this, m.
    pub gps_uere_m: f32,
    /// Floor on the GPS position σ, m.
    pub gps_min_sigma_m: f32,
    /// Fixes with a worse HDOP are not used.
    pub max_hdop: f32,
    /// χ² gate for the 2-D GPS position innovation (13.8 = 99.9 %).
    pub gps_gate_chi2: f32,
    /// A fix older than this (ms) relative to the filter time is dropped.
    pub gps_max_latency_ms: u64,
    /// After this many consecutive rejected fixes that agree with each other, the
    /// filter believes the GPS and relocates (a real jump is not rejected forever).
    pub relocate_after: u8,
    /// Rejected fixes "agree" when their innovations differ by less than this, m.
    pub relocate_consistency_m: f32,
    /// Heading variance added on a relocation, rad².
    pub relocate_yaw_inflation: f32,

    /// GPS course and speed are used only above this speed, m/s.
    pub course_min_speed_mps: f32,
    /// GPS speed noise, m/s (course σ is this over the speed).
    pub gps_speed_sigma_mps: f32,
    /// Floor on the GPS course σ, rad.
    pub course_min_sigma_rad: f32,
    /// χ² gate for 1-D updates (course, speed); 10.8 = 99.9 %.
    pub gate_chi2_1d: f32,

    /// Travel needed from the first fix to take the heading from motion, m.
    pub init_min_travel_m: f32,
    /// … at an average speed of at least this (m/s), so that a standing receiver's
    /// wander is not taken for motion.
    pub init_min_speed_mps: f32,
    /// If the vehicle has not travelled far enough after this long, restart from the latest fix, ms.
    pub init_max_anchor_age_ms: u64,
    /// Initial speed σ, m/s.
    pub init_speed_sigma: f32,
    /// Initial gyro bias σ, rad/s.
    pub init_bias_sigma: f32,

    /// A prediction step longer than this (s) is an IMU gap: covariance grows, the mean holds.
    pub max_dt_s: f32,
    /// A gap longer than this (s) counts as this long for covariance growth.
    pub max_gap_s: f32,

    /// Health: Degraded when no GPS was accepted for this long, ms.
    pub degraded_after_ms: u64,
    /// Health: Lost when no GPS was accepted for this long, ms.
    pub lost_after_ms: u64,
    /// Health: Degraded when the position σ (major axis) exceeds this, m.
    pub degraded_sigma_m: f32,
    /// Health: Lost when the position σ exceeds this, m.
    pub lost_sigma_m: f32,
    /// Health: Degraded when the heading σ exceeds this, rad.
    pub degraded_yaw_sigma_rad: f32,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            gyro_noise_density: 0.01,
            gyro_rate_sigma: 0.01,
            accel_noise_density: 0.3,
            odom_yaw_noise_density: 0.05,
            unmodelled_yaw_density: 0.5,
            gyro_bias_density: 0.0005,
            position_noise_density: 0.05,
            use_accel: true,
            odom_speed_sigma: 0.1,
            odom_yaw_rate_sigma: 0.05,
            odom_gate_chi2: 20.0,
            odom_force_after: 10,
            imu_timeout_ms: 200,
            gps_uere_m: 2.0,
            gps_min_sigma_m: 0.3,
            max_hdop: 5.0,
            gps_gate_chi2: 13.8,
            gps_max_latency_ms: 500,
            relocate_after: 5,
            relocate_consistency_m: 5.0,
            relocate_yaw_inflation: 0.05,
            course_min_speed_mps: 1.0,
            gps_speed_sigma_mps: 0.2,
            course_min_sigma_rad: 0.05,
            gate_chi2_1d: 10.8,
            init_min_travel_m: 3.0,
            init_min_speed_mps: 0.5,
            init_max_anchor_age_ms: 20_000,
            init_speed_sigma: 1.0,
            init_bias_sigma: 0.05,
            max_dt_s: 0.5,
            max_gap_s: 10.0,
            degraded_after_ms: 2_000,
            lost_after_ms: 30_000,
            degraded_sigma_m: 3.0,
            lost_sigma_m: 25.0,
            degraded_yaw_sigma_rad: 0.35,
        }
    }
}
