//! The onboard program's link key file. It is loaded by the one loader every
//! Outrider program shares ([`shared_msgs::keyfile`]), so the agent accepts
//! exactly what the base station and `linkdump` accept: 64 hex digits
//! (whitespace around them ignored) or exactly 32 raw bytes, in a file only its
//! owner may access. Errors name the path and never include key material.

pub use shared_msgs::keyfile::KeyFileError;
pub use shared_msgs::keyfile::load as load_key;
