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
//!
//! Both runners apply the hardware faults of the timeline (all but
//! `link_outage`, which is the radio's) through one [`FaultTimeline`] per robot,
//! so a fault means the same in lockstep and in process mode.
//!
//! Every number has a valid range (the constants in [`ranges`]), checked when
//! the scenario is loaded, before any world is built: a value outside it or a
//! non-finite float is an error naming the item, the value and the range. The
//! file is read through `shared_msgs::files::read_text_capped` (at most
//! [`MAX_CONFIG_FILE`] bytes).

use std::path::{Path, PathBuf};

use base_core::load::bounds::{FloatRange, IntRange, OutOfRange};
use serde::Deserialize;
use shared_msgs::files::{FileError, MAX_CONFIG_FILE, read_text_capped};

use crate::sensors::gps::GpsFault;
use crate::world::{Obstacle, SlowZone};

/// The valid range of every number of a scenario file, in one place.
pub mod ranges {
    use base_core::load::bounds::{FloatRange, IntRange};

    /// Radio probabilities: `loss`, `duplicate`, `reorder`, `corrupt`.
    pub const PROBABILITY: FloatRange = FloatRange::closed(0.0, 1.0);
    /// `radio.latency_ms` and `radio.jitter_ms`.
    pub const RADIO_DELAY_MS: IntRange = IntRange::new(0, 60_000);
    pub const RADIO_BAUD: IntRange = IntRange::new(300, 10_000_000);
    /// Obstacle and slow zone coordinates, ENU metres from the datum.
    pub const POSITION_M: FloatRange = FloatRange::closed(-1.0e6, 1.0e6);
    pub const OBSTACLE_R_M: FloatRange = FloatRange::above(0.0, 1000.0);
    pub const SLOW_R_M: FloatRange = FloatRange::above(0.0, 10_000.0);
    pub const SLOW_FACTOR: FloatRange = FloatRange::above(0.0, 1.0);
    /// `fault.at_s` and `fault.duration_s` (about 11.5 days).
    pub const FAULT_TIME_S: FloatRange = FloatRange::closed(0.0, 1.0e6);
    /// GPS glitch offsets `de`, `dn`.
    pub const GLITCH_OFFSET_M: FloatRange = FloatRange::closed(-10_000.0, 10_000.0);
    /// Most `[[obstacle]]`, `[[slow]]` and `[[fault]]` tables, and `blocked` names.
    pub const MAX_ITEMS: usize = 10_000;
}

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Unreadable, too large or not UTF-8 (the error names the file).
    #[error("{0}")]
    Read(#[source] FileError),
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: {item}: {message}")]
    Invalid {
        path: PathBuf,
        item: String,
        message: String,
    },
    #[error("{path}: {item}: {source}")]
    OutOfRange {
        path: PathBuf,
        item: String,
        source: OutOfRange,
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

/// Default GPS glitch offset east, metres (when `de` is absent).
pub const DEFAULT_GLITCH_DE_M: f64 = 50.0;

/// What the hardware fault timeline does to one robot at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FaultsNow {
    /// The GPS fault in force (of several, the last listed).
    pub gps: Option<GpsFault>,
    /// The motors are stalled (a `motor_stall` is active).
    pub stalled: bool,
    /// A `reboot` fell due: power-cycle the onboard computer now (each
    /// `reboot` fault is due once, at the first instant at or after `at_s`).
    pub reboot: bool,
}

/// One robot's hardware faults (`link_outage` is the radio's: see
/// `lockstep::radio_config`), and which of its reboots have happened.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultTimeline {
    faults: Vec<FaultSpec>,
    rebooted: Vec<bool>,
}

impl FaultTimeline {
    /// The faults of `faults` that strike robot `agent`'s hardware.
    pub fn for_agent(faults: &[FaultSpec], agent: &str) -> FaultTimeline {
        let faults: Vec<FaultSpec> = faults
            .iter()
            .filter(|f| f.agent == agent && f.kind != FaultKind::LinkOutage)
            .cloned()
            .collect();
        FaultTimeline {
            rebooted: vec![false; faults.len()],
            faults,
        }
    }

    /// Whether a `reboot` is on the timeline.
    pub fn has_reboot(&self) -> bool {
        self.faults.iter().any(|f| f.kind == FaultKind::Reboot)
    }

