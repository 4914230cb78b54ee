//! Outrider onboard firmware core: `no_std`, no heap.
//!
//! - [`types`]: pose, motor command, navigation status, sensor samples.
//! - [`primitives`]: the executor ↔ primitives interface.
//! - [`gps`]: NMEA bytes → GPS fixes (quality, HDOP) → local ENU.
//! - [`estimator`]: EKF pose estimate (IMU, odometry, GPS) with health flag.
//! - [`hal`]: traits for link, GPS, IMU, odometry, LIDAR, motors, clock, NV store; mocks.
#![cfg_attr(not(feature = "std"), no_std)]

pub mod agent;
pub mod executor;
pub mod hal;
#[cfg(feature = "std")]
pub mod host;
pub mod nav;
pub mod perception;
pub mod primitives;
pub mod types;

/// Identifies the firmware core build (linked by the no_std proof).
pub const FIRMWARE_CORE_ID: u16 = 1;
