//! Hardware abstraction: the small traits the firmware core drives and that
//! real drivers and the simulator implement. Byte links are embedded-io
//! (`Read + Write + ReadReady`, so every serial driver with an embedded-io impl
//! fits as is); sensors hand over the firmware's own sample types; delays are
//! embedded-hal's `DelayNs`. Every trait whose IO can fail has an `Error` type.
//! [`mock`] holds no_std in-memory implementations for tests.

pub use embedded_hal::delay::DelayNs;
pub use embedded_io::{ErrorType, Read, ReadReady, Write};
pub use shared_msgs::nvstore::{NvBlobStore, NvStore};

use crate::types::{ImuSample, LidarScan, MotorCommand, OdomSample};

/// The serial/radio link to the base: an embedded-io byte port that can say
/// whether a read would block. Implemented for every such port.
pub trait LinkPort: Read + Write + ReadReady {}

impl<T: Read + Write + ReadReady> LinkPort for T {}

/// Reads whatever the port has without blocking (0 if nothing is ready).
pub fn read_nonblocking<P: Read + ReadReady>(
    port: &mut P,
    buf: &mut [u8],
) -> Result<usize, P::Error> {
    if buf.is_empty() || !port.read_ready()? {
        return Ok(0);
    }
    port.read(buf)
}

/// The GPS receiver's byte stream (NMEA, possibly mixed with binary).
pub trait GpsSource {
    type Error: core::fmt::Debug;
    /// Copies the bytes available now into `buf`; never blocks; 0 if none.
    fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error>;
}

/// A GPS receiver on a UART with an embedded-io driver.
#[derive(Debug)]
pub struct UartGps<P>(pub P);

impl<P: Read + ReadReady> GpsSource for UartGps<P> {
    type Error = P::Error;
    fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        read_nonblocking(&mut self.0, buf)
    }
}

/// Inertial sensor (yaw rate and accelerations in the body frame).
pub trait ImuSensor {
    type Error: core::fmt::Debug;
    /// The next sample if one is ready (never blocks).
    fn read(&mut self) -> Result<Option<ImuSample>, Self::Error>;
}

/// Wheel odometry.
pub trait Odometer {
    type Error: core::fmt::Debug;
    /// The next sample if one is ready (never blocks).
    fn read(&mut self) -> Result<Option<OdomSample>, Self::Error>;
}

/// 2-D LIDAR.
pub trait Lidar {
    type Error: core::fmt::Debug;
    /// The newest complete scan not returned before, if any (never blocks).
    fn latest(&mut self) -> Result<Option<&LidarScan>, Self::Error>;
}

/// Drive motors (body velocity command; the driver maps it to sides or axles).
pub trait Motors {
    type Error: core::fmt::Debug;
    fn command(&mut self, cmd: MotorCommand) -> Result<(), Self::Error>;
    /// Stops the vehicle.
    fn stop(&mut self) -> Result<(), Self::Error> {
        self.command(MotorCommand::STOP)
    }
}

/// Monotonic milliseconds since an arbitrary start (boot).
pub trait Clock {
    fn now_ms(&self) -> u64;
}

pub mod mock {
    //! In-memory, no_std implementations of the HAL traits for tests and host runs.

    use core::cell::Cell;
    use core::convert::Infallible;

    use heapless::Deque;

    use super::{Clock, DelayNs, GpsSource, ImuSensor, Lidar, Motors, Odometer};
    use crate::types::{ImuSample, LidarScan, MotorCommand, OdomSample};

    /// Bytes a [`MemLink`] can hold in each direction.
    pub const LINK_BUFFER: usize = 1024;
    /// Samples a [`SampleQueue`] holds before refusing more.
    pub const SAMPLE_QUEUE: usize = 64;

    /// A byte link backed by two fixed queues: the test pushes what the base
    /// "sent" with [`MemLink::inject`], and drains what the agent wrote with [`MemLink::drain`].
    #[derive(Debug, Default)]
    pub struct MemLink {
        rx: Deque<u8, LINK_BUFFER>,
        tx: Deque<u8, LINK_BUFFER>,
    }

    impl MemLink {
        pub fn new() -> Self {
            Self::default()
        }
        /// Queues bytes for the agent to read; returns how many fitted.
        pub fn inject(&mut self, bytes: &[u8]) -> usize {
            bytes
                .iter()
                .take_while(|&&b| self.rx.push_back(b).is_ok())
                .count()
        }
        /// Moves the agent's written bytes into `out`; returns how many.
        pub fn drain(&mut self, out: &mut [u8]) -> usize {
            pop_into(&mut self.tx, out)
        }
        pub fn pending_tx(&self) -> usize {
            self.tx.len()
        }
    }

