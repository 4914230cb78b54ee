//! The schema hash both ends exchange in [`Hello`] / [`Welcome`], and the
//! handshake check that refuses a peer of another protocol version or schema.
//!
//! [`SCHEMA`] describes every message type's fields in wire order, by hand.
//! `tests/it/codec_schema.rs` regenerates the same text from the types themselves
//! (through their serde `Deserialize` impls) and fails on any difference, so a
//! change to `msg.rs` cannot ship without a new [`SCHEMA_HASH`].

use core::fmt;

use crate::PROTOCOL_VERSION;
use crate::msg::{Hello, Welcome};

/// Every message: `0xTAG Name{field:type,...}` in tag order, `;`-separated,
/// then the capacities of [`crate::limits`]. Enums list their variants `[A|B]`.
pub const SCHEMA: &str = concat!(
    "0x0001 reliable Hello{protocol_version:u16,schema_hash:u32,agent:AgentId(u8),vehicle:VehicleClass[Scout|Heavy|Other],boot:u32,state:Option<AgentState{node:NodeId(u16),last_command:Option<CommandId(u32)>,pending_result:Option<MacroResult{command:CommandId(u32),epoch:Epoch(u32),outcome:Outcome[Succeeded|Failed|Interrupted],final_node:NodeId(u16),observations:[Observation{edge:EdgeId(u16),traversable:bool}],elapsed_ms:u32,waited_ms:u32,distance_dm:u32,failure:Option<Failure{reason:FailureReason[NavigationFailed|Stalled|GoalUnreachable|EstimatorUnhealthy|InvalidCommand|Aborted|PathBlocked],edge:Option<EdgeId(u16)>}>}>}>};\n",
    "0x0002 reliable Welcome{protocol_version:u16,schema_hash:u32,epoch:Epoch(u32),result_accepted:Option<CommandId(u32)>};\n",
    "0x0003 telemetry Ack;\n",
    "0x0004 telemetry Heartbeat{uptime_ms:u32,stats:LinkStats{frames_sent:u32,frames_received:u32,frames_rejected:u32,retransmits:u32,srtt_ms:u32,loss_permille:u16},rx_seq:u32};\n",
    "0x0005 telemetry HandshakeInit{nonce:(u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8),boot:u32};\n",
    "0x0006 telemetry HandshakeResponse{init_nonce:(u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8),nonce:(u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8,u8)};\n",
    "0x0007 telemetry HandshakeRequest{session:u32,seq:u32};\n",
    "0x0010 telemetry Telemetry{pos:Enu{e:f32,n:f32},heading:f32,speed_mps:f32,primitive:PrimitiveKind[Idle|Navigate|Sense|Wait|Hold],command:Option<CommandId(u32)>,path_index:u8,health:EstimatorHealth[Ok|Degraded|Lost]};\n",
    "0x0020 reliable MacroAction{command:CommandId(u32),epoch:Epoch(u32),kind:MacroKind[GoToGoal|Sense|Wait],path:[PathNode{node:NodeId(u16),via:Option<EdgeId(u16)>,pos:GeoPoint{lat_e7:i32,lon_e7:i32},sense:[SenseTarget{edge:EdgeId(u16),toward:GeoPoint{lat_e7:i32,lon_e7:i32}}]}],sense_target:Option<EdgeId(u16)>,wait_ms:u32};\n",
    "0x0021 reliable Interrupt{epoch:Epoch(u32),command:CommandId(u32)};\n",
    "0x0022 reliable MacroResult{command:CommandId(u32),epoch:Epoch(u32),outcome:Outcome[Succeeded|Failed|Interrupted],final_node:NodeId(u16),observations:[Observation{edge:EdgeId(u16),traversable:bool}],elapsed_ms:u32,waited_ms:u32,distance_dm:u32,failure:Option<Failure{reason:FailureReason[NavigationFailed|Stalled|GoalUnreachable|EstimatorUnhealthy|InvalidCommand|Aborted|PathBlocked],edge:Option<EdgeId(u16)>}>};\n",
    "0x0023 reliable Control{kind:ControlKind[Stop|Resume|Abort]};\n",
    "limits MAX_PATH_NODES=12,MAX_SENSE_PER_NODE=4,MAX_OBSERVATIONS=8",
);

/// 32-bit FNV-1a, usable in const context.
pub const fn fnv1a32(bytes: &[u8]) -> u32 {
    let mut hash: u32 = 0x811c_9dc5;
    let mut i = 0;
    while i < bytes.len() {
        hash ^= bytes[i] as u32;
        hash = hash.wrapping_mul(0x0100_0193);
        i += 1;
    }
    hash
}

/// FNV-1a of [`SCHEMA`], computed at compile time.
pub const SCHEMA_HASH: u32 = fnv1a32(SCHEMA.as_bytes());

/// A peer that must not be talked to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HandshakeError {
    /// The peer speaks another protocol version.
    Version { ours: u16, theirs: u16 },
    /// Same version, but the message definitions differ.
    Schema { ours: u32, theirs: u32 },
}

impl fmt::Display for HandshakeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HandshakeError::Version { ours, theirs } => write!(
                f,
                "protocol version mismatch: peer speaks v{theirs}, this build speaks v{ours}"
            ),
            HandshakeError::Schema { ours, theirs } => write!(
                f,
                "message schema mismatch: peer has schema hash {theirs:#010x}, this build has {ours:#010x} (rebuild both from the same shared_msgs)"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for HandshakeError {}

/// Refuses a peer whose protocol version or schema hash differs from ours.
pub fn check_peer(protocol_version: u16, schema_hash: u32) -> Result<(), HandshakeError> {
    if protocol_version != PROTOCOL_VERSION {
        return Err(HandshakeError::Version {
            ours: PROTOCOL_VERSION,
            theirs: protocol_version,
        });
    }
    if schema_hash != SCHEMA_HASH {
        return Err(HandshakeError::Schema {
            ours: SCHEMA_HASH,
            theirs: schema_hash,
        });
    }
    Ok(())
}

/// The base's check of an agent's [`Hello`].
pub fn check_hello(h: &Hello) -> Result<(), HandshakeError> {
    check_peer(h.protocol_version, h.schema_hash)
}

/// The agent's check of the base's [`Welcome`].
pub fn check_welcome(w: &Welcome) -> Result<(), HandshakeError> {
    check_peer(w.protocol_version, w.schema_hash)
}
