//! A real GPS receiver on a serial port (`--gps serial:/dev/ttyACM0@9600`): raw NMEA
//! bytes, read without blocking the main loop, for runs whose sensors are not
//! simulated. The driver is the firmware core's [`UartGps`] (embedded-hal-nb)
//! over `linux-embedded-hal`'s tty, the same driver a microcontroller runs; the
//! bytes go to the agent's own NMEA parser unchanged.

use std::time::Duration;

use linux_embedded_hal::{Serial, SerialError};

use crate::perception::gps::UartGps;

/// A `--gps` argument or port that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum GpsError {
    #[error("bad --gps `{spec}`: {problem} (expected serial:/dev/ttyX@BAUD)")]
    Spec { spec: String, problem: &'static str },
    #[error("GPS serial port {path}: cannot open it at {baud} baud: {source}")]
    Open {
        path: String,
        baud: u32,
        source: serialport::Error,
    },
    #[error("GPS serial port {path}: {source}")]
    Read { path: String, source: SerialError },
}

/// Where the receiver is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GpsSpec {
    pub path: String,
    pub baud: u32,
}

impl GpsSpec {
    pub fn parse(spec: &str) -> Result<GpsSpec, GpsError> {
        let bad = |problem| GpsError::Spec {
            spec: spec.to_string(),
            problem,
        };
        let rest = spec
            .strip_prefix("serial:")
            .ok_or(bad("unknown GPS kind"))?;
        let (path, baud) = super::link::parse_serial_port(rest).map_err(bad)?;
        Ok(GpsSpec {
            path: path.to_string(),
            baud,
        })
    }
}

/// An open receiver.
pub struct SerialGps {
    driver: Box<UartGps<Serial>>,
    path: String,
}

impl SerialGps {
    pub fn open(spec: &GpsSpec) -> Result<SerialGps, GpsError> {
        // A zero timeout: a read returns at once when no byte is waiting.
        let builder = serialport::new(&spec.path, spec.baud).timeout(Duration::ZERO);
        let port = Serial::open_from_builder(builder).map_err(|source| GpsError::Open {
            path: spec.path.clone(),
            baud: spec.baud,
            source,
        })?;
        Ok(SerialGps {
            driver: Box::new(UartGps::new(port)),
            path: spec.path.clone(),
        })
    }

    /// Appends the bytes that arrived since the last call to `out`.
    pub fn read_into(&mut self, out: &mut Vec<u8>) -> Result<(), GpsError> {
        match self.driver.poll() {
            Ok(bytes) => {
                out.extend_from_slice(bytes);
                Ok(())
            }
            Err(source) => Err(GpsError::Read {
                path: self.path.clone(),
                source,
            }),
        }
    }

    /// The port's byte and line-error counters.
    pub fn stats(&self) -> crate::perception::gps::UartStats {
        self.driver.stats()
    }
}
