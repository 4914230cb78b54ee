//! GPS input: NMEA 0183 bytes from the receiver → [`GpsFix`] epochs with fix
//! quality and HDOP, convertible to the mission's local ENU frame.
//!
//! - [`framer`]: byte stream → checksummed sentence lines (fixed buffer, resync at `$`).
//! - [`receiver`]: sentences → one fix per epoch, with drop counters.
//! - [`fix`]: the fix type the estimator consumes.

pub mod fix;
pub mod framer;
pub mod receiver;

pub use fix::{FixMode, FixQuality, GpsFix};
pub use framer::{LINE_CAPACITY, LineError, NmeaFramer};
pub use receiver::{EPOCH_HOLD_MS, GpsReceiver, GpsStats};
