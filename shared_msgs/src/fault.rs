//! A seeded fault injector for one direction of a radio link.
//!
//! [`FaultyChannel`] stands in for the radio in tests, the link simulator
//! ([`crate::linksim`]) and `hil_sim`: whole frames go in with [`FaultyChannel::push`]
//! and come out at their delivery instant with [`FaultyChannel::poll_deliver`], after
//! loss, duplication, reordering, bit corruption, bursty outages (scheduled windows
//! and/or a time-based Gilbert–Elliott model), latency, jitter and a serial
//! bandwidth limit (57600 baud 8N1 ⇒ 5760 B/s). Like the link session it owns no
//! clock: the caller passes `now` (milliseconds) in. Every random choice comes
//! from a xoshiro256++ generator seeded from [`FaultConfig::seed`], so a run is
//! reproduced exactly by its seed. Memory is fixed: `N` frame slots of
//! [`MAX_WIRE_FRAME`] bytes; a push into a full channel is dropped (drop-tail) and
//! counted as loss.

use heapless::Vec;
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::limits::MAX_WIRE_FRAME;

/// Scheduled outage windows one [`FaultConfig`] can hold.
pub const MAX_OUTAGE_WINDOWS: usize = 4;
/// Frame slots of a [`FaultyChannel`] unless another capacity is named.
pub const DEFAULT_CHANNEL_FRAMES: usize = 32;
/// Bits on the serial line per payload byte (8N1: start + 8 data + stop).
pub const BITS_PER_BYTE: u32 = 10;
/// Most bits one corruption event flips.
pub const MAX_FLIPPED_BITS: u32 = 3;
/// Bound on Gilbert–Elliott state switches evaluated per push (protects against
/// a degenerate model with tiny mean durations and a large jump in time).
const MAX_GE_STEPS: u32 = 10_000;

/// A scheduled outage: nothing transmitted in `[start_ms, start_ms + duration_ms)` arrives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutageWindow {
    pub start_ms: u64,
    pub duration_ms: u64,
}

impl OutageWindow {
    pub fn contains(&self, t: u64) -> bool {
        t >= self.start_ms && t - self.start_ms < self.duration_ms
    }
}

/// A two-state (good/bad) bursty channel over time: the state lasts an
/// exponentially distributed time with the given mean; while bad, frames are
/// lost with probability `loss_bad` (1.0 = a full outage).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GilbertElliott {
    pub mean_good_ms: u32,
    pub mean_bad_ms: u32,
    pub loss_bad: f32,
}

/// What the channel does to frames. Probabilities are per frame, in `[0, 1]`.
#[derive(Clone, Debug, PartialEq)]
pub struct FaultConfig {
    /// Seed of every random choice.
    pub seed: u64,
    /// Frame silently lost.
    pub loss: f32,
    /// Frame delivered twice (the copy shortly after the original).
    pub duplicate: f32,
    /// Frame held back by up to `reorder_delay_ms` extra, so later frames overtake it.
    pub reorder: f32,
    pub reorder_delay_ms: u32,
    /// 1..=[`MAX_FLIPPED_BITS`] random bits of the frame flipped.
    pub corrupt: f32,
    /// Scheduled outage windows (checked at the instant a frame starts transmitting).
    pub outages: Vec<OutageWindow, MAX_OUTAGE_WINDOWS>,
    /// Random bursty outages on top of the scheduled ones.
    pub gilbert_elliott: Option<GilbertElliott>,
    /// Propagation + radio processing delay.
    pub latency_ms: u32,
    /// Uniform extra delay in `[0, jitter_ms]` per frame.
    pub jitter_ms: u32,
    /// Serial line rate; `None` = unlimited bandwidth.
    pub baud: Option<u32>,
}

impl Default for FaultConfig {
    /// A perfect link: no faults, no delay, unlimited bandwidth.
    fn default() -> Self {
        FaultConfig {
            seed: 0,
            loss: 0.0,
            duplicate: 0.0,
            reorder: 0.0,
            reorder_delay_ms: 100,
            corrupt: 0.0,
            outages: Vec::new(),
            gilbert_elliott: None,
            latency_ms: 0,
            jitter_ms: 0,
            baud: None,
        }
    }
}

