//! Scenario files: which mission, which weather, what extra obstacles and slow
//! terrain, the radio's faults, and a timeline of hardware faults.
//!
//! ```toml
//! mission = "fig1.toml"          # relative to this file
//! seed = 7
//! blocked = ["SH-X"]             # optional: edge names "A-B" blocked in this run;
//!                                # absent = sampled from the priors with the seed
//! [radio]                        # optional, shared_msgs fault injector settings
//! loss = 0.05
//! latency_ms = 40
//! [[obstacle]]                   # a bush over node GH's exact coordinate
//! at_node = "GH"
//! r = 1.5
//! [[obstacle]]
//! x = 10.0
//! y = 20.0
//! r = 1.0
//! [[slow]]
//! x = 50.0
//! y = 0.0
//! r = 10.0
//! factor = 0.5
//! [[fault]]
//! at_s = 30.0
//! duration_s = 30.0
//! agent = "husky"
//! kind = "link_outage"           # link_outage | gps_glitch | gps_dropout | gps_fix_loss | motor_stall | reboot
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::world::{Obstacle, SlowZone};

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: {item}: {message}")]
    Invalid {
        path: PathBuf,
        item: String,
        message: String,
    },
}

/// Radio fault settings (mapped onto `shared_msgs::fault::FaultConfig`).
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadioSpec {
    #[serde(default)]
    pub loss: f64,
    #[serde(default)]
    pub duplicate: f64,
    #[serde(default)]
    pub reorder: f64,
    #[serde(default)]
    pub corrupt: f64,
    #[serde(default)]
    pub latency_ms: u64,
    #[serde(default)]
    pub jitter_ms: u64,
    /// Serial radio rate; absent = unlimited.
    pub baud: Option<u32>,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleSpec {
    at_node: Option<String>,
    x: Option<f64>,
    y: Option<f64>,
    r: Option<f64>,
    x1: Option<f64>,
    y1: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct SlowSpec {
    x: f64,
    y: f64,
    r: f64,
    factor: f64,
}

/// Kinds of timed faults.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    LinkOutage,
    GpsGlitch,
    GpsDropout,
    GpsFixLoss,
    MotorStall,
    Reboot,
}

/// One fault on the timeline.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    pub at_s: f64,
    #[serde(default)]
    pub duration_s: f64,
    pub agent: String,
    pub kind: FaultKind,
    /// GPS glitch offset east/north, metres (default 50 m east).
    #[serde(default)]
    pub de: Option<f64>,
    #[serde(default)]
    pub dn: Option<f64>,
}

impl FaultSpec {
    pub fn active(&self, t_s: f64) -> bool {
        t_s >= self.at_s && t_s < self.at_s + self.duration_s.max(0.0)
    }
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    mission: String,
    #[serde(default = "default_seed")]
    seed: u64,
    blocked: Option<Vec<String>>,
    #[serde(default)]
    radio: RadioSpec,
    #[serde(default)]
    obstacle: Vec<ObstacleSpec>,
    #[serde(default)]
    slow: Vec<SlowSpec>,
    #[serde(default)]
    fault: Vec<FaultSpec>,
}

fn default_seed() -> u64 {
    1
}

/// Obstacles that are given relative to a node are resolved once the graph is loaded.
#[derive(Clone, Debug, PartialEq)]
pub enum ObstaclePlace {
    Fixed(Obstacle),
    AtNode { node: String, r: f64 },
}

/// A parsed scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub path: PathBuf,
    pub mission: PathBuf,
    pub seed: u64,
    pub blocked: Option<Vec<String>>,
    pub radio: RadioSpec,
    pub obstacles: Vec<ObstaclePlace>,
    pub slow: Vec<SlowZone>,
    pub faults: Vec<FaultSpec>,
}

