//! libFuzzer entry point of the `simproto` target; the harness is
//! [`outrider_fuzz::simproto`] so that the corpus replay test runs the same code.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| outrider_fuzz::simproto(data));