impl FaultConfig {
    /// A clean 57600-baud telemetry radio with 20 ms latency and 5 ms jitter.
    pub fn radio_57600(seed: u64) -> Self {
        FaultConfig {
            seed,
            latency_ms: 20,
            jitter_ms: 5,
            baud: Some(57_600),
            ..FaultConfig::default()
        }
    }

    /// Adds a scheduled outage; returns `false` (and changes nothing) when
    /// [`MAX_OUTAGE_WINDOWS`] are already set.
    pub fn add_outage(&mut self, start_ms: u64, duration_ms: u64) -> bool {
        self.outages
            .push(OutageWindow {
                start_ms,
                duration_ms,
            })
            .is_ok()
    }
}

/// What happened to one pushed frame (its copy, if duplicated, is not reported separately).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fate {
    /// Will be delivered at the given instant (possibly corrupted).
    Queued { deliver_at: u64 },
    /// Lost to random loss.
    Lost,
    /// Lost to an outage (scheduled or Gilbert–Elliott).
    Outage,
    /// The channel's frame slots were full.
    DropTail,
    /// Longer than one radio packet ([`MAX_WIRE_FRAME`]); the radio cannot send it.
    Oversize,
}

/// Counters of one channel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ChannelStats {
    pub pushed: u32,
    pub bytes_pushed: u64,
    pub delivered: u32,
    pub lost: u32,
    pub outage_dropped: u32,
    pub drop_tail: u32,
    pub oversize: u32,
    pub duplicated: u32,
    pub corrupted: u32,
    pub reordered: u32,
}

impl ChannelStats {
    /// Frames that never arrived, for any reason.
    pub fn dropped(&self) -> u32 {
        self.lost + self.outage_dropped + self.drop_tail + self.oversize
    }
}

#[derive(Clone, Copy)]
struct InFlight {
    /// 0 = free slot.
    len: u16,
    deliver_at: u64,
    /// Push order, breaks ties between equal delivery instants (FIFO).
    order: u64,
    bytes: [u8; MAX_WIRE_FRAME],
}

impl InFlight {
    const EMPTY: InFlight = InFlight {
        len: 0,
        deliver_at: 0,
        order: 0,
        bytes: [0; MAX_WIRE_FRAME],
    };
}

/// One direction of a faulty radio link with `N` frame slots.
pub struct FaultyChannel<const N: usize = DEFAULT_CHANNEL_FRAMES> {
    config: FaultConfig,
    rng: Xoshiro256PlusPlus,
    slots: [InFlight; N],
    next_order: u64,
    /// The transmitter is busy serialising until this instant (microseconds).
    tx_busy_until_us: u64,
    ge_bad: bool,
    ge_next_switch: u64,
    stats: ChannelStats,
}

impl<const N: usize> FaultyChannel<N> {
    pub fn new(config: FaultConfig) -> Self {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(config.seed);
        let ge_next_switch = match config.gilbert_elliott {
            Some(ge) => exponential_ms(&mut rng, ge.mean_good_ms),
            None => u64::MAX,
        };
        FaultyChannel {
            config,
            rng,
            slots: [InFlight::EMPTY; N],
            next_order: 0,
            tx_busy_until_us: 0,
            ge_bad: false,
            ge_next_switch,
            stats: ChannelStats::default(),
        }
    }

    pub fn config(&self) -> &FaultConfig {
        &self.config
    }

    pub fn stats(&self) -> ChannelStats {
        self.stats
    }

    /// Frames queued for delivery.
    pub fn queued(&self) -> usize {
        self.slots.iter().filter(|s| s.len != 0).count()
    }

    /// Instant (ms, rounded up) at which the transmitter has finished serialising
    /// everything pushed so far. A driver that models a UART with no deep buffer
    /// pushes the next frame only at or after this instant.
    pub fn tx_idle_at(&self) -> u64 {
        self.tx_busy_until_us.div_ceil(1000)
    }

    /// Time to serialise `len` bytes on the line, in microseconds (0 if unlimited).
    pub fn serialisation_us(&self, len: usize) -> u64 {
        match self.config.baud {
            Some(baud) if baud > 0 => {
                (len as u64) * u64::from(BITS_PER_BYTE) * 1_000_000 / u64::from(baud)
            }
            _ => 0,
        }
    }

