//! Every capacity of the wire contract, in one place.
//!
//! Firmware buffers are sized from these; the codec refuses (never truncates)
//! anything that would not fit one radio packet.

/// Largest frame on the wire, delimiter included: one radio packet.
pub const MAX_WIRE_FRAME: usize = 240;
/// Nodes in one macro-action path (start node included).
pub const MAX_PATH_NODES: usize = 12;
/// Unknown edges to sense at one node of a path.
pub const MAX_SENSE_PER_NODE: usize = 4;
/// Observations carried by one macro result.
pub const MAX_OBSERVATIONS: usize = 8;
