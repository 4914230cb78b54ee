//! The rig pieces the ROS peer tests share (`ros1`, `ros2`): children killed
//! on drop with their output in a log file, the two-node mission and the
//! agent's config, the real `base_daemon` on a UDP link on loopback, and the
//! test robot's JSON-lines log (its true poses and every command it received),
//! the [`Rig`] of one test, and the checks every transport's robot must pass.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use hil_sim::processes::children::{die_with_parent, find_or_build_children};
use serde_json::Value;
use shared_msgs::GeoPoint;
use shared_msgs::geo::LocalFrame;

/// Ends a hung run; never decides a test.
pub const HANG_GUARD: Duration = Duration::from_secs(600);
/// The mission datum.
pub const DATUM: (f64, f64) = (42.3601, -71.0942);

pub fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(
            t0.elapsed() < HANG_GUARD,
            "hang guard: still waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A child, killed on drop (interrupted first: roscore then stops the master
/// and rosout it started in sessions of their own, a DDS peer says goodbye).
pub struct Proc {
    name: String,
    child: Child,
    log: PathBuf,
}

impl Proc {
    pub fn spawn(name: &str, cmd: &mut Command, log: PathBuf) -> Proc {
        let out = std::fs::File::create(&log).expect("log file");
        let err = out.try_clone().expect("log file");
        // No orphans even if the test process is killed before the guards run.
        die_with_parent(cmd);
        let child = cmd
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        Proc {
            name: name.to_string(),
            child,
            log,
        }
    }

    pub fn signal(&self, sig: libc::c_int) {
        let pid = libc::pid_t::try_from(self.child.id()).expect("pid");
        // SAFETY: kill(2) on our own child's pid; it cannot be reused before we reap it.
        unsafe {
            libc::kill(pid, sig);
        }
    }

    /// Waits up to `within` for the child to exit.
    pub fn exited_within(&mut self, within: Duration) -> bool {
        let t0 = Instant::now();
        while t0.elapsed() < within {
            if !self.alive() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        false
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    pub fn wait(&mut self) -> ExitStatus {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().expect("wait") {
                return s;
            }
            assert!(
                t0.elapsed() < HANG_GUARD,
                "hang guard: {} still running\n{}",
                self.name,
                self.log()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn alive(&mut self) -> bool {
        self.child.try_wait().ok().flatten().is_none()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.alive() {
            self.signal(libc::SIGINT);
            if !self.exited_within(Duration::from_secs(5)) {
                let _ = self.child.kill();
            }
        }
        let _ = self.child.wait();
    }
}

/// A two-node mission: S at the datum, G `length_m` east, one open road.
pub fn write_mission(dir: &Path, name: &str, length_m: f64) -> PathBuf {
    let frame = LocalFrame::new(GeoPoint::from_degrees(DATUM.0, DATUM.1));
    let (glat, glon) = frame.to_geo_deg(length_m, 0.0);
    let geojson = format!(
        r#"{{"type": "FeatureCollection", "features": [
  {{"type": "Feature", "properties": {{"node": "S"}}, "geometry": {{"type": "Point", "coordinates": [{}, {}]}}}},
  {{"type": "Feature", "properties": {{"node": "G"}}, "geometry": {{"type": "Point", "coordinates": [{glon}, {glat}]}}}},
  {{"type": "Feature", "properties": {{"from": "S", "to": "G", "name": "road", "p_blocked": 0.0}}, "geometry": {{"type": "LineString", "coordinates": [[{}, {}], [{glon}, {glat}]]}}}}
]}}"#,
        DATUM.1, DATUM.0, DATUM.1, DATUM.0
    );
    std::fs::write(dir.join(format!("{name}.geojson")), geojson).expect("geojson");
    let toml = format!(
        "name = \"{name}\"\ngraph = \"{name}.geojson\"\n\n[planner]\nkind = \"baseline\"\n\n\
         [[agent]]\nid = \"husky\"\nspeed_mps = 1.0\nstart = \"S\"\ngoal = \"G\"\nvehicle = \"heavy\"\n"
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, toml).expect("mission");
    path
}

/// The agent's config, its key and the daemon's copy of it.
pub fn write_agent(dir: &Path) -> (PathBuf, PathBuf) {
    use std::os::unix::fs::PermissionsExt;
    let key_dir = dir.join("keys");
    std::fs::create_dir_all(&key_dir).expect("key dir");
    std::fs::create_dir_all(dir.join("nv")).expect("nv dir");
    let hex: String = (0..32)
        .map(|i| format!("{:02x}", 0x40 + i))
        .collect::<String>()
        + "\n";
    for p in [dir.join("link.key"), key_dir.join("husky.key")] {
        std::fs::write(&p, &hex).expect("key");
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).expect("chmod");
    }
    let config = dir.join("agent.toml");
    let text = format!(
        "agent = 1\nvehicle = \"heavy\"\nkey_file = \"link.key\"\nnv_path = \"nv\"\nstart_node = 0\n\
         mppi_batch = \"light\"\n\n[datum]\nlat = {}\nlon = {}\n\n\
         [initial_pose]\nx = 0.0\ny = 0.0\nyaw = 0.0\nsigma_m = 0.5\nyaw_sigma_rad = 0.1\n\n\
         [limits]\nmax_v = 1.0\nmax_accel = 1.0\n",
        DATUM.0, DATUM.1
    );
    std::fs::write(&config, text).expect("agent.toml");
    (config, key_dir)
}

/// The robot's JSON lines: its poses, the commands it received and what it
/// heard on the operator topics (`topic` records, kept whole).
#[derive(Default)]
pub struct RobotLog {
    pub poses: Vec<(f64, f64, f64, f64)>,
    pub cmds: Vec<(f64, f64, f64)>,
    pub heard: Vec<Value>,
}

impl RobotLog {
    /// The robot's true track as a Markdown table, a row every `every_s`
    /// seconds from its first pose (and the last), with the distance to `goal` (shown by
    /// `--nocapture`: the track into the goal region, in the closing note).
    pub fn track(&self, every_s: f64, goal: (f64, f64)) -> String {
        let mut s = String::from(
            "| t (s) | x (m) | y (m) | v (m/s) | to goal (m) |\n|---|---|---|---|---|\n",
        );
        let mut next = f64::NEG_INFINITY;
        let last = self.poses.len().saturating_sub(1);
        let t0 = self.poses.first().map_or(0.0, |p| p.0);
        for (i, &(t, x, y, v)) in self.poses.iter().enumerate() {
            if t >= next || i == last {
                let t = t - t0;
                let d = (x - goal.0).hypot(y - goal.1);
                s += &format!("| {t:.1} | {x:.2} | {y:.2} | {v:.2} | {d:.2} |\n");
                next = t0 + t + every_s;
            }
        }
        s
    }

    /// The last record heard on `topic`.
    pub fn last(&self, topic: &str) -> Option<&Value> {
        self.heard.iter().rev().find(|v| v["topic"] == topic)
    }
}

pub fn robot_log(path: &Path) -> RobotLog {
    let mut log = RobotLog::default();
    let Ok(f) = std::fs::File::open(path) else {
        return log;
    };
    for line in std::io::BufReader::new(f).lines().map_while(Result::ok) {
        let Ok(v) = serde_json::from_str::<Value>(&line) else {
            continue; // a line being written
        };
        let num = |k: &str| v.get(k).and_then(Value::as_f64);
        if v.get("topic").is_some() {
            log.heard.push(v);
        } else if let Some(c) = v.get("cmd").and_then(Value::as_array) {
            let c: Vec<f64> = c.iter().filter_map(Value::as_f64).collect();
            if let (Some(t), [cv, cw]) = (num("t"), c.as_slice()) {
                log.cmds.push((t, *cv, *cw));
            }
        } else if let (Some(t), Some(x), Some(y), Some(vel)) =
            (num("t"), num("x"), num("y"), num("v"))
        {
            log.poses.push((t, x, y, vel));
        }
    }
    log
}

/// The real `base_daemon` running the mission with a UDP link for `husky` on
/// loopback, and the address its link is bound to.
pub fn start_daemon(
    dir: &Path,
    daemon_bin: &Path,
    mission: &Path,
    key_dir: &Path,
) -> (Proc, String) {
    let mut cmd = Command::new(daemon_bin);
    cmd.arg("run")
        .arg("--mission")
        .arg(mission)
        .arg("--key-dir")
        .arg(key_dir)
        .arg("--journal")
        .arg(dir.join("mission.journal"))
        .args(["--no-stdin", "--status-interval-s", "0"])
        .args(["--link", "husky=udp:127.0.0.1:0"]);
    let mut daemon = Proc::spawn("base_daemon", &mut cmd, dir.join("daemon.log"));
    let mut bound = None;
    wait_until("the daemon's link address", || {
        assert!(daemon.alive(), "base_daemon exited:\n{}", daemon.log());
        bound = daemon
            .log()
            .lines()
            .find(|l| l.contains("link open"))
            .and_then(|l| {
                l.split("bound=")
                    .nth(1)?
                    .split_whitespace()
                    .next()
                    .map(String::from)
            });
        bound.is_some()
    });
    (daemon, bound.unwrap_or_default())
}

/// What a transport's test brings to a [`Rig`]: the robot side's services
/// (roscore), the robot's command (the common arguments are added), the
/// environment of the robot and the agent, and the agent's `--robot`.
pub struct RobotSide {
    pub services: Vec<Proc>,
    pub robot: Command,
    pub robot_name: &'static str,
    pub env: Vec<(String, String)>,
    /// Variables neither may inherit.
    pub unset: Vec<&'static str>,
    pub robot_arg: String,
}

/// The robot side, the robot, the daemon and the agent of one test (dropped
/// in this order: the agent first, the directory last).
pub struct Rig {
    pub agent: Proc,
    pub daemon: Proc,
    pub robot: Proc,
    _services: Vec<Proc>,
    dir: tempfile::TempDir,
}

impl Rig {
    /// A mission `length_m` long, and `side` (made in the test's directory)
    /// driving with `robot_args` for its robot.
    pub fn start(
        name: &str,
        length_m: f64,
        robot_args: &[&str],
        side: impl FnOnce(&Path) -> RobotSide,
    ) -> Rig {
        // Under the target directory: nothing else cleans it up mid-run.
        let dir = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).expect("tempdir");
        let d = dir.path();
        let (daemon_bin, agent_bin) = find_or_build_children().expect("the binaries");
        let mut side = side(d);
        side.robot
            .args([
                "--datum-lat",
                &DATUM.0.to_string(),
                "--datum-lon",
                &DATUM.1.to_string(),
            ])
            .arg("--log")
            .arg(d.join("robot.jsonl"))
            .args(robot_args)
            .envs(side.env.iter().map(|(k, v)| (k, v)));
        for k in &side.unset {
            side.robot.env_remove(k);
        }
        let robot = Proc::spawn(side.robot_name, &mut side.robot, d.join("robot.log"));

        let mission = write_mission(d, name, length_m);
        let (config, key_dir) = write_agent(d);
        let (daemon, bound) = start_daemon(d, &daemon_bin, &mission, &key_dir);
        let mut cmd = Command::new(&agent_bin);
        cmd.arg("--config")
            .arg(&config)
            .args(["--link", &format!("udp:{bound}")])
            .args(["--robot", &side.robot_arg])
            .env("RUST_LOG", "info")
            .envs(side.env.iter().map(|(k, v)| (k, v)));
        for k in &side.unset {
            cmd.env_remove(k);
        }
        let agent = Proc::spawn("agent_fw", &mut cmd, d.join("agent.log"));
        Rig {
            dir,
            _services: side.services,
            robot,
            daemon,
            agent,
        }
    }

    pub fn robot_log(&self) -> RobotLog {
        robot_log(&self.dir.path().join("robot.jsonl"))
    }

    pub fn logs(&self) -> String {
        format!(
            "--- agent_fw\n{}\n--- base_daemon\n{}\n--- robot\n{}",
            self.agent.log(),
            self.daemon.log(),
            self.robot.log()
        )
    }
}

