//! How fast agents really drive in `eval`'s team simulator, when that differs
//! from the speed they are planned with.
//!
//! By default the simulated world and the planner agree: an edge takes its
//! length / `speed_mps`. A real vehicle does not make its nominal speed (see
//! `crate::speeds`), so `eval` can give each agent a true speed factor and
//! each of its edge traversals a lognormal noise: [`PaceModel`] is that
//! description, [`TruePace`] one trial's draw of it. Planners never see it;
//! they see the nominal or the learned speed, which is what shows the value
//! of learning.

use rand_core::Rng;

use super::weather::uniform;
use crate::load::bounds::{FloatRange, OutOfRange};

/// Largest per-edge noise (the standard deviation of the log factor).
pub const MAX_EDGE_NOISE: f64 = 1.0;
/// Valid per-agent factors.
pub const FACTOR_RANGE: (f64, f64) = (0.05, 10.0);

/// The truth of a trial's speeds, before it is drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct PaceModel {
    /// Per agent (mission order): true speed / planned speed.
    pub agent_factor: Vec<f64>,
    /// Standard deviation of the log of each (agent, edge) factor: 0.1 means
    /// a traversal is typically within ±10% of the agent's true speed.
    pub edge_noise: f64,
}

impl PaceModel {
    /// Every agent at its planned speed, no noise: the simulator's default.
    pub fn exact(agents: usize) -> Self {
        PaceModel {
            agent_factor: vec![1.0; agents],
            edge_noise: 0.0,
        }
    }

    /// Checks every factor against [`FACTOR_RANGE`] and the noise against
    /// [`MAX_EDGE_NOISE`]; the error names the one out of range.
    pub fn validate(&self) -> Result<(), OutOfRange> {
        let factors = FloatRange::closed(FACTOR_RANGE.0, FACTOR_RANGE.1);
        for (i, &f) in self.agent_factor.iter().enumerate() {
            factors.check(&format!("speed factor of agent {}", i + 1), f)?;
        }
        FloatRange::closed(0.0, MAX_EDGE_NOISE).check("speed noise", self.edge_noise)?;
        Ok(())
    }

    /// True when it changes nothing.
    pub fn is_exact(&self) -> bool {
        self.edge_noise == 0.0 && self.agent_factor.iter().all(|&f| f == 1.0)
    }

    /// Draws every (agent, edge) factor: the agent's factor times
    /// `exp(edge_noise · z)`, `z` standard normal (Box–Muller), in agent then
    /// edge order from `rng`.
    pub fn draw(&self, edges: usize, rng: &mut impl Rng) -> TruePace {
        let factors = self
            .agent_factor
            .iter()
            .map(|&f| {
                (0..edges)
                    .map(|_| {
                        if self.edge_noise == 0.0 {
                            return f;
                        }
                        let u1 = uniform(rng).max(f64::MIN_POSITIVE);
                        let u2 = uniform(rng);
                        let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                        f * (self.edge_noise * z).exp()
                    })
                    .collect()
            })
            .collect();
        TruePace { factors }
    }
}

/// One trial's true speed factors, per agent and edge.
#[derive(Clone, Debug, PartialEq)]
pub struct TruePace {
    factors: Vec<Vec<f64>>,
}

impl TruePace {
    /// Agent `agent`'s true speed on edge `edge` as a multiple of its planned
    /// speed (1 for an agent or edge the draw does not know).
    pub fn factor(&self, agent: usize, edge: usize) -> f64 {
        self.factors
            .get(agent)
            .and_then(|f| f.get(edge))
            .copied()
            .unwrap_or(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::rng;

    #[test]
    fn an_exact_model_draws_ones() {
        let m = PaceModel::exact(2);
        assert!(m.is_exact());
        let t = m.draw(5, &mut rng(1));
        assert_eq!(t.factor(0, 0), 1.0);
        assert_eq!(t.factor(1, 4), 1.0);
        assert_eq!(t.factor(7, 9), 1.0);
    }

    #[test]
    fn factors_scatter_around_the_agents_factor() {
        let m = PaceModel {
            agent_factor: vec![0.8, 1.0],
            edge_noise: 0.1,
        };
        assert!(!m.is_exact());
        let t = m.draw(4000, &mut rng(3));
        let logs: Vec<f64> = (0..4000).map(|e| (t.factor(0, e) / 0.8).ln()).collect();
        let mean = logs.iter().sum::<f64>() / logs.len() as f64;
        let sd = (logs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / logs.len() as f64).sqrt();
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((sd - 0.1).abs() < 0.01, "{sd}");
        // The same seed draws the same factors.
        assert_eq!(m.draw(4000, &mut rng(3)), t);
    }
}
