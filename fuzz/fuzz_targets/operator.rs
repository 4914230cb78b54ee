//! libFuzzer entry point of the `operator` target; the harness is
//! [`outrider_fuzz::operator`] so that the corpus replay test runs the same code.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| outrider_fuzz::operator(data));
