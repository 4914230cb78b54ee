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
//! [limits]                     # optional overrides of nav::VehicleLimits
//! max_v = 2.0
//! [executor]                   # goal_radius_m, goal_offset_m, sense_distance_m, max_pose_jump_m
//! [sense]                      # detour_ratio
//! [nav]                        # replan_period_ms, stall_timeout_ms, stall_distance_m, attempt_timeout_ms, no_path_limit, lookahead_m
//! [mppi]                       # seed, temperature, v_std, omega_std, w_goal, w_path, w_obstacle
//! [link]                       # heartbeat_interval_ms, degraded_after_ms, lost_after_ms
//! ```

use std::fs;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use shared_msgs::{AgentId, GeoPoint, NodeId, VehicleClass};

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
}

/// A configuration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    #[error("cannot read config file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// TOML syntax, a wrong type, a missing or an unknown field (toml names it and its line).
    #[error("config file {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("config file {path}: field `{field}`: {problem}")]
    Invalid {
        path: PathBuf,
        field: String,
        problem: String,
    },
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
    x: f32,
    y: f32,
    #[serde(default)]
    yaw: f32,
    sigma_m: Option<f32>,
    yaw_sigma_rad: Option<f32>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct LimitsToml {
    max_v: Option<f32>,
    max_omega: Option<f32>,
    max_accel: Option<f32>,
    max_alpha: Option<f32>,
    track_width: Option<f32>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct ExecutorToml {
    goal_radius_m: Option<f32>,
    goal_offset_m: Option<f32>,
    sense_distance_m: Option<f32>,
    max_pose_jump_m: Option<f32>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct SenseToml {
    detour_ratio: Option<f32>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct NavToml {
    replan_period_ms: Option<u64>,
    stall_timeout_ms: Option<u64>,
    stall_distance_m: Option<f32>,
    attempt_timeout_ms: Option<u64>,
    no_path_limit: Option<u8>,
    lookahead_m: Option<f32>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct MppiToml {
    seed: Option<u64>,
    temperature: Option<f32>,
    v_std: Option<f32>,
    omega_std: Option<f32>,
    w_goal: Option<f32>,
    w_path: Option<f32>,
    w_obstacle: Option<f32>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct LinkToml {
    heartbeat_interval_ms: Option<u32>,
    degraded_after_ms: Option<u32>,
    lost_after_ms: Option<u32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileToml {
    agent: u8,
    vehicle: VehicleToml,
    key_file: PathBuf,
    nv_path: PathBuf,
    start_node: u16,
    datum: Datum,
    control_period_ms: Option<u64>,
    telemetry_period_ms: Option<u64>,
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
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum VehicleToml {
    Scout,
    Heavy,
    Other,
}

fn set<T>(dst: &mut T, v: Option<T>) {
    if let Some(v) = v {
        *dst = v;
    }
}

/// Reads and validates the configuration file at `path`.
pub fn load(path: &Path) -> Result<HostConfig, ConfigFileError> {
    let text = fs::read_to_string(path).map_err(|source| ConfigFileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    parse(&text, path, base)
}

/// Parses configuration text; `path` names it in errors, relative paths resolve against `base`.
pub fn parse(text: &str, path: &Path, base: &Path) -> Result<HostConfig, ConfigFileError> {
    let f: FileToml = toml::from_str(text).map_err(|e| ConfigFileError::Parse {
        path: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })?;
    let invalid = |field: &str, problem: &str| ConfigFileError::Invalid {
        path: path.to_path_buf(),
        field: field.to_string(),
        problem: problem.to_string(),
    };
    if !(f.datum.lat.is_finite() && (-90.0..=90.0).contains(&f.datum.lat)) {
        return Err(invalid(
            "datum.lat",
            "must be a latitude in [-90, 90] degrees",
        ));
    }
    if !(f.datum.lon.is_finite() && (-180.0..=180.0).contains(&f.datum.lon)) {
        return Err(invalid(
            "datum.lon",
            "must be a longitude in [-180, 180] degrees",
        ));
    }
    let vehicle = match f.vehicle {
        VehicleToml::Scout => VehicleClass::Scout,
        VehicleToml::Heavy => VehicleClass::Heavy,
        VehicleToml::Other => VehicleClass::Other,
    };
    let mut a = AgentConfig::new(
        AgentId(f.agent),
        vehicle,
        GeoPoint::from_degrees(f.datum.lat, f.datum.lon),
        NodeId(f.start_node),
    );
    set(&mut a.control_period_ms, f.control_period_ms);
    set(&mut a.telemetry_period_ms, f.telemetry_period_ms);
    if let Some(p) = f.initial_pose {
        a.initial_pose = Some(Pose {
            x: p.x,
            y: p.y,
            yaw: p.yaw,
        });
        set(&mut a.initial_pose_sigma_m, p.sigma_m);
        set(&mut a.initial_yaw_sigma_rad, p.yaw_sigma_rad);
    }
    let l = &mut a.nav.limits;
    set(&mut l.max_v, f.limits.max_v);
    set(&mut l.max_omega, f.limits.max_omega);
    set(&mut l.max_accel, f.limits.max_accel);
    set(&mut l.max_alpha, f.limits.max_alpha);
    set(&mut l.track_width, f.limits.track_width);
    let e = &mut a.executor;
    set(&mut e.goal_radius_m, f.executor.goal_radius_m);
    set(&mut e.goal_offset_m, f.executor.goal_offset_m);
    set(&mut e.sense_distance_m, f.executor.sense_distance_m);
    set(&mut e.max_pose_jump_m, f.executor.max_pose_jump_m);
    set(&mut a.nav.sense.detour_ratio, f.sense.detour_ratio);
    let n = &mut a.nav.nav;
    set(&mut n.replan_period_ms, f.nav.replan_period_ms);
    set(&mut n.stall_timeout_ms, f.nav.stall_timeout_ms);
    set(&mut n.stall_distance_m, f.nav.stall_distance_m);
    set(&mut n.attempt_timeout_ms, f.nav.attempt_timeout_ms);
    set(&mut n.no_path_limit, f.nav.no_path_limit);
    set(&mut n.lookahead_m, f.nav.lookahead_m);
    let m = &mut a.nav.mppi;
    set(&mut m.seed, f.mppi.seed);
    set(&mut m.temperature, f.mppi.temperature);
    set(&mut m.v_std, f.mppi.v_std);
    set(&mut m.omega_std, f.mppi.omega_std);
    set(&mut m.w_goal, f.mppi.w_goal);
    set(&mut m.w_path, f.mppi.w_path);
    set(&mut m.w_obstacle, f.mppi.w_obstacle);
    let s = &mut a.session;
    set(&mut s.heartbeat_interval_ms, f.link.heartbeat_interval_ms);
    set(&mut s.degraded_after_ms, f.link.degraded_after_ms);
    set(&mut s.lost_after_ms, f.link.lost_after_ms);
    if s.heartbeat_interval_ms == 0 {
        return Err(invalid("link.heartbeat_interval_ms", "must be at least 1"));
    }
    if s.lost_after_ms < s.degraded_after_ms {
        return Err(invalid(
            "link.lost_after_ms",
            "must not be less than link.degraded_after_ms",
        ));
    }
    if !(a.nav.mppi.temperature.is_finite() && a.nav.mppi.temperature > 0.0) {
        return Err(invalid(
            "mppi.temperature",
            "must be a positive finite number",
        ));
    }
    a.validate().map_err(|e| invalid(e.field, e.problem))?;
    Ok(HostConfig {
        agent: a,
        key_file: base.join(f.key_file),
        nv_path: base.join(f.nv_path),
        mppi_batch: f.mppi_batch,
    })
}
