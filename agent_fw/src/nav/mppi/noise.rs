//! Cheap, seeded Gaussian noise for MPPI without std: one `next_u32` from xoshiro128++
//! gives two 12-bit indices into a table of standard-normal quantiles (inverse CDF at
//! `(i + ½) / N`, Acklam's approximation, built once). The table's tails stop at ±3.7σ
//! and its standard deviation is 0.998 — ample for exploration noise, and ≈ 20× cheaper
//! than Box–Muller with `libm` logs and square roots.

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro128PlusPlus;

/// log2 of the quantile table size.
pub const NORMAL_TABLE_BITS: u32 = 12;
/// Quantiles in the table (16 KiB of f32).
pub const NORMAL_TABLE_SIZE: usize = 1 << NORMAL_TABLE_BITS;
const MASK: u32 = (NORMAL_TABLE_SIZE as u32) - 1;

/// A seeded source of standard-normal pairs.
pub struct NormalSource {
    table: [f32; NORMAL_TABLE_SIZE],
    rng: Xoshiro128PlusPlus,
}

impl NormalSource {
    pub fn new(seed: u64) -> Self {
        let mut table = [0.0f32; NORMAL_TABLE_SIZE];
        for (i, q) in table.iter_mut().enumerate() {
            let p = (i as f64 + 0.5) / NORMAL_TABLE_SIZE as f64;
            *q = inverse_normal_cdf(p) as f32;
        }
        NormalSource {
            table,
            rng: Xoshiro128PlusPlus::seed_from_u64(seed),
        }
    }

    /// Restarts the stream (same seed ⇒ same noise).
    pub fn reseed(&mut self, seed: u64) {
        self.rng = Xoshiro128PlusPlus::seed_from_u64(seed);
    }

    /// Two independent N(0, 1) draws.
    #[inline]
    pub fn pair(&mut self) -> (f32, f32) {
        let r = self.rng.next_u32();
        let a = self.table[(r & MASK) as usize];
        let b = self.table[((r >> 16) & MASK) as usize];
        (a, b)
    }
}

/// Acklam's rational approximation of the standard normal quantile (|rel err| < 1.2e-9).
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.024_25;
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < P_LOW {
        tail(libm::sqrt(-2.0 * libm::log(p)))
    } else if p > 1.0 - P_LOW {
        -tail(libm::sqrt(-2.0 * libm::log(1.0 - p)))
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_known_values() {
        assert!((inverse_normal_cdf(0.5)).abs() < 1e-9);
        assert!((inverse_normal_cdf(0.975) - 1.959_964).abs() < 1e-5);
        assert!((inverse_normal_cdf(0.001) + 3.090_232).abs() < 1e-5);
    }

    #[test]
    fn samples_have_unit_variance_and_are_seeded() {
        let mut a = NormalSource::new(7);
        let mut b = NormalSource::new(7);
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        let n = 20_000;
        for _ in 0..n {
            let (x, y) = a.pair();
            assert_eq!((x, y), b.pair());
            s += f64::from(x) + f64::from(y);
            s2 += f64::from(x * x) + f64::from(y * y);
        }
        let mean = s / (2.0 * n as f64);
        let var = s2 / (2.0 * n as f64) - mean * mean;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "var {var}");
    }
}
