//! Every message exchanged between an agent and the base station.
//!
//! Each message has an explicit, stable u16 [`MessageTag`] carried in the frame
//! header (never postcard's enum order), and a [`TrafficClass`]: reliable
//! messages are retransmitted until acknowledged and delivered exactly once;
//! telemetry is latest-value only. Collections are `heapless` with the
//! capacities of [`crate::limits`].

use heapless::Vec;
use serde::{Deserialize, Serialize};

use crate::geo::{Enu, GeoPoint};
use crate::ids::{AgentId, CommandId, EdgeId, Epoch, NodeId};
use crate::limits::{MAX_OBSERVATIONS, MAX_PATH_NODES, MAX_SENSE_PER_NODE};

/// How the link session treats a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TrafficClass {
    /// Selective repeat, exactly-once delivery.
    Reliable,
    /// Latest value only: never retransmitted, dropped first under congestion.
    Telemetry,
}

/// Explicit wire tag of each message type. Values are part of the contract.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum MessageTag {
    Hello = 0x0001,
    Welcome = 0x0002,
    Ack = 0x0003,
    Heartbeat = 0x0004,
    HandshakeInit = 0x0005,
    HandshakeResponse = 0x0006,
    HandshakeRequest = 0x0007,
    Telemetry = 0x0010,
    MacroAction = 0x0020,
    Interrupt = 0x0021,
    MacroResult = 0x0022,
    Control = 0x0023,
}

impl MessageTag {
    pub const ALL: [MessageTag; 12] = [
        MessageTag::Hello,
        MessageTag::Welcome,
        MessageTag::Ack,
        MessageTag::Heartbeat,
        MessageTag::HandshakeInit,
        MessageTag::HandshakeResponse,
        MessageTag::HandshakeRequest,
        MessageTag::Telemetry,
        MessageTag::MacroAction,
        MessageTag::Interrupt,
        MessageTag::MacroResult,
        MessageTag::Control,
    ];

    pub fn from_u16(v: u16) -> Option<MessageTag> {
        MessageTag::ALL.iter().copied().find(|t| *t as u16 == v)
    }

    /// Handshake messages: authenticated with the link's handshake MAC key,
    /// never encrypted, never part of a session's stream.
    pub fn is_handshake(self) -> bool {
        matches!(
            self,
            MessageTag::HandshakeInit
                | MessageTag::HandshakeResponse
                | MessageTag::HandshakeRequest
        )
    }

    pub fn class(self) -> TrafficClass {
        match self {
            MessageTag::Ack
            | MessageTag::Heartbeat
            | MessageTag::HandshakeInit
            | MessageTag::HandshakeResponse
            | MessageTag::HandshakeRequest
            | MessageTag::Telemetry => TrafficClass::Telemetry,
            MessageTag::Hello
            | MessageTag::Welcome
            | MessageTag::MacroAction
            | MessageTag::Interrupt
            | MessageTag::MacroResult
            | MessageTag::Control => TrafficClass::Reliable,
        }
    }
}

/// The robot's kind; the planner uses it only through the mission's speeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum VehicleClass {
    /// Fast, light vehicle (the paper's Jackal).
    Scout,
    /// Slow, heavy vehicle (the paper's Husky).
    Heavy,
    Other,
}

impl VehicleClass {
    /// Every class, in the order of [`VehicleClass::name`]'s names.
    pub const ALL: [VehicleClass; 3] = [
        VehicleClass::Scout,
        VehicleClass::Heavy,
        VehicleClass::Other,
    ];

    /// The name mission and agent files use (`scout`, `heavy`, `other`).
    pub const fn name(self) -> &'static str {
        match self {
            VehicleClass::Scout => "scout",
            VehicleClass::Heavy => "heavy",
            VehicleClass::Other => "other",
        }
    }

    /// The class a file names, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Serde `deserialize_with` for a file field holding a class name; an
    /// unknown name is an error that names it and the known ones.
    pub fn deserialize_name<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Name;
        impl serde::de::Visitor<'_> for Name {
            type Value = VehicleClass;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str("scout, heavy or other")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<VehicleClass, E> {
                VehicleClass::from_name(s)
                    .ok_or_else(|| E::invalid_value(serde::de::Unexpected::Str(s), &self))
            }
        }
        d.deserialize_str(Name)
    }
}

/// What the agent was doing and where it is, so the base can resume after a
/// reboot of either side without duplicating or losing a result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    /// Graph node the agent is at (the last node it reached).
    pub node: NodeId,
    /// The newest command the agent accepted, if any.
    pub last_command: Option<CommandId>,
    /// A result the base has not acknowledged yet.
    pub pending_result: Option<MacroResult>,
}

