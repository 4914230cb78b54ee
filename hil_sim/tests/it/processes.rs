//! Process-in-the-loop: `hil_sim run --processes` runs a small two-robot mission
//! with the real `base_daemon` and `agent_fw` binaries over pseudo-terminal serial
//! links, and the mission completes with a consistent result: the daemon exits 0
//! with its Table-I summary, both agents finish at their goal nodes (the daemon's
//! view) with the simulated vehicles inside the goal regions (the world's view),
//! and the uncertain edge J1-J2 is believed what the world made it: open (the
//! scout drives it) or blocked (the scout's LIDAR sees the barrier, it detours).
//!
//! The scenario's hardware faults strike the real processes with their lockstep
//! meaning, each judged by its effect (the firmware's counters, which the
//! report reads back from the agents' logs, and the daemon's journal): a 50 m
//! GPS glitch reaches the scout's estimator and is refused as an outlier (the
//! calm runs refuse no fix); a motor stall longer than the navigator's stall
//! monitor fails an attempt, which is retried (the calm runs stall none); a
//! reboot kills the scout's `agent_fw` and starts it again from its NV store,
//! and the mission completes with no command executed twice; a link outage
//! (the radio's fault) drops frames and the husky's link degrades and recovers.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hil_sim::lockstep::OnboardCounts;
use hil_sim::processes::faults::onboard_from_log;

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
/// J1-J2 (25 m: longer than the onboard sense distance) is `blocked` or open,
/// with the scenario tables `extra` (faults) at its end; returns the scenario path.
fn write_mission(dir: &Path, blocked: bool, extra: &str) -> PathBuf {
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
    let text = format!("mission = \"tiny.toml\"\nseed = 3\nblocked = {weather}\n{extra}");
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

/// A finished `hil_sim run --processes`.
struct Run {
    /// hil_sim's stdout (the daemon's summary).
    stdout: String,
    /// `report.json`'s run.
    run: serde_json::Value,
    /// Where the children's logs are.
    logs: PathBuf,
    /// Everything to show when an assertion fails.
    context: String,
}

impl Run {
    /// The report's entry of agent `id`.
    fn agent(&self, id: &str) -> &serde_json::Value {
        let agents = self.run["agents"].as_array().expect("agents");
        agents
            .iter()
            .find(|a| a["id"] == id)
            .unwrap_or_else(|| panic!("no agent {id} in the report:\n{}", self.context))
    }

    /// What agent `id`'s firmware counted, over all its boots, as the run's
    /// report reads it back from its log.
    fn onboard(&self, id: &str) -> OnboardCounts {
        onboard_from_log(&self.log(&format!("agent_fw-{id}.log")))
    }

    /// The route agent `id`'s vehicle drove, node names.
    fn route(&self, id: &str) -> Vec<String> {
        self.agent(id)["route"]
            .as_array()
            .expect("route")
            .iter()
            .filter_map(|n| n.as_str().map(str::to_string))
            .collect()
    }

    /// The log of child `name` (e.g. `agent_fw-jackal.log`).
    fn log(&self, name: &str) -> String {
        read(&self.logs.join(name))
    }
}

/// Runs `scenario` with the real binaries at time scale 2 (at most 300
/// simulated seconds) and checks that it succeeded.
fn run_processes(dir: &Path, scenario: &Path) -> Run {
    let out = dir.join("out");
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
        .arg(scenario)
        .arg("--out")
        .arg(&out)
        .env("OUTRIDER_BASE_DAEMON", &daemon)
        .env("OUTRIDER_AGENT_FW", &agent)
        .env("RUST_LOG", "info")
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
    let report: serde_json::Value =
        serde_json::from_str(&read(&out.join("report.json"))).expect("report.json parses");
    let run = report["runs"][0].clone();
    assert_eq!(run["complete"], true, "{context}");
    assert_eq!(run["outcome"], "Completed", "{context}");
    Run {
        stdout,
        run,
        logs: out.join("logs"),
        context,
    }
}

/// Runs the tiny mission with J1-J2 `blocked` or open and checks the result.
fn run_mission(blocked: bool) {
    let dir = tempfile::tempdir().expect("tempdir");
    let scenario = write_mission(dir.path(), blocked, "");
    let out = dir.path().join("out");
    let r = run_processes(dir.path(), &scenario);
    let (stdout, context) = (&r.stdout, &r.context);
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
    // No fault, no fault effect: the fault tests' counters start from zero.
    for id in ["jackal", "husky"] {
        let on = r.onboard(id);
        assert_eq!(on, OnboardCounts::default(), "{id}: {on:?}\n{context}");
    }
    assert_eq!(
        r.run["radio_dropped"], 0,
        "a calm radio drops nothing\n{context}"
    );

    // The report: the journal's summary and the simulated vehicles agree.
    let run = &r.run;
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

/// The report's trajectory sampling period, simulated seconds.
const TRACE_PERIOD_S: f64 = hil_sim::lockstep::TRACE_PERIOD_MS as f64 / 1000.0;

/// One `[[fault]]` table of the tiny mission's scenario.
fn fault(kind: &str, agent: &str, at_s: f64, duration_s: f64) -> String {
    format!(
        "\n[[fault]]\nkind = \"{kind}\"\nagent = \"{agent}\"\nat_s = {at_s:?}\nduration_s = {duration_s:?}\n"
    )
}

/// Checks that robot `id` ended in its goal region at node `goal`, drove no
/// node twice (a command executed twice would drive part of its route again)
/// and had one result accepted per command.
fn assert_arrived_once(r: &Run, id: &str, goal: &str) {
    let a = r.agent(id);
    assert_eq!(
        a["reached_goal_region"], true,
        "{id}: {} m from its goal\n{}",
        a["final_goal_distance_m"], r.context
    );
    let route = r.route(id);
    assert_eq!(
        route.last().map(String::as_str),
        Some(goal),
        "{id}: {route:?}"
    );
    let mut seen = route.clone();
    seen.sort();
    seen.dedup();
    assert_eq!(
        seen.len(),
        route.len(),
        "{id} drove a node twice: {route:?}"
    );
    // The daemon accepted one result per command it sent (a result that came
    // again, e.g. in a rebooted agent's Hello and then retransmitted, is
    // ignored as a duplicate, and not logged as a result).
    let daemon = r.log("base_daemon.log");
    let sent: Vec<&str> = daemon
        .lines()
        .filter_map(|l| {
            l.split_once(&format!("base → {id}: #"))?
                .1
                .split(' ')
                .next()
        })
        .collect();
    let mut done: Vec<&str> = daemon
        .lines()
        .filter_map(|l| {
            l.split_once(&format!("{id} → base: #"))?
                .1
                .split(' ')
                .next()
        })
        .collect();
    assert!(!sent.is_empty(), "no command sent to {id}:\n{daemon}");
    done.sort();
    let results = done.len();
    done.dedup();
    assert_eq!(
        done.len(),
        results,
        "{id}: a command's result accepted twice:\n{daemon}"
    );
    assert!(
        done.iter().all(|c| sent.contains(c)),
        "{id}: results of commands never sent:\n{daemon}"
    );
}

/// The scout's GPS jumps 50 m east for 3 s while it drives J0 → J1 → J2: the
/// glitched NMEA reaches the real `agent_fw`, whose estimator refuses the
/// jumped fixes as outliers until consistent ones make it relocate, and refuses
/// the true fixes in turn when the glitch ends until it relocates back (the
/// lockstep test's two relocations). The scout still drives its straight
/// route to J2 (never the J3 detour) and ends in its goal region.
#[test]
fn a_gps_glitch_reaches_the_real_scout_and_is_refused_as_an_outlier() {
    let dir = tempfile::tempdir().expect("tempdir");
    let glitch = fault("gps_glitch", "jackal", 6.0, 3.0) + "de = 50.0\n";
    let r = run_processes(dir.path(), &write_mission(dir.path(), false, &glitch));
    let after =
        u32::from(agent_fw::perception::estimator::EstimatorConfig::default().relocate_after);
    let on = r.onboard("jackal");
    assert_eq!(on.gps_relocations, 2, "jackal: {on:?}\n{}", r.context);
    assert!(
        on.gps_rejected >= 2 * after,
        "jackal: {on:?}\n{}",
        r.context
    );
    let husky = r.onboard("husky");
    assert_eq!(husky.gps_rejected, 0, "the husky had no glitch: {husky:?}");
    assert_arrived_once(&r, "jackal", "J2");
    assert!(
        !r.route("jackal").iter().any(|n| n == "J3"),
        "the scout left its route: {:?}",
        r.route("jackal")
    );
}

/// The husky's motors stall for 12 s while it drives H0 → H1, longer than the
/// navigator's 8 s stall monitor: the real `agent_fw` fails the attempt as
/// stalled and retries it at an alternative goal, and the husky still arrives.
#[test]
fn a_motor_stall_fails_the_real_husky_attempt_and_it_retries() {
    let dir = tempfile::tempdir().expect("tempdir");
    let stall = fault("motor_stall", "husky", 5.0, 12.0);
    let r = run_processes(dir.path(), &write_mission(dir.path(), false, &stall));
    let on = r.onboard("husky");
    assert!(
        on.nav.stalled >= 1,
        "no stalled attempt: {on:?}\n{}",
        r.context
    );
    assert!(on.nav.retries >= 1, "no retry: {on:?}\n{}", r.context);
    assert_eq!(
        r.onboard("jackal").nav.stalled,
        0,
        "the scout never stalled"
    );
    assert_arrived_once(&r, "husky", "H1");
    // The stall held the true vehicle mid-drive: it had left H0 when the
    // stall began and stood still while it lasted (trajectory points every
    // 0.5 s of simulated time after the start point; 1 s to brake).
    let track: Vec<(f64, f64)> = r.agent("husky")["trajectory"]
        .as_array()
        .expect("trajectory")
        .iter()
        .filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()?)))
        .collect();
    let at = |t_s: f64| track[1 + (t_s / TRACE_PERIOD_S).round() as usize];
    let dist = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1);
    assert!(
        dist(at(0.0), at(5.0)) > 1.0,
        "not driving when the stall began: {track:?}"
    );
    let held = at(6.0);
    let moved = (12..=33)
        .map(|i| dist(at(f64::from(i) * TRACE_PERIOD_S), held))
        .fold(0.0, f64::max);
    assert!(moved < 0.3, "the stalled husky moved {moved} m: {track:?}");
}

