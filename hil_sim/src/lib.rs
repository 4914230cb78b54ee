//! Outrider host-in-the-loop simulator.
//!
//! - [`world`]: the terrain raster built from the mission graph and one weather.
//! - [`vehicle`]: skid-steer dynamics, the motors' stand-in.
//! - [`hardware`]: one robot's vehicle + sensors and the tick both runners share.
//! - [`sensors`]: GPS (NMEA bytes), IMU + odometry, LIDAR stand-ins.
//! - [`setup`]: mission + scenario + weather → a world.
//! - [`lockstep`]: the in-process lockstep runner (the base `Station`, the firmware agents and the world on one clock).
//! - [`console`]: the live web console of a lockstep run (`run --console`).
//! - [`processes`]: the real `base_daemon` and `agent_fw` binaries in the loop (`run --processes`).
//! - [`demo`]: the README's main job (Table I, report.json, SVG).
//! - [`gis`]: `--export-geojson`, each run as GeoJSON with its ground truth.
//! - [`svg`]: SVG plots of runs.
//! - [`noise`]: seeded noise streams.
//! - [`scenario`]: scenario files (weather, obstacles, radio, fault timeline).
pub mod console;
pub mod demo;
pub mod gis;
pub mod hardware;
pub mod lockstep;
pub mod noise;
pub mod processes;
pub mod scenario;
pub mod sensors;
pub mod setup;
pub mod svg;
#[cfg(test)]
mod testkit;
pub mod vehicle;
pub mod world;
