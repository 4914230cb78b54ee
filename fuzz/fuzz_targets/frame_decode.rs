//! libFuzzer entry point of the `frame_decode` target; the harness is
//! [`outrider_fuzz::frame_decode`] so that the corpus replay test runs the same code.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| outrider_fuzz::frame_decode(data));