/// Agent → base, first message after boot or link (re)establishment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    pub protocol_version: u16,
    pub schema_hash: u32,
    pub agent: AgentId,
    pub vehicle: VehicleClass,
    /// Persisted boot counter of the sender.
    pub boot: u32,
    pub state: Option<AgentState>,
}

/// Base → agent, the answer to a [`Hello`] whose version and schema match.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Welcome {
    pub protocol_version: u16,
    pub schema_hash: u32,
    pub epoch: Epoch,
    /// The pending result of the Hello, if the base accepted (or already had) it.
    pub result_accepted: Option<CommandId>,
}

/// The three macro-action kinds of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum MacroKind {
    /// Follow the path (edges believed traversable) to the agent's goal.
    GoToGoal,
    /// Follow the path to a frontier node and sense its unknown edges.
    Sense,
    /// Hold position for a teammate's observation, at most `wait_ms`.
    Wait,
}

/// An unknown edge to sense from a path node.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SenseTarget {
    pub edge: EdgeId,
    /// The point 20 m along the edge from the node (its far end if the edge is
    /// shorter): the sense test probes toward it, never past it.
    pub toward: GeoPoint,
}

/// One node of a macro-action path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathNode {
    pub node: NodeId,
    /// The edge driven from the previous path node to this one (`None` for the first node).
    pub via: Option<EdgeId>,
    pub pos: GeoPoint,
    /// Unknown edges to sense on arrival at this node, in order.
    pub sense: Vec<SenseTarget, MAX_SENSE_PER_NODE>,
}

/// Base → agent: one macro-action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MacroAction {
    pub command: CommandId,
    pub epoch: Epoch,
    pub kind: MacroKind,
    /// The node path, starting at the agent's current node.
    pub path: Vec<PathNode, MAX_PATH_NODES>,
    /// For `Sense`: the edge the macro-action exists to sense.
    pub sense_target: Option<EdgeId>,
    /// For `Wait`: the longest wait; otherwise 0.
    pub wait_ms: u32,
}

/// Base → agent: stop the current macro-action at the next safe point (DESIGN.md, "Interrupts").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Interrupt {
    pub epoch: Epoch,
    /// The command being interrupted.
    pub command: CommandId,
}

/// Outcome of a macro-action.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Outcome {
    Succeeded,
    Failed,
    Interrupted,
}

/// Why a macro-action failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FailureReason {
    /// Navigation failed after every alternative goal.
    NavigationFailed,
    /// The vehicle made no progress (stall) after every alternative goal.
    Stalled,
    /// The agent's goal is unreachable; the agent is finished.
    GoalUnreachable,
    /// The estimator could not give a trustworthy pose.
    EstimatorUnhealthy,
    /// The command was malformed (e.g. the path does not start where the agent is).
    InvalidCommand,
    /// The operator aborted the mission.
    Aborted,
    /// Every attempt found no way through in the occupancy map: an obstacle
    /// barrier across the edge. Unlike a stall or a timeout, evidence that the
    /// edge is blocked. (Appended last: the other variants keep their tags.)
    PathBlocked,
}

impl FailureReason {
    /// True for the failures that say the edge is blocked (the base marks it
    /// blocked); the others (a stall, a timeout, a bad estimate) say only that
    /// this attempt failed, and make the edge suspect.
    pub fn is_blockage(self) -> bool {
        matches!(self, FailureReason::PathBlocked)
    }
}

/// A failure and the edge it happened on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Failure {
    pub reason: FailureReason,
    pub edge: Option<EdgeId>,
}

/// One sensed edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Observation {
    pub edge: EdgeId,
    pub traversable: bool,
}

/// Agent → base: the folded result of one macro-action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MacroResult {
    pub command: CommandId,
    pub epoch: Epoch,
    pub outcome: Outcome,
    pub final_node: NodeId,
    pub observations: Vec<Observation, MAX_OBSERVATIONS>,
    pub elapsed_ms: u32,
    /// Time of `elapsed_ms` spent waiting or holding.
    pub waited_ms: u32,
    /// Odometric distance driven, in decimetres.
    pub distance_dm: u32,
    pub failure: Option<Failure>,
}

/// The primitive an agent is executing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PrimitiveKind {
    Idle,
    Navigate,
    Sense,
    Wait,
    Hold,
}

