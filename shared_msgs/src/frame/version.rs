//! The protocol version byte every frame header starts with.
//!
//! A leaf of the frame module: the header checks it and the decode errors
//! name it, so both import it from here (and neither from the other).

/// The protocol version byte this build speaks.
pub const WIRE_VERSION: u8 = crate::PROTOCOL_VERSION as u8;
const _: () = assert!(crate::PROTOCOL_VERSION <= u8::MAX as u16);
