//! [`SessionConfig`]: the session's tunables. A leaf of the session module:
//! the session and its handshake both read it, and it imports neither.

use crate::frame::Role;
use crate::ids::AgentId;

/// Session tunables. All durations in milliseconds (u32: up to ~49 days).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SessionConfig {
    /// This endpoint's link address.
    pub local: AgentId,
    /// The peer's link address; frames from anyone else are refused.
    pub peer: AgentId,
    /// Which end of the handshake this endpoint is (agents initiate, the base responds).
    pub role: Role,
    /// The boot counter, sent in the handshake as a diagnostic hint only.
    pub boot_hint: u32,
    /// First retry interval of a handshake (doubling up to `max_rto_ms`).
    pub handshake_retry_ms: u32,
    pub heartbeat_interval_ms: u32,
    /// Silence after which the link is `Degraded`.
    pub degraded_after_ms: u32,
    /// Silence after which the link is `Lost`.
    pub lost_after_ms: u32,
    pub min_rto_ms: u32,
    pub max_rto_ms: u32,
    /// RTO before the first RTT sample.
    pub initial_rto_ms: u32,
    /// How long an acknowledgement may wait for a frame to ride on before a pure Ack is sent.
    pub ack_delay_ms: u32,
    /// Queued telemetry older than this is dropped instead of sent.
    pub telemetry_max_age_ms: u32,
}

impl SessionConfig {
    /// Defaults (1 Hz heartbeats, degraded after 3 s, lost after 10 s, RTO 200 ms..8 s).
    pub const fn new(local: AgentId, peer: AgentId) -> Self {
        SessionConfig {
            local,
            peer,
            role: if local.0 == AgentId::BASE.0 {
                Role::Responder
            } else {
                Role::Initiator
            },
            boot_hint: 0,
            handshake_retry_ms: 1_000,
            heartbeat_interval_ms: 1_000,
            degraded_after_ms: 3_000,
            lost_after_ms: 10_000,
            min_rto_ms: 200,
            max_rto_ms: 8_000,
            initial_rto_ms: 1_000,
            ack_delay_ms: 10,
            telemetry_max_age_ms: 1_000,
        }
    }
}

impl Default for SessionConfig {
    /// The base station's side of the link to agent 1.
    fn default() -> Self {
        SessionConfig::new(AgentId::BASE, AgentId(1))
    }
}
