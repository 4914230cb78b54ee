//! Sensor stand-ins: what the firmware would read from real devices.
pub mod gps;
pub mod imu;
pub mod lidar;