impl Scenario {
    /// A scenario with no extras for `mission`.
    pub fn plain(mission: &Path, seed: u64) -> Scenario {
        Scenario {
            path: mission.to_path_buf(),
            mission: mission.to_path_buf(),
            seed,
            blocked: None,
            radio: RadioSpec::default(),
            obstacles: Vec::new(),
            slow: Vec::new(),
            faults: Vec::new(),
        }
    }

    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let invalid = |item: String, message: &str| ScenarioError::Invalid {
            path: path.to_path_buf(),
            item,
            message: message.to_string(),
        };
        let mut obstacles = Vec::new();
        for (i, o) in file.obstacle.iter().enumerate() {
            let item = format!("obstacle #{}", i + 1);
            let r = o.r.unwrap_or(1.0);
            if !(r.is_finite() && r > 0.0) {
                return Err(invalid(item, "radius `r` must be a positive number"));
            }
            let place = match (&o.at_node, o.x, o.y, o.x1, o.y1) {
                (Some(node), None, None, None, None) => ObstaclePlace::AtNode {
                    node: node.clone(),
                    r,
                },
                (None, Some(x), Some(y), None, None) => {
                    ObstaclePlace::Fixed(Obstacle::Disc { x, y, r })
                }
                (None, Some(x0), Some(y0), Some(x1), Some(y1)) => {
                    ObstaclePlace::Fixed(Obstacle::Rect { x0, y0, x1, y1 })
                }
                _ => {
                    return Err(invalid(
                        item,
                        "give either `at_node` (+ `r`), or `x`,`y` (+ `r`) for a disc, or `x`,`y`,`x1`,`y1` for a box",
                    ));
                }
            };
            obstacles.push(place);
        }
        let mut slow = Vec::new();
        for (i, s) in file.slow.iter().enumerate() {
            if !(s.factor > 0.0 && s.factor <= 1.0) {
                return Err(invalid(
                    format!("slow #{}", i + 1),
                    "`factor` must be in (0, 1]",
                ));
            }
            slow.push(SlowZone {
                x: s.x,
                y: s.y,
                r: s.r,
                speed_factor: s.factor,
            });
        }
        for (i, f) in file.fault.iter().enumerate() {
            if !(f.at_s.is_finite()
                && f.at_s >= 0.0
                && f.duration_s.is_finite()
                && f.duration_s >= 0.0)
            {
                return Err(invalid(
                    format!("fault #{}", i + 1),
                    "`at_s` and `duration_s` must be ≥ 0",
                ));
            }
        }
        let r = &file.radio;
        for (name, p) in [
            ("loss", r.loss),
            ("duplicate", r.duplicate),
            ("reorder", r.reorder),
            ("corrupt", r.corrupt),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(invalid(
                    format!("radio.{name}"),
                    "must be a probability in [0, 1]",
                ));
            }
        }
        let base = path.parent().unwrap_or(Path::new("."));
        Ok(Scenario {
            path: path.to_path_buf(),
            mission: base.join(&file.mission),
            seed: file.seed,
            blocked: file.blocked,
            radio: file.radio,
            obstacles,
            slow,
            faults: file.fault,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_example() {
        let text = r#"
mission = "fig1.toml"
seed = 7
blocked = ["SH-X"]
[radio]
loss = 0.05
latency_ms = 40
[[obstacle]]
at_node = "GH"
r = 1.5
[[obstacle]]
x = 10.0
y = 20.0
r = 1.0
[[slow]]
x = 50.0
y = 0.0
r = 10.0
factor = 0.5
[[fault]]
at_s = 30.0
duration_s = 30.0
agent = "husky"
kind = "link_outage"
"#;
        let s = Scenario::parse(text, Path::new("/x/scn.toml")).unwrap();
        assert_eq!(s.mission, Path::new("/x/fig1.toml"));
        assert_eq!(
            s.obstacles[0],
            ObstaclePlace::AtNode {
                node: "GH".into(),
                r: 1.5
            }
        );
        assert_eq!(s.faults[0].kind, FaultKind::LinkOutage);
        assert!(s.faults[0].active(45.0) && !s.faults[0].active(60.0));
        assert_eq!(s.radio.latency_ms, 40);
    }

    #[test]
    fn errors_name_the_item() {
        let e = Scenario::parse(
            "mission = \"m.toml\"\n[[obstacle]]\nx = 1.0\n",
            Path::new("s.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("obstacle #1"), "{e}");
        let e = Scenario::parse(
            "mission = \"m.toml\"\n[radio]\nloss = 2.0\n",
            Path::new("s.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("radio.loss"), "{e}");
        let e = Scenario::parse("mision = \"m.toml\"\n", Path::new("s.toml")).unwrap_err();
        assert!(e.to_string().contains("s.toml"), "{e}");
    }
}
