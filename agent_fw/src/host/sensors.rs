//! Where the onboard program's sensor data comes from (`--sensors`):
//! - `sim:ADDR`: a simulator over TCP ([`super::simproto`]); simulated time is `now`;
//! - `none`: no sensors (link bring-up, bench tests): the wall clock drives a
//!   stationary agent that can still handshake, take commands and report; with
//!   `--gps serial:PATH@BAUD` a real NMEA receiver feeds the estimator;
//! - `devices`: real drivers — not available on this build (a clear error).

/// A `--sensors` argument.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SensorSpec {
    Sim { addr: String },
    None,
}

/// A `--sensors` argument that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SensorSpecError {
    #[error(
        "--sensors devices: real sensor drivers are not available on this build; use --sensors sim:HOST:PORT (hil_sim), or --sensors none [--gps serial:/dev/ttyACM0@9600]"
    )]
    DevicesUnavailable,
    #[error("bad --sensors `{0}`: expected sim:HOST:PORT, none or devices")]
    Unknown(String),
    #[error("bad --sensors `{0}`: sim needs an address, e.g. sim:127.0.0.1:7300")]
    MissingAddress(String),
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
        match spec {
            "none" => Ok(SensorSpec::None),
            "devices" => Err(SensorSpecError::DevicesUnavailable),
            _ => Err(SensorSpecError::Unknown(spec.to_string())),
        }
    }
}