    fn pop_into<const N: usize>(q: &mut Deque<u8, N>, out: &mut [u8]) -> usize {
        let mut n = 0;
        for slot in out.iter_mut() {
            match q.pop_front() {
                Some(b) => {
                    *slot = b;
                    n += 1;
                }
                None => break,
            }
        }
        n
    }

    impl embedded_io::ErrorType for MemLink {
        type Error = Infallible;
    }

    impl embedded_io::Read for MemLink {
        /// Returns 0 when nothing is queued (a real port would block; check `read_ready`).
        fn read(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
            Ok(pop_into(&mut self.rx, buf))
        }
    }

    impl embedded_io::ReadReady for MemLink {
        fn read_ready(&mut self) -> Result<bool, Infallible> {
            Ok(!self.rx.is_empty())
        }
    }

    impl embedded_io::Write for MemLink {
        /// Writes what fits; 0 only when the buffer is full.
        fn write(&mut self, buf: &[u8]) -> Result<usize, Infallible> {
            Ok(buf
                .iter()
                .take_while(|&&b| self.tx.push_back(b).is_ok())
                .count())
        }
        fn flush(&mut self) -> Result<(), Infallible> {
            Ok(())
        }
    }

    /// GPS bytes replayed from a slice, at most `chunk` bytes per read.
    #[derive(Debug, Clone)]
    pub struct SliceGps<'a> {
        data: &'a [u8],
        pos: usize,
        chunk: usize,
    }

    impl<'a> SliceGps<'a> {
        pub fn new(data: &'a [u8], chunk: usize) -> Self {
            SliceGps {
                data,
                pos: 0,
                chunk: chunk.max(1),
            }
        }
        pub fn remaining(&self) -> usize {
            self.data.len().saturating_sub(self.pos)
        }
    }

    impl GpsSource for SliceGps<'_> {
        type Error = Infallible;
        fn read_available(&mut self, buf: &mut [u8]) -> Result<usize, Infallible> {
            let rest = self.data.get(self.pos..).unwrap_or(&[]);
            let n = rest.len().min(buf.len()).min(self.chunk);
            if let (Some(dst), Some(src)) = (buf.get_mut(..n), rest.get(..n)) {
                dst.copy_from_slice(src);
            }
            self.pos += n;
            Ok(n)
        }
    }

    /// A FIFO of samples the test pushes and the sensor trait pops.
    #[derive(Debug)]
    pub struct SampleQueue<T> {
        q: Deque<T, SAMPLE_QUEUE>,
        /// Samples refused because the queue was full.
        pub overruns: u32,
    }

    impl<T> Default for SampleQueue<T> {
        fn default() -> Self {
            SampleQueue {
                q: Deque::new(),
                overruns: 0,
            }
        }
    }

    impl<T> SampleQueue<T> {
        pub fn new() -> Self {
            Self::default()
        }
        /// Queues a sample; a full queue drops it and counts an overrun.
        pub fn push(&mut self, s: T) {
            if self.q.push_back(s).is_err() {
                self.overruns += 1;
            }
        }
        pub fn len(&self) -> usize {
            self.q.len()
        }
        pub fn is_empty(&self) -> bool {
            self.q.is_empty()
        }
        fn pop(&mut self) -> Option<T> {
            self.q.pop_front()
        }
    }

    /// An IMU fed by the test.
    pub type MockImu = SampleQueue<ImuSample>;
    /// Wheel odometry fed by the test.
    pub type MockOdometer = SampleQueue<OdomSample>;

    impl ImuSensor for SampleQueue<ImuSample> {
        type Error = Infallible;
        fn read(&mut self) -> Result<Option<ImuSample>, Infallible> {
            Ok(self.pop())
        }
    }

    impl Odometer for SampleQueue<OdomSample> {
        type Error = Infallible;
        fn read(&mut self) -> Result<Option<OdomSample>, Infallible> {
            Ok(self.pop())
        }
    }

    /// A LIDAR holding one scan; each scan is returned once.
    #[derive(Debug, Default)]
    pub struct MockLidar {
        scan: Option<LidarScan>,
        fresh: bool,
    }

    impl MockLidar {
        pub fn new() -> Self {
            Self::default()
        }
        /// Publishes a new scan (replacing an unread one).
        pub fn publish(&mut self, scan: LidarScan) {
            self.scan = Some(scan);
            self.fresh = true;
        }
    }

    impl Lidar for MockLidar {
        type Error = Infallible;
        fn latest(&mut self) -> Result<Option<&LidarScan>, Infallible> {
            let fresh = core::mem::replace(&mut self.fresh, false);
            Ok(self.scan.as_ref().filter(|_| fresh))
        }
    }

    /// Motors that record the last command and count commands and stops.
    #[derive(Debug, Default, Clone, Copy, PartialEq)]
    pub struct MockMotors {
        pub last: MotorCommand,
        pub commands: u32,
        pub stops: u32,
    }

    impl Motors for MockMotors {
        type Error = Infallible;
        fn command(&mut self, cmd: MotorCommand) -> Result<(), Infallible> {
            self.last = cmd;
            self.commands += 1;
            Ok(())
        }
        fn stop(&mut self) -> Result<(), Infallible> {
            self.stops += 1;
            self.command(MotorCommand::STOP)
        }
    }

    /// A manual clock: tests set or advance it; `DelayNs` advances it too, so
    /// code that waits on embedded-hal delays runs instantly and deterministically.
    #[derive(Debug, Default)]
    pub struct MockClock {
        now_ms: Cell<u64>,
        sub_ms_ns: Cell<u32>,
    }

    impl MockClock {
        pub fn new(start_ms: u64) -> Self {
            MockClock {
                now_ms: Cell::new(start_ms),
                sub_ms_ns: Cell::new(0),
            }
        }
        pub fn set(&self, ms: u64) {
            self.now_ms.set(self.now_ms.get().max(ms));
        }
        pub fn advance(&self, ms: u64) {
            self.now_ms.set(self.now_ms.get().saturating_add(ms));
        }
    }

    impl Clock for MockClock {
        fn now_ms(&self) -> u64 {
            self.now_ms.get()
        }
    }

    impl DelayNs for MockClock {
        fn delay_ns(&mut self, ns: u32) {
            let total = self.sub_ms_ns.get() as u64 + ns as u64;
            self.advance(total / 1_000_000);
            self.sub_ms_ns.set((total % 1_000_000) as u32);
        }
    }

    #[cfg(test)]
    mod tests {
        use super::super::{LinkPort, read_nonblocking};
        use super::*;
        use embedded_io::Write;

        fn assert_link<L: LinkPort>(_: &L) {}

        #[test]
        fn mem_link_is_a_link_port_and_moves_bytes_both_ways() {
            let mut link = MemLink::new();
            assert_link(&link);
            let mut buf = [0u8; 8];
            assert_eq!(read_nonblocking(&mut link, &mut buf), Ok(0));
            assert_eq!(link.inject(b"abc"), 3);
            assert_eq!(read_nonblocking(&mut link, &mut buf), Ok(3));
            assert_eq!(&buf[..3], b"abc");
            assert_eq!(link.write(b"xyz"), Ok(3));
            let mut out = [0u8; 8];
            assert_eq!(link.drain(&mut out), 3);
            assert_eq!(&out[..3], b"xyz");
        }

        #[test]
        fn mem_link_refuses_bytes_beyond_its_buffer() {
            let mut link = MemLink::new();
            let big = [7u8; LINK_BUFFER + 10];
            assert_eq!(link.inject(&big), LINK_BUFFER);
            assert_eq!(link.write(&big), Ok(LINK_BUFFER));
            assert_eq!(link.write(b"x"), Ok(0));
        }

        #[test]
        fn slice_gps_delivers_in_chunks_then_nothing() {
            let mut gps = SliceGps::new(b"$GPGGA,1*00\r\n", 5);
            let mut buf = [0u8; 16];
            let mut total = 0;
            for _ in 0..10 {
                let n = gps.read_available(&mut buf).unwrap_or(0);
                assert!(n <= 5);
                total += n;
            }
            assert_eq!(total, 13);
            assert_eq!(gps.remaining(), 0);
        }

        #[test]
        fn sample_queue_counts_overruns_and_lidar_returns_each_scan_once() {
            let mut imu = MockImu::new();
            for i in 0..(SAMPLE_QUEUE as u64 + 3) {
                imu.push(ImuSample {
                    t_ms: i,
                    ..ImuSample::default()
                });
            }
            assert_eq!(imu.overruns, 3);
            assert_eq!(imu.read().ok().flatten().map(|s| s.t_ms), Some(0));

            let mut lidar = MockLidar::new();
            assert!(matches!(lidar.latest(), Ok(None)));
            lidar.publish(LidarScan {
                t_ms: 5,
                angle_min: 0.0,
                angle_increment: 0.1,
                range_max: 10.0,
                ranges: heapless::Vec::new(),
            });
            assert_eq!(lidar.latest().ok().flatten().map(|s| s.t_ms), Some(5));
            assert!(matches!(lidar.latest(), Ok(None)));
        }

        #[test]
        fn motors_record_stop_and_clock_advances_with_delays() {
            let mut m = MockMotors::default();
            let _ = m.command(MotorCommand { v: 1.0, omega: 0.2 });
            let _ = m.stop();
            assert_eq!(m.last, MotorCommand::STOP);
            assert_eq!((m.commands, m.stops), (2, 1));

            let mut clock = MockClock::new(100);
            clock.delay_ms(25);
            clock.delay_us(600);
            clock.delay_us(600);
            assert_eq!(clock.now_ms(), 126);
            clock.set(50);
            assert_eq!(clock.now_ms(), 126, "the clock is monotonic");
        }
    }
}
