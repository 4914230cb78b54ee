//! Effective traversal speeds, learned from what the agents report.
//!
//! A mission gives each agent a `speed_mps`, and every planner prices a route
//! as graph length / speed. A real vehicle drives slower than that: it
//! accelerates and brakes, turns, tracks its path with MPPI and stops to
//! sense. A heavy vehicle in the loop makes about 87% of its nominal speed; a
//! planner that does not know it prices its choices with times that never
//! happen.
//!
//! [`SpeedEstimate`] is one agent's effective speed on the graph's scale: a
//! shrinkage ratio estimator over completed macro-actions, with the mission's
//! nominal speed as its prior,
//!
//! ```text
//! speed = (PRIOR_M + Σ dᵢ) / (PRIOR_M / nominal + Σ tᵢ)
//! ```
//!
//! where `dᵢ` is the graph length a macro-action covered and `tᵢ` its time
//! spent moving (elapsed minus waited). The prior weighs as [`PRIOR_M`] metres
//! of driving at the nominal speed, so one short edge moves the estimate part
//! of the way and a few edges settle it. It is robust in two ways: a macro
//! that failed (a stall, retries, a timeout) is not evidence of the vehicle's
//! pace and is not observed, and each observation's pace is clipped to
//! [`MIN_FACTOR`]..=[`MAX_FACTOR`] of the nominal one, so one freak result
//! cannot wreck the estimate.
//!
//! The coordinator keeps one estimate per agent in its durable state, fed only
//! by journaled results, so a resumed mission rebuilds the same estimates bit
//! for bit; `eval`'s team simulator feeds the same estimator from its own
//! macro-actions. Per-edge estimates are not kept: an edge is rarely driven
//! twice by the same vehicle in one mission.
//!
//! Before an agent has driven, the first decision knows only the prior. A
//! [`profile::SpeedProfile`] carries what earlier missions learned into the
//! next one's prior ([`SpeedPrior`]), so the first plan is priced with the
//! speeds the robots really make.

pub mod profile;

use serde::{Deserialize, Serialize};

use crate::graph::AgentSpec;

/// Weight of the prior (the nominal speed), metres of driving.
pub const PRIOR_M: f64 = 25.0;
/// Slowest observed pace taken, as a fraction of the nominal speed.
pub const MIN_FACTOR: f64 = 0.2;
/// Fastest observed pace taken, as a multiple of the nominal speed.
pub const MAX_FACTOR: f64 = 1.5;
/// Shortest macro-action observed, metres of graph length.
pub const MIN_OBSERVED_M: f64 = 1.0;
/// Shortest macro-action observed, seconds of moving time.
pub const MIN_OBSERVED_S: f64 = 0.5;

/// A prior for an agent's speed other than its nominal one: what earlier
/// missions learned.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpeedPrior {
    /// The speed before anything is observed, m/s.
    pub speed_mps: f64,
    /// Its weight, metres of driving (at least [`PRIOR_M`]).
    pub weight_m: f64,
}

/// One agent's effective speed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedEstimate {
    nominal_mps: f64,
    prior: SpeedPrior,
    distance_m: f64,
    time_s: f64,
    samples: u32,
}

impl SpeedEstimate {
    /// The nominal speed as the prior, weighing [`PRIOR_M`] (positive, as
    /// the loader checks).
    pub fn new(nominal_mps: f64) -> Self {
        Self::with_prior(
            nominal_mps,
            SpeedPrior {
                speed_mps: nominal_mps,
                weight_m: PRIOR_M,
            },
        )
    }

    /// An estimate that starts from `prior` instead (a prior that is not a
    /// positive finite speed, or weighs less than [`PRIOR_M`], is replaced by
    /// the nominal speed or that weight). Observations are still clipped
    /// relative to the nominal speed.
    pub fn with_prior(nominal_mps: f64, prior: SpeedPrior) -> Self {
        let speed_mps = if prior.speed_mps.is_finite() && prior.speed_mps > 0.0 {
            prior.speed_mps
        } else {
            nominal_mps
        };
        let weight_m = if prior.weight_m.is_finite() {
            prior.weight_m.max(PRIOR_M)
        } else {
            PRIOR_M
        };
        SpeedEstimate {
            nominal_mps,
            prior: SpeedPrior {
                speed_mps,
                weight_m,
            },
            distance_m: 0.0,
            time_s: 0.0,
            samples: 0,
        }
    }

