//! The `hil_sim` integration tests, one test binary: the real binaries over
//! pseudo-terminal serial links, the onboard sense test in the simulated
//! world, recordings read back by the Python MCAP reader, the GeoJSON
//! export, the simulation cap, loader warnings, learned speeds, and the
//! cruise speed of each vehicle class.

mod cap;
mod cruise;
mod gis;
mod load_warnings;
mod processes;
mod record;
mod sense_in_world;
mod speeds;
