//! Round-trip time estimation and the retransmission timeout (RFC 6298).
//!
//! SRTT/RTTVAR are kept in scaled integers (SRTT×8, RTTVAR×4, as in most TCP
//! stacks) so the firmware needs no floating point. Samples come only from
//! messages acknowledged after a single transmission (Karn's rule: the caller
//! decides, see [`super::reliable`]). Exponential backoff is applied per message
//! by [`RttEstimator::backed_off`], so one long-lost message does not inflate the
//! timer of the others; a fresh sample always resets to the measured RTO.

/// RFC 6298 clock granularity G, milliseconds.
const GRANULARITY_MS: u32 = 1;
/// Most doublings of the RTO for one message (the RTO is also capped at `max_rto_ms`).
pub const MAX_BACKOFF_SHIFT: u8 = 10;

/// SRTT/RTTVAR estimator with RTO bounds (32-bit milliseconds inside; RTTs
/// and RTOs are far below the 2^32 ms ≈ 49 days this allows).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RttEstimator {
    /// SRTT × 8, ms; `None` before the first sample.
    srtt_x8: Option<u32>,
    /// RTTVAR × 4, ms.
    rttvar_x4: u32,
    min_rto_ms: u32,
    max_rto_ms: u32,
    initial_rto_ms: u32,
    samples: u32,
    latest_ms: u32,
}

/// Clamps a millisecond count into the estimator's range.
fn ms(v: u64) -> u32 {
    u32::try_from(v).unwrap_or(u32::MAX)
}

impl RttEstimator {
    /// `min ≤ initial ≤ max` is enforced by clamping (a misordered config cannot
    /// panic); bounds above 2^28 ms (3 days) are clamped there.
    pub fn new(min_rto_ms: u64, initial_rto_ms: u64, max_rto_ms: u64) -> Self {
        const CAP: u64 = 1 << 28;
        let min_rto_ms = min_rto_ms.min(CAP);
        let max_rto_ms = max_rto_ms.max(min_rto_ms).clamp(1, CAP);
        RttEstimator {
            srtt_x8: None,
            rttvar_x4: 0,
            min_rto_ms: ms(min_rto_ms),
            max_rto_ms: ms(max_rto_ms),
            initial_rto_ms: ms(initial_rto_ms.clamp(min_rto_ms, max_rto_ms)),
            samples: 0,
            latest_ms: 0,
        }
    }

    /// Folds in one RTT measurement (RFC 6298 §2.2/2.3).
    pub fn on_sample(&mut self, rtt_ms: u64) {
        // Bounded so the ×8 scaling cannot overflow.
        let r = ms(rtt_ms.min(1 << 28));
        self.latest_ms = r;
        self.samples = self.samples.saturating_add(1);
        match self.srtt_x8 {
            None => {
                self.srtt_x8 = Some(r.saturating_mul(8));
                self.rttvar_x4 = r.saturating_mul(2); // RTTVAR = R/2
            }
            Some(srtt_x8) => {
                let delta = (srtt_x8 / 8).abs_diff(r);
                // RTTVAR = 3/4 RTTVAR + 1/4 |SRTT - R|, then SRTT = 7/8 SRTT + 1/8 R.
                self.rttvar_x4 = (self.rttvar_x4 - self.rttvar_x4 / 4).saturating_add(delta);
                self.srtt_x8 = Some((srtt_x8 - srtt_x8 / 8).saturating_add(r));
            }
        }
    }

    /// Smoothed RTT in ms, if measured.
    pub fn srtt_ms(&self) -> Option<u64> {
        self.srtt_x8.map(|s| u64::from(s / 8))
    }

    pub fn rttvar_ms(&self) -> u64 {
        u64::from(self.rttvar_x4 / 4)
    }

    pub fn latest_ms(&self) -> u64 {
        u64::from(self.latest_ms)
    }

    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// RTO = SRTT + max(G, 4·RTTVAR), within `[min, max]`; the initial RTO before any sample.
    pub fn rto_ms(&self) -> u64 {
        let rto = match self.srtt_x8 {
            None => self.initial_rto_ms,
            Some(s) => (s / 8)
                .saturating_add(GRANULARITY_MS.max(self.rttvar_x4))
                .clamp(self.min_rto_ms, self.max_rto_ms),
        };
        u64::from(rto)
    }

