//! Outrider base station.
//!
//! - [`graph`]: the stochastic navigation graph and the mission (agents, planner settings).
//! - [`belief`]: what the team knows of each edge.
//! - [`planner`]: the team planners behind one trait.
pub mod belief;
pub mod cli;
pub mod graph;
pub mod planner;
