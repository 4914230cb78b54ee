//! The test kit shared by the test modules (and, for [`common`], the codec bench).

pub mod common;
pub mod session;
