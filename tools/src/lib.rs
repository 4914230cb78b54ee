//! Outrider's operator tools, shared by the `tools`, `fwimage` and `linkdump` programs.
//!
//! - [`fwimage`]: signed firmware images (format, Ed25519 signing keys, build / inspect / verify).
//! - [`deploy`]: A/B install directories, local or over ssh; the launcher with trial boots and rollback.
//! - [`linkdump`]: decoding a captured link byte stream with an agent's key.

pub mod deploy;
pub mod fwimage;
pub mod linkdump;
