//! The onboard program's configuration file (TOML) → [`AgentConfig`] plus the host's
//! own settings (key file, NV store directory, MPPI batch). Every error names the
//! file and the offending field; unknown fields are refused (a typo is not ignored).
//!
//! ```toml
//! agent = 1                    # link address, 1..=255
//! vehicle = "scout"            # scout | heavy | other
//! key_file = "agent1.key"      # 64 hex digits (or 32 raw bytes); relative to this file
//! nv_path = "nv/agent1"        # NV store directory; relative to this file
//! start_node = 0               # mission start node (first boot)
//! control_period_ms = 50       # optional
//! telemetry_period_ms = 500    # optional
//! mppi_batch = "flight"        # flight (2000 x 56) | light (256 x 56)
//!
//! [datum]                      # mission datum (ENU origin), degrees
//! lat = 42.3601
//! lon = -71.0942
//!
//! [initial_pose]               # optional: ENU metres and radians
//! x = 0.0
//! y = 0.0
//! yaw = 0.0
//!
//! [limits]                     # optional overrides of nav::limits::VehicleLimits
//! max_v = 2.0
//! [executor]                   # goal_radius_m, goal_offset_m, sense_distance_m, max_pose_jump_m, estimator_grace_ms
//! [sense]                      # detour_ratio, unseen_cost (0.5: the pessimistic option, see nav::sense)
//! [nav]                        # replan_period_ms, stall_timeout_ms, stall_distance_m, attempt_timeout_ms, no_path_limit, lookahead_m
//! [mppi]                       # seed, temperature, v_std, omega_std, w_goal, w_path, w_obstacle
//! [link]                       # heartbeat_interval_ms, degraded_after_ms, lost_after_ms
//! [ros]                        # --robot ros1:…: node_name, namespace, cmd_vel_stamped,
//!                              # cmd_period_ms, cmd_timeout_ms, stale_ms, sensor_timeout_ms,
//!                              # state_period_ms, map_period_ms (see host::ros::RosConfig)
//!                              # cloud_z_min, cloud_z_max (the height band of a flattened cloud),
//!                              # sensor_reliability (best_effort | reliable), qos_depth
//! [ros.topics]                 # cmd_vel, odom, imu, fix, scan, cloud, path, goal, map, diagnostics
//! [ros.frames]                 # world, base, odom, imu, gps, scan ("" accepts any frame id)
//! ```
//!
//! Every number has a valid range, listed in [`ranges`] (one place): a value
//! outside it, or a non-finite float, is refused at startup with an error naming
//! the field, the value and the range, before the agent is built. The file is
//! read through `shared_msgs::files::read_text_capped` (at most
//! [`MAX_CONFIG_FILE`] bytes), so a config path naming a device or a huge file
//! is refused too.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use shared_msgs::files::{FileError, MAX_CONFIG_FILE, read_text_capped};
use shared_msgs::{AgentId, GeoPoint, NodeId, VehicleClass};

use super::ros::RosConfig;
use crate::agent::AgentConfig;
use crate::types::Pose;

/// Which MPPI batch the program runs (the batch is a compile-time constant of the agent).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MppiBatch {
    /// 2000 samples × 56 steps.
    #[default]
    Flight,
    /// [`crate::agent::LIGHT_MPPI_SAMPLES`] × 56 (simulation on small hosts).
    Light,
}

/// Everything the onboard program needs from its configuration file.
#[derive(Clone, Debug)]
pub struct HostConfig {
    pub agent: AgentConfig,
    /// Resolved against the config file's directory.
    pub key_file: PathBuf,
    pub nv_path: PathBuf,
    pub mppi_batch: MppiBatch,
    /// The `[ros]` table (used with `--robot ros1:…`).
    pub ros: RosConfig,
}

/// A configuration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    /// Unreadable, larger than [`MAX_CONFIG_FILE`], or not UTF-8 (the error names the file).
    #[error("config file {0}")]
    Read(#[source] FileError),
    /// TOML syntax, a wrong type, a missing or an unknown field (toml names it and its line).
    #[error("config file {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("config file {path}: field `{field}`: {problem}")]
    Invalid {
        path: PathBuf,
        field: String,
        problem: String,
    },
    #[error("config file {path}: field `{field}` = {value} is out of range (valid: {range})")]
    OutOfRange {
        path: PathBuf,
        field: &'static str,
        value: String,
        range: String,
    },
}

