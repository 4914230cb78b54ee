//! Fixtures shared by the test modules, compiled once.
//!
//! - [`agent`]: a small `Agent`, a scripted base station, a fake vehicle and sensors.
//! - [`executor`]: a small world of nodes and scripted `Primitives`.
//! - [`nav`]: hand-built grids, a unicycle simulator, a reference Dijkstra.

pub mod agent;
pub mod executor;
pub mod nav;
