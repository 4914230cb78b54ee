//! The `shared_msgs` integration tests, one test binary: the codec (`codec_*`)
//! and the link session (`session_*`), on the shared test kit in [`support`].

mod support;

mod codec_key;
mod codec_nvstore;
mod codec_reject;
mod codec_roundtrip;
mod codec_schema;
mod codec_stream;
mod session_api;
mod session_fuzz;
mod session_handshake;
mod session_link;
mod session_reboot;