    /// Hands one frame (delimiter included) to the radio at `now`.
    pub fn push(&mut self, now: u64, frame: &[u8]) -> Fate {
        self.stats.pushed = self.stats.pushed.saturating_add(1);
        self.stats.bytes_pushed = self.stats.bytes_pushed.saturating_add(frame.len() as u64);
        if frame.is_empty() || frame.len() > MAX_WIRE_FRAME {
            self.stats.oversize = self.stats.oversize.saturating_add(1);
            return Fate::Oversize;
        }
        let Some(slot) = self.free_slot() else {
            self.stats.drop_tail = self.stats.drop_tail.saturating_add(1);
            return Fate::DropTail;
        };
        // Airtime is spent whatever happens to the frame afterwards.
        let start_us = self.tx_busy_until_us.max(now.saturating_mul(1000));
        let end_us = start_us.saturating_add(self.serialisation_us(frame.len()));
        self.tx_busy_until_us = end_us;
        let start_ms = start_us / 1000;

        if self.in_outage(start_ms) {
            self.stats.outage_dropped = self.stats.outage_dropped.saturating_add(1);
            return Fate::Outage;
        }
        if self.chance(self.config.loss) {
            self.stats.lost = self.stats.lost.saturating_add(1);
            return Fate::Lost;
        }
        let mut deliver_at = end_us.div_ceil(1000) + u64::from(self.config.latency_ms);
        deliver_at += self.uniform_upto(self.config.jitter_ms);
        if self.chance(self.config.reorder) {
            self.stats.reordered = self.stats.reordered.saturating_add(1);
            deliver_at += 1 + self.uniform_upto(self.config.reorder_delay_ms.saturating_sub(1));
        }
        let corrupt = self.chance(self.config.corrupt);
        self.store(slot, frame, deliver_at);
        if corrupt {
            self.stats.corrupted = self.stats.corrupted.saturating_add(1);
            self.corrupt_slot(slot);
        }
        if self.chance(self.config.duplicate)
            && let Some(copy) = self.free_slot()
        {
            self.stats.duplicated = self.stats.duplicated.saturating_add(1);
            let later = deliver_at + 1 + self.uniform_upto(self.config.jitter_ms);
            let bytes = self.slots[slot].bytes;
            let len = usize::from(self.slots[slot].len);
            self.store(copy, &bytes[..len], later);
        }
        Fate::Queued { deliver_at }
    }

    /// Earliest delivery instant of a queued frame.
    pub fn next_delivery(&self) -> Option<u64> {
        self.earliest().map(|i| self.slots[i].deliver_at)
    }

    /// Copies the next frame due at `now` into `out` and returns its length.
    /// A frame longer than `out` is cut to `out.len()` (as a short receive
    /// buffer would); give `out` [`MAX_WIRE_FRAME`] bytes to avoid that.
    pub fn poll_deliver(&mut self, now: u64, out: &mut [u8]) -> Option<usize> {
        let i = self.earliest()?;
        let slot = &mut self.slots[i];
        if slot.deliver_at > now {
            return None;
        }
        let n = usize::from(slot.len).min(out.len());
        out[..n].copy_from_slice(&slot.bytes[..n]);
        slot.len = 0;
        self.stats.delivered = self.stats.delivered.saturating_add(1);
        Some(n)
    }

    fn earliest(&self) -> Option<usize> {
        self.slots
            .iter()
            .enumerate()
            .filter(|(_, s)| s.len != 0)
            .min_by_key(|(_, s)| (s.deliver_at, s.order))
            .map(|(i, _)| i)
    }

    fn free_slot(&self) -> Option<usize> {
        self.slots.iter().position(|s| s.len == 0)
    }

    fn store(&mut self, slot: usize, frame: &[u8], deliver_at: u64) {
        let s = &mut self.slots[slot];
        s.bytes[..frame.len()].copy_from_slice(frame);
        s.len = frame.len() as u16;
        s.deliver_at = deliver_at;
        s.order = self.next_order;
        self.next_order += 1;
    }