    /// The prior it started from.
    pub fn prior(&self) -> SpeedPrior {
        self.prior
    }

    /// Takes one completed macro-action: `distance_m` of graph length in
    /// `moving_s` seconds of motion. Returns false (and changes nothing) when
    /// it is too short to say anything, or not finite.
    pub fn observe(&mut self, distance_m: f64, moving_s: f64) -> bool {
        let usable = distance_m.is_finite()
            && moving_s.is_finite()
            && distance_m >= MIN_OBSERVED_M
            && moving_s >= MIN_OBSERVED_S
            && self.nominal_mps > 0.0;
        if !usable {
            return false;
        }
        let fastest_s = distance_m / (self.nominal_mps * MAX_FACTOR);
        let slowest_s = distance_m / (self.nominal_mps * MIN_FACTOR);
        self.distance_m += distance_m;
        self.time_s += moving_s.clamp(fastest_s, slowest_s);
        self.samples += 1;
        true
    }

    /// The estimate, m/s: the prior's speed until something is observed.
    pub fn speed_mps(&self) -> f64 {
        let SpeedPrior {
            speed_mps,
            weight_m,
        } = self.prior;
        if self.samples == 0 || speed_mps <= 0.0 {
            return speed_mps;
        }
        (weight_m + self.distance_m) / (weight_m / speed_mps + self.time_s)
    }

    /// The estimate as a fraction of the nominal speed.
    pub fn factor(&self) -> f64 {
        if self.nominal_mps > 0.0 {
            self.speed_mps() / self.nominal_mps
        } else {
            1.0
        }
    }

    pub fn nominal_mps(&self) -> f64 {
        self.nominal_mps
    }

    /// Macro-actions observed.
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Graph length observed, metres.
    pub fn observed_m(&self) -> f64 {
        self.distance_m
    }

    /// Moving time observed (each observation clipped), seconds.
    pub fn observed_s(&self) -> f64 {
        self.time_s
    }
}

/// Which speeds the planner is given.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SpeedModel {
    /// The mission's `speed_mps`, whatever the agents report.
    Nominal,
    /// Each agent's [`SpeedEstimate`] (the nominal speed until it has driven).
    #[default]
    Learned,
}

impl SpeedModel {
    /// The names `from_name` takes.
    pub const NAMES: &'static str = "nominal, learned";

    pub fn name(self) -> &'static str {
        match self {
            SpeedModel::Nominal => "nominal",
            SpeedModel::Learned => "learned",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "nominal" => Some(SpeedModel::Nominal),
            "learned" => Some(SpeedModel::Learned),
            _ => None,
        }
    }

    /// The spec the planner is shown: `spec` with the speed this model gives.
    pub fn planned(self, spec: &AgentSpec, estimate: &SpeedEstimate) -> AgentSpec {
        let mut out = spec.clone();
        if self == SpeedModel::Learned {
            out.speed_mps = estimate.speed_mps();
        }
        out
    }
}

/// A speed model name that is not one of [`SpeedModel::NAMES`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown speed model `{0}` (known: {names})", names = SpeedModel::NAMES)]
pub struct UnknownSpeedModel(pub String);

impl std::str::FromStr for SpeedModel {
    type Err = UnknownSpeedModel;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_name(s).ok_or_else(|| UnknownSpeedModel(s.to_string()))
    }
}