    /// The faults in force at `t_s` (simulated seconds); a reboot is reported
    /// once (the call marks it done).
    pub fn at(&mut self, t_s: f64) -> FaultsNow {
        let mut now = FaultsNow::default();
        for (f, done) in self.faults.iter().zip(self.rebooted.iter_mut()) {
            match f.kind {
                FaultKind::GpsGlitch if f.active(t_s) => {
                    now.gps = Some(GpsFault::Glitch {
                        de: f.de.unwrap_or(DEFAULT_GLITCH_DE_M),
                        dn: f.dn.unwrap_or(0.0),
                    })
                }
                FaultKind::GpsDropout if f.active(t_s) => now.gps = Some(GpsFault::Dropout),
                FaultKind::GpsFixLoss if f.active(t_s) => now.gps = Some(GpsFault::FixLoss),
                FaultKind::MotorStall if f.active(t_s) => now.stalled = true,
                FaultKind::Reboot if t_s >= f.at_s && !*done => {
                    *done = true;
                    now.reboot = true;
                }
                _ => {}
            }
        }
        now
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
        let text = read_text_capped(path, MAX_CONFIG_FILE).map_err(ScenarioError::Read)?;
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
        let range = |item: String, field: &str, v: f64, r: FloatRange| {
            r.check(field, v)
                .map_err(|source| ScenarioError::OutOfRange {
                    path: path.to_path_buf(),
                    item,
                    source,
                })
        };
        let int_range = |field: &str, v: u64, r: IntRange| {
            r.check(field, v)
                .map(|_| ())
                .map_err(|source| ScenarioError::OutOfRange {
                    path: path.to_path_buf(),
                    item: "radio".into(),
                    source,
                })
        };
        for (what, n) in [
            ("obstacle", file.obstacle.len()),
            ("slow", file.slow.len()),
            ("fault", file.fault.len()),
            ("blocked", file.blocked.as_ref().map_or(0, Vec::len)),
        ] {
            if n > ranges::MAX_ITEMS {
                return Err(invalid(
                    what.to_string(),
                    &format!("{n} entries (at most {})", ranges::MAX_ITEMS),
                ));
            }
        }
        let mut obstacles = Vec::new();
        for (i, o) in file.obstacle.iter().enumerate() {
            let item = || format!("obstacle #{}", i + 1);
            let r = range(item(), "r", o.r.unwrap_or(1.0), ranges::OBSTACLE_R_M)?;
            for (field, v) in [("x", o.x), ("y", o.y), ("x1", o.x1), ("y1", o.y1)] {
                if let Some(v) = v {
                    range(item(), field, v, ranges::POSITION_M)?;
                }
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
                        item(),
                        "give either `at_node` (+ `r`), or `x`,`y` (+ `r`) for a disc, or `x`,`y`,`x1`,`y1` for a box",
                    ));
                }
            };
            obstacles.push(place);
        }
        let mut slow = Vec::new();
        for (i, s) in file.slow.iter().enumerate() {
            let item = || format!("slow #{}", i + 1);
            slow.push(SlowZone {
                x: range(item(), "x", s.x, ranges::POSITION_M)?,
                y: range(item(), "y", s.y, ranges::POSITION_M)?,
                r: range(item(), "r", s.r, ranges::SLOW_R_M)?,
                speed_factor: range(item(), "factor", s.factor, ranges::SLOW_FACTOR)?,
            });
        }
        for (i, f) in file.fault.iter().enumerate() {
            let item = || format!("fault #{}", i + 1);
            range(item(), "at_s", f.at_s, ranges::FAULT_TIME_S)?;
            range(item(), "duration_s", f.duration_s, ranges::FAULT_TIME_S)?;
            for (field, v) in [("de", f.de), ("dn", f.dn)] {
                if let Some(v) = v {
                    range(item(), field, v, ranges::GLITCH_OFFSET_M)?;
                }
            }
        }
        let r = &file.radio;
        for (name, p) in [
            ("loss", r.loss),
            ("duplicate", r.duplicate),
            ("reorder", r.reorder),
            ("corrupt", r.corrupt),
        ] {
            range("radio".into(), name, p, ranges::PROBABILITY)?;
        }
        int_range("latency_ms", r.latency_ms, ranges::RADIO_DELAY_MS)?;
        int_range("jitter_ms", r.jitter_ms, ranges::RADIO_DELAY_MS)?;
        if let Some(b) = r.baud {
            int_range("baud", u64::from(b), ranges::RADIO_BAUD)?;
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

    fn fault(at_s: f64, duration_s: f64, agent: &str, kind: FaultKind) -> FaultSpec {
        FaultSpec {
            at_s,
            duration_s,
            agent: agent.into(),
            kind,
            de: None,
            dn: None,
        }
    }

    #[test]
    fn the_timeline_applies_one_robots_hardware_faults_and_each_reboot_once() {
        let faults = [
            fault(1.0, 2.0, "a", FaultKind::GpsGlitch),
            fault(2.0, 2.0, "a", FaultKind::GpsDropout),
            fault(0.0, 10.0, "a", FaultKind::LinkOutage),
            fault(5.0, 1.0, "a", FaultKind::MotorStall),
            fault(7.0, 0.0, "a", FaultKind::Reboot),
            fault(0.0, 10.0, "b", FaultKind::GpsFixLoss),
        ];
        let mut t = FaultTimeline::for_agent(&faults, "a");
        assert!(t.has_reboot());
        assert_eq!(t.at(0.5), FaultsNow::default(), "the outage is the radio's");
        let glitch = Some(GpsFault::Glitch { de: 50.0, dn: 0.0 });
        assert_eq!(t.at(1.0).gps, glitch, "default offset 50 m east");
        assert_eq!(t.at(2.5).gps, Some(GpsFault::Dropout), "the later one wins");
        assert_eq!(t.at(3.0).gps, Some(GpsFault::Dropout));
        assert_eq!(t.at(4.0), FaultsNow::default(), "ends at at_s + duration_s");
        assert!(t.at(5.5).stalled && !t.at(6.0).stalled);
        assert!(!t.at(6.99).reboot);
        assert!(t.at(7.5).reboot, "due at the first instant past at_s");
        assert!(!t.at(7.6).reboot && !t.at(100.0).reboot, "once");
        let mut b = FaultTimeline::for_agent(&faults, "b");
        assert!(!b.has_reboot());
        assert_eq!(b.at(9.0).gps, Some(GpsFault::FixLoss));
        assert_eq!(
            FaultTimeline::for_agent(&faults, "c").at(5.5),
            FaultsNow::default()
        );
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
        let msg = e.to_string();
        assert!(
            msg.contains("radio: loss = 2.0") && msg.contains("[0.0, 1.0]"),
            "{msg}"
        );
        let e = Scenario::parse("mision = \"m.toml\"\n", Path::new("s.toml")).unwrap_err();
        assert!(e.to_string().contains("s.toml"), "{e}");
    }

    #[test]
    fn numbers_outside_their_range_are_refused_naming_item_value_and_range() {
        for (body, needle) in [
            (
                "[radio]\nlatency_ms = 4294967295\n",
                "radio: latency_ms = 4294967295 is out of range (valid: [0, 60000])",
            ),
            ("[radio]\nbaud = 1\n", "radio: baud = 1"),
            ("[radio]\nloss = nan\n", "radio: loss = NaN"),
            (
                "[[obstacle]]\nx = 1.0\ny = 2.0\nr = inf\n",
                "obstacle #1: r = inf",
            ),
            (
                "[[obstacle]]\nx = 1e300\ny = 2.0\n",
                "obstacle #1: x = 1e300",
            ),
            (
                "[[slow]]\nx = 0.0\ny = 0.0\nr = 5.0\nfactor = 0.0\n",
                "slow #1: factor = 0.0 is out of range (valid: (0.0, 1.0])",
            ),
            (
                "[[fault]]\nat_s = nan\nagent = \"a\"\nkind = \"reboot\"\n",
                "fault #1: at_s = NaN",
            ),
            (
                "[[fault]]\nat_s = 1.0\nduration_s = 1e12\nagent = \"a\"\nkind = \"reboot\"\n",
                "fault #1: duration_s = 1000000000000.0",
            ),
        ] {
            let text = format!("mission = \"m.toml\"\n{body}");
            let e = Scenario::parse(&text, Path::new("s.toml")).unwrap_err();
            let msg = e.to_string();
            assert!(msg.starts_with("s.toml: ") && msg.contains(needle), "{msg}");
        }
    }

    #[test]
    fn scenario_file_that_never_ends_is_refused_naming_it() {
        let e = Scenario::load(Path::new("/dev/zero")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("/dev/zero") && msg.contains("limit"), "{msg}");
    }
}
