//! Speed profiles: what earlier missions learned of each robot's effective
//! speed, kept in a small TOML file and read as the next mission's priors.
//!
//! Without one, the first decision of every mission prices routes with the
//! nominal `speed_mps`, and a robot that makes 57% of it is planned as if it
//! made 100% until it has driven. `base_daemon run --speed-profile FILE` and
//! `hil_sim run|demo --speed-profile FILE` read the file at the start (a
//! missing file is an empty profile) and write it back, updated with the
//! mission's observations, when the mission ends.
//!
//! ```toml
//! [agent.husky]
//! nominal_mps = 0.25     # the mission's speed_mps it was learned against
//! effective_mps = 0.233  # the estimate
//! observed_m = 151.6     # the graph length behind it (capped: old evidence fades)
//! missions = 1
//! ```
//!
//! An entry applies only to an agent of the same id and the same nominal
//! speed: a mission that changes `speed_mps` starts from it afresh.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use shared_msgs::files::{FileError, MAX_CONFIG_FILE, read_text_capped, write_atomic};

use super::{MAX_FACTOR, MIN_FACTOR, PRIOR_M, SpeedEstimate, SpeedPrior};
use crate::graph::Mission;

/// The most evidence a profile keeps per agent, metres: beyond it older
/// missions weigh less, so a robot that changes (tyres, load) is followed.
pub const MAX_PROFILE_M: f64 = 2000.0;

/// One agent's learned speed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileEntry {
    pub nominal_mps: f64,
    pub effective_mps: f64,
    pub observed_m: f64,
    pub missions: u32,
}

/// A speed profile: agent id → what was learned.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedProfile {
    #[serde(default)]
    pub agent: BTreeMap<String, ProfileEntry>,
}

#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    #[error("speed profile: {0}")]
    File(#[from] FileError),
    #[error("speed profile {}: {why}", path.display())]
    Parse { path: PathBuf, why: String },
    #[error("speed profile {}: agent `{agent}`: {why}", path.display())]
    Entry {
        path: PathBuf,
        agent: String,
        why: String,
    },
}

/// An entry a mission cannot use, and why (shown to the operator).
#[derive(Clone, Debug, PartialEq)]
pub struct Ignored {
    pub agent: String,
    pub why: String,
}

impl std::fmt::Display for Ignored {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "speed profile entry `{}` not used: {}",
            self.agent, self.why
        )
    }
}

