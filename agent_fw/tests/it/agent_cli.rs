//! The `agent_fw` binary: setup errors exit non-zero with a message naming what is
//! wrong (key file, serial port, config field, unavailable sensors); over a real UDP
//! link it completes the handshake with a scripted base, creates the health file,
//! warns about a wrong key, and stops cleanly on SIGTERM.

use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use agent_fw::host::run::{HEALTH_FILE_ENV, NO_ANSWER_WARNING};
use shared_msgs::frame::LinkKey;
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::schema::SCHEMA_HASH;
use shared_msgs::session::{Event, LINK_WINDOW, Session, SessionConfig};
use shared_msgs::{AgentId, Epoch, Message, PROTOCOL_VERSION, Welcome};

const BIN: &str = env!("CARGO_BIN_EXE_agent_fw");
const KEY_HEX: &str = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";
/// Generous bound on how long the wall-clock tests wait for something to happen.
const PATIENCE: Duration = Duration::from_secs(30);

fn write_config(dir: &Path, key_file: &str) -> PathBuf {
    let path = dir.join("agent.toml");
    let text = format!(
        "agent = 1\nvehicle = \"scout\"\nkey_file = \"{key_file}\"\nnv_path = \"nv\"\nstart_node = 0\nmppi_batch = \"light\"\n[datum]\nlat = 42.36\nlon = -71.09\n[link]\nheartbeat_interval_ms = 200\n"
    );
    std::fs::write(&path, text).expect("write config");
    path
}

/// Writes a key file as an operator must: readable by its owner only.
fn write_key(path: &Path, content: &[u8]) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::write(path, content).expect("key");
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).expect("chmod");
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .env("RUST_LOG", "info")
        .output()
        .expect("run agent_fw")
}

/// Runs the program with `--config cfg --link link --sensors none`.
fn run_config(cfg: &std::path::Path, link: &str) -> Output {
    run(&[
        "--config",
        cfg.to_str().expect("utf8"),
        "--link",
        link,
        "--sensors",
        "none",
    ])
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A refusal: exit status 2 and `why` as the last line on stderr, word for word.
fn assert_refused(o: &Output, why: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().last(), Some(why), "{err}");
}

#[test]
fn missing_key_file_exits_nonzero_naming_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cfg = write_config(dir.path(), "absent.key");
    let o = run_config(&cfg, "udp:127.0.0.1:9");
    let key = dir.path().join("absent.key");
    assert_refused(
        &o,
        &format!(
            "agent_fw: link key file {}: No such file or directory (os error 2)",
            key.display()
        ),
    );
}

#[test]
fn short_key_file_exits_nonzero_saying_what_is_wrong() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_key(&dir.path().join("short.key"), b"0011\n");
    let cfg = write_config(dir.path(), "short.key");
    let o = run_config(&cfg, "udp:127.0.0.1:9");
    assert_refused(
        &o,
        &format!(
            "agent_fw: link key file {}: 5 bytes (4 without surrounding whitespace): \
             expected 64 hex digits or 32 raw bytes",
            dir.path().join("short.key").display()
        ),
    );
}

#[test]
fn world_readable_key_file_is_refused() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().expect("tempdir");
    let key = dir.path().join("open.key");
    write_key(&key, KEY_HEX.as_bytes());
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o644)).expect("chmod");
    let cfg = write_config(dir.path(), "open.key");
    let o = run_config(&cfg, "udp:127.0.0.1:9");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("open.key") && err.contains("permissions 0644"),
        "{err}"
    );
}

#[test]
fn hex_and_raw_key_files_are_both_accepted() {
    // A link spec that is refused right after the key is loaded: the error is
    // about the link, so the key was accepted.
    for (name, content) in [
        ("hex.key", format!(" {KEY_HEX}\n").into_bytes()),
        ("raw.key", vec![0xA5; 32]),
    ] {
        let dir = tempfile::tempdir().expect("tempdir");
        write_key(&dir.path().join(name), &content);
        let cfg = write_config(dir.path(), name);
        let o = run_config(&cfg, "tcp:127.0.0.1:9");
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let err = stderr(&o);
        assert!(
            err.contains("tcp:127.0.0.1:9") && !err.contains("key file"),
            "{name}: {err}"
        );
    }
}

