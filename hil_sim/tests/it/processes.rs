//! Process-in-the-loop: `hil_sim run --processes` runs a small two-robot mission
//! with the real `base_daemon` and `agent_fw` binaries over pseudo-terminal serial
//! links, and the mission completes with a consistent result: the daemon exits 0
//! with its Table-I summary, both agents finish at their goal nodes (the daemon's
//! view) with the simulated vehicles inside the goal regions (the world's view),
//! and the uncertain edge J1-J2 is believed what the world made it: open (the
//! scout drives it) or blocked (the scout's LIDAR sees the barrier, it detours).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Only ends a hung run (SIGTERM, then SIGKILL): a passing run takes well under
/// a minute, and the test judges it by what the processes report, never by
/// how long a loaded machine took.
const HANG_GUARD: Duration = Duration::from_secs(600);
/// Datum of the test mission.
const LAT0: f64 = 42.0;
const LON0: f64 = -71.0;

/// ENU metres → [lon, lat] degrees (small-area approximation; the loader
/// recomputes ENU from these, so only consistency matters).
fn lonlat(e: f64, n: f64) -> (f64, f64) {
    let m_per_deg_lat = 111_320.0;
    let m_per_deg_lon = m_per_deg_lat * LAT0.to_radians().cos();
    (LON0 + e / m_per_deg_lon, LAT0 + n / m_per_deg_lat)
}

