//! Outrider onboard firmware core: `no_std`, no heap (`std` adds the onboard program).
//!
//! - [`agent`]: the whole agent as one sans-IO state machine (link session, executor,
//!   estimator, navigation stack) that a board's main loop drives.
//! - [`executor`]: level 2, the macro-action runner (expansion into primitives,
//!   interrupts, goal adjustment, results, persistence for reboot).
//! - [`primitives`]: the executor ↔ primitives interface.
//! - [`nav`]: level 3, the navigation and sense primitives — [`nav::navigator`]
//!   (and `NavStack`), [`nav::gridplan`], [`nav::mppi`], [`nav::sense`], [`nav::limits`].
//! - [`perception`]: [`perception::map`] (occupancy grid, cost layer),
//!   [`perception::gps`] (NMEA → fixes), [`perception::estimator`] (EKF pose + health).
//! - [`types`]: pose, motor command, navigation status, sensor samples.
//! - `host` (feature `std`): the Linux onboard program (config, link, sensors).
#![cfg_attr(not(feature = "std"), no_std)]

pub mod agent;
pub mod executor;
#[cfg(feature = "std")]
pub mod host;
pub mod nav;
pub mod perception;
pub mod primitives;
pub mod types;

/// Identifies the firmware core build (linked by the no_std proof).
pub const FIRMWARE_CORE_ID: u16 = 1;