    fn corrupt_slot(&mut self, slot: usize) {
        let len = u64::from(self.slots[slot].len);
        let flips = 1 + self.uniform_upto(MAX_FLIPPED_BITS - 1);
        for _ in 0..flips {
            let bit = self.rng.next_u64() % (len * 8);
            let byte = (bit / 8) as usize;
            self.slots[slot].bytes[byte] ^= 1 << (bit % 8);
        }
    }

    fn in_outage(&mut self, t: u64) -> bool {
        if self.config.outages.iter().any(|w| w.contains(t)) {
            return true;
        }
        let Some(ge) = self.config.gilbert_elliott else {
            return false;
        };
        let mut steps = 0;
        while self.ge_next_switch <= t && steps < MAX_GE_STEPS {
            self.ge_bad = !self.ge_bad;
            let mean = if self.ge_bad {
                ge.mean_bad_ms
            } else {
                ge.mean_good_ms
            };
            self.ge_next_switch = self
                .ge_next_switch
                .saturating_add(exponential_ms(&mut self.rng, mean));
            steps += 1;
        }
        self.ge_bad && self.chance(ge.loss_bad)
    }

    fn chance(&mut self, p: f32) -> bool {
        p > 0.0 && unit(&mut self.rng) < f64::from(p)
    }

    /// Uniform integer in `[0, max]`.
    fn uniform_upto(&mut self, max: u32) -> u64 {
        if max == 0 {
            0
        } else {
            self.rng.next_u64() % (u64::from(max) + 1)
        }
    }
}

