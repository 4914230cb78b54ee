//! What the caller hands [`super::Agent::step`] (sensor data since the last step) and
//! what it takes back (the motor command, the primitive, and the NV record to write).

use shared_msgs::PrimitiveKind;

use crate::executor::PersistedState;
use crate::executor::persist::{PERSIST_CAPACITY, PersistError};
use crate::perception::gps::GpsFix;
use crate::types::{ImuSample, LidarScan, MotorCommand, OdomSample};

/// Sensor data that arrived since the previous step.
#[derive(Clone, Copy, Debug, Default)]
pub struct SensorInputs<'a> {
    /// Raw bytes from the GPS receiver (NMEA), any chunking.
    pub gps_bytes: &'a [u8],
    /// A fix already decoded by the robot's own driver (a ROS `NavSatFix`), for
    /// receivers that do not hand over NMEA; fused exactly like a parsed one.
    pub gps_fix: Option<GpsFix>,
    pub imu: Option<ImuSample>,
    pub odom: Option<OdomSample>,
    pub scan: Option<&'a LidarScan>,
}

/// The encoded executor record to write to the NV store under
/// `shared_msgs::nvstore::NvKey::ExecutorState`.
#[derive(Clone, Debug, PartialEq)]
pub struct PersistRecord {
    buf: [u8; PERSIST_CAPACITY],
    len: usize,
}

impl PersistRecord {
    /// Encodes `state` (see [`PersistedState::encode`]).
    pub fn encode(state: &PersistedState) -> Result<PersistRecord, PersistError> {
        let mut buf = [0u8; PERSIST_CAPACITY];
        let len = state.encode(&mut buf)?.len();
        Ok(PersistRecord { buf, len })
    }

    /// The bytes to store.
    pub fn bytes(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }
}

/// What one step hands back.
#[derive(Clone, Debug, PartialEq)]
pub struct Actuation {
    /// Apply to the motors now (held between control ticks; `STOP` when not driving).
    pub motor: MotorCommand,
    pub primitive: PrimitiveKind,
    /// The executor's durable state changed: write this record before acting further.
    pub persist: Option<PersistRecord>,
}
