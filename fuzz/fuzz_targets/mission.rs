//! libFuzzer entry point of the `mission` target; the harness is
//! [`outrider_fuzz::mission`] so that the corpus replay test runs the same code.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| outrider_fuzz::mission(data));
