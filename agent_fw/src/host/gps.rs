//! A real GPS receiver on a serial port (`--gps serial:/dev/ttyACM0@9600`): raw NMEA
//! bytes, read without blocking the main loop, for runs whose sensors are not
//! simulated. The bytes go to the agent's own NMEA parser unchanged.

use std::io::{self, Read};
use std::time::Duration;

/// How long one read may wait for receiver bytes.
const GPS_READ_TIMEOUT: Duration = Duration::from_millis(1);
/// Bytes read per tick at most (a u-blox at 115200 baud sends ~115 per 10 ms).
const GPS_READ_CHUNK: usize = 1024;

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
    Read { path: String, source: io::Error },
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
    port: Box<dyn serialport::SerialPort>,
    path: String,
    buf: Vec<u8>,
}

impl SerialGps {
    pub fn open(spec: &GpsSpec) -> Result<SerialGps, GpsError> {
        let port = serialport::new(&spec.path, spec.baud)
            .timeout(GPS_READ_TIMEOUT)
            .open()
            .map_err(|source| GpsError::Open {
                path: spec.path.clone(),
                baud: spec.baud,
                source,
            })?;
        Ok(SerialGps {
            port,
            path: spec.path.clone(),
            buf: vec![0; GPS_READ_CHUNK],
        })
    }

    /// Appends the bytes that arrived since the last call to `out`.
    pub fn read_into(&mut self, out: &mut Vec<u8>) -> Result<(), GpsError> {
        match self.port.read(&mut self.buf) {
            Ok(n) => {
                out.extend_from_slice(self.buf.get(..n).unwrap_or(&[]));
                Ok(())
            }
            Err(e) if super::no_data_yet(&e) => Ok(()),
            Err(source) => Err(GpsError::Read {
                path: self.path.clone(),
                source,
            }),
        }
    }
}
