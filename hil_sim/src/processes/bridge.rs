//! The radio between the daemon and one agent: two pseudo-terminal pairs, the
//! daemon on one slave, the agent on the other, and a thread that moves frames
//! between the two masters through the `shared_msgs` fault injector (one
//! `FaultyChannel` per direction, clocked by simulated time so scenario outages
//! line up with the agents' clock).

use std::io::{ErrorKind, Read, Write};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};
use shared_msgs::fault::{ChannelStats, FaultConfig, FaultyChannel};
use shared_msgs::limits::MAX_WIRE_FRAME;

use super::ProcessError;

/// How long one master read waits for bytes.
const READ_TIMEOUT: Duration = Duration::from_millis(1);
/// Pause after a read error (the slave is not open yet, or was closed).
const IDLE: Duration = Duration::from_millis(2);
/// COBS frame delimiter on the wire.
const DELIMITER: u8 = 0;

/// Splits a byte stream into delimiter-terminated frames (delimiter included).
#[derive(Debug, Default)]
struct Splitter {
    buf: Vec<u8>,
}

impl Splitter {
    /// Feeds `bytes`; hands every completed frame to `out`. A run longer than a
    /// wire frame is passed on as is (the injector counts it oversize and drops it).
    fn feed(&mut self, bytes: &[u8], mut out: impl FnMut(&[u8])) {
        for &b in bytes {
            self.buf.push(b);
            if b == DELIMITER || self.buf.len() > MAX_WIRE_FRAME {
                if self.buf.len() > 1 || b != DELIMITER {
                    out(&self.buf);
                }
                self.buf.clear();
            }
        }
    }
}

/// One direction: master it reads, injector, master it writes.
struct Direction {
    splitter: Splitter,
    channel: FaultyChannel,
}

/// Frame counts of both directions.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BridgeStats {
    pub up: ChannelStats,
    pub down: ChannelStats,
}

/// A running bridge; stopped and joined on drop.
pub struct Bridge {
    /// The slave the daemon opens.
    pub daemon_port: String,
    /// The slave the agent opens.
    pub agent_port: String,
    stop: Arc<AtomicBool>,
    stats: Arc<Mutex<BridgeStats>>,
    thread: Option<JoinHandle<()>>,
}

fn pty_pair(agent: &str) -> Result<(TTYPort, String), ProcessError> {
    let pty = |e: serialport::Error| ProcessError::Pty {
        agent: agent.into(),
        why: e.to_string(),
    };
    let (mut master, slave) = TTYPort::pair().map_err(pty)?;
    let name = slave.name().ok_or_else(|| ProcessError::Pty {
        agent: agent.into(),
        why: "the pseudo-terminal slave has no name".into(),
    })?;
    // The child opens the slave by name (exclusively): ours must be closed first.
    drop(slave);
    master.set_timeout(READ_TIMEOUT).map_err(pty)?;
    Ok((master, name))
}

/// Reads what `from` has and pushes its frames into `dir` at `now`.
fn pump_in(from: &mut TTYPort, dir: &mut Direction, now: u64, buf: &mut [u8]) -> bool {
    match from.read(buf) {
        Ok(0) => false,
        Ok(n) => {
            let ch = &mut dir.channel;
            dir.splitter.feed(buf.get(..n).unwrap_or(&[]), |f| {
                let _ = ch.push(now, f);
            });
            true
        }
        Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => false,
        Err(_) => {
            // EIO: no one has the slave open (yet); nothing to read.
            std::thread::sleep(IDLE);
            false
        }
    }
}

/// Writes the frames due at `now` to `to`; a frame the pty cannot take is lost.
fn pump_out(to: &mut TTYPort, dir: &mut Direction, now: u64) {
    let mut frame = [0u8; MAX_WIRE_FRAME];
    while let Some(n) = dir.channel.poll_deliver(now, &mut frame) {
        if let Some(bytes) = frame.get(..n) {
            let _ = to.write_all(bytes);
        }
    }
}

impl Bridge {
    /// Opens the two pairs and starts the thread; `clock` is simulated ms.
    pub fn start(
        agent: &str,
        up: FaultConfig,
        down: FaultConfig,
        clock: Arc<AtomicU64>,
    ) -> Result<Bridge, ProcessError> {
        let (mut daemon_master, daemon_port) = pty_pair(agent)?;
        let (mut agent_master, agent_port) = pty_pair(agent)?;
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(Mutex::new(BridgeStats::default()));
        let (stop2, stats2) = (stop.clone(), stats.clone());
        let mut upd = Direction {
            splitter: Splitter::default(),
            channel: FaultyChannel::new(up),
        };
        let mut downd = Direction {
            splitter: Splitter::default(),
            channel: FaultyChannel::new(down),
        };
        let thread = std::thread::Builder::new()
            .name(format!("radio-{agent}"))
            .spawn(move || {
                let mut buf = [0u8; 1024];
                while !stop2.load(Ordering::Relaxed) {
                    let now = clock.load(Ordering::Relaxed);
                    let a = pump_in(&mut agent_master, &mut upd, now, &mut buf);
                    let d = pump_in(&mut daemon_master, &mut downd, now, &mut buf);
                    pump_out(&mut daemon_master, &mut upd, now);
                    pump_out(&mut agent_master, &mut downd, now);
                    if !(a || d) {
                        std::thread::yield_now();
                    }
                    if let Ok(mut s) = stats2.lock() {
                        s.up = upd.channel.stats();
                        s.down = downd.channel.stats();
                    }
                }
            })
            .map_err(|e| ProcessError::Pty {
                agent: agent.into(),
                why: format!("cannot start the radio thread: {e}"),
            })?;
        Ok(Bridge {
            daemon_port,
            agent_port,
            stop,
            stats,
            thread: Some(thread),
        })
    }

    pub fn stats(&self) -> BridgeStats {
        self.stats.lock().map(|s| *s).unwrap_or_default()
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_splitter_cuts_at_delimiters_across_chunks() {
        let mut s = Splitter::default();
        let mut frames: Vec<Vec<u8>> = Vec::new();
        s.feed(&[1, 2], |f| frames.push(f.to_vec()));
        s.feed(&[3, 0, 0, 4, 0], |f| frames.push(f.to_vec()));
        assert_eq!(frames, vec![vec![1, 2, 3, 0], vec![4, 0]]);
    }

    #[test]
    fn the_bridge_carries_bytes_both_ways_between_the_slaves() {
        let clock = Arc::new(AtomicU64::new(0));
        let b = Bridge::start("t", FaultConfig::default(), FaultConfig::default(), clock)
            .expect("bridge");
        let open = |p: &str| {
            serialport::new(p, 115_200)
                .timeout(Duration::from_millis(200))
                .open()
                .expect("open slave")
        };
        let mut d = open(&b.daemon_port);
        let mut a = open(&b.agent_port);
        let mut got = [0u8; 16];
        d.write_all(&[9, 8, 7, 0]).expect("write");
        let mut n = 0;
        for _ in 0..20 {
            n += a.read(&mut got[n..]).unwrap_or(0);
            if n >= 4 {
                break;
            }
        }
        assert_eq!(&got[..n], &[9, 8, 7, 0]);
        a.write_all(&[5, 0]).expect("write");
        let mut n = 0;
        for _ in 0..20 {
            n += d.read(&mut got[n..]).unwrap_or(0);
            if n >= 2 {
                break;
            }
        }
        assert_eq!(&got[..n], &[5, 0]);
        assert_eq!(b.stats().down.delivered, 1);
    }
}
