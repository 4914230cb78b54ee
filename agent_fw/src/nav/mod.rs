//! Level 3 of the planning hierarchy: the navigation and sense primitives the
//! executor drives through [`crate::primitives::Primitives`].
//!
//! - [`navigator`]: the navigation primitive (re-planning, MPPI tracking, stall /
//!   timeout / no-path monitors) and [`navigator::NavStack`], the bundle that
//!   implements `Primitives`.
//! - [`gridplan`]: A* on the local cost layer (goal regions, escape from the
//!   inscribed zone).
//! - [`mppi`]: the MPPI local controller (const-generic batch) and its escape manoeuvre.
//! - [`sense`]: the sense test (plan to the probe point, 1.2 × detour ratio).
//! - [`limits`]: the vehicle's motion limits, shared by the navigator and MPPI.

pub mod gridplan;
pub mod limits;
pub mod mppi;
pub mod navigator;
pub mod sense;
