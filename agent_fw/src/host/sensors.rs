//! Which robot the onboard program drives (`--robot`, or its older name `--sensors`):
//! - `sim:ADDR`: a simulator over TCP ([`super::simproto`]); simulated time is `now`;
//! - `none`: no sensors (link bring-up, bench tests): the wall clock drives a
//!   stationary agent that can still handshake, take commands and report; with
//!   `--gps serial:PATH@BAUD` a real NMEA receiver feeds the estimator;
//! - `ros1:http://MASTER:11311`: a ROS 1 robot through its master ([`super::ros`]);
//! - `ros2[:DOMAIN_ID]`: a ROS 2 robot — not available on this build yet (a clear error);
//! - `devices`: the old name for real drivers — an error that names the ROS choices.

/// A `--sensors` argument.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SensorSpec {
    Sim {
        addr: String,
    },
    None,
    /// A ROS 1 master's XML-RPC URI, e.g. `http://localhost:11311`.
    Ros1 {
        master: String,
    },
    /// A ROS 2 domain id (0..=232).
    Ros2 {
        domain: u8,
    },
}

/// The highest ROS 2 domain id (the RTPS port formula runs out above it).
pub const MAX_ROS2_DOMAIN: u8 = 232;

/// A `--sensors` argument that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SensorSpecError {
    #[error(
        "--sensors devices: there are no direct device drivers; drive a real robot through its ROS drivers with --robot ros1:http://MASTER:11311, or use --robot sim:HOST:PORT (hil_sim), or --robot none [--gps serial:/dev/ttyACM0@9600]"
    )]
    DevicesUnavailable,
    #[error(
        "bad --robot `{0}`: expected sim:HOST:PORT, none, ros1:http://MASTER:PORT or ros2[:DOMAIN_ID]"
    )]
    Unknown(String),
    #[error("bad --robot `{0}`: sim needs an address, e.g. sim:127.0.0.1:7300")]
    MissingAddress(String),
    #[error("bad --robot `{0}`: ros1 needs the master's URI, e.g. ros1:http://localhost:11311")]
    BadMaster(String),
    #[error("bad --robot `{0}`: the ROS 2 domain id must be a number in 0..={MAX_ROS2_DOMAIN}")]
    BadDomain(String),
}

impl SensorSpec {
    pub fn parse(spec: &str) -> Result<SensorSpec, SensorSpecError> {
        if let Some(addr) = spec.strip_prefix("sim:") {
            if addr.is_empty() {
                return Err(SensorSpecError::MissingAddress(spec.to_string()));
            }
            return Ok(SensorSpec::Sim {
                addr: addr.to_string(),
            });
        }
        if let Some(master) = spec.strip_prefix("ros1:") {
            let host = master.strip_prefix("http://").unwrap_or("");
            if host.is_empty() || host.contains(char::is_whitespace) {
                return Err(SensorSpecError::BadMaster(spec.to_string()));
            }
            return Ok(SensorSpec::Ros1 {
                master: master.to_string(),
            });
        }
        if spec == "ros2" {
            return Ok(SensorSpec::Ros2 { domain: 0 });
        }
        if let Some(d) = spec.strip_prefix("ros2:") {
            return match d.parse::<u8>() {
                Ok(domain) if domain <= MAX_ROS2_DOMAIN => Ok(SensorSpec::Ros2 { domain }),
                _ => Err(SensorSpecError::BadDomain(spec.to_string())),
            };
        }
        match spec {
            "none" => Ok(SensorSpec::None),
            "devices" => Err(SensorSpecError::DevicesUnavailable),
            _ => Err(SensorSpecError::Unknown(spec.to_string())),
        }
    }
}
