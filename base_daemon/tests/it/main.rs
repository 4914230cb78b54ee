//! The base daemon's and the base core's integration tests: one binary.

mod coordinator_interrupts;
mod coordinator_planners;
mod coordinator_replay;
mod coordinator_to_wire;
mod journal_recovery;
mod load_bounds;
mod load_common;
mod load_ctp;
mod load_geojson;
mod load_mission;
mod load_validate;
mod monitor_feed;
mod planner_baseline;
mod planner_eval;
mod planner_exact;
mod planner_fig1;
mod planner_quality;
mod planner_shipped;
mod planner_sim;
mod planner_support;
mod run_console;
mod run_journal;
mod run_operator;
mod run_serial;
mod station;
mod support;
