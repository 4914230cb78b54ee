//! libFuzzer entry point of the `agent_config` target; the harness is
//! [`outrider_fuzz::agent_config`] so that the corpus replay test runs the same code.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| outrider_fuzz::agent_config(data));