#[test]
fn malformed_key_error_does_not_show_the_key() {
    let dir = tempfile::tempdir().expect("tempdir");
    let secret = KEY_HEX.replace("ff", "fg");
    write_key(&dir.path().join("bad.key"), secret.as_bytes());
    let cfg = write_config(dir.path(), "bad.key");
    let o = run_config(&cfg, "udp:127.0.0.1:9");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("bad.key") && err.contains("position 31"),
        "{err}"
    );
    for w in secret.as_bytes().windows(4) {
        let w = std::str::from_utf8(w).expect("ascii");
        assert!(!err.contains(w), "`{w}` of the key in: {err}");
    }
}

#[test]
fn out_of_range_config_and_endless_config_exit_2_naming_them() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_key(&dir.path().join("k.key"), KEY_HEX.as_bytes());
    let cfg = write_config(dir.path(), "k.key");
    let text = std::fs::read_to_string(&cfg).expect("read") + "[limits]\nmax_v = 1e30\n";
    std::fs::write(&cfg, text).expect("write");
    let o = run_config(&cfg, "udp:127.0.0.1:9");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("limits.max_v") && err.contains("1e30") && err.contains("(0.0, 50.0]"),
        "{err}"
    );
    let o = run_config(Path::new("/dev/zero"), "udp:127.0.0.1:9");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("/dev/zero") && err.contains("limit"), "{err}");
}

#[test]
fn missing_serial_port_exits_nonzero_naming_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_key(&dir.path().join("k.key"), KEY_HEX.as_bytes());
    let cfg = write_config(dir.path(), "k.key");
    let o = run_config(&cfg, "serial:/dev/outrider-no-such-port@115200");
    assert_refused(
        &o,
        "agent_fw: serial port /dev/outrider-no-such-port: cannot open it at 115200 baud: \
         No such file or directory",
    );
}

#[test]
fn bad_config_and_unavailable_sensors_exit_nonzero() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_key(&dir.path().join("k.key"), KEY_HEX.as_bytes());
    let cfg = write_config(dir.path(), "k.key");
    let o = run(&[
        "--config",
        cfg.to_str().expect("utf8"),
        "--link",
        "udp:127.0.0.1:9",
        "--sensors",
        "devices",
    ]);
    assert_refused(
        &o,
        "agent_fw: --sensors devices: there are no direct device drivers; drive a real robot \
         through its ROS drivers with --robot ros1:http://MASTER:11311, or use --robot \
         sim:HOST:PORT (hil_sim), or --robot none [--gps serial:/dev/ttyACM0@9600]",
    );

    let bad = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(&cfg)
        .expect("read")
        .replace("lat = 42.36", "lat = 420.0");
    std::fs::write(&bad, text).expect("write");
    let o = run(&[
        "--config",
        bad.to_str().expect("utf8"),
        "--link",
        "udp:127.0.0.1:9",
        "--sensors",
        "none",
    ]);
    assert_refused(
        &o,
        &format!(
            "agent_fw: config file {}: field `datum.lat` = 420.0 is out of range (valid: [-90.0, 90.0])",
            bad.display()
        ),
    );
}

/// A base on a UDP socket, answering the Hello with a Welcome.
struct UdpBase {
    socket: UdpSocket,
    session: Session<LINK_WINDOW>,
    agent_addr: Option<std::net::SocketAddr>,
    hellos: u32,
    start: Instant,
    /// Every datagram the base sent (what an eavesdropper records).
    recorded: Vec<Vec<u8>>,
}

impl UdpBase {
    fn new(key: LinkKey) -> Self {
        let socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .expect("timeout");
        let mut cfg = SessionConfig::new(AgentId::BASE, AgentId(1));
        cfg.heartbeat_interval_ms = 100;
        UdpBase {
            socket,
            session: Session::new(cfg, key, [3; 32], 0),
            agent_addr: None,
            hellos: 0,
            start: Instant::now(),
            recorded: Vec::new(),
        }
    }

    fn port(&self) -> u16 {
        self.socket.local_addr().expect("addr").port()
    }

