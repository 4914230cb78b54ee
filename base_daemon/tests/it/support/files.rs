//! Writing a test mission as the operator's files (GeoJSON graph, mission
//! TOML, key files) and the two-agent pty mission used by the run tests.

use std::path::{Path, PathBuf};

use base_core::graph::Mission;

/// Writes `mission` as `DIR/NAME.geojson` + `DIR/NAME.toml` (planner `planner`)
/// with the generator's writer; returns the TOML path.
pub fn write_mission(dir: &Path, m: &Mission, planner: &str) -> PathBuf {
    let mut m = m.clone();
    m.planner.kind = planner.into();
    base_core::generator::write(dir, &m, None).expect("test mission written")
}

/// A deterministic key per agent index (its bytes).
pub fn key_for(i: usize) -> [u8; 32] {
    [0x11 * (i as u8 + 1); 32]
}

/// Writes `DIR/<agent>.key` for every agent (owner-only, as the daemon
/// requires); returns DIR.
pub fn write_keys(dir: &Path, m: &Mission) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let kd = dir.join("keys");
    std::fs::create_dir_all(&kd).unwrap();
    for (i, a) in m.agents.iter().enumerate() {
        let hex: String = key_for(i).iter().map(|b| format!("{b:02x}")).collect();
        let path = kd.join(format!("{}.key", a.id));
        std::fs::write(&path, format!("{hex}\n")).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    kd
}

/// Two agents on separate subgraphs, each with one unknown edge on its
/// optimistic route, so the final belief does not depend on timing.
///
/// Jackal: J0 → J2 via J1; J1-J2 unknown (edge 1). Detour J1-J3-J2.
/// Husky: H0 → H2 via H1; H0-H1 unknown (edge 4). Detour H0-H3-H2.
pub fn pty_mission() -> Mission {
    let g = super::graph(
        &[
            ("J0", 0.0, 0.0),
            ("J1", 40.0, 0.0),
            ("J2", 80.0, 0.0),
            ("J3", 40.0, 30.0),
            ("H0", 0.0, -100.0),
            ("H1", 30.0, -100.0),
            ("H2", 60.0, -100.0),
            ("H3", 30.0, -130.0),
        ],
        &[
            (0, 1, 0.0),
            (1, 2, 0.5),
            (1, 3, 0.0),
            (3, 2, 0.0),
            (4, 5, 0.5),
            (5, 6, 0.0),
            (4, 7, 0.0),
            (7, 6, 0.0),
        ],
    );
    super::mission("ptyrun", g, &[("jackal", 8.0, 0, 2), ("husky", 2.0, 4, 6)])
}

/// The pty mission's weather: J1-J2 blocked, H0-H1 open.
pub fn pty_weather(m: &Mission) -> super::exec::Weather {
    super::exec::Weather::with_blocked(&m.graph, &[1])
}
