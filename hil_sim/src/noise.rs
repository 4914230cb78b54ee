//! Seeded noise sources for the sensor stand-ins: one RNG stream per sensor,
//! derived from the scenario seed, so a run is reproducible bit for bit.

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A seeded source of uniform and Gaussian samples.
#[derive(Clone, Debug)]
pub struct Noise {
    rng: Xoshiro256PlusPlus,
    spare: Option<f64>,
}

impl Noise {
    /// A stream for `(seed, stream)`: different streams are independent.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mixed = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17);
        Noise {
            rng: Xoshiro256PlusPlus::seed_from_u64(mixed),
            spare: None,
        }
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Standard normal (Box–Muller).
    pub fn gaussian(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.uniform() < p
    }
}

/// A first-order Gauss–Markov process: correlated noise with standard deviation
/// `sigma` and correlation time `tau_s` (GPS multipath, bias drift).
#[derive(Clone, Debug)]
pub struct GaussMarkov {
    pub sigma: f64,
    pub tau_s: f64,
    pub value: f64,
}

impl GaussMarkov {
    pub fn new(sigma: f64, tau_s: f64, noise: &mut Noise) -> Self {
        GaussMarkov {
            sigma,
            tau_s,
            value: sigma * noise.gaussian(),
        }
    }
    pub fn step(&mut self, dt_s: f64, noise: &mut Noise) -> f64 {
        let phi = (-dt_s / self.tau_s.max(1e-9)).exp();
        self.value = phi * self.value + self.sigma * (1.0 - phi * phi).sqrt() * noise.gaussian();
        self.value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream() {
        let (mut a, mut b) = (Noise::new(7, 1), Noise::new(7, 1));
        for _ in 0..100 {
            assert_eq!(a.gaussian().to_bits(), b.gaussian().to_bits());
        }
        let mut c = Noise::new(7, 2);
        assert_ne!(Noise::new(7, 1).uniform(), c.uniform());
    }

    #[test]
    fn gaussian_has_unit_variance() {
        let mut n = Noise::new(1, 0);
        let xs: Vec<f64> = (0..20000).map(|_| n.gaussian()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
    }

    #[test]
    fn gauss_markov_keeps_its_sigma() {
        let mut n = Noise::new(3, 0);
        let mut gm = GaussMarkov::new(2.0, 5.0, &mut n);
        let xs: Vec<f64> = (0..50000).map(|_| gm.step(0.2, &mut n)).collect();
        let var = xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64;
        assert!((var.sqrt() - 2.0).abs() < 0.3, "{}", var.sqrt());
    }
}
