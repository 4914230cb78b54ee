//! Cheap, seeded Gaussian noise for MPPI without std: one 32-bit draw gives two 12-bit
//! indices into a table of standard-normal quantiles (inverse CDF at `(i + ½) / N`,
//! Acklam's approximation, built once). The table's tails stop at ±3.7σ and its
//! standard deviation is 0.998 — ample for exploration noise, and ≈ 20× cheaper than
//! Box–Muller with `libm` logs and square roots.
//!
//! The draws come a block at a time: [`MPPI_LANES`] xoshiro128++ generators, one per
//! lane of the batched rollout, kept as a structure of arrays so that one step of all of
//! them is a handful of vector instructions (shifts, xors, adds); each lane's generator
//! is seeded from the seed and the lane through SplitMix64.

use super::MPPI_LANES;

/// log2 of the quantile table size.
pub const NORMAL_TABLE_BITS: u32 = 12;
/// Quantiles in the table (16 KiB of f32).
pub const NORMAL_TABLE_SIZE: usize = 1 << NORMAL_TABLE_BITS;
const MASK: u32 = (NORMAL_TABLE_SIZE as u32) - 1;

/// A seeded source of standard-normal pairs, [`MPPI_LANES`] streams side by side.
pub struct NormalSource {
    table: [f32; NORMAL_TABLE_SIZE],
    /// xoshiro128++ state words `s[0..4]`, one column per lane.
    s: [[u32; MPPI_LANES]; 4],
}

fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl NormalSource {
    pub fn new(seed: u64) -> Self {
        let mut table = [0.0f32; NORMAL_TABLE_SIZE];
        for (i, q) in table.iter_mut().enumerate() {
            let p = (i as f64 + 0.5) / NORMAL_TABLE_SIZE as f64;
            *q = inverse_normal_cdf(p) as f32;
        }
        let mut n = NormalSource {
            table,
            s: [[0; MPPI_LANES]; 4],
        };
        n.reseed(seed);
        n
    }

    /// Restarts the streams (same seed ⇒ same noise).
    pub fn reseed(&mut self, seed: u64) {
        let mut sm = seed;
        for l in 0..MPPI_LANES {
            let (a, b) = (splitmix64(&mut sm), splitmix64(&mut sm));
            let words = [a as u32, (a >> 32) as u32, b as u32, (b >> 32) as u32];
            for (w, v) in self.s.iter_mut().zip(words) {
                w[l] = v;
            }
            if words == [0; 4] {
                self.s[0][l] = 1; // xoshiro's one forbidden state
            }
        }
    }

    /// One 32-bit draw of every lane's generator (xoshiro128++), one lane at a time.
    #[cfg(any(test, not(all(target_arch = "x86_64", target_feature = "sse2"))))]
    #[inline(always)]
    fn next_u32s_scalar(&mut self) -> [u32; MPPI_LANES] {
        let [s0, s1, s2, s3] = &mut self.s;
        let mut out = [0u32; MPPI_LANES];
        for l in 0..MPPI_LANES {
            out[l] = s0[l].wrapping_add(s3[l]).rotate_left(7).wrapping_add(s0[l]);
            let t = s1[l] << 9;
            s2[l] ^= s0[l];
            s3[l] ^= s1[l];
            s1[l] ^= s2[l];
            s0[l] ^= s3[l];
            s2[l] ^= t;
            s3[l] = s3[l].rotate_left(11);
        }
        out
    }

    /// Fills `v` and `w` (`[step][lane]`) with independent N(0, 1) draws times each
    /// lane's scale (`scale_v[l]`, `scale_w[l]`): every step, one draw of each lane's
    /// generator, whatever its scale. With SSE2 the generators stay in registers for
    /// the whole block ([`sse2::fill_block`]).
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    pub fn fill_block<const T: usize>(
        &mut self,
        v: (&mut [[f32; MPPI_LANES]; T], &[f32; MPPI_LANES]),
        w: (&mut [[f32; MPPI_LANES]; T], &[f32; MPPI_LANES]),
    ) {
        // SAFETY: compiled only where the whole build targets SSE2 (the `cfg` above),
        // so every CPU this code runs on has it.
        unsafe { sse2::fill_block(&mut self.s, &self.table, v, w) }
    }

    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    pub fn fill_block<const T: usize>(
        &mut self,
        v: (&mut [[f32; MPPI_LANES]; T], &[f32; MPPI_LANES]),
        w: (&mut [[f32; MPPI_LANES]; T], &[f32; MPPI_LANES]),
    ) {
        self.fill_block_scalar(v, w)
    }

    /// [`Self::fill_block`] one lane at a time.
    #[cfg(any(test, not(all(target_arch = "x86_64", target_feature = "sse2"))))]
    fn fill_block_scalar<const T: usize>(
        &mut self,
        (v, scale_v): (&mut [[f32; MPPI_LANES]; T], &[f32; MPPI_LANES]),
        (w, scale_w): (&mut [[f32; MPPI_LANES]; T], &[f32; MPPI_LANES]),
    ) {
        for (vt, wt) in v.iter_mut().zip(w.iter_mut()) {
            let r = self.next_u32s_scalar();
            for l in 0..MPPI_LANES {
                vt[l] = self.table[(r[l] & MASK) as usize] * scale_v[l];
                wt[l] = self.table[((r[l] >> 16) & MASK) as usize] * scale_w[l];
            }
        }
    }
}