    /// QUIC-style probe timeout: SRTT + max(G, 4·RTTVAR) + `extra_ms` (the
    /// peer's ack delay), without the RTO floor; the RTO before any sample.
    pub fn pto_ms(&self, extra_ms: u64) -> u64 {
        match self.srtt_x8 {
            None => self.rto_ms(),
            Some(s) => u64::from((s / 8).saturating_add(GRANULARITY_MS.max(self.rttvar_x4)))
                .saturating_add(extra_ms)
                .min(u64::from(self.max_rto_ms)),
        }
    }

    /// `base_ms` doubled `shift` times, capped at the maximum RTO.
    pub fn backed_off_from(&self, base_ms: u64, shift: u8) -> u64 {
        let shift = u32::from(shift.min(MAX_BACKOFF_SHIFT));
        base_ms
            .saturating_mul(1u64 << shift)
            .min(u64::from(self.max_rto_ms))
    }

    /// The RTO doubled `shift` times (a message's timeouts so far), capped at the maximum.
    pub fn backed_off(&self, shift: u8) -> u64 {
        self.backed_off_from(self.rto_ms(), shift)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_rto_until_first_sample() {
        let e = RttEstimator::new(200, 1000, 8000);
        assert_eq!(e.rto_ms(), 1000);
        assert_eq!(e.srtt_ms(), None);
    }

    #[test]
    fn first_sample_sets_srtt_and_half_variance() {
        let mut e = RttEstimator::new(10, 1000, 8000);
        e.on_sample(100);
        assert_eq!(e.srtt_ms(), Some(100));
        assert_eq!(e.rttvar_ms(), 50);
        // RTO = 100 + 4*50.
        assert_eq!(e.rto_ms(), 300);
    }

    #[test]
    fn latest_is_the_newest_sample_not_the_smoothed_one() {
        let mut e = RttEstimator::new(10, 1000, 8000);
        assert_eq!((e.latest_ms(), e.samples()), (0, 0));
        e.on_sample(100);
        e.on_sample(300);
        assert_eq!((e.latest_ms(), e.samples()), (300, 2));
        assert!(e.srtt_ms() < Some(300));
    }

    #[test]
    fn converges_on_a_steady_rtt_and_respects_min() {
        let mut e = RttEstimator::new(200, 1000, 8000);
        for _ in 0..200 {
            e.on_sample(80);
        }
        assert_eq!(e.srtt_ms(), Some(80));
        assert!(e.rttvar_ms() <= 1);
        assert_eq!(e.rto_ms(), 200, "clamped to min_rto");
    }

    #[test]
    fn variance_grows_with_jitter() {
        let mut steady = RttEstimator::new(1, 1000, 60_000);
        let mut jittery = RttEstimator::new(1, 1000, 60_000);
        for i in 0..100u64 {
            steady.on_sample(300);
            jittery.on_sample(if i % 2 == 0 { 100 } else { 500 });
        }
        assert!(jittery.rto_ms() > steady.rto_ms() + 300);
    }

    #[test]
    fn backoff_doubles_and_caps() {
        let e = RttEstimator::new(200, 500, 8000);
        assert_eq!(e.backed_off(0), 500);
        assert_eq!(e.backed_off(1), 1000);
        assert_eq!(e.backed_off(3), 4000);
        assert_eq!(e.backed_off(4), 8000);
        assert_eq!(e.backed_off(200), 8000);
    }

    #[test]
    fn probe_timeout_has_no_floor_but_adds_the_ack_delay() {
        let mut e = RttEstimator::new(200, 1000, 8000);
        assert_eq!(e.pto_ms(20), 1000, "before a sample");
        for _ in 0..100 {
            e.on_sample(40);
        }
        assert_eq!(e.rto_ms(), 200);
        let pto = e.pto_ms(20);
        assert!((61..=64).contains(&pto), "{pto}");
    }

    #[test]
    fn misordered_bounds_do_not_panic() {
        let mut e = RttEstimator::new(9000, 10, 100);
        e.on_sample(u64::MAX);
        assert!(e.rto_ms() >= 100);
    }
}