/// The valid range of every number of the configuration file, in one place.
/// Integers are inclusive `(min, max)`; floats must also be finite.
pub mod ranges {
    use super::Real;

    pub const AGENT: (i64, i64) = (1, 255);
    pub const START_NODE: (i64, i64) = (0, u16::MAX as i64);
    pub const CONTROL_PERIOD_MS: (i64, i64) = (1, 10_000);
    pub const TELEMETRY_PERIOD_MS: (i64, i64) = (1, 600_000);
    pub const DATUM_LAT: Real = Real::closed(-90.0, 90.0);
    pub const DATUM_LON: Real = Real::closed(-180.0, 180.0);
    /// Initial pose position, ENU metres from the datum.
    pub const POSE_XY_M: Real = Real::closed(-1.0e6, 1.0e6);
    pub const POSE_YAW_RAD: Real = Real::closed(-core::f64::consts::TAU, core::f64::consts::TAU);
    pub const POSE_SIGMA_M: Real = Real::above(0.0, 1000.0);
    pub const POSE_YAW_SIGMA_RAD: Real = Real::above(0.0, 10.0);
    pub const MAX_V: Real = Real::above(0.0, 50.0);
    pub const MAX_OMEGA: Real = Real::above(0.0, 20.0);
    pub const MAX_ACCEL: Real = Real::above(0.0, 50.0);
    pub const MAX_ALPHA: Real = Real::above(0.0, 100.0);
    pub const TRACK_WIDTH_M: Real = Real::above(0.0, 10.0);
    pub const GOAL_RADIUS_M: Real = Real::above(0.0, 100.0);
    pub const GOAL_OFFSET_M: Real = Real::closed(0.0, 10.0);
    pub const SENSE_DISTANCE_M: Real = Real::above(0.0, 500.0);
    pub const MAX_POSE_JUMP_M: Real = Real::above(0.0, 1000.0);
    pub const ESTIMATOR_GRACE_MS: (i64, i64) = (0, 3_600_000);
    /// Below 1 every edge would read as blocked.
    pub const DETOUR_RATIO: Real = Real::closed(1.0, 10.0);
    pub const UNSEEN_COST: Real = Real::closed(0.0, 10.0);
    pub const REPLAN_PERIOD_MS: (i64, i64) = (1, 600_000);
    pub const STALL_TIMEOUT_MS: (i64, i64) = (1, 3_600_000);
    pub const STALL_DISTANCE_M: Real = Real::above(0.0, 100.0);
    pub const ATTEMPT_TIMEOUT_MS: (i64, i64) = (1, 86_400_000);
    pub const NO_PATH_LIMIT: (i64, i64) = (1, 255);
    pub const LOOKAHEAD_M: Real = Real::above(0.0, 100.0);
    pub const MPPI_SEED: (i64, i64) = (0, i64::MAX);
    pub const MPPI_TEMPERATURE: Real = Real::above(0.0, 1.0e6);
    pub const MPPI_V_STD: Real = Real::closed(0.0, 10.0);
    pub const MPPI_OMEGA_STD: Real = Real::closed(0.0, 10.0);
    pub const MPPI_WEIGHT: Real = Real::closed(0.0, 1.0e6);
    pub const HEARTBEAT_INTERVAL_MS: (i64, i64) = (1, 60_000);
    pub const DEGRADED_AFTER_MS: (i64, i64) = (1, 600_000);
    /// Also at least `degraded_after_ms`.
    pub const LOST_AFTER_MS: (i64, i64) = (1, 3_600_000);
    pub const ROS_CMD_PERIOD_MS: (i64, i64) = (10, 1_000);
    pub const ROS_CMD_TIMEOUT_MS: (i64, i64) = (20, 10_000);
    pub const ROS_STALE_MS: (i64, i64) = (10, 60_000);
    pub const ROS_SENSOR_TIMEOUT_MS: (i64, i64) = (50, 600_000);
    pub const ROS_STATE_PERIOD_MS: (i64, i64) = (50, 600_000);
    pub const ROS_MAP_PERIOD_MS: (i64, i64) = (100, 3_600_000);
    pub const ROS_QOS_DEPTH: (i64, i64) = (1, 1000);
    /// The height band of a flattened point cloud, metres in the cloud's frame.
    pub const ROS_CLOUD_Z_M: Real = Real::closed(-10.0, 10.0);
}

