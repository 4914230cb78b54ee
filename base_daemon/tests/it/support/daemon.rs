//! Driving the real `base_daemon run` process in tests: a mission written as
//! files, pseudo-terminal links, scripted agents, exit and log helpers.

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use base_core::belief::Belief;
use base_core::coordinator::{Coordinator, CoordinatorConfig};
use base_core::graph::Mission;
use base_core::journal::Journal;
use base_core::planner::baseline::Baseline;
use serialport::{SerialPort, TTYPort};
use shared_msgs::PROTOCOL_VERSION;

use super::files::{key_for, pty_mission, pty_weather, write_keys, write_mission};
use super::harness::{Harness, sim_config};
use super::scripted_agent::{AgentLog, AgentScript, AgentThread, Port, pty_port, spawn};

pub const TIME_SCALE: f64 = 0.05;
/// Only ends a hung test: a passing test never comes near it (its missions
/// take seconds); what it asserts is decided by exit codes, logs and journals,
/// never by how long the machine took.
pub const HANG_GUARD: Duration = Duration::from_secs(600);

pub struct Fixture {
    pub dir: tempfile::TempDir,
    pub mission_path: PathBuf,
    pub key_dir: PathBuf,
    pub journal: PathBuf,
    pub mission: Mission,
    pub slaves: Vec<String>,
    pub masters: Vec<Option<TTYPort>>,
    pub runs: usize,
}

pub fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let m = pty_mission();
    let mission_path = write_mission(dir.path(), &m, "baseline");
    let key_dir = write_keys(dir.path(), &m);
    let mission = base_core::load::load_any(&mission_path).expect("test mission loads");
    let mut slaves = Vec::new();
    let mut masters = Vec::new();
    for _ in &mission.agents {
        let (master, slave) = TTYPort::pair().expect("pty pair");
        slaves.push(slave.name().expect("pty slave name"));
        // The daemon opens the slave by name; ours is closed so only it reads.
        drop(slave);
        masters.push(Some(master));
    }
    let journal = dir.path().join("mission.journal");
    Fixture {
        dir,
        mission_path,
        key_dir,
        journal,
        mission,
        slaves,
        masters,
        runs: 0,
    }
}

impl Fixture {
    pub fn args(&self) -> Vec<String> {
        let mut a = vec![
            "run".to_string(),
            "--mission".into(),
            self.mission_path.display().to_string(),
            "--key-dir".into(),
            self.key_dir.display().to_string(),
            "--journal".into(),
            self.journal.display().to_string(),
            "--no-stdin".into(),
            "--status-interval-s".into(),
            "0".into(),
        ];
        for (agent, slave) in self.mission.agents.iter().zip(&self.slaves) {
            a.push("--link".into());
            a.push(format!("{}=serial:{slave}@115200", agent.id));
        }
        a
    }

    pub fn log_path(&self, n: usize) -> PathBuf {
        self.dir.path().join(format!("daemon-{n}.log"))
    }

    pub fn daemon_with(&mut self, args: &[String]) -> Child {
        self.spawn_daemon(args, Stdio::null())
    }

    pub fn spawn_daemon(&mut self, args: &[String], stdin: Stdio) -> Child {
        self.runs += 1;
        let log = std::fs::File::create(self.log_path(self.runs)).unwrap();
        Command::new(env!("CARGO_BIN_EXE_base_daemon"))
            .args(args)
            .env("RUST_LOG", "info")
            .stdin(stdin)
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .expect("spawn base_daemon")
    }

    pub fn daemon(&mut self) -> Child {
        let args = self.args();
        self.daemon_with(&args)
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(self.log_path(self.runs)).unwrap_or_default()
    }

    pub fn script(&self, i: usize, key: [u8; 32], protocol_version: u16) -> AgentScript {
        let m = &self.mission;
        AgentScript {
            id: Coordinator::agent_id(i),
            key,
            speed_mps: m.agents[i].speed_mps,
            start: m.agents[i].start,
            graph: m.graph.clone(),
            weather: pty_weather(m),
            time_scale: TIME_SCALE,
            boot: 1,
            protocol_version,
        }
    }

    pub fn agent(&mut self, i: usize, key: [u8; 32], protocol_version: u16) -> AgentThread {
        let script = self.script(i, key, protocol_version);
        spawn(
            script,
            pty_port(self.masters[i].take().expect("one agent per pty")),
        )
    }

    /// Agent `i` on another port (e.g. UDP).
    pub fn agent_on(&self, i: usize, port: impl Port) -> AgentThread {
        spawn(self.script(i, key_for(i), PROTOCOL_VERSION), port)
    }

    pub fn agents(&mut self) -> Vec<AgentThread> {
        (0..self.mission.agents.len())
            .map(|i| self.agent(i, key_for(i), PROTOCOL_VERSION))
            .collect()
    }

    pub fn journal_belief(&self) -> Belief {
        let (_, records) = Journal::open(&self.journal).unwrap();
        let c = Coordinator::open(
            self.mission.clone(),
            "baseline",
            CoordinatorConfig::default(),
            &records,
            0,
        )
        .unwrap();
        c.belief().clone()
    }
}

pub fn wait_exit(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let until = Instant::now() + timeout;
    while Instant::now() < until {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

pub fn wait_for(what: &str, timeout: Duration, mut cond: impl FnMut() -> bool) {
    let until = Instant::now() + timeout;
    while Instant::now() < until {
        if cond() {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("timed out waiting for {what}");
}

pub fn reference_belief(m: &Mission) -> Belief {
    let mut h = Harness::new(m.clone(), Box::new(Baseline), pty_weather(m), sim_config());
    assert!(h.run(1000));
    h.coord().belief().clone()
}

pub fn stdout_of(child: &mut Child) -> String {
    use std::io::Read;
    let mut s = String::new();
    if let Some(mut out) = child.stdout.take() {
        let _ = out.read_to_string(&mut s);
    }
    s
}

pub fn assert_mission_done(f: &Fixture, logs: &[AgentLog]) {
    for (i, l) in logs.iter().enumerate() {
        assert_eq!(
            l.node, f.mission.agents[i].goal,
            "agent {i} at its goal: {l:?}"
        );
        let mut ids = l.executed.clone();
        ids.sort();
        ids.dedup();
        assert_eq!(
            ids.len(),
            l.executed.len(),
            "agent {i} executed a command twice: {:?}",
            l.executed
        );
    }
    assert_eq!(f.journal_belief(), reference_belief(&f.mission));
}