    fn now(&self) -> u64 {
        self.start.elapsed().as_millis() as u64
    }

    fn service(&mut self) {
        let mut buf = [0u8; 2048];
        if let Ok((n, from)) = self.socket.recv_from(&mut buf) {
            self.agent_addr = Some(from);
            let now = self.now();
            self.session.handle_bytes(now, &buf[..n]);
        }
        let now = self.now();
        self.session.handle_timeout(now);
        while let Some(ev) = self.session.poll_event() {
            if let Event::Message(Message::Hello(_)) = ev {
                self.hellos += 1;
                let w = Welcome {
                    protocol_version: PROTOCOL_VERSION,
                    schema_hash: SCHEMA_HASH,
                    epoch: Epoch(1),
                    result_accepted: None,
                };
                let _ = self.session.send(now, Message::Welcome(w));
            }
        }
        if let Some(addr) = self.agent_addr {
            let mut out = [0u8; MAX_WIRE_FRAME];
            while let Some(n) = self.session.poll_transmit(now, &mut out) {
                let _ = self.socket.send_to(&out[..n], addr);
                self.recorded.push(out[..n].to_vec());
            }
        }
    }
}

fn spawn_agent(dir: &Path, port: u16, health: &Path) -> Child {
    write_key(&dir.join("k.key"), KEY_HEX.as_bytes());
    let cfg = write_config(dir, "k.key");
    Command::new(BIN)
        .args([
            "--config",
            cfg.to_str().expect("utf8"),
            "--link",
            &format!("udp:127.0.0.1:{port}"),
            "--sensors",
            "none",
        ])
        .env(HEALTH_FILE_ENV, health)
        .env("RUST_LOG", "info")
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("spawn agent_fw")
}

fn terminate(child: Child) -> Output {
    let pid = child.id().to_string();
    let status = Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill");
    assert!(status.success());
    child.wait_with_output().expect("wait")
}

#[test]
fn udp_handshake_creates_the_health_file_and_sigterm_stops_cleanly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let health = dir.path().join("healthy");
    let mut base = UdpBase::new(LinkKey::from_hex(KEY_HEX).expect("key"));
    let child = spawn_agent(dir.path(), base.port(), &health);
    let deadline = Instant::now() + PATIENCE;
    while !health.exists() && Instant::now() < deadline {
        base.service();
    }
    let healthy = health.exists();
    let out = terminate(child);
    let err = stderr(&out);
    assert!(healthy, "no health file; agent said:\n{err}");
    assert!(base.hellos >= 1);
    assert!(out.status.success(), "exit {:?}:\n{err}", out.status);
    let boot = std::fs::read_to_string(dir.path().join("nv/boot_counter")).expect("boot counter");
    assert_eq!(boot.trim(), "1");
    assert!(
        dir.path().join("nv/exec.bin").exists(),
        "NV record flushed at stop"
    );
}

/// Everything the base sent to an agent (its handshake answer, its Welcome, a
/// Stop), replayed to the rebooted agent with no base running: the agent
/// never completes a handshake, so it never writes the health file that
/// would confirm a trial image.
#[test]
fn recorded_base_traffic_replayed_after_a_reboot_never_makes_the_agent_healthy() {
    let dir = tempfile::tempdir().expect("tempdir");
    let health = dir.path().join("healthy");
    let mut base = UdpBase::new(LinkKey::from_hex(KEY_HEX).expect("key"));
    let child = spawn_agent(dir.path(), base.port(), &health);
    let deadline = Instant::now() + PATIENCE;
    while !health.exists() && Instant::now() < deadline {
        base.service();
    }
    assert!(
        health.exists(),
        "the genuine handshake made the agent healthy"
    );
    let now = base.now();
    let _ = base.session.send(
        now,
        Message::Control(shared_msgs::Control {
            kind: shared_msgs::ControlKind::Stop,
        }),
    );
    let until = Instant::now() + Duration::from_millis(500);
    while Instant::now() < until {
        base.service();
    }
    let _ = terminate(child);
    std::fs::remove_file(&health).expect("remove health file");
    let recording = std::mem::take(&mut base.recorded);
    assert!(
        recording.len() > 3,
        "recorded {} datagrams",
        recording.len()
    );

    // Reboot; the attacker owns the base's port and replays the recording to
    // wherever the agent's datagrams come from, over and over.
    let socket = base.socket;
    let child = spawn_agent(
        dir.path(),
        socket.local_addr().expect("addr").port(),
        &health,
    );
    let until = Instant::now() + Duration::from_secs(4);
    let mut buf = [0u8; 2048];
    let mut replayed = 0;
    while Instant::now() < until {
        if let Ok((_, from)) = socket.recv_from(&mut buf) {
            for d in &recording {
                let _ = socket.send_to(d, from);
                replayed += 1;
            }
        }
    }
    let out = terminate(child);
    let err = stderr(&out);
    assert!(replayed > recording.len(), "the replay reached the agent");
    assert!(!health.exists(), "a replay made the agent healthy:\n{err}");
    let boot = std::fs::read_to_string(dir.path().join("nv/boot_counter")).expect("boot counter");
    assert_eq!(boot.trim(), "2", "the agent rebooted");
}

