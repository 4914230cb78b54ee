//! What the agent knows of itself and its surroundings, from its sensors: the
//! occupancy map from LIDAR, GPS fixes from NMEA, and the pose estimate.
//!
//! - [`map`]: rolling log-odds occupancy grid, LIDAR ray casting, inflated cost layer.
//! - [`gps`]: NMEA 0183 bytes → GPS fixes (quality, HDOP) → local ENU.
//! - [`estimator`]: EKF pose estimate (IMU, odometry, GPS) with χ² gating and a
//!   health flag.

pub mod estimator;
pub mod gps;
pub mod map;