/// The scout reboots 5 s in, while it drives its first macro-action (J0 → J1,
/// about 10 s): its `agent_fw` is killed and started again (one log, two
/// boots), resumes its macro-action from the NV store, says Hello to the
/// daemon again, and the mission completes with no command executed twice.
#[test]
fn a_reboot_restarts_the_real_scout_which_resumes_and_nothing_runs_twice() {
    let dir = tempfile::tempdir().expect("tempdir");
    let reboot = fault("reboot", "jackal", 5.0, 0.0);
    let r = run_processes(dir.path(), &write_mission(dir.path(), false, &reboot));
    let log = r.log("agent_fw-jackal.log");
    let boots: Vec<&str> = log.lines().filter(|l| l.contains("agent booted")).collect();
    assert_eq!(boots.len(), 2, "jackal's boots: {boots:#?}\n{}", r.context);
    assert!(boots[0].contains("restored=false"), "{}", boots[0]);
    assert!(
        boots[1].contains("restored=true"),
        "the rebooted agent did not resume from its NV store: {}",
        boots[1]
    );
    let cycle = log
        .lines()
        .position(|l| l.starts_with("--- hil_sim: power cycle at 5.00 s"))
        .unwrap_or_else(|| panic!("no power cycle note in the log:\n{log}"));
    let second = log
        .lines()
        .position(|l| l.contains("agent booted") && l.contains("restored=true"));
    assert!(
        second > Some(cycle),
        "boot 2 logged before the power cycle:\n{log}"
    );
    // The daemon saw the new boot's Hello and the session re-established.
    let daemon = r.log("base_daemon.log");
    assert!(
        daemon.contains("jackal said hello (boot 2"),
        "the daemon never heard the rebooted scout:\n{}",
        r.context
    );
    let husky = r.log("agent_fw-husky.log");
    assert_eq!(
        husky.matches("agent booted").count(),
        1,
        "only the scout rebooted"
    );
    assert_arrived_once(&r, "jackal", "J2");
    assert_arrived_once(&r, "husky", "H1");
}

/// The husky's radio goes dead for 8 s while it drives (the bridge's outage,
/// on simulated time): frames are dropped, the real `agent_fw` sees its link
/// degrade (after 6 s: 3 s stretched by the time scale) and recover, and the
/// mission completes.
#[test]
fn a_link_outage_drops_the_real_husky_frames_and_its_link_recovers() {
    let dir = tempfile::tempdir().expect("tempdir");
    let outage = fault("link_outage", "husky", 3.0, 8.0);
    let r = run_processes(dir.path(), &write_mission(dir.path(), false, &outage));
    let dropped = r.run["radio_dropped"].as_u64().unwrap_or(0);
    assert!(dropped > 0, "the outage dropped no frames\n{}", r.context);
    let log = r.log("agent_fw-husky.log");
    let degraded = log.find("link degraded");
    let back = degraded.and_then(|at| log[at..].find("link ok"));
    assert!(
        degraded.is_some() && back.is_some(),
        "the husky's link did not degrade and recover:\n{log}"
    );
    assert!(
        !r.log("agent_fw-jackal.log").contains("link degraded"),
        "the scout's radio had no outage"
    );
    assert_arrived_once(&r, "husky", "H1");
}
