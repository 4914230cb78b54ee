//! The GPS receiver's serial port, through `embedded-hal-nb`'s serial `Read`:
//! one driver for every board. On the Linux onboard computer the port is
//! `linux-embedded-hal`'s `Serial` (the `std` program's `--gps serial:…`); on
//! a microcontroller it is the HAL's UART. The driver only moves bytes: the
//! NMEA framing, checksums and fixes are [`super::GpsReceiver`]'s.
//!
//! Reads are non-blocking and bounded: [`UartGps::poll`] takes what has
//! arrived, at most [`UART_CHUNK`] bytes a call. A line error (overrun,
//! framing, parity, noise) loses bytes, which the NMEA checksum then catches:
//! it is counted and reading goes on. Any other error is the port's own (a
//! receiver unplugged) and goes back to the caller.

use embedded_hal_nb::serial::{Error, ErrorKind, Read};

/// Bytes one [`UartGps::poll`] moves at most (a u-blox at 115200 baud sends
/// about 115 bytes per 10 ms tick).
pub const UART_CHUNK: usize = 1024;

/// Counters of the port's line errors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct UartStats {
    pub bytes: u64,
    pub overruns: u32,
    pub line_errors: u32,
}

/// A GPS receiver on a serial port `U`.
pub struct UartGps<U> {
    uart: U,
    buf: [u8; UART_CHUNK],
    stats: UartStats,
}

impl<U: Read<u8>> UartGps<U> {
    pub fn new(uart: U) -> Self {
        UartGps {
            uart,
            buf: [0; UART_CHUNK],
            stats: UartStats::default(),
        }
    }

    /// The bytes that arrived since the last call (at most [`UART_CHUNK`]),
    /// or the port's error.
    pub fn poll(&mut self) -> Result<&[u8], U::Error> {
        let mut n = 0;
        while n < UART_CHUNK {
            match self.uart.read() {
                Ok(b) => {
                    if let Some(slot) = self.buf.get_mut(n) {
                        *slot = b;
                    }
                    n += 1;
                }
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(e)) => match e.kind() {
                    ErrorKind::Overrun => {
                        self.stats.overruns = self.stats.overruns.saturating_add(1)
                    }
                    ErrorKind::FrameFormat | ErrorKind::Parity | ErrorKind::Noise => {
                        self.stats.line_errors = self.stats.line_errors.saturating_add(1)
                    }
                    _ => return Err(e),
                },
            }
        }
        self.stats.bytes = self.stats.bytes.saturating_add(n as u64);
        Ok(self.buf.get(..n).unwrap_or(&[]))
    }

    pub fn stats(&self) -> UartStats {
        self.stats
    }

    pub fn uart(&self) -> &U {
        &self.uart
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scripted port: each step is a byte, "nothing yet", or an error.
    enum Step {
        Byte(u8),
        Idle,
        Fail(ErrorKind),
    }

    struct Script<'a>(core::slice::Iter<'a, Step>);

    impl embedded_hal_nb::serial::ErrorType for Script<'_> {
        type Error = ErrorKind;
    }

    impl Read<u8> for Script<'_> {
        fn read(&mut self) -> nb::Result<u8, ErrorKind> {
            match self.0.next() {
                Some(Step::Byte(b)) => Ok(*b),
                Some(Step::Fail(k)) => Err(nb::Error::Other(*k)),
                Some(Step::Idle) | None => Err(nb::Error::WouldBlock),
            }
        }
    }

    #[test]
    fn bytes_come_until_the_port_has_none_and_line_errors_are_counted_not_fatal() {
        use Step::*;
        let steps = [
            Byte(b'$'),
            Fail(ErrorKind::Overrun),
            Byte(b'G'),
            Fail(ErrorKind::Parity),
            Fail(ErrorKind::Noise),
            Idle,
            Byte(b'P'),
        ];
        let mut gps = UartGps::new(Script(steps.iter()));
        assert_eq!(gps.poll(), Ok(&b"$G"[..]));
        assert_eq!(gps.poll(), Ok(&b"P"[..]));
        assert_eq!(gps.poll(), Ok(&b""[..]));
        assert_eq!(
            gps.stats(),
            UartStats {
                bytes: 3,
                overruns: 1,
                line_errors: 2
            }
        );
    }

    #[test]
    fn a_port_error_is_returned_and_a_poll_is_bounded_by_the_chunk() {
        let unplugged = [Step::Byte(1), Step::Fail(ErrorKind::Other)];
        let mut gps = UartGps::new(Script(unplugged.iter()));
        assert_eq!(gps.poll(), Err(ErrorKind::Other));
        let flood: std::vec::Vec<Step> = (0..UART_CHUNK + 5).map(|i| Step::Byte(i as u8)).collect();
        let mut gps = UartGps::new(Script(flood.iter()));
        assert_eq!(gps.poll().map(<[u8]>::len), Ok(UART_CHUNK));
        assert_eq!(gps.poll().map(<[u8]>::len), Ok(5));
    }
}
