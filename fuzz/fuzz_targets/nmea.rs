//! libFuzzer entry point of the `nmea` target; the harness is
//! [`outrider_fuzz::nmea`] so that the corpus replay test runs the same code.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| outrider_fuzz::nmea(data));
