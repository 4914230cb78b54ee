//! GPS input: NMEA 0183 bytes from the receiver → [`GpsFix`] epochs with fix
//! quality and HDOP, convertible to the mission's local ENU frame.
//!
//! - [`framer`]: byte stream → checksummed sentence lines (fixed buffer, resync at `$`).
//! - [`receiver`]: sentences → one fix per epoch, with drop counters.
//! - [`fix`]: the fix type the estimator consumes.
//! - [`uart`]: the receiver's serial port through `embedded-hal-nb` (the one
//!   driver for a Linux computer's tty and a microcontroller's UART).

pub mod fix;
pub mod framer;
pub mod receiver;
pub mod uart;

pub use fix::{FixMode, FixQuality, GpsFix};
pub use framer::{LINE_CAPACITY, LineError, NmeaFramer};
pub use receiver::{EPOCH_HOLD_MS, GpsReceiver, GpsStats};
pub use uart::{UART_CHUNK, UartGps, UartStats};
