//! Where a session's 32 bytes of boot entropy come from.
//!
//! A real endpoint must use a real random source, fresh at every boot: the
//! OS RNG on std ([`os`]), the board's TRNG on a microcontroller (the no_std
//! core takes the bytes from its caller and has no source of its own). A
//! simulation needs reproducible runs instead: [`simulated`] derives distinct
//! entropy per (run seed, endpoint, boot) so that the same seed gives the
//! same run bit for bit, while every boot still gets different nonces.

/// Deterministic entropy for simulations and tests only: never for a real link.
pub fn simulated(seed: u64, endpoint: u32, boot: u32) -> [u8; 32] {
    // SplitMix64 over the three inputs: cheap, well mixed, and distinct streams.
    let mut state =
        seed ^ (u64::from(endpoint) << 32 | u64::from(boot)).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let mut out = [0u8; 32];
    for chunk in out.chunks_exact_mut(8) {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        chunk.copy_from_slice(&z.to_le_bytes());
    }
    out
}

/// 32 bytes from the operating system's RNG (getrandom(2) on Linux).
#[cfg(feature = "std")]
pub fn os() -> Result<[u8; 32], std::io::Error> {
    let mut out = [0u8; 32];
    getrandom::fill(&mut out).map_err(|e| std::io::Error::other(format!("OS RNG: {e}")))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulated_entropy_differs_per_endpoint_and_boot_and_repeats_per_seed() {
        let a = simulated(7, 1, 1);
        assert_eq!(a, simulated(7, 1, 1));
        assert_ne!(a, simulated(7, 1, 2));
        assert_ne!(a, simulated(7, 2, 1));
        assert_ne!(a, simulated(8, 1, 1));
    }

    #[test]
    fn every_seed_bit_changes_every_endpoints_entropy() {
        for (endpoint, boot) in [(1, 1), (2, 7), (u32::MAX, u32::MAX)] {
            let base = simulated(0, endpoint, boot);
            for bit in 0..64 {
                assert_ne!(simulated(1 << bit, endpoint, boot), base, "bit {bit}");
            }
        }
    }

    #[test]
    fn simulated_entropy_is_splitmix64() {
        // Seed, endpoint and boot 0 start SplitMix64 at state 0, whose first
        // outputs are the reference values of Steele, Lea and Flood's generator.
        let want = [
            0xe220_a839_7b1d_cdafu64,
            0x6e78_9e6a_a1b9_65f4,
            0x06c4_5d18_8009_454f,
            0xf88b_b8a8_724c_81ec,
        ];
        let got = simulated(0, 0, 0);
        for (chunk, w) in got.chunks_exact(8).zip(want) {
            assert_eq!(chunk, w.to_le_bytes());
        }
    }
}
