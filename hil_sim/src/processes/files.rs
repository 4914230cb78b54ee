//! The files a process run hands its children: per-agent `agent.toml` (the same
//! `AgentConfig` the lockstep runner flashes, written in `agent_fw`'s config
//! format, and `agent-reboot.toml`, the same without the initial pose: after a
//! power cycle the robot knows only what GPS tells it), the link keys (`KEY_DIR/<agent>.key` for the daemon, the same key for
//! the agent) and a fresh journal path.

use std::fmt::Write as _;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

use agent_fw::agent::AgentConfig;
use shared_msgs::VehicleClass;

use super::ProcessError;

/// Where one agent's files are.
#[derive(Clone, Debug)]
pub struct AgentFiles {
    pub config: PathBuf,
    /// The config of a boot after a power cycle (no initial pose).
    pub reboot_config: PathBuf,
    pub key: PathBuf,
    pub nv: PathBuf,
}

/// 64 hex digits of a key, as both programs read it.
pub fn key_hex(key: &[u8; 32]) -> String {
    key.iter().fold(String::with_capacity(64), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

/// The `agent.toml` text for `cfg` (paths relative to the config file). The
/// agent's link timeouts are stretched by `time_scale` (when above 1): the base's
/// heartbeats come on the wall clock, so the agent's simulated clock sees them
/// `time_scale` times further apart.
pub fn agent_toml(
    cfg: &AgentConfig,
    kind: VehicleClass,
    key_file: &str,
    nv_dir: &str,
    time_scale: f64,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Written by hil_sim --processes.");
    let _ = writeln!(s, "agent = {}", cfg.agent.0);
    let _ = writeln!(s, "vehicle = \"{}\"", kind.name());
    let _ = writeln!(s, "key_file = \"{key_file}\"");
    let _ = writeln!(s, "nv_path = \"{nv_dir}\"");
    let _ = writeln!(s, "start_node = {}", cfg.start_node.0);
    let _ = writeln!(s, "control_period_ms = {}", cfg.control_period_ms);
    let _ = writeln!(s, "telemetry_period_ms = {}", cfg.telemetry_period_ms);
    let _ = writeln!(s, "mppi_batch = \"light\"");
    let _ = writeln!(
        s,
        "\n[datum]\nlat = {:?}\nlon = {:?}",
        cfg.datum.lat_deg(),
        cfg.datum.lon_deg()
    );
    if let Some(p) = cfg.initial_pose {
        let _ = writeln!(
            s,
            "\n[initial_pose]\nx = {:?}\ny = {:?}\nyaw = {:?}\nsigma_m = {:?}\nyaw_sigma_rad = {:?}",
            p.x, p.y, p.yaw, cfg.initial_pose_sigma_m, cfg.initial_yaw_sigma_rad
        );
    }
    let stretch = |ms: u32| (f64::from(ms) * time_scale.max(1.0)).ceil() as u32;
    let _ = writeln!(
        s,
        "\n[link]\nheartbeat_interval_ms = {}\ndegraded_after_ms = {}\nlost_after_ms = {}",
        cfg.session.heartbeat_interval_ms,
        stretch(cfg.session.degraded_after_ms),
        stretch(cfg.session.lost_after_ms)
    );
    let l = &cfg.nav.limits;
    let _ = writeln!(
        s,
        "\n[limits]\nmax_v = {:?}\nmax_omega = {:?}\nmax_accel = {:?}\nmax_alpha = {:?}\ntrack_width = {:?}",
        l.max_v, l.max_omega, l.max_accel, l.max_alpha, l.track_width
    );
    let sense = &cfg.nav.sense;
    let _ = writeln!(
        s,
        "\n[sense]\ndetour_ratio = {:?}\nunseen_cost = {:?}",
        sense.detour_ratio, sense.unknown_cost
    );
    s
}

fn write(path: &Path, text: &str) -> Result<(), ProcessError> {
    std::fs::write(path, text).map_err(|source| ProcessError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Appends `text` to the file at `path`.
pub fn append(path: &Path, text: &str) -> Result<(), ProcessError> {
    use std::io::Write as _;
    std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|source| ProcessError::Write {
            path: path.to_path_buf(),
            source,
        })
}

fn mkdir(path: &Path) -> Result<(), ProcessError> {
    std::fs::create_dir_all(path).map_err(|source| ProcessError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes agent `name`'s configs (first boot, reboot) and key under `dir/<name>/` and the daemon's copy
/// of the key as `key_dir/<name>.key`.
pub fn write_agent(
    dir: &Path,
    key_dir: &Path,
    name: &str,
    cfg: &AgentConfig,
    kind: VehicleClass,
    key: &[u8; 32],
    time_scale: f64,
) -> Result<AgentFiles, ProcessError> {
    let adir = dir.join(name);
    let nv = adir.join("nv");
    mkdir(&nv)?;
    mkdir(key_dir)?;
    let hex = key_hex(key) + "\n";
    let key_path = adir.join("link.key");
    let daemon_key = key_dir.join(format!("{name}.key"));
    for p in [&key_path, &daemon_key] {
        write(p, &hex)?;
        // Key files must be owner-only: both programs refuse any other.
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o600)).map_err(|source| {
            ProcessError::Write {
                path: p.to_path_buf(),
                source,
            }
        })?;
    }
    let config = adir.join("agent.toml");
    write(
        &config,
        &agent_toml(cfg, kind, "link.key", "nv", time_scale),
    )?;
    let reboot_config = adir.join("agent-reboot.toml");
    let rebooted = AgentConfig {
        initial_pose: None,
        ..*cfg
    };
    write(
        &reboot_config,
        &agent_toml(&rebooted, kind, "link.key", "nv", time_scale),
    )?;
    Ok(AgentFiles {
        config,
        reboot_config,
        key: key_path,
        nv,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_msgs::{AgentId, GeoPoint, NodeId, VehicleClass};

    #[test]
    fn the_written_config_loads_back_as_the_same_agent_config() {
        let mut cfg = AgentConfig::new(
            AgentId(2),
            VehicleClass::Heavy,
            GeoPoint::from_degrees(42.1, -71.2),
            NodeId(3),
        );
        cfg.initial_pose = Some(agent_fw::types::Pose {
            x: 1.5,
            y: -2.0,
            yaw: 0.25,
        });
        cfg.nav.limits.max_v = 0.7;
        cfg.nav.sense = agent_fw::nav::sense::SenseConfig::pessimistic();
        let text = agent_toml(&cfg, VehicleClass::Heavy, "k.key", "nv", 2.0);
        let back = agent_fw::host::config::parse(&text, Path::new("agent.toml"), Path::new("/x"))
            .expect("parses");
        assert_eq!(back.agent.agent, AgentId(2));
        assert_eq!(back.agent.start_node, NodeId(3));
        assert_eq!(back.agent.initial_pose, cfg.initial_pose);
        assert_eq!(back.agent.nav.limits, cfg.nav.limits);
        assert_eq!(back.agent.nav.sense, cfg.nav.sense);
        assert_eq!(back.agent.datum, cfg.datum);
        assert_eq!(back.key_file, Path::new("/x/k.key"));
        let (a, b) = (&back.agent.session, &cfg.session);
        assert_eq!(a.heartbeat_interval_ms, b.heartbeat_interval_ms);
        assert_eq!(a.degraded_after_ms, 2 * b.degraded_after_ms);
        assert_eq!(a.lost_after_ms, 2 * b.lost_after_ms);
        assert_eq!(key_hex(&[0xab; 32]).len(), 64);
    }

    #[test]
    fn the_reboot_config_is_the_first_without_the_initial_pose() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut cfg = AgentConfig::new(
            AgentId(1),
            VehicleClass::Scout,
            GeoPoint::from_degrees(42.0, -71.0),
            NodeId(0),
        );
        cfg.initial_pose = Some(agent_fw::types::Pose {
            x: 0.0,
            y: 0.0,
            yaw: 1.0,
        });
        let f = write_agent(
            dir.path(),
            &dir.path().join("keys"),
            "a",
            &cfg,
            VehicleClass::Scout,
            &[7; 32],
            1.0,
        )
        .expect("written");
        let load = |p: &Path| {
            let text = std::fs::read_to_string(p).expect("config");
            agent_fw::host::config::parse(&text, p, dir.path().join("a").as_path()).expect("parses")
        };
        let (first, reboot) = (load(&f.config), load(&f.reboot_config));
        assert_eq!(first.agent.initial_pose, cfg.initial_pose);
        assert_eq!(reboot.agent.initial_pose, None);
        let mut same = reboot.agent;
        same.initial_pose = cfg.initial_pose;
        assert_eq!(same, first.agent, "nothing else differs");
        assert_eq!(
            (reboot.key_file, reboot.nv_path),
            (first.key_file, first.nv_path)
        );
    }
}