impl std::fmt::Display for SpeedModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_prior_alone_is_the_nominal_speed() {
        let e = SpeedEstimate::new(2.0);
        assert_eq!(e.speed_mps(), 2.0);
        assert_eq!(e.factor(), 1.0);
        assert_eq!(e.samples(), 0);
    }

    #[test]
    fn observations_pull_the_estimate_toward_the_observed_pace() {
        // A vehicle with nominal 0.25 m/s that makes 0.2175 m/s (87%).
        let mut e = SpeedEstimate::new(0.25);
        assert!(e.observe(50.0, 50.0 / 0.2175));
        let one = e.speed_mps();
        // (25 + 50) / (100 + 229.885) = 0.22735…
        assert!(
            (one - 75.0 / (100.0 + 50.0 / 0.2175)).abs() < 1e-12,
            "{one}"
        );
        assert!(one < 0.25 && one > 0.2175);
        for _ in 0..20 {
            e.observe(50.0, 50.0 / 0.2175);
        }
        let many = e.speed_mps();
        assert!(many < one && (many - 0.2175).abs() < 0.002, "{many}");
        assert_eq!(e.samples(), 21);
        assert!((e.factor() - many / 0.25).abs() < 1e-12);
    }

    #[test]
    fn a_freak_observation_is_clipped() {
        let mut e = SpeedEstimate::new(1.0);
        // 40 m in 10 000 s (a stall mistaken for driving) counts as 40 m at 0.2 m/s.
        assert!(e.observe(40.0, 10_000.0));
        let expect = (PRIOR_M + 40.0) / (PRIOR_M + 40.0 / MIN_FACTOR);
        assert!((e.speed_mps() - expect).abs() < 1e-12);
        // And 40 m in 1 s as 40 m at 1.5 m/s.
        let mut f = SpeedEstimate::new(1.0);
        assert!(f.observe(40.0, 1.0));
        let expect = (PRIOR_M + 40.0) / (PRIOR_M + 40.0 / MAX_FACTOR);
        assert!((f.speed_mps() - expect).abs() < 1e-12);
    }

    #[test]
    fn too_short_or_bad_observations_change_nothing() {
        let mut e = SpeedEstimate::new(1.0);
        let before = e;
        assert!(!e.observe(0.5, 10.0));
        assert!(!e.observe(10.0, 0.1));
        assert!(!e.observe(f64::NAN, 10.0));
        assert!(!e.observe(10.0, f64::INFINITY));
        assert!(!e.observe(-5.0, 10.0));
        assert_eq!(e, before);
        // The boundaries are taken.
        assert!(e.observe(MIN_OBSERVED_M, MIN_OBSERVED_S.max(MIN_OBSERVED_M / 1.5)));
        assert_eq!(e.samples(), 1);
    }

    #[test]
    fn a_learned_prior_starts_where_it_left_off() {
        let prior = SpeedPrior {
            speed_mps: 1.1,
            weight_m: 300.0,
        };
        let mut e = SpeedEstimate::with_prior(2.0, prior);
        assert_eq!(e.speed_mps(), 1.1);
        assert_eq!(e.prior(), prior);
        e.observe(30.0, 30.0);
        let expect = (300.0 + 30.0) / (300.0 / 1.1 + 30.0);
        assert!((e.speed_mps() - expect).abs() < 1e-12);
        // A prior that is no speed falls back to the nominal one; a light one weighs PRIOR_M.
        let bad = SpeedEstimate::with_prior(
            2.0,
            SpeedPrior {
                speed_mps: f64::NAN,
                weight_m: 1.0,
            },
        );
        assert_eq!(bad, SpeedEstimate::new(2.0));
    }

    #[test]
    fn the_model_decides_what_the_planner_sees() {
        let spec = AgentSpec {
            id: "husky".into(),
            speed_mps: 0.25,
            start: shared_msgs::NodeId(0),
            goal: shared_msgs::NodeId(1),
        };
        let mut e = SpeedEstimate::new(0.25);
        e.observe(100.0, 500.0);
        assert_eq!(SpeedModel::Nominal.planned(&spec, &e).speed_mps, 0.25);
        let learned = SpeedModel::Learned.planned(&spec, &e);
        assert_eq!(learned.speed_mps, e.speed_mps());
        assert_eq!(learned.id, "husky");
        assert_eq!(SpeedModel::from_name("learned"), Some(SpeedModel::Learned));
        assert_eq!(SpeedModel::from_name("nominal"), Some(SpeedModel::Nominal));
        assert_eq!(SpeedModel::from_name("fast"), None);
        assert_eq!(
            "fast".parse::<SpeedModel>().unwrap_err().to_string(),
            "unknown speed model `fast` (known: nominal, learned)"
        );
        assert_eq!("nominal".parse::<SpeedModel>(), Ok(SpeedModel::Nominal));
        assert_eq!(SpeedModel::default(), SpeedModel::Learned);
    }
}
