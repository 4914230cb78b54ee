//! Outrider base station.
//!
//! - [`graph`]: the stochastic navigation graph and the mission (agents, planner settings).
//! - [`belief`]: what the team knows of each edge.
//! - [`load`]: graph and mission loaders (GeoJSON, mission TOML, CTP benchmarks).
//! - [`paths`]: Dijkstra over a chosen subset of edges.
//! - [`planner`]: the team planners behind one trait.
//! - [`sim`]: weather sampling and the abstract team simulator.
//! - [`eval`]: offline evaluation of planners over sampled weathers.
pub mod belief;
pub mod cli;
pub mod coordinator;
pub mod eval;
pub mod graph;
pub mod journal;
pub mod load;
pub mod paths;
pub mod planner;
pub mod runtime;
pub mod sim;
