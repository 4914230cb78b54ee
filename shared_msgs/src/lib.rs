//! Outrider's wire contract, shared by the agent firmware and the base station.
//!
//! `no_std`, no allocation: every capacity is a named constant in [`limits`].
//! - [`ids`]: typed identifiers (agents, nodes, edges, commands, epochs).
//! - [`geo`]: WGS84 positions in fixed point and local ENU metres.
//! - [`msg`]: every message exchanged between an agent and the base.
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]

pub mod geo;
pub mod ids;
pub mod limits;
pub mod msg;

pub use geo::{Enu, GeoPoint};
pub use ids::{AgentId, CommandId, EdgeId, Epoch, NodeId};
pub use msg::*;

/// Version of the wire protocol; exchanged in [`msg::Hello`], mismatches are refused.
pub const PROTOCOL_VERSION: u16 = 1;
