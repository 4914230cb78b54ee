//! The `hil_sim` integration tests, one test binary: the real binaries over
//! pseudo-terminal serial links, the onboard sense test in the simulated
//! world, and recordings read back by the Python MCAP reader.

mod processes;
mod record;
mod sense_in_world;