/// Uniform in `[0, 1)` with 53 random bits.
fn unit(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// Exponentially distributed duration with the given mean, at least 1 ms.
fn exponential_ms(rng: &mut Xoshiro256PlusPlus, mean_ms: u32) -> u64 {
    let u = 1.0 - unit(rng); // (0, 1]
    let d = -libm::log(u) * f64::from(mean_ms);
    (d as u64).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drain<const N: usize>(
        ch: &mut FaultyChannel<N>,
        until: u64,
    ) -> heapless::Vec<(u64, u8), 256> {
        let mut got = heapless::Vec::new();
        let mut buf = [0u8; MAX_WIRE_FRAME];
        while let Some(t) = ch.next_delivery() {
            if t > until {
                break;
            }
            while let Some(n) = ch.poll_deliver(t, &mut buf) {
                assert!(n > 0);
                let _ = got.push((t, buf[0]));
            }
        }
        got
    }

    #[test]
    fn perfect_channel_delivers_everything_in_order_immediately() {
        let mut ch: FaultyChannel<8> = FaultyChannel::new(FaultConfig::default());
        for i in 0..5u8 {
            assert_eq!(ch.push(10, &[i, 1, 2]), Fate::Queued { deliver_at: 10 });
        }
        let got = drain(&mut ch, 100);
        let order: heapless::Vec<u8, 8> = got.iter().map(|g| g.1).collect();
        assert_eq!(&order[..], &[0, 1, 2, 3, 4]);
        assert_eq!(ch.stats().delivered, 5);
        assert_eq!(ch.queued(), 0);
    }

    #[test]
    fn baud_limit_serialises_frames_back_to_back() {
        // 57600 baud 8N1 = 5760 B/s: 240 bytes take 41.67 ms.
        let mut ch: FaultyChannel<8> = FaultyChannel::new(FaultConfig {
            baud: Some(57_600),
            latency_ms: 10,
            ..FaultConfig::default()
        });
        let frame = [7u8; MAX_WIRE_FRAME];
        let a = ch.push(0, &frame);
        let b = ch.push(0, &frame);
        assert_eq!(
            a,
            Fate::Queued {
                deliver_at: 42 + 10
            }
        );
        assert_eq!(
            b,
            Fate::Queued {
                deliver_at: 84 + 10
            }
        );
        assert_eq!(ch.tx_idle_at(), 84);
        // Nothing is delivered before its instant.
        let mut buf = [0u8; MAX_WIRE_FRAME];
        assert_eq!(ch.poll_deliver(51, &mut buf), None);
        assert_eq!(ch.poll_deliver(52, &mut buf), Some(MAX_WIRE_FRAME));
    }

    #[test]
    fn full_channel_drops_tail_and_oversize_is_refused() {
        let mut ch: FaultyChannel<2> = FaultyChannel::new(FaultConfig::default());
        assert!(matches!(ch.push(0, &[1]), Fate::Queued { .. }));
        assert!(matches!(ch.push(0, &[2]), Fate::Queued { .. }));
        assert_eq!(ch.push(0, &[3]), Fate::DropTail);
        assert_eq!(ch.push(0, &[0u8; MAX_WIRE_FRAME + 1]), Fate::Oversize);
        assert_eq!(ch.stats().dropped(), 2);
    }

    #[test]
    fn scheduled_outage_drops_only_inside_the_window() {
        let mut cfg = FaultConfig::default();
        assert!(cfg.add_outage(1_000, 30_000));
        let mut ch: FaultyChannel<4> = FaultyChannel::new(cfg);
        assert!(matches!(ch.push(999, &[1]), Fate::Queued { .. }));
        assert_eq!(ch.push(1_000, &[2]), Fate::Outage);
        assert_eq!(ch.push(30_999, &[3]), Fate::Outage);
        assert!(matches!(ch.push(31_000, &[4]), Fate::Queued { .. }));
    }

    #[test]
    fn loss_rate_matches_configuration_and_seed_reproduces() {
        let run = |seed| {
            let mut ch: FaultyChannel<4> = FaultyChannel::new(FaultConfig {
                seed,
                loss: 0.3,
                ..FaultConfig::default()
            });
            let mut fates = [false; 2000];
            let mut buf = [0u8; 8];
            for (t, f) in fates.iter_mut().enumerate() {
                *f = matches!(ch.push(t as u64, &[1, 2, 3]), Fate::Lost);
                while ch.poll_deliver(t as u64, &mut buf).is_some() {}
            }
            fates
        };
        let a = run(7);
        let lost = a.iter().filter(|l| **l).count();
        assert!((500..700).contains(&lost), "lost {lost} of 2000 at p=0.3");
        assert_eq!(a, run(7));
        assert_ne!(a, run(8));
    }

    #[test]
    fn corruption_duplication_and_reordering_happen() {
        let mut ch: FaultyChannel<64> = FaultyChannel::new(FaultConfig {
            seed: 3,
            duplicate: 0.3,
            reorder: 0.3,
            reorder_delay_ms: 50,
            corrupt: 0.3,
            ..FaultConfig::default()
        });
        let mut corrupted = 0;
        let mut out = heapless::Vec::<u8, 128>::new();
        let mut buf = [0u8; MAX_WIRE_FRAME];
        for i in 0..40u8 {
            let _ = ch.push(u64::from(i), &[i; 16]);
        }
        for t in 0..200 {
            while let Some(n) = ch.poll_deliver(t, &mut buf) {
                if buf[..n].iter().any(|b| *b != buf[0]) {
                    corrupted += 1;
                }
                let _ = out.push(buf[0]);
            }
        }
        let s = ch.stats();
        assert!(
            s.duplicated > 0 && s.reordered > 0 && s.corrupted > 0,
            "{s:?}"
        );
        assert_eq!(out.len() as u32, 40 + s.duplicated);
        assert!(corrupted > 0);
        assert!(out.windows(2).any(|w| w[1] < w[0]), "some frame overtaken");
    }

    #[test]
    fn gilbert_elliott_loses_frames_in_bursts() {
        let mut ch: FaultyChannel<4> = FaultyChannel::new(FaultConfig {
            seed: 11,
            gilbert_elliott: Some(GilbertElliott {
                mean_good_ms: 5_000,
                mean_bad_ms: 1_000,
                loss_bad: 1.0,
            }),
            ..FaultConfig::default()
        });
        let mut buf = [0u8; 4];
        let mut runs = 0;
        let mut prev = false;
        let mut lost = 0;
        for t in (0..120_000u64).step_by(10) {
            let l = ch.push(t, &[1]) == Fate::Outage;
            while ch.poll_deliver(t, &mut buf).is_some() {}
            lost += u32::from(l);
            if l && !prev {
                runs += 1;
            }
            prev = l;
        }
        // ~1/6 of the time bad, in a handful of long bursts (not scattered).
        assert!(runs > 3 && runs < 60, "{runs} bursts");
        assert!(lost / runs > 10, "bursts average {} frames", lost / runs);
    }
}
