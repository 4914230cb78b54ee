//! The onboard program's std side (feature `std`): configuration file, link IO,
//! sensor sources and the simulator sensor protocol. The binary
//! `src/bin/agent_fw.rs` wires these around the sans-IO [`crate::agent::Agent`].
//!
//! - [`config`]: the TOML configuration file → `AgentConfig` + host settings;
//! - [`key`]: the link key file;
//! - [`link`]: serial (`serialport`) or UDP link;
//! - [`sensors`]: the `--robot` (`--sensors`) choice;
//! - [`robot`]: the robot-I/O boundary (sensor ticks in, motor commands out, a
//!   view for operators) and its simulator and wall-clock sources;
//! - [`ros`]: a robot driven through ROS (the `[ros]` table, input gates and the
//!   safe hold, conversions, and the ROS 1 transport with feature `ros1`);
//! - [`gps`]: a real NMEA receiver on a serial port (`--gps`);
//! - [`simproto`]: the simulator sensor protocol (TCP, length-prefixed postcard);
//! - [`run`]: the main loop, health file, wrong-key warning, clean stop;
//! - [`signals`]: SIGINT/SIGTERM → stop flag.

pub mod config;
pub mod gps;
pub mod key;
pub mod link;
pub mod robot;
pub mod ros;
pub mod run;
pub mod sensors;
pub mod signals;
pub mod simproto;

/// A read that found nothing yet (non-blocking or timed-out port, or a signal):
/// not an error for a polling loop.
pub(crate) fn no_data_yet(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::Interrupted
    )
}
