//! Operator tools shared code.

pub mod deploy;
pub mod fwimage;
pub mod linkdump;
