//! The `hil_sim` integration tests, one test binary: the real binaries over
//! pseudo-terminal serial links, and the onboard sense test in the simulated world.

mod processes;
mod sense_in_world;