#[test]
fn wrong_key_is_reported_and_the_agent_keeps_running() {
    let dir = tempfile::tempdir().expect("tempdir");
    let health = dir.path().join("healthy");
    let mut base = UdpBase::new(LinkKey::new([0x77; 32]));
    let mut child = spawn_agent(dir.path(), base.port(), &health);
    // The agent's handshake initiations all fail authentication at the base,
    // which therefore never answers.
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until {
        base.service();
    }
    assert!(
        child.try_wait().expect("try_wait").is_none(),
        "agent exited"
    );
    let out = terminate(child);
    let err = stderr(&out);
    assert!(err.contains(NO_ANSWER_WARNING), "{err}");
    assert!(!health.exists(), "no handshake with a wrong key");
    assert_eq!(base.hellos, 0);
    assert!(
        base.session
            .stats()
            .rejects
            .get(shared_msgs::frame::RejectReason::Auth)
            >= 3,
        "the base sees the agent's initiations fail authentication"
    );
}

#[test]
fn sim_sensors_drive_the_clock_and_shutdown_exits_cleanly() {
    use agent_fw::host::simproto::{
        AgentToSim, FrameDecoder, SimImu, SimOdom, SimToAgent, write_message,
    };
    use std::io::Read;
    use std::net::TcpListener;

    let dir = tempfile::tempdir().expect("tempdir");
    write_key(&dir.path().join("k.key"), KEY_HEX.as_bytes());
    let cfg = write_config(dir.path(), "k.key");
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = listener.local_addr().expect("addr");
    let child = Command::new(BIN)
        .args([
            "--config",
            cfg.to_str().expect("utf8"),
            "--link",
            "udp:127.0.0.1:9",
            "--sensors",
            &format!("sim:{addr}"),
        ])
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("spawn agent_fw");
    let (mut s, _) = listener.accept().expect("agent connects");
    s.set_read_timeout(Some(PATIENCE)).expect("timeout");
    let mut dec = FrameDecoder::new();
    let mut recv = |s: &mut std::net::TcpStream| -> AgentToSim {
        let mut buf = [0u8; 512];
        loop {
            if let Some(m) = dec.next_message::<AgentToSim>().expect("decode") {
                return m;
            }
            let n = s.read(&mut buf).expect("read from agent");
            assert!(n > 0, "agent closed the connection");
            dec.push(&buf[..n]);
        }
    };
    assert_eq!(recv(&mut s), AgentToSim::Hello { agent_id: 1 });
    let mut motors = Vec::new();
    for i in 1..=40u64 {
        let now = i * 10;
        write_message(
            &mut s,
            &SimToAgent::Imu(SimImu {
                t_ms: now,
                gyro_z: 0.0,
                accel_x: 0.0,
                accel_y: 0.0,
            }),
        )
        .expect("send");
        write_message(
            &mut s,
            &SimToAgent::Odom(SimOdom {
                t_ms: now,
                v: 0.0,
                omega: 0.0,
            }),
        )
        .expect("send");
        write_message(&mut s, &SimToAgent::Tick { now_ms: now }).expect("send");
        match recv(&mut s) {
            AgentToSim::Motor(m) => motors.push(m),
            other => panic!("expected Motor, got {other:?}"),
        }
    }
    write_message(&mut s, &SimToAgent::Shutdown).expect("send");
    let out = child.wait_with_output().expect("wait");
    let err = stderr(&out);
    assert!(out.status.success(), "exit {:?}:\n{err}", out.status);
    assert_eq!(motors.len(), 40);
    // One answer per tick, stamped with the simulated time; idle agent: stopped.
    for (i, m) in motors.iter().enumerate() {
        assert_eq!(m.now_ms, (i as u64 + 1) * 10);
        assert_eq!((m.v, m.omega), (0.0, 0.0));
    }
}