fn same_speed(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

impl SpeedProfile {
    /// Reads a profile; a file that does not exist is an empty profile.
    /// Every entry is checked: speeds positive and finite, the effective one
    /// within the clip range of the nominal one, evidence not negative.
    pub fn load(path: &Path) -> Result<Self, ProfileError> {
        if !path.exists() {
            return Ok(SpeedProfile::default());
        }
        let text = read_text_capped(path, MAX_CONFIG_FILE)?;
        let p: SpeedProfile = toml::from_str(&text).map_err(|e| ProfileError::Parse {
            path: path.into(),
            why: e.to_string(),
        })?;
        for (agent, e) in &p.agent {
            let bad = |why: String| ProfileError::Entry {
                path: path.into(),
                agent: agent.clone(),
                why,
            };
            if !(e.nominal_mps.is_finite() && e.nominal_mps > 0.0) {
                return Err(bad(format!(
                    "nominal_mps = {} is not a speed",
                    e.nominal_mps
                )));
            }
            let (lo, hi) = (e.nominal_mps * MIN_FACTOR, e.nominal_mps * MAX_FACTOR);
            if !(e.effective_mps >= lo && e.effective_mps <= hi) {
                return Err(bad(format!(
                    "effective_mps = {} is outside [{lo}, {hi}] ({MIN_FACTOR} to {MAX_FACTOR} of nominal_mps)",
                    e.effective_mps
                )));
            }
            if !(e.observed_m.is_finite() && e.observed_m >= 0.0) {
                return Err(bad(format!(
                    "observed_m = {} is not a length",
                    e.observed_m
                )));
            }
        }
        Ok(p)
    }

    /// Writes the profile atomically.
    pub fn save(&self, path: &Path) -> Result<(), ProfileError> {
        let body = toml::to_string(self).map_err(|e| ProfileError::Parse {
            path: path.into(),
            why: e.to_string(),
        })?;
        let text = format!(
            "# Effective speeds learned by Outrider (base_core::speeds::profile);\n\
             # read as priors when a mission starts, updated when it ends.\n\n{body}"
        );
        write_atomic(path, text.as_bytes())?;
        Ok(())
    }

    /// The prior of each of `mission`'s agents (mission order; `None`: the
    /// nominal speed), and the entries it cannot use.
    pub fn priors(&self, mission: &Mission) -> (Vec<Option<SpeedPrior>>, Vec<Ignored>) {
        let mut ignored = Vec::new();
        let priors = mission
            .agents
            .iter()
            .map(|a| {
                let e = self.agent.get(&a.id)?;
                if !same_speed(e.nominal_mps, a.speed_mps) {
                    ignored.push(Ignored {
                        agent: a.id.clone(),
                        why: format!(
                            "learned at speed_mps {}, the mission says {}",
                            e.nominal_mps, a.speed_mps
                        ),
                    });
                    return None;
                }
                Some(SpeedPrior {
                    speed_mps: e.effective_mps,
                    weight_m: e.observed_m.clamp(PRIOR_M, MAX_PROFILE_M),
                })
            })
            .collect();
        (priors, ignored)
    }

    /// Reads the profile at `path` for `mission`: the profile (to [`learn`]
    /// into and save when the mission ends) and the priors it gives, with
    /// each entry it cannot use logged as a warning.
    ///
    /// [`learn`]: SpeedProfile::learn
    pub fn open_for(
        path: &Path,
        mission: &Mission,
    ) -> Result<(SpeedProfile, Vec<Option<SpeedPrior>>), ProfileError> {
        let profile = SpeedProfile::load(path)?;
        let (priors, ignored) = profile.priors(mission);
        for i in &ignored {
            tracing::warn!("{}: {i}", path.display());
        }
        for (a, p) in mission.agents.iter().zip(&priors) {
            if let Some(p) = p {
                tracing::info!(
                    "{}: `{}` starts from a learned {:.3} m/s (nominal {:.3}, from {:.0} m)",
                    path.display(),
                    a.id,
                    p.speed_mps,
                    a.speed_mps,
                    p.weight_m
                );
            }
        }
        Ok((profile, priors))
    }

    /// Folds in every agent's estimate ([`learn`]) and writes the profile to
    /// `path`: what a program does when its mission ends.
    ///
    /// [`learn`]: SpeedProfile::learn
    pub fn learn_all_and_save<'a>(
        &mut self,
        path: &Path,
        agents: impl IntoIterator<Item = (&'a str, &'a SpeedEstimate)>,
    ) -> Result<(), ProfileError> {
        for (agent, estimate) in agents {
            self.learn(agent, estimate);
        }
        self.save(path)
    }

    /// Folds in what one mission observed of `agent`: its observations, not
    /// its prior (the prior came from this profile, or was the nominal
    /// speed), so several runs can be folded in without counting the profile
    /// twice. Nothing observed, nothing changes.
    pub fn learn(&mut self, agent: &str, estimate: &SpeedEstimate) {
        if estimate.samples() == 0 {
            return;
        }
        let nominal = estimate.nominal_mps();
        let base = self
            .agent
            .get(agent)
            .filter(|e| same_speed(e.nominal_mps, nominal))
            .copied();
        let (speed, weight, missions) = base.map_or((nominal, PRIOR_M, 0), |e| {
            (
                e.effective_mps,
                e.observed_m.clamp(PRIOR_M, MAX_PROFILE_M),
                e.missions,
            )
        });
        let d = estimate.observed_m();
        let effective = (weight + d) / (weight / speed + estimate.observed_s());
        self.agent.insert(
            agent.to_string(),
            ProfileEntry {
                nominal_mps: nominal,
                effective_mps: effective,
                observed_m: (base.map_or(0.0, |e| e.observed_m) + d).min(MAX_PROFILE_M),
                missions: missions + 1,
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::AgentSpec;
    use shared_msgs::NodeId;

    fn mission(speeds: &[(&str, f64)]) -> Mission {
        Mission {
            name: "m".into(),
            graph: crate::graph::Graph::new(Default::default(), Vec::new(), Vec::new()),
            agents: speeds
                .iter()
                .map(|(id, v)| AgentSpec {
                    id: (*id).into(),
                    speed_mps: *v,
                    start: NodeId(0),
                    goal: NodeId(0),
                })
                .collect(),
            planner: Default::default(),
        }
    }

    fn driven(nominal: f64, metres: f64, secs: f64) -> SpeedEstimate {
        let mut e = SpeedEstimate::new(nominal);
        assert!(e.observe(metres, secs));
        e
    }

    #[test]
    fn a_mission_teaches_the_profile_and_the_next_mission_starts_from_it() {
        let mut p = SpeedProfile::default();
        p.learn("jackal", &driven(2.0, 100.0, 100.0));
        p.learn("husky", &SpeedEstimate::new(0.25)); // never drove: nothing learned
        let e = p.agent["jackal"];
        assert_eq!(e.missions, 1);
        assert_eq!(e.observed_m, 100.0);
        let expect = (PRIOR_M + 100.0) / (PRIOR_M / 2.0 + 100.0);
        assert!((e.effective_mps - expect).abs() < 1e-12);
        assert!(!p.agent.contains_key("husky"));

        let m = mission(&[("jackal", 2.0), ("husky", 0.25)]);
        let (priors, ignored) = p.priors(&m);
        assert!(ignored.is_empty());
        assert_eq!(
            priors[0],
            Some(SpeedPrior {
                speed_mps: e.effective_mps,
                weight_m: 100.0
            })
        );
        assert_eq!(priors[1], None);

        // A second mission folds in its own drives on top.
        p.learn("jackal", &driven(2.0, 100.0, 100.0));
        let e2 = p.agent["jackal"];
        assert_eq!(e2.missions, 2);
        assert_eq!(e2.observed_m, 200.0);
        assert!(e2.effective_mps < e.effective_mps && e2.effective_mps > 1.0);
    }

    #[test]
    fn an_entry_learned_at_another_nominal_speed_is_not_used() {
        let mut p = SpeedProfile::default();
        p.learn("jackal", &driven(2.0, 100.0, 100.0));
        let (priors, ignored) = p.priors(&mission(&[("jackal", 3.0)]));
        assert_eq!(priors, vec![None]);
        assert_eq!(
            ignored[0].to_string(),
            "speed profile entry `jackal` not used: learned at speed_mps 2, the mission says 3"
        );
        // And learning at the new speed starts afresh.
        p.learn("jackal", &driven(3.0, 50.0, 50.0));
        assert_eq!(p.agent["jackal"].missions, 1);
        assert_eq!(p.agent["jackal"].nominal_mps, 3.0);
    }

    #[test]
    fn a_profile_survives_its_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("speeds.toml");
        assert_eq!(SpeedProfile::load(&path).unwrap(), SpeedProfile::default());
        let mut p = SpeedProfile::default();
        p.learn("husky", &driven(0.25, 150.0, 650.0));
        p.save(&path).unwrap();
        assert_eq!(SpeedProfile::load(&path).unwrap(), p);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("[agent.husky]"), "{text}");
    }

    #[test]
    fn a_bad_profile_is_refused_naming_what_is_wrong() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("speeds.toml");
        let cases = [
            (
                "[agent.a]\nnominal_mps = 1.0\n",
                "missing field `effective_mps`",
            ),
            (
                "[agent.a]\nnominal_mps = 1.0\neffective_mps = 9.0\nobserved_m = 1.0\nmissions = 1\n",
                "agent `a`: effective_mps = 9 is outside [0.2, 1.5]",
            ),
            (
                "[agent.a]\nnominal_mps = -1.0\neffective_mps = 1.0\nobserved_m = 1.0\nmissions = 1\n",
                "agent `a`: nominal_mps = -1 is not a speed",
            ),
            (
                "[agent.a]\nnominal_mps = 1.0\neffective_mps = 1.0\nobserved_m = -3.0\nmissions = 1\n",
                "agent `a`: observed_m = -3 is not a length",
            ),
            ("speed = 3\n", "unknown field `speed`"),
        ];
        for (text, needle) in cases {
            std::fs::write(&path, text).unwrap();
            let e = SpeedProfile::load(&path).unwrap_err().to_string();
            assert!(e.contains("speeds.toml"), "{e}");
            assert!(e.contains(needle), "`{needle}` not in: {e}");
        }
    }
}