/// A 15 m mission, the robot started with `--bad-odom-every 10`: the daemon
/// sees it complete, the robot's true pose ends in the goal region, it was
/// commanded above 0.5 m/s, the agent said `connected` when it joined the
/// robot, and the robot heard the operator views as RViz would.
pub fn drives_into_the_goal_region(rig: &mut Rig, connected: &str) {
    let status = rig.daemon.wait();
    assert!(
        status.success(),
        "the mission did not complete ({status})\n{}",
        rig.logs()
    );
    let log = rig.robot_log();
    println!(
        "the robot's track ({connected}):\n{}",
        log.track(2.0, (15.0, 0.0))
    );
    let &(_, x, y, _) = log.poses.last().expect("the robot logged its pose");
    let to_goal = ((x - 15.0).powi(2) + y.powi(2)).sqrt();
    // The executor stops once its estimate is inside the default 2.5 m goal
    // radius; the true pose may lie outside by the estimate's error (the
    // robot's fix has σ = 0.5 m): 1 m of margin.
    assert!(
        to_goal <= 2.5 + 1.0,
        "the robot stopped {to_goal:.2} m from G at ({x:.2}, {y:.2})\n{}",
        rig.logs()
    );
    let top = log.cmds.iter().map(|c| c.1).fold(0.0, f64::max);
    assert!(
        top > 0.5,
        "the robot was never commanded above 0.5 m/s (max {top:.2})"
    );
    assert!(rig.agent.log().contains(connected), "{}", rig.agent.log());
    // What RViz would show, decoded by the robot's ROS stack: the path and goal in the mission
    // frame, the 200 x 200 occupancy window at 0.25 m with seen cells, and the
    // diagnostics counting the bad odometry it dropped.
    let path = log.heard.iter().filter(|v| v["topic"] == "path");
    let longest = path.filter_map(|v| v["poses"].as_u64()).max();
    assert!(
        longest.is_some_and(|n| n >= 2),
        "no path with poses: {longest:?}"
    );
    let goal = log
        .heard
        .iter()
        .find(|v| v["topic"] == "goal")
        .expect("a goal");
    let (gx, gy) = (
        goal["x"].as_f64().unwrap_or(f64::NAN),
        goal["y"].as_f64().unwrap_or(f64::NAN),
    );
    assert!(
        ((gx - 15.0).powi(2) + gy.powi(2)).sqrt() < 3.0,
        "goal at ({gx:.2}, {gy:.2})"
    );
    assert_eq!(goal["frame"], "map");
    let map = log.last("map").expect("an occupancy grid");
    assert_eq!(
        (map["width"].as_u64(), map["height"].as_u64()),
        (Some(200), Some(200)),
        "{map}"
    );
    assert_eq!(
        (map["resolution"].as_f64(), &map["frame"]),
        (Some(0.25), &Value::from("map"))
    );
    assert!(
        map["known"].as_u64().is_some_and(|n| n > 100),
        "hardly any seen cells: {map}"
    );
    let diag = log.last("diag").expect("diagnostics");
    let names: Vec<&str> = diag["names"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .collect();
    for part in ["link", "estimator", "executor", "ros_inputs"] {
        assert!(
            names.contains(&format!("outrider/agent1/{part}").as_str()),
            "{names:?}"
        );
    }
    let count = |k: &str| {
        diag["values"][k]
            .as_str()
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or_else(|| panic!("{k} in {diag}"))
    };
    let (accepted, dropped) = (count("odometry_accepted"), count("odometry_dropped"));
    assert!(
        accepted > 100 && dropped > 3,
        "odometry accepted {accepted}, dropped {dropped}"
    );
    assert!(
        dropped * 5 < accepted,
        "more odometry dropped ({dropped}) than the robot spoiled"
    );
}

/// (On an 80 m mission.) SIGTERM while the robot drives: the agent's last word on `cmd_vel` is a
/// zero twist. The robot has no command timeout of its own, so without that
/// zero it would drive on; with it, it stops.
pub fn stops_with_a_zero_twist_on_sigterm(rig: &mut Rig) {
    wait_until("the robot driving at 0.5 m/s", || {
        assert!(rig.agent.alive(), "agent_fw exited\n{}", rig.logs());
        rig.robot_log().poses.last().is_some_and(|p| p.3 > 0.5)
    });
    rig.agent.signal(libc::SIGTERM);
    let status = rig.agent.wait();
    assert!(
        status.success(),
        "agent_fw after SIGTERM: {status}\n{}",
        rig.logs()
    );
    let killed_at = rig.robot_log().poses.last().map_or(0.0, |p| p.0);
    // The robot decelerates within its 0.2 s lag; two seconds of poses later:
    wait_until("two seconds of the robot's poses after the kill", || {
        rig.robot_log()
            .poses
            .last()
            .is_some_and(|p| p.0 > killed_at + 2.0)
    });
    let log = rig.robot_log();
    let &(t, v, w) = log.cmds.last().expect("commands");
    assert_eq!(
        (v, w),
        (0.0, 0.0),
        "the last command was not a zero twist\n{}",
        rig.logs()
    );
    assert!(
        t >= killed_at - 0.5,
        "the last command came {:.2} s before the kill",
        killed_at - t
    );
    let speed = log.poses.last().map_or(f64::NAN, |p| p.3);
    assert!(
        speed.abs() < 0.05,
        "the robot still moves at {speed:.2} m/s\n{}",
        rig.logs()
    );
    assert!(
        rig.agent.log().contains("zero twist published on cmd_vel"),
        "{}",
        rig.agent.log()
    );
}

/// (With the robot started with `--mute-odom-after 2.0`.) The odometry goes silent mid-drive: the agent holds the robot with a zero
/// twist (the robot's own log shows it stop) and says why.
pub fn holds_on_silent_odometry(rig: &mut Rig) {
    wait_until("the hold after the odometry went silent", || {
        assert!(rig.agent.alive(), "agent_fw exited\n{}", rig.logs());
        rig.agent.log().contains("odometry silent for more than")
    });
    let held_at = rig.robot_log().poses.last().map_or(0.0, |p| p.0);
    wait_until("two seconds of the robot's poses after the hold", || {
        rig.robot_log()
            .poses
            .last()
            .is_some_and(|p| p.0 > held_at + 2.0)
    });
    let log = rig.robot_log();
    let top = log.poses.iter().map(|p| p.3).fold(0.0, f64::max);
    assert!(
        top > 0.3,
        "the robot never drove before the odometry went silent (max {top:.2} m/s)"
    );
    let &(_, v, w) = log.cmds.last().expect("commands");
    assert_eq!(
        (v, w),
        (0.0, 0.0),
        "still commanded while the odometry is silent\n{}",
        rig.logs()
    );
    let speed = log.poses.last().map_or(f64::NAN, |p| p.3);
    assert!(
        speed.abs() < 0.05,
        "the robot still moves at {speed:.2} m/s\n{}",
        rig.logs()
    );
}