#[test]
fn serial_gps_receiver_feeds_the_estimator() {
    use std::io::Write;

    use serialport::SerialPort;

    let dir = tempfile::tempdir().expect("tempdir");
    let health = dir.path().join("healthy");
    let (mut master, slave) = serialport::TTYPort::pair().expect("pseudo-terminal pair");
    let gps_path = slave.name().expect("pty name");
    write_key(&dir.path().join("k.key"), KEY_HEX.as_bytes());
    let cfg = write_config(dir.path(), "k.key");
    let child = Command::new(BIN)
        .args([
            "--config",
            cfg.to_str().expect("utf8"),
            "--link",
            "udp:127.0.0.1:9",
            "--sensors",
            "none",
            "--gps",
            &format!("serial:{gps_path}@9600"),
        ])
        .env(HEALTH_FILE_ENV, &health)
        .env("RUST_LOG", "info")
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("spawn agent_fw");
    let gga = "$GPGGA,000001.00,4221.6060,N,07105.6520,W,1,08,0.8,10.0,M,0.0,M,,*79\r\n";
    for _ in 0..30 {
        master.write_all(gga.as_bytes()).expect("write NMEA");
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = terminate(child);
    let err = stderr(&out);
    assert!(out.status.success(), "exit {:?}:\n{err}", out.status);
    let fixes: u32 = err
        .split("gps_fixes=")
        .nth(1)
        .and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no gps_fixes in the stop log:\n{err}"));
    assert!(fixes >= 10, "{fixes} fixes:\n{err}");
}

#[test]
fn gps_option_is_refused_with_simulated_sensors() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_key(&dir.path().join("k.key"), KEY_HEX.as_bytes());
    let cfg = write_config(dir.path(), "k.key");
    let o = run(&[
        "--config",
        cfg.to_str().expect("utf8"),
        "--link",
        "udp:127.0.0.1:9",
        "--sensors",
        "sim:127.0.0.1:1",
        "--gps",
        "serial:/dev/ttyACM0@9600",
    ]);
    assert_refused(
        &o,
        "agent_fw: --gps needs --robot none or ros1 (the simulator serves its own GPS)",
    );
    let o = run(&[
        "--config",
        cfg.to_str().expect("utf8"),
        "--link",
        "udp:127.0.0.1:9",
        "--sensors",
        "none",
        "--gps",
        "serial:/dev/outrider-no-gps@9600",
    ]);
    assert_refused(
        &o,
        "agent_fw: GPS serial port /dev/outrider-no-gps: cannot open it at 9600 baud: \
         No such file or directory",
    );
}

/// The firmware arguments of the shipped `deploy/systemd/agent.env.example`
/// (what `outrider-agent.service` passes after the launcher's `--config FILE`)
/// are ones `agent_fw` accepts: it gets past its command line to the config
/// file (missing here) instead of refusing a flag.
#[test]
fn the_agent_units_firmware_arguments_are_accepted() {
    use outrider_cli::units;
    let env = units::read("agent.env.example");
    let args: Vec<&str> = units::value(&env, "OUTRIDER_AGENT_ARGS")
        .expect("OUTRIDER_AGENT_ARGS")
        .split_whitespace()
        .collect();
    let mut all = vec!["--config", "/nonexistent/agent.toml"];
    all.extend(&args);
    let o = run(&all);
    assert_refused(
        &o,
        "agent_fw: config file /nonexistent/agent.toml: No such file or directory (os error 2)",
    );
}