/// Writes the mission (GeoJSON + TOML) and a scenario in which the uncertain edge
/// J1-J2 (25 m: longer than the onboard sense distance) is `blocked` or open;
/// returns the scenario path.
fn write_mission(dir: &Path, blocked: bool) -> PathBuf {
    let nodes = [
        ("J0", 0.0, 0.0),
        ("J1", 12.0, 0.0),
        ("J2", 37.0, 0.0),
        ("J3", 24.5, 16.0),
        ("H0", 0.0, -25.0),
        ("H1", 12.0, -25.0),
    ];
    // (from, to, p_blocked)
    let edges = [
        ("J0", "J1", 0.0),
        ("J1", "J2", 0.4),
        ("J1", "J3", 0.0),
        ("J3", "J2", 0.0),
        ("H0", "H1", 0.0),
    ];
    let at = |name: &str| {
        let n = nodes.iter().find(|n| n.0 == name).expect("node");
        lonlat(n.1, n.2)
    };
    let mut features = Vec::new();
    for (name, e, n) in nodes {
        let (lon, lat) = lonlat(e, n);
        features.push(format!(
            r#"{{"type":"Feature","properties":{{"node":"{name}"}},"geometry":{{"type":"Point","coordinates":[{lon},{lat}]}}}}"#
        ));
    }
    for (a, b, p) in edges {
        let (pa, pb) = (at(a), at(b));
        features.push(format!(
            r#"{{"type":"Feature","properties":{{"from":"{a}","to":"{b}","p_blocked":{p}}},"geometry":{{"type":"LineString","coordinates":[[{},{}],[{},{}]]}}}}"#,
            pa.0, pa.1, pb.0, pb.1
        ));
    }
    std::fs::write(
        dir.join("tiny.geojson"),
        format!(
            r#"{{"type":"FeatureCollection","features":[{}]}}"#,
            features.join(",\n")
        ),
    )
    .expect("write geojson");
    std::fs::write(
        dir.join("tiny.toml"),
        r#"name = "tiny"
graph = "tiny.geojson"

[planner]
kind = "collab"
rollouts = 16
budget_ms = 50
seed = 1

[[agent]]
id = "jackal"
speed_mps = 2.0
start = "J0"
goal = "J2"
vehicle = "scout"

[[agent]]
id = "husky"
speed_mps = 1.0
start = "H0"
goal = "H1"
vehicle = "heavy"
"#,
    )
    .expect("write mission");
    let scenario = dir.join("tiny-scenario.toml");
    let weather = if blocked { r#"["J1-J2"]"# } else { "[]" };
    let text = format!("mission = \"tiny.toml\"\nseed = 3\nblocked = {weather}\n");
    std::fs::write(&scenario, text).expect("write scenario");
    scenario
}

/// `base_daemon` and `agent_fw` next to `hil_sim` in the target directory; built
/// with cargo if a clean checkout has not built them yet.
fn sibling_binaries() -> (PathBuf, PathBuf) {
    let hil = PathBuf::from(env!("CARGO_BIN_EXE_hil_sim"));
    let dir = hil.parent().expect("target dir").to_path_buf();
    let (daemon, agent) = (dir.join("base_daemon"), dir.join("agent_fw"));
    if !(daemon.is_file() && agent.is_file()) {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let profile = dir.file_name().and_then(|s| s.to_str()).unwrap_or("debug");
        let mut cmd = Command::new(cargo);
        cmd.args([
            "build",
            "-p",
            "base_daemon",
            "-p",
            "agent_fw",
            "--features",
            "agent_fw/std",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"));
        if profile == "release" {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("run cargo build");
        assert!(
            status.success(),
            "cargo build -p base_daemon -p agent_fw failed"
        );
    }
    assert!(daemon.is_file(), "missing {}", daemon.display());
    assert!(agent.is_file(), "missing {}", agent.display());
    (daemon, agent)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_default()
}

fn logs(out: &Path) -> String {
    let mut s = String::new();
    for name in [
        "base_daemon.log",
        "agent_fw-jackal.log",
        "agent_fw-husky.log",
    ] {
        let text = read(&out.join("logs").join(name));
        let tail: String = text
            .lines()
            .rev()
            .take(40)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect::<Vec<_>>()
            .join("\n");
        s += &format!("--- {name} (last 40 lines)\n{tail}\n");
    }
    s
}

#[test]
fn a_mission_completes_with_the_real_binaries_over_pty_serial_links() {
    run_mission(false);
}

#[test]
fn the_real_scout_senses_a_blocked_edge_and_detours() {
    run_mission(true);
}

/// Runs the tiny mission with J1-J2 `blocked` or open and checks the result.
fn run_mission(blocked: bool) {
    let dir = tempfile::tempdir().expect("tempdir");
    let scenario = write_mission(dir.path(), blocked);
    let out = dir.path().join("out");
    let (daemon, agent) = sibling_binaries();
    let mut child = Command::new(env!("CARGO_BIN_EXE_hil_sim"))
        .args([
            "run",
            "--processes",
            "--time-scale",
            "2",
            "--max-sim-s",
            "300",
        ])
        .arg("--scenario")
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .env("OUTRIDER_BASE_DAEMON", &daemon)
        .env("OUTRIDER_AGENT_FW", &agent)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn hil_sim");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break Some(s);
        }
        if t0.elapsed() > HANG_GUARD {
            // SIGTERM first: hil_sim's guards then stop its children.
            let _ = Command::new("kill")
                .args(["-TERM", &child.id().to_string()])
                .status();
            std::thread::sleep(Duration::from_secs(5));
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let output = child.wait_with_output().expect("output");
    let stdout = String::from_utf8_lossy(&output.stdout).to_string();
    let stderr = String::from_utf8_lossy(&output.stderr).to_string();
    let context = format!(
        "hil_sim {status:?}\nstdout:\n{stdout}\nstderr:\n{stderr}\n{}",
        logs(&out)
    );
    assert!(
        status.is_some_and(|s| s.success()),
        "the mission did not complete in time:\n{context}"
    );
    // The daemon's own verdict.
    assert!(
        stdout.contains("base_daemon exited with status 0"),
        "{context}"
    );
    assert!(
        stdout.contains("Graph distance traveled, jackal (m)"),
        "{context}"
    );
    assert!(stdout.contains(": completed"), "{context}");
    assert!(stdout.contains("jackal (agent 1): at goal"), "{context}");
    assert!(stdout.contains("husky (agent 2): at goal"), "{context}");

    // The report: the journal's summary and the simulated vehicles agree.
    let report: serde_json::Value =
        serde_json::from_str(&read(&out.join("report.json"))).expect("report.json parses");
    let run = &report["runs"][0];
    assert_eq!(run["complete"], true, "{context}");
    assert_eq!(run["outcome"], "Completed", "{context}");
    let agents = run["agents"].as_array().expect("agents");
    assert_eq!(agents.len(), 2);
    for (a, goal) in agents.iter().zip(["J2", "H1"]) {
        assert_eq!(
            a["reached_goal_region"], true,
            "{}: {} m from its goal\n{context}",
            a["id"], a["final_goal_distance_m"]
        );
        assert!(a["finished_at_s"].is_number(), "{}: {context}", a["id"]);
        assert!(a["driven_m"].as_f64().unwrap_or(0.0) > 8.0, "{}", a["id"]);
        let route: Vec<&str> = a["route"]
            .as_array()
            .expect("route")
            .iter()
            .filter_map(|n| n.as_str())
            .collect();
        assert_eq!(route.last(), Some(&goal), "{}: route {route:?}", a["id"]);
    }
    // J1-J2 (edge 1) is believed what the world made it, nothing is left
    // unknown, and the scout went straight or round the J3 detour accordingly.
    let belief: Vec<&str> = run["belief"]
        .as_array()
        .expect("belief")
        .iter()
        .filter_map(|b| b.as_str())
        .collect();
    assert_eq!(belief.len(), 5, "{context}");
    let expected = if blocked { "blocked" } else { "open" };
    assert_eq!(belief[1], expected, "{belief:?}\n{context}");
    assert!(!belief.contains(&"unknown"), "{belief:?}");
    let jackal_route: Vec<&str> = agents[0]["route"]
        .as_array()
        .expect("route")
        .iter()
        .filter_map(|n| n.as_str())
        .collect();
    assert_eq!(
        jackal_route.contains(&"J3"),
        blocked,
        "jackal's route {jackal_route:?} with J1-J2 {expected}"
    );
    assert!(
        out.join("demo.svg").is_file() && out.join("timing.json").is_file(),
        "outputs written"
    );
}

/// `--robot-io` refusals, each naming what is wrong, before anything starts:
/// ROS robots without `--processes`, a name that is none, a time scale other
/// than 1 over ROS (ROS time is the wall clock) or, in a build without the
/// ROS features, the feature to build with.
#[test]
fn robot_io_is_refused_where_it_cannot_work() {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/tiny/blocked.toml");
    let run = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_hil_sim"))
            .arg("run")
            .args(args)
            .arg("--scenario")
            .arg(&scenario)
            .output()
            .expect("hil_sim runs");
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let (code, err) = run(&["--robot-io", "ros1"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(
            "hil_sim: --robot-io ros1 serves the real agent_fw processes: add --processes"
        ),
        "{err}"
    );
    let (code, err) = run(&["--processes", "--robot-io", "ros3"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("`ros3`: expected sim, ros1, ros1:http://HOST:PORT, ros2 or ros2:DOMAIN_ID"),
        "{err}"
    );
    let (code, err) = run(&["--processes", "--robot-io", "ros2:4", "--time-scale", "2"]);
    assert_eq!(code, Some(1), "{err}");
    let want = if cfg!(feature = "ros2") {
        "hil_sim: --robot-io ros2:4 runs in real time (ROS time is the wall clock): --time-scale must be 1, not 2"
    } else {
        "hil_sim: --robot-io ros2:4: this hil_sim was built without ROS (rebuild it with `--features ros2`)"
    };
    assert!(err.contains(want), "{err}");
}
