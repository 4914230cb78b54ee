//! Outrider's wire contract, shared by the agent firmware and the base station.
//!
//! `no_std`, no allocation: every capacity is a named constant in [`limits`].
//! - [`ids`]: typed identifiers (agents, nodes, edges, commands, epochs).
//! - [`geo`]: WGS84 positions in fixed point and local ENU metres.
//! - [`msg`]: every message exchanged between an agent and the base.
//! - [`frame`]: the authenticated wire codec (COBS, compact header, AES-256-CCM-8).
//! - [`schema`]: the schema hash and the Hello version check.
//! - [`nvstore`]: the persisted boot counter (a hint in the handshake) and small blobs.
//! - [`session`]: the sans-IO link session (handshake, selective repeat, telemetry, heartbeats).
//! - [`fault`]: a seeded one-way faulty radio channel (loss, outages, 57600 baud…).
//! - `files` (std): bounded file reads with a size cap per kind of file.
//! - `keyfile` (std): the one link key file loader (hex or raw, owner-only, no key in errors).
//! - [`linksim`]: a deterministic two-peer link simulator over two faulty channels.
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]

pub mod fault;
#[cfg(feature = "std")]
pub mod files;
pub mod frame;
pub mod geo;
pub mod ids;
#[cfg(feature = "std")]
pub mod keyfile;
pub mod limits;
pub mod linksim;
pub mod msg;
pub mod nvstore;
pub mod schema;
pub mod session;

pub use geo::{Enu, GeoPoint};
pub use ids::{AgentId, CommandId, EdgeId, Epoch, NodeId};
pub use msg::*;

/// Version of the wire protocol; exchanged in [`msg::Hello`], mismatches are refused.
pub const PROTOCOL_VERSION: u16 = 3;