/// Health of the onboard state estimate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum EstimatorHealth {
    Ok,
    /// Dead-reckoning (e.g. GPS dropout) or large covariance.
    Degraded,
    /// No usable pose.
    Lost,
}

/// Agent → base, latest value only.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    pub pos: Enu,
    /// Heading, radians counter-clockwise from East.
    pub heading: f32,
    pub speed_mps: f32,
    pub primitive: PrimitiveKind,
    pub command: Option<CommandId>,
    /// Index into the current path of the node being driven to.
    pub path_index: u8,
    pub health: EstimatorHealth,
}

/// Link statistics, carried by heartbeats both ways.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LinkStats {
    pub frames_sent: u32,
    pub frames_received: u32,
    pub frames_rejected: u32,
    pub retransmits: u32,
    /// Smoothed round-trip time, milliseconds.
    pub srtt_ms: u32,
    /// Recent loss estimate, per mille.
    pub loss_permille: u16,
}

/// Both ways at 1–2 Hz.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Heartbeat {
    pub uptime_ms: u32,
    pub stats: LinkStats,
    /// The highest frame `seq` this side has accepted from the peer in the
    /// current session (0 before any): the peer may truncate its `seq`
    /// relative to it (`frame::header`).
    pub rx_seq: u32,
}

/// A pure acknowledgement frame (the ack fields live in the frame header).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Ack;

/// Initiator (agent) → responder (base): opens a handshake with a fresh nonce.
/// Replaying one achieves nothing: the answer carries the responder's own
/// fresh nonce, and only someone holding the link key can use it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct HandshakeInit {
    /// The initiator's fresh random nonce (its challenge to the responder).
    pub nonce: [u8; crate::frame::HANDSHAKE_NONCE_LEN],
    /// The initiator's boot counter: a diagnostic hint, never relied on for uniqueness.
    pub boot: u32,
}

/// Responder → initiator: answers one [`HandshakeInit`] (its nonce echoed
/// under the MAC) with the responder's own fresh nonce (its challenge, which
/// the initiator answers by sending under the new session keys).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct HandshakeResponse {
    pub init_nonce: [u8; crate::frame::HANDSHAKE_NONCE_LEN],
    pub nonce: [u8; crate::frame::HANDSHAKE_NONCE_LEN],
}

/// Responder → initiator: "I hold no session with you, start a handshake"
/// (after a base restart). It names the data frame the responder could not
/// open; the initiator honours it only if that frame is one it sent recently,
/// so a recorded request replayed later is ignored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct HandshakeRequest {
    /// Session key id of the frame that could not be opened, as its header
    /// carried it: the id's low byte.
    pub session: u32,
    /// Its frame number as its header carried it: the low 1, 2 or 4 bytes.
    pub seq: u32,
}

/// Operator commands relayed by the base.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ControlKind {
    /// Finish the current primitive, then hold position.
    Stop,
    /// Continue after a stop.
    Resume,
    /// End the mission: stop and report the current macro-action as aborted.
    Abort,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Control {
    pub kind: ControlKind,
}

/// Any message.
///
/// Variants differ in size by design: without a heap, a `MacroAction` is carried
/// inline (about 0.9 KiB); callers keep at most a few `Message`s alive.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    Hello(Hello),
    Welcome(Welcome),
    Ack(Ack),
    Heartbeat(Heartbeat),
    HandshakeInit(HandshakeInit),
    HandshakeResponse(HandshakeResponse),
    HandshakeRequest(HandshakeRequest),
    Telemetry(Telemetry),
    MacroAction(MacroAction),
    Interrupt(Interrupt),
    MacroResult(MacroResult),
    Control(Control),
}

impl Message {
    pub fn tag(&self) -> MessageTag {
        match self {
            Message::Hello(_) => MessageTag::Hello,
            Message::Welcome(_) => MessageTag::Welcome,
            Message::Ack(_) => MessageTag::Ack,
            Message::Heartbeat(_) => MessageTag::Heartbeat,
            Message::HandshakeInit(_) => MessageTag::HandshakeInit,
            Message::HandshakeResponse(_) => MessageTag::HandshakeResponse,
            Message::HandshakeRequest(_) => MessageTag::HandshakeRequest,
            Message::Telemetry(_) => MessageTag::Telemetry,
            Message::MacroAction(_) => MessageTag::MacroAction,
            Message::Interrupt(_) => MessageTag::Interrupt,
            Message::MacroResult(_) => MessageTag::MacroResult,
            Message::Control(_) => MessageTag::Control,
        }
    }

    pub fn class(&self) -> TrafficClass {
        self.tag().class()
    }
}