/// The block in SSE2, four lanes a vector (the compiler would not vectorise the scalar
/// form: it kept the eight generators in scalar registers).
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod sse2 {
    use core::arch::x86_64::{
        __m128i, _mm_add_epi32, _mm_and_si128, _mm_cvtsi128_si32, _mm_extract_epi16, _mm_or_si128,
        _mm_set_epi32, _mm_set1_epi32, _mm_shuffle_epi32, _mm_slli_epi32, _mm_srli_epi32,
        _mm_xor_si128,
    };

    use super::{MASK, MPPI_LANES, NORMAL_TABLE_SIZE};

    const _: () = assert!(MPPI_LANES.is_multiple_of(4));

    #[target_feature(enable = "sse2")]
    #[inline]
    fn load(w: &[u32; MPPI_LANES], j: usize) -> __m128i {
        _mm_set_epi32(
            w[4 * j + 3] as i32,
            w[4 * j + 2] as i32,
            w[4 * j + 1] as i32,
            w[4 * j] as i32,
        )
    }

    #[target_feature(enable = "sse2")]
    #[inline]
    fn store(v: __m128i, w: &mut [u32; MPPI_LANES], j: usize) {
        w[4 * j] = _mm_cvtsi128_si32(v) as u32;
        w[4 * j + 1] = _mm_cvtsi128_si32(_mm_shuffle_epi32::<0b01>(v)) as u32;
        w[4 * j + 2] = _mm_cvtsi128_si32(_mm_shuffle_epi32::<0b10>(v)) as u32;
        w[4 * j + 3] = _mm_cvtsi128_si32(_mm_shuffle_epi32::<0b11>(v)) as u32;
    }

    /// One xoshiro128++ step of four lanes: the draw, and the state advanced.
    #[target_feature(enable = "sse2")]
    #[inline]
    fn step(st: &mut [__m128i; 4]) -> __m128i {
        let [s0, s1, s2, s3] = st;
        let sum = _mm_add_epi32(*s0, *s3);
        let rot = _mm_or_si128(_mm_slli_epi32::<7>(sum), _mm_srli_epi32::<25>(sum));
        let out = _mm_add_epi32(rot, *s0);
        let t = _mm_slli_epi32::<9>(*s1);
        *s2 = _mm_xor_si128(*s2, *s0);
        *s3 = _mm_xor_si128(*s3, *s1);
        *s1 = _mm_xor_si128(*s1, *s2);
        *s0 = _mm_xor_si128(*s0, *s3);
        *s2 = _mm_xor_si128(*s2, t);
        *s3 = _mm_or_si128(_mm_slli_epi32::<11>(*s3), _mm_srli_epi32::<21>(*s3));
        out
    }

    /// `NormalSource::fill_block` with the generators in registers for the whole
    /// block: per step and four lanes one [`step`], the 12-bit table indices of v and ω
    /// as the 16-bit halves of each lane's draw.
    #[target_feature(enable = "sse2")]
    pub(super) fn fill_block<const T: usize>(
        s: &mut [[u32; MPPI_LANES]; 4],
        table: &[f32; NORMAL_TABLE_SIZE],
        (v, scale_v): (&mut [[f32; MPPI_LANES]; T], &[f32; MPPI_LANES]),
        (w, scale_w): (&mut [[f32; MPPI_LANES]; T], &[f32; MPPI_LANES]),
    ) {
        let mask = _mm_set1_epi32(((MASK << 16) | MASK) as i32);
        let q = |i: i32| table[i as usize & MASK as usize];
        for j in 0..MPPI_LANES / 4 {
            let mut st = [
                load(&s[0], j),
                load(&s[1], j),
                load(&s[2], j),
                load(&s[3], j),
            ];
            let b = 4 * j;
            for (vt, wt) in v.iter_mut().zip(w.iter_mut()) {
                let r = _mm_and_si128(step(&mut st), mask);
                vt[b] = q(_mm_extract_epi16::<0>(r)) * scale_v[b];
                wt[b] = q(_mm_extract_epi16::<1>(r)) * scale_w[b];
                vt[b + 1] = q(_mm_extract_epi16::<2>(r)) * scale_v[b + 1];
                wt[b + 1] = q(_mm_extract_epi16::<3>(r)) * scale_w[b + 1];
                vt[b + 2] = q(_mm_extract_epi16::<4>(r)) * scale_v[b + 2];
                wt[b + 2] = q(_mm_extract_epi16::<5>(r)) * scale_w[b + 2];
                vt[b + 3] = q(_mm_extract_epi16::<6>(r)) * scale_v[b + 3];
                wt[b + 3] = q(_mm_extract_epi16::<7>(r)) * scale_w[b + 3];
            }
            for (k, word) in st.into_iter().enumerate() {
                store(word, &mut s[k], j);
            }
        }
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
    fn vector_and_scalar_blocks_agree() {
        let mut a = NormalSource::new(5);
        let mut b = NormalSource::new(5);
        let sv = [0.3, 0.0, 1.0, 0.5, 2.0, 0.3, 0.1, 0.7];
        let sw = [0.8, 0.0, 1.0, 0.2, 0.3, 0.9, 0.4, 0.6];
        let (mut va, mut wa) = ([[0.0f32; MPPI_LANES]; 56], [[0.0f32; MPPI_LANES]; 56]);
        let (mut vb, mut wb) = ([[0.0f32; MPPI_LANES]; 56], [[0.0f32; MPPI_LANES]; 56]);
        for _ in 0..20 {
            a.fill_block((&mut va, &sv), (&mut wa, &sw));
            b.fill_block_scalar((&mut vb, &sv), (&mut wb, &sw));
            assert_eq!((va, wa), (vb, wb));
        }
    }

    #[test]
    fn samples_have_unit_variance_and_are_seeded() {
        const ONE: [f32; MPPI_LANES] = [1.0; MPPI_LANES];
        let mut a = NormalSource::new(7);
        let mut b = NormalSource::new(7);
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        // Neighbouring lanes and the two draws of a lane are uncorrelated.
        let (mut lanes, mut vw) = (0.0f64, 0.0f64);
        let mut n = 0usize;
        let (mut va, mut wa) = ([[0.0f32; MPPI_LANES]; 50], [[0.0f32; MPPI_LANES]; 50]);
        let (mut vb, mut wb) = ([[0.0f32; MPPI_LANES]; 50], [[0.0f32; MPPI_LANES]; 50]);
        for _ in 0..50 {
            a.fill_block((&mut va, &ONE), (&mut wa, &ONE));
            b.fill_block((&mut vb, &ONE), (&mut wb, &ONE));
            assert_eq!((va, wa), (vb, wb));
            for (vt, wt) in va.iter().zip(&wa) {
                for l in 0..MPPI_LANES {
                    let (x, y) = (f64::from(vt[l]), f64::from(wt[l]));
                    s += x + y;
                    s2 += x * x + y * y;
                    vw += x * y;
                    lanes += x * f64::from(vt[(l + 1) % MPPI_LANES]);
                    n += 1;
                }
            }
        }
        let mean = s / (2.0 * n as f64);
        let var = s2 / (2.0 * n as f64) - mean * mean;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "var {var}");
        assert!(
            (vw / n as f64).abs() < 0.03,
            "v-w correlation {}",
            vw / n as f64
        );
        assert!(
            (lanes / n as f64).abs() < 0.03,
            "lane correlation {}",
            lanes / n as f64
        );
        let mut c = NormalSource::new(8);
        c.fill_block((&mut vb, &ONE), (&mut wb, &ONE));
        a.reseed(7);
        a.fill_block((&mut va, &ONE), (&mut wa, &ONE));
        assert_ne!(va, vb, "another seed, other noise");
    }
}
