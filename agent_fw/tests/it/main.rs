//! agent_fw's integration tests, one binary (one link, one run). Each module is
//! one former test file; `support` holds the fixtures they share.

mod support;

mod agent_cli;
mod agent_goto;
mod agent_host;
mod agent_link;
mod agent_reboot;
mod agent_size;
mod estimator_real_gps;
mod estimator_scenarios;
mod executor_commands;
mod executor_dedup_persist;
mod executor_estimator;
mod executor_goal_adjust;
mod executor_interrupts;
mod gps_captures;
mod gps_robustness;
mod nav_gridplan;
mod nav_map;
mod nav_mppi;
mod nav_navigator;
mod nav_sense;
mod nav_sizes;
mod ros_inputs;
