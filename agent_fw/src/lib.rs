//! Outrider onboard firmware core: `no_std`, no heap.
//!
//! - [`types`]: pose, motor command, navigation status, sensor samples.
//! - [`primitives`]: the executor ↔ primitives interface.
#![cfg_attr(not(feature = "std"), no_std)]

pub mod primitives;
pub mod types;

/// Identifies the firmware core build (linked by the no_std proof).
pub const FIRMWARE_CORE_ID: u16 = 1;
