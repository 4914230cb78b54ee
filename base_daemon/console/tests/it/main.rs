//! The console's integration tests: one binary. A real HTTP client (hyper)
//! against the real server on 127.0.0.1:0.

mod api;
mod auth;
mod stream;
mod support;
mod tokens;
