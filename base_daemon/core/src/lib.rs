//! Outrider base-station core: everything the base station decides, without IO
//! threads or an async runtime, so the daemon, the simulators and the tests
//! drive the very same code.
//!
//! - [`graph`]: the stochastic navigation graph and the mission (agents, planner settings).
//! - [`belief`]: what the team knows of each edge.
//! - [`load`]: graph and mission loaders (GeoJSON, mission TOML, CTP benchmarks), with bounds.
//! - [`paths`]: the one Dijkstra, over a chosen subset of edges.
//! - [`plan`]: the planning vocabulary (requests, planned actions, the `TeamPlanner` trait).
//! - [`planner`]: the concrete team planners and `by_name`.
//! - [`sim`]: weather sampling and the abstract team simulator.
//! - [`speeds`]: each agent's effective speed, learned from its results.
//! - [`eval`]: offline evaluation of planners over sampled weathers.
//! - [`coordinator`]: the mission owner (rounds, interrupts, replans, durable records).
//! - [`station`]: the sans-IO base station: every link session and the coordinator.
//! - [`monitor`]: what the operator looks at (the console's and the recordings' model).
//! - [`journal`]: the append-only record file the coordinator's records go to.
pub mod belief;
pub mod coordinator;
pub mod eval;
pub mod generator;
pub mod graph;
pub mod journal;
pub mod load;
pub mod monitor;
pub mod paths;
pub mod plan;
pub mod planner;
pub mod sim;
pub mod speeds;
pub mod station;

#[cfg(test)]
mod alloc_count;