/// A float range: `[min, max]`, or `(min, max]` when `min_open`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Real {
    pub min: f64,
    pub max: f64,
    pub min_open: bool,
}

impl Real {
    pub const fn closed(min: f64, max: f64) -> Self {
        Real {
            min,
            max,
            min_open: false,
        }
    }
    pub const fn above(min: f64, max: f64) -> Self {
        Real {
            min,
            max,
            min_open: true,
        }
    }
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite()
            && v <= self.max
            && if self.min_open {
                v > self.min
            } else {
                v >= self.min
            }
    }
}

impl std::fmt::Display for Real {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let open = if self.min_open { '(' } else { '[' };
        write!(f, "{open}{:?}, {:?}]", self.min, self.max)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Datum {
    lat: f64,
    lon: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseToml {
    x: f64,
    y: f64,
    #[serde(default)]
    yaw: f64,
    sigma_m: Option<f64>,
    yaw_sigma_rad: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct LimitsToml {
    max_v: Option<f64>,
    max_omega: Option<f64>,
    max_accel: Option<f64>,
    max_alpha: Option<f64>,
    track_width: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct ExecutorToml {
    goal_radius_m: Option<f64>,
    goal_offset_m: Option<f64>,
    sense_distance_m: Option<f64>,
    max_pose_jump_m: Option<f64>,
    estimator_grace_ms: Option<i64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct SenseToml {
    detour_ratio: Option<f64>,
    unseen_cost: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct NavToml {
    replan_period_ms: Option<i64>,
    stall_timeout_ms: Option<i64>,
    stall_distance_m: Option<f64>,
    attempt_timeout_ms: Option<i64>,
    no_path_limit: Option<i64>,
    lookahead_m: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct MppiToml {
    seed: Option<i64>,
    temperature: Option<f64>,
    v_std: Option<f64>,
    omega_std: Option<f64>,
    w_goal: Option<f64>,
    w_path: Option<f64>,
    w_obstacle: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct LinkToml {
    heartbeat_interval_ms: Option<i64>,
    degraded_after_ms: Option<i64>,
    lost_after_ms: Option<i64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RosTopicsToml {
    cmd_vel: Option<String>,
    odom: Option<String>,
    imu: Option<String>,
    fix: Option<String>,
    scan: Option<String>,
    cloud: Option<String>,
    path: Option<String>,
    goal: Option<String>,
    map: Option<String>,
    diagnostics: Option<String>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RosFramesToml {
    world: Option<String>,
    base: Option<String>,
    odom: Option<String>,
    imu: Option<String>,
    gps: Option<String>,
    scan: Option<String>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RosToml {
    node_name: Option<String>,
    namespace: Option<String>,
    cmd_vel_stamped: Option<bool>,
    cmd_period_ms: Option<i64>,
    cmd_timeout_ms: Option<i64>,
    stale_ms: Option<i64>,
    sensor_timeout_ms: Option<i64>,
    state_period_ms: Option<i64>,
    map_period_ms: Option<i64>,
    cloud_z_min: Option<f64>,
    cloud_z_max: Option<f64>,
    sensor_reliability: Option<String>,
    qos_depth: Option<i64>,
    #[serde(default)]
    topics: RosTopicsToml,
    #[serde(default)]
    frames: RosFramesToml,
}

/// A ROS graph resource name: letters, digits, `_` and `/` (a leading `~` or
/// `/` allowed), not starting with a digit.
fn is_ros_name(s: &str) -> bool {
    let body = s.strip_prefix('~').unwrap_or(s);
    !body.starts_with(|c: char| c.is_ascii_digit())
        && !body.contains("//")
        && body
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileToml {
    agent: i64,
    #[serde(deserialize_with = "VehicleClass::deserialize_name")]
    vehicle: VehicleClass,
    key_file: PathBuf,
    nv_path: PathBuf,
    start_node: i64,
    datum: Datum,
    control_period_ms: Option<i64>,
    telemetry_period_ms: Option<i64>,
    #[serde(default)]
    mppi_batch: MppiBatch,
    initial_pose: Option<PoseToml>,
    #[serde(default)]
    limits: LimitsToml,
    #[serde(default)]
    executor: ExecutorToml,
    #[serde(default)]
    sense: SenseToml,
    #[serde(default)]
    nav: NavToml,
    #[serde(default)]
    mppi: MppiToml,
    #[serde(default)]
    link: LinkToml,
    #[serde(default)]
    ros: RosToml,
}

fn set<T>(dst: &mut T, v: Option<T>) {
    if let Some(v) = v {
        *dst = v;
    }
}

/// Checks the file's numbers against [`ranges`]; `path` names the file in errors.
struct Checker<'a> {
    path: &'a Path,
}

impl Checker<'_> {
    fn out_of_range(&self, field: &'static str, value: String, range: String) -> ConfigFileError {
        ConfigFileError::OutOfRange {
            path: self.path.to_path_buf(),
            field,
            value,
            range,
        }
    }

    /// An integer in `(min, max)` (inclusive), converted to the field's type.
    fn int<T: TryFrom<i64>>(
        &self,
        field: &'static str,
        v: i64,
        (min, max): (i64, i64),
    ) -> Result<T, ConfigFileError> {
        let bad = || self.out_of_range(field, v.to_string(), format!("[{min}, {max}]"));
        if !(min..=max).contains(&v) {
            return Err(bad());
        }
        T::try_from(v).map_err(|_| bad())
    }

    fn opt_int<T: TryFrom<i64>>(
        &self,
        field: &'static str,
        v: Option<i64>,
        range: (i64, i64),
    ) -> Result<Option<T>, ConfigFileError> {
        v.map(|v| self.int(field, v, range)).transpose()
    }

    /// A finite float in `range`.
    fn real(&self, field: &'static str, v: f64, range: Real) -> Result<f64, ConfigFileError> {
        if range.contains(v) {
            Ok(v)
        } else {
            Err(self.out_of_range(field, format!("{v:?}"), range.to_string()))
        }
    }

    /// [`Checker::real`] of an optional field, as the agent's `f32`.
    fn opt_f32(
        &self,
        field: &'static str,
        v: Option<f64>,
        range: Real,
    ) -> Result<Option<f32>, ConfigFileError> {
        v.map(|v| self.real(field, v, range).map(|v| v as f32))
            .transpose()
    }
}

/// Reads and validates the configuration file at `path`.
pub fn load(path: &Path) -> Result<HostConfig, ConfigFileError> {
    let text = read_text_capped(path, MAX_CONFIG_FILE).map_err(ConfigFileError::Read)?;
    let base = path.parent().unwrap_or(Path::new("."));
    parse(&text, path, base)
}

/// Parses configuration text; `path` names it in errors, relative paths resolve against `base`.
pub fn parse(text: &str, path: &Path, base: &Path) -> Result<HostConfig, ConfigFileError> {
    use ranges as r;
    let f: FileToml = toml::from_str(text).map_err(|e| ConfigFileError::Parse {
        path: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })?;
    let invalid = |field: &str, problem: &str| ConfigFileError::Invalid {
        path: path.to_path_buf(),
        field: field.to_string(),
        problem: problem.to_string(),
    };
    let c = Checker { path };
    let lat = c.real("datum.lat", f.datum.lat, r::DATUM_LAT)?;
    let lon = c.real("datum.lon", f.datum.lon, r::DATUM_LON)?;
    let vehicle = f.vehicle;
    let mut a = AgentConfig::new(
        AgentId(c.int("agent", f.agent, r::AGENT)?),
        vehicle,
        GeoPoint::from_degrees(lat, lon),
        NodeId(c.int("start_node", f.start_node, r::START_NODE)?),
    );
    set(
        &mut a.control_period_ms,
        c.opt_int(
            "control_period_ms",
            f.control_period_ms,
            r::CONTROL_PERIOD_MS,
        )?,
    );
    set(
        &mut a.telemetry_period_ms,
        c.opt_int(
            "telemetry_period_ms",
            f.telemetry_period_ms,
            r::TELEMETRY_PERIOD_MS,
        )?,
    );
    if let Some(p) = f.initial_pose {
        a.initial_pose = Some(Pose {
            x: c.real("initial_pose.x", p.x, r::POSE_XY_M)? as f32,
            y: c.real("initial_pose.y", p.y, r::POSE_XY_M)? as f32,
            yaw: c.real("initial_pose.yaw", p.yaw, r::POSE_YAW_RAD)? as f32,
        });
        set(
            &mut a.initial_pose_sigma_m,
            c.opt_f32("initial_pose.sigma_m", p.sigma_m, r::POSE_SIGMA_M)?,
        );
        set(
            &mut a.initial_yaw_sigma_rad,
            c.opt_f32(
                "initial_pose.yaw_sigma_rad",
                p.yaw_sigma_rad,
                r::POSE_YAW_SIGMA_RAD,
            )?,
        );
    }
    let l = &mut a.nav.limits;
    let fl = &f.limits;
    set(&mut l.max_v, c.opt_f32("limits.max_v", fl.max_v, r::MAX_V)?);
    set(
        &mut l.max_omega,
        c.opt_f32("limits.max_omega", fl.max_omega, r::MAX_OMEGA)?,
    );
    set(
        &mut l.max_accel,
        c.opt_f32("limits.max_accel", fl.max_accel, r::MAX_ACCEL)?,
    );
    set(
        &mut l.max_alpha,
        c.opt_f32("limits.max_alpha", fl.max_alpha, r::MAX_ALPHA)?,
    );
    set(
        &mut l.track_width,
        c.opt_f32("limits.track_width", fl.track_width, r::TRACK_WIDTH_M)?,
    );
    let e = &mut a.executor;
    let fe = &f.executor;
    set(
        &mut e.goal_radius_m,
        c.opt_f32("executor.goal_radius_m", fe.goal_radius_m, r::GOAL_RADIUS_M)?,
    );
    set(
        &mut e.goal_offset_m,
        c.opt_f32("executor.goal_offset_m", fe.goal_offset_m, r::GOAL_OFFSET_M)?,
    );
    set(
        &mut e.sense_distance_m,
        c.opt_f32(
            "executor.sense_distance_m",
            fe.sense_distance_m,
            r::SENSE_DISTANCE_M,
        )?,
    );
    set(
        &mut e.max_pose_jump_m,
        c.opt_f32(
            "executor.max_pose_jump_m",
            fe.max_pose_jump_m,
            r::MAX_POSE_JUMP_M,
        )?,
    );
    set(
        &mut e.estimator_grace_ms,
        c.opt_int(
            "executor.estimator_grace_ms",
            fe.estimator_grace_ms,
            r::ESTIMATOR_GRACE_MS,
        )?,
    );
    set(
        &mut a.nav.sense.detour_ratio,
        c.opt_f32("sense.detour_ratio", f.sense.detour_ratio, r::DETOUR_RATIO)?,
    );
    set(
        &mut a.nav.sense.unknown_cost,
        c.opt_f32("sense.unseen_cost", f.sense.unseen_cost, r::UNSEEN_COST)?,
    );
    let n = &mut a.nav.nav;
    let fnav = &f.nav;
    set(
        &mut n.replan_period_ms,
        c.opt_int(
            "nav.replan_period_ms",
            fnav.replan_period_ms,
            r::REPLAN_PERIOD_MS,
        )?,
    );
    set(
        &mut n.stall_timeout_ms,
        c.opt_int(
            "nav.stall_timeout_ms",
            fnav.stall_timeout_ms,
            r::STALL_TIMEOUT_MS,
        )?,
    );
    set(
        &mut n.stall_distance_m,
        c.opt_f32(
            "nav.stall_distance_m",
            fnav.stall_distance_m,
            r::STALL_DISTANCE_M,
        )?,
    );
    set(
        &mut n.attempt_timeout_ms,
        c.opt_int(
            "nav.attempt_timeout_ms",
            fnav.attempt_timeout_ms,
            r::ATTEMPT_TIMEOUT_MS,
        )?,
    );
    set(
        &mut n.no_path_limit,
        c.opt_int("nav.no_path_limit", fnav.no_path_limit, r::NO_PATH_LIMIT)?,
    );
    set(
        &mut n.lookahead_m,
        c.opt_f32("nav.lookahead_m", fnav.lookahead_m, r::LOOKAHEAD_M)?,
    );
    let m = &mut a.nav.mppi;
    let fm = &f.mppi;
    set(&mut m.seed, c.opt_int("mppi.seed", fm.seed, r::MPPI_SEED)?);
    set(
        &mut m.temperature,
        c.opt_f32("mppi.temperature", fm.temperature, r::MPPI_TEMPERATURE)?,
    );
    set(
        &mut m.v_std,
        c.opt_f32("mppi.v_std", fm.v_std, r::MPPI_V_STD)?,
    );
    set(
        &mut m.omega_std,
        c.opt_f32("mppi.omega_std", fm.omega_std, r::MPPI_OMEGA_STD)?,
    );
    set(
        &mut m.w_goal,
        c.opt_f32("mppi.w_goal", fm.w_goal, r::MPPI_WEIGHT)?,
    );
    set(
        &mut m.w_path,
        c.opt_f32("mppi.w_path", fm.w_path, r::MPPI_WEIGHT)?,
    );
    set(
        &mut m.w_obstacle,
        c.opt_f32("mppi.w_obstacle", fm.w_obstacle, r::MPPI_WEIGHT)?,
    );
    let s = &mut a.session;
    let fs = &f.link;
    set(
        &mut s.heartbeat_interval_ms,
        c.opt_int(
            "link.heartbeat_interval_ms",
            fs.heartbeat_interval_ms,
            r::HEARTBEAT_INTERVAL_MS,
        )?,
    );
    set(
        &mut s.degraded_after_ms,
        c.opt_int(
            "link.degraded_after_ms",
            fs.degraded_after_ms,
            r::DEGRADED_AFTER_MS,
        )?,
    );
    set(
        &mut s.lost_after_ms,
        c.opt_int("link.lost_after_ms", fs.lost_after_ms, r::LOST_AFTER_MS)?,
    );
    if s.lost_after_ms < s.degraded_after_ms {
        return Err(invalid(
            "link.lost_after_ms",
            "must not be less than link.degraded_after_ms",
        ));
    }
    a.validate().map_err(|e| invalid(e.field, e.problem))?;
    let ros = parse_ros(&c, &f.ros)?;
    Ok(HostConfig {
        agent: a,
        key_file: base.join(f.key_file),
        nv_path: base.join(f.nv_path),
        mppi_batch: f.mppi_batch,
        ros,
    })
}

/// The `[ros]` table over [`RosConfig::default`].
fn parse_ros(c: &Checker<'_>, f: &RosToml) -> Result<RosConfig, ConfigFileError> {
    use ranges as r;
    let mut ros = RosConfig::default();
    let invalid = |field: &str, problem: String| ConfigFileError::Invalid {
        path: c.path.to_path_buf(),
        field: field.to_string(),
        problem,
    };
    // (field, value, destination, may be empty)
    let t = &f.topics;
    let fr = &f.frames;
    let rt = &mut ros.topics;
    let rf = &mut ros.frames;
    let names: [(&str, &Option<String>, &mut String, bool); 18] = [
        ("ros.node_name", &f.node_name, &mut ros.node_name, true),
        ("ros.namespace", &f.namespace, &mut ros.namespace, true),
        ("ros.topics.cmd_vel", &t.cmd_vel, &mut rt.cmd_vel, false),
        ("ros.topics.odom", &t.odom, &mut rt.odom, false),
        ("ros.topics.imu", &t.imu, &mut rt.imu, false),
        ("ros.topics.fix", &t.fix, &mut rt.fix, true),
        ("ros.topics.scan", &t.scan, &mut rt.scan, true),
        ("ros.topics.cloud", &t.cloud, &mut rt.cloud, true),
        ("ros.topics.path", &t.path, &mut rt.path, false),
        ("ros.topics.goal", &t.goal, &mut rt.goal, false),
        ("ros.topics.map", &t.map, &mut rt.map, false),
        (
            "ros.topics.diagnostics",
            &t.diagnostics,
            &mut rt.diagnostics,
            false,
        ),
        ("ros.frames.world", &fr.world, &mut rf.world, false),
        ("ros.frames.base", &fr.base, &mut rf.base, false),
        ("ros.frames.odom", &fr.odom, &mut rf.odom, true),
        ("ros.frames.imu", &fr.imu, &mut rf.imu, true),
        ("ros.frames.gps", &fr.gps, &mut rf.gps, true),
        ("ros.frames.scan", &fr.scan, &mut rf.scan, true),
    ];
    for (field, value, dst, may_be_empty) in names {
        let Some(v) = value else { continue };
        if v.is_empty() && !may_be_empty {
            return Err(invalid(field, "must not be empty".into()));
        }
        if !is_ros_name(v) {
            return Err(invalid(
                field,
                format!("`{v}` is not a ROS name (letters, digits, `_` and `/`)"),
            ));
        }
        dst.clone_from(v);
    }
    set(&mut ros.cmd_vel_stamped, f.cmd_vel_stamped);
    type IntField<'a> = (&'static str, Option<i64>, &'a mut u32, (i64, i64));
    let ints: [IntField<'_>; 6] = [
        (
            "ros.cmd_period_ms",
            f.cmd_period_ms,
            &mut ros.cmd_period_ms,
            r::ROS_CMD_PERIOD_MS,
        ),
        (
            "ros.cmd_timeout_ms",
            f.cmd_timeout_ms,
            &mut ros.cmd_timeout_ms,
            r::ROS_CMD_TIMEOUT_MS,
        ),
        (
            "ros.stale_ms",
            f.stale_ms,
            &mut ros.stale_ms,
            r::ROS_STALE_MS,
        ),
        (
            "ros.sensor_timeout_ms",
            f.sensor_timeout_ms,
            &mut ros.sensor_timeout_ms,
            r::ROS_SENSOR_TIMEOUT_MS,
        ),
        (
            "ros.state_period_ms",
            f.state_period_ms,
            &mut ros.state_period_ms,
            r::ROS_STATE_PERIOD_MS,
        ),
        (
            "ros.map_period_ms",
            f.map_period_ms,
            &mut ros.map_period_ms,
            r::ROS_MAP_PERIOD_MS,
        ),
    ];
    for (field, v, dst, range) in ints {
        set(dst, c.opt_int(field, v, range)?);
    }
    set(
        &mut ros.cloud.z_min,
        c.opt_f32("ros.cloud_z_min", f.cloud_z_min, r::ROS_CLOUD_Z_M)?,
    );
    set(
        &mut ros.cloud.z_max,
        c.opt_f32("ros.cloud_z_max", f.cloud_z_max, r::ROS_CLOUD_Z_M)?,
    );
    set(
        &mut ros.qos_depth,
        c.opt_int("ros.qos_depth", f.qos_depth, r::ROS_QOS_DEPTH)?,
    );
    match f.sensor_reliability.as_deref() {
        None => {}
        Some("best_effort") => ros.sensor_reliable = false,
        Some("reliable") => ros.sensor_reliable = true,
        Some(other) => {
            return Err(invalid(
                "ros.sensor_reliability",
                format!("`{other}`: expected best_effort or reliable"),
            ));
        }
    }
    if ros.cloud.z_max <= ros.cloud.z_min {
        return Err(invalid(
            "ros.cloud_z_max",
            "must be above ros.cloud_z_min".into(),
        ));
    }
    if ros.cmd_timeout_ms <= ros.cmd_period_ms {
        return Err(invalid(
            "ros.cmd_timeout_ms",
            "must be longer than ros.cmd_period_ms (the watchdog would fire between commands)"
                .into(),
        ));
    }
    Ok(ros)
}
