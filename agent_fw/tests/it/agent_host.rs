//! The onboard program's std pieces: config file errors that name the field, key
//! file errors that name the path, `--link` / `--sensors` parsing, and the
//! simulator sensor protocol (round trip, framing under any chunking, the client
//! against a real TCP server).

use std::io::Write;
use std::net::TcpListener;
use std::path::Path;
use std::time::Duration;

use agent_fw::host::config::{self, ConfigFileError, MppiBatch};
use agent_fw::host::key::{KeyFileError, load_key};
use agent_fw::host::link::LinkSpec;
use agent_fw::host::sensors::{SensorSpec, SensorSpecError};
use agent_fw::host::simproto::{
    AgentToSim, FrameDecoder, SimEvent, SimImu, SimOdom, SimScan, SimSensorClient, SimToAgent,
    encode, write_message,
};
use agent_fw::types::MotorCommand;
use shared_msgs::{AgentId, NodeId, VehicleClass};

const MINIMAL: &str = r#"
agent = 2
vehicle = "heavy"
key_file = "k.key"
nv_path = "nv"
start_node = 4
[datum]
lat = 42.0
lon = -71.0
"#;

fn parse(text: &str) -> Result<config::HostConfig, ConfigFileError> {
    config::parse(text, Path::new("test.toml"), Path::new("/etc/outrider"))
}

fn parse_err(text: &str) -> String {
    match parse(text) {
        Ok(_) => panic!("config should be refused:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn minimal_config_fills_defaults_and_resolves_paths() {
    let c = parse(MINIMAL).expect("minimal config");
    assert_eq!(c.agent.agent, AgentId(2));
    assert_eq!(c.agent.vehicle, VehicleClass::Heavy);
    assert_eq!(c.agent.start_node, NodeId(4));
    assert_eq!(c.agent.executor.goal_radius_m, 3.0);
    assert_eq!(c.agent.control_period_ms, 50);
    assert_eq!(c.key_file, Path::new("/etc/outrider/k.key"));
    assert_eq!(c.nv_path, Path::new("/etc/outrider/nv"));
    assert_eq!(c.mppi_batch, MppiBatch::Flight);
}

#[test]
fn the_ros_table_defaults_to_clearpath_names_and_takes_overrides() {
    let c = parse(MINIMAL).expect("minimal config");
    assert_eq!(c.ros.topics.cmd_vel, "platform/cmd_vel_unstamped");
    assert_eq!(c.ros.resolve(&c.ros.topics.odom), "/platform/odom");
    assert_eq!((c.ros.cmd_timeout_ms, c.ros.sensor_timeout_ms), (250, 1000));
    assert_eq!((c.ros.sensor_reliable, c.ros.qos_depth), (false, 10));
    let text = format!(
        "{MINIMAL}\n[ros]\nnamespace = \"/a200_0000\"\ncmd_vel_stamped = true\nstale_ms = 200\n\
         sensor_reliability = \"reliable\"\nqos_depth = 5\n\
         [ros.topics]\ncmd_vel = \"cmd_vel\"\nscan = \"\"\n[ros.frames]\nimu = \"\"\n"
    );
    let c = parse(&text).expect("overrides");
    assert_eq!(c.ros.resolve(&c.ros.topics.cmd_vel), "/a200_0000/cmd_vel");
    assert!(c.ros.cmd_vel_stamped);
    assert_eq!(c.ros.stale_ms, 200);
    assert_eq!((c.ros.sensor_reliable, c.ros.qos_depth), (true, 5));
    assert_eq!(
        (c.ros.topics.scan.as_str(), c.ros.frames.imu.as_str()),
        ("", "")
    );
}

/// The shipped Husky (ROS 1 Noetic) example parses to its robot's names.
#[test]
fn the_husky_example_names_its_noetic_topics() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/husky-noetic.toml");
    let c = config::load(&path).expect("the shipped Husky example parses");
    assert_eq!(c.agent.vehicle, VehicleClass::Heavy);
    assert_eq!(c.agent.nav.limits.max_v, 1.0);
    let r = &c.ros;
    assert_eq!(r.resolve(&r.topics.cmd_vel), "/cmd_vel");
    assert_eq!(r.resolve(&r.topics.odom), "/husky_velocity_controller/odom");
    assert_eq!(r.resolve(&r.topics.fix), "/navsat/fix");
    assert_eq!(
        (r.frames.imu.as_str(), r.frames.scan.as_str()),
        ("imu_link", "front_laser")
    );
}

#[test]
fn ros_table_errors_name_the_field() {
    for (table, why) in [
        (
            "[ros]\nstale_ms = 5",
            "config file test.toml: field `ros.stale_ms` = 5 is out of range (valid: [10, 60000])",
        ),
        (
            "[ros]\ncmd_period_ms = 100\ncmd_timeout_ms = 100",
            "config file test.toml: field `ros.cmd_timeout_ms`: must be longer than ros.cmd_period_ms \
             (the watchdog would fire between commands)",
        ),
        (
            "[ros]\nsensor_reliability = \"sometimes\"",
            "config file test.toml: field `ros.sensor_reliability`: `sometimes`: expected best_effort or reliable",
        ),
        (
            "[ros]\nqos_depth = 0",
            "config file test.toml: field `ros.qos_depth` = 0 is out of range (valid: [1, 1000])",
        ),
        (
            "[ros]\ncloud_z_min = 0.5\ncloud_z_max = 0.5",
            "config file test.toml: field `ros.cloud_z_max`: must be above ros.cloud_z_min",
        ),
        (
            "[ros]\ncloud_z_min = -20.0",
            "config file test.toml: field `ros.cloud_z_min` = -20.0 is out of range (valid: [-10.0, 10.0])",
        ),
        (
            "[ros.topics]\nodom = \"\"",
            "config file test.toml: field `ros.topics.odom`: must not be empty",
        ),
        (
            "[ros.topics]\nimu = \"imu data\"",
            "config file test.toml: field `ros.topics.imu`: `imu data` is not a ROS name \
             (letters, digits, `_` and `/`)",
        ),
        (
            "[ros.topics]\nimu = \"9imu\"",
            "config file test.toml: field `ros.topics.imu`: `9imu` is not a ROS name \
             (letters, digits, `_` and `/`)",
        ),
    ] {
        assert_eq!(parse_err(&format!("{MINIMAL}\n{table}\n")), why, "{table}");
    }
    let e = parse_err(&format!("{MINIMAL}\n[ros]\ncmdvel = \"x\"\n"));
    assert!(e.contains("unknown field `cmdvel`"), "{e}");
}

#[test]
fn example_config_parses_with_its_overrides() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/agent.toml");
    let c = config::load(&path).expect("the shipped example parses");
    assert_eq!(c.agent.nav.limits.max_v, 2.0);
    assert_eq!(c.agent.session.lost_after_ms, 10_000);
    assert!(c.agent.initial_pose.is_some());
    // Git checks the example key out world-readable, which the loader refuses;
    // an owner-only copy of it loads.
    let e = load_key(&c.key_file).expect_err("a 0644 key file");
    assert!(e.to_string().contains("permissions 0644"), "{e}");
    let dir = tempfile::tempdir().expect("tempdir");
    let copy = dir.path().join("k.key");
    std::fs::copy(&c.key_file, &copy).expect("copy");
    owner_only(&copy);
    load_key(&copy).expect("the example key loads");
}

fn owner_only(p: &Path) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o600)).expect("chmod");
}

#[test]
fn config_errors_name_the_field() {
    let cases: &[(&str, &str)] = &[
        (&MINIMAL.replace("agent = 2", "agent = 0"), "`agent`"),
        (&MINIMAL.replace("agent = 2", "agent = \"two\""), "agent"),
        (
            &MINIMAL.replace("vehicle = \"heavy\"", "vehicle = \"tank\""),
            "vehicle",
        ),
        (&MINIMAL.replace("lat = 42.0", "lat = 142.0"), "datum.lat"),
        (&MINIMAL.replace("start_node = 4\n", ""), "start_node"),
        (
            &format!("{MINIMAL}\n[limits]\nmax_v = -1.0\n"),
            "limits.max_v",
        ),
        (
            &format!("{MINIMAL}\n[limits]\nmax_speed = 1.0\n"),
            "max_speed",
        ),
        (
            &format!("{MINIMAL}\n[executor]\ngoal_radius_m = 0.0\n"),
            "executor.goal_radius_m",
        ),
        (
            &format!("{MINIMAL}\n[link]\ndegraded_after_ms = 5000\nlost_after_ms = 100\n"),
            "link.lost_after_ms",
        ),
        (
            &MINIMAL.replace("start_node = 4", "start_node = 4\ncontrol_period_ms = 0"),
            "control_period_ms",
        ),
    ];
    let ranged = out_of_range_cases();
    let ranged = ranged.iter().map(|(t, f)| (t.as_str(), *f));
    for (text, field) in cases.iter().copied().chain(ranged) {
        let msg = parse_err(text);
        assert!(msg.contains(field), "error does not name {field}: {msg}");
        assert!(
            msg.contains("test.toml"),
            "error does not name the file: {msg}"
        );
    }
}

/// Numbers outside their documented range ([`config::ranges`]), named with
/// the value and the range.
fn out_of_range_cases() -> Vec<(String, &'static str)> {
    let with = |section: &str| format!("{MINIMAL}\n{section}\n");
    vec![
        (
            MINIMAL.replace("agent = 2", "agent = 300"),
            "`agent` = 300 is out of range (valid: [1, 255])",
        ),
        (
            MINIMAL.replace("start_node = 4", "start_node = 70000"),
            "`start_node` = 70000",
        ),
        (
            with("[limits]\nmax_v = 1e30"),
            "`limits.max_v` = 1e30 is out of range (valid: (0.0, 50.0])",
        ),
        (
            with("[limits]\nmax_omega = nan"),
            "`limits.max_omega` = NaN",
        ),
        (
            with("[limits]\ntrack_width = inf"),
            "`limits.track_width` = inf",
        ),
        (
            with("[nav]\nno_path_limit = 4294967296"),
            "`nav.no_path_limit` = 4294967296",
        ),
        (
            with("[nav]\nattempt_timeout_ms = -1"),
            "`nav.attempt_timeout_ms` = -1",
        ),
        (
            with("[link]\nheartbeat_interval_ms = 9999999999"),
            "`link.heartbeat_interval_ms` = 9999999999 is out of range (valid: [1, 60000])",
        ),
        (with("[mppi]\nw_goal = -1.0"), "`mppi.w_goal` = -1.0"),
        (
            with("[sense]\ndetour_ratio = 0.5"),
            "`sense.detour_ratio` = 0.5",
        ),
        (
            MINIMAL.replace("start_node = 4", "start_node = 4\ntelemetry_period_ms = 0"),
            "`telemetry_period_ms` = 0",
        ),
        (
            with("[initial_pose]\nx = 1e12\ny = 0.0"),
            "`initial_pose.x` = 1000000000000.0",
        ),
    ]
}

#[test]
fn config_file_that_never_ends_is_refused_naming_it() {
    let e = config::load(Path::new("/dev/zero")).expect_err("endless");
    let msg = e.to_string();
    assert!(msg.contains("/dev/zero") && msg.contains("limit"), "{msg}");
}

#[test]
fn missing_config_file_names_the_path() {
    let e = config::load(Path::new("/nonexistent/agent.toml")).expect_err("missing");
    assert!(e.to_string().contains("/nonexistent/agent.toml"), "{e}");
}

#[test]
fn key_file_errors_name_the_path_and_the_problem() {
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("none.key");
    let e = load_key(&missing).expect_err("missing");
    assert!(matches!(e, KeyFileError::File(_)));
    assert!(e.to_string().contains("none.key"), "{e}");

    let short = dir.path().join("short.key");
    std::fs::write(&short, "abcd\n").expect("write");
    owner_only(&short);
    let e = load_key(&short).expect_err("short");
    let msg = e.to_string();
    assert!(
        msg.contains("short.key") && msg.contains("4 without surrounding whitespace"),
        "{msg}"
    );
    assert!(!msg.contains("abcd"), "key material in {msg}");

    let raw = dir.path().join("raw.key");
    std::fs::write(&raw, [0xA5u8; 32]).expect("write");
    owner_only(&raw);
    let k = load_key(&raw).expect("raw 32-byte key");
    assert_eq!(k.expose_secret(), &[0xA5; 32]);

    let hex = dir.path().join("hex.key");
    std::fs::write(&hex, format!("  {}\n", "0f".repeat(32))).expect("write");
    owner_only(&hex);
    assert_eq!(
        load_key(&hex).expect("hex key").expose_secret(),
        &[0x0f; 32]
    );
}

#[test]
fn link_and_sensor_specs_parse_or_explain() {
    assert_eq!(
        LinkSpec::parse("serial:/dev/ttyUSB0@57600").expect("serial"),
        LinkSpec::Serial {
            path: "/dev/ttyUSB0".into(),
            baud: 57_600
        }
    );
    assert_eq!(
        LinkSpec::parse("udp:127.0.0.1:7000").expect("udp"),
        LinkSpec::Udp {
            peer: "127.0.0.1:7000".into()
        }
    );
    for bad in [
        "serial:/dev/ttyUSB0",
        "serial:/dev/x@fast",
        "udp:host",
        "tcp:x:1",
    ] {
        let e = LinkSpec::parse(bad).expect_err(bad).to_string();
        assert!(e.contains(bad), "{e}");
    }
    assert_eq!(
        SensorSpec::parse("sim:127.0.0.1:7300").expect("sim"),
        SensorSpec::Sim {
            addr: "127.0.0.1:7300".into()
        }
    );
    assert_eq!(SensorSpec::parse("none").expect("none"), SensorSpec::None);
    assert!(matches!(
        SensorSpec::parse("devices"),
        Err(SensorSpecError::DevicesUnavailable)
    ));
    assert_eq!(
        SensorSpec::parse("ros1:http://localhost:11311").expect("ros1"),
        SensorSpec::Ros1 {
            master: "http://localhost:11311".into()
        }
    );
    assert_eq!(
        SensorSpec::parse("ros2").expect("ros2"),
        SensorSpec::Ros2 { domain: 0 }
    );
    assert_eq!(
        SensorSpec::parse("ros2:232").expect("ros2"),
        SensorSpec::Ros2 { domain: 232 }
    );
    for (spec, why) in [
        (
            "sim:",
            "bad --robot `sim:`: sim needs an address, e.g. sim:127.0.0.1:7300",
        ),
        (
            "ros1:localhost:11311",
            "bad --robot `ros1:localhost:11311`: ros1 needs the master's URI, e.g. ros1:http://localhost:11311",
        ),
        (
            "ros1:http://",
            "bad --robot `ros1:http://`: ros1 needs the master's URI, e.g. ros1:http://localhost:11311",
        ),
        (
            "ros2:233",
            "bad --robot `ros2:233`: the ROS 2 domain id must be a number in 0..=232",
        ),
        (
            "ros2:x",
            "bad --robot `ros2:x`: the ROS 2 domain id must be a number in 0..=232",
        ),
        (
            "robot",
            "bad --robot `robot`: expected sim:HOST:PORT, none, ros1:http://MASTER:PORT or ros2[:DOMAIN_ID]",
        ),
    ] {
        assert_eq!(
            SensorSpec::parse(spec).map_err(|e| e.to_string()),
            Err(why.to_string()),
            "{spec}"
        );
    }
}

fn scan() -> SimScan {
    SimScan {
        t_ms: 40,
        angle_min: -1.0,
        angle_increment: 0.01,
        range_max: 12.0,
        ranges: (0..200).map(|i| i as f32 * 0.05).collect(),
    }
}

#[test]
fn simproto_round_trips_under_any_chunking() {
    let msgs = vec![
        SimToAgent::Gps(b"$GPGGA,....*00\r\n".to_vec()),
        SimToAgent::Imu(SimImu {
            t_ms: 10,
            gyro_z: 0.1,
            accel_x: 0.2,
            accel_y: -0.3,
        }),
        SimToAgent::Odom(SimOdom {
            t_ms: 10,
            v: 1.5,
            omega: -0.2,
        }),
        SimToAgent::Scan(scan()),
        SimToAgent::Tick { now_ms: 12_345 },
        SimToAgent::Shutdown,
    ];
    let mut bytes = Vec::new();
    for m in &msgs {
        bytes.extend(encode(m).expect("encode"));
    }
    for chunk in [1, 3, 7, 64, bytes.len()] {
        let mut dec = FrameDecoder::new();
        let mut got = Vec::new();
        for c in bytes.chunks(chunk) {
            dec.push(c);
            while let Some(m) = dec.next_message::<SimToAgent>().expect("decode") {
                got.push(m);
            }
        }
        assert_eq!(got, msgs, "chunk {chunk}");
        assert_eq!(dec.pending(), 0);
    }
}

#[test]
fn simproto_refuses_oversized_and_garbage_frames() {
    let mut dec = FrameDecoder::new();
    dec.push(&u32::MAX.to_le_bytes());
    assert_eq!(
        dec.next_message::<SimToAgent>().map_err(|e| e.to_string()),
        Err(format!(
            "simulator message of {} bytes exceeds {}",
            u32::MAX,
            agent_fw::host::simproto::MAX_SIM_MESSAGE
        ))
    );
    let mut dec = FrameDecoder::new();
    dec.push(&[2, 0, 0, 0, 0xff, 0xff]);
    assert!(matches!(
        dec.next_message::<SimToAgent>(),
        Err(agent_fw::host::simproto::SimProtoError::Decode(_))
    ));
    let mut too_many = scan();
    too_many.ranges = vec![1.0; agent_fw::types::MAX_BEAMS + 1];
    assert_eq!(too_many.to_scan(), Err(agent_fw::types::MAX_BEAMS + 1));
}

#[test]
fn sim_client_collects_a_tick_and_answers_with_the_motor_command() {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = listener.local_addr().expect("addr").to_string();
    let server = std::thread::spawn(move || {
        let (mut s, _) = listener.accept().expect("accept");
        let mut dec = FrameDecoder::new();
        let mut read_one = |s: &mut std::net::TcpStream| -> AgentToSim {
            let mut buf = [0u8; 256];
            loop {
                if let Some(m) = dec.next_message::<AgentToSim>().expect("decode") {
                    return m;
                }
                let n = std::io::Read::read(s, &mut buf).expect("read");
                assert!(n > 0, "agent closed");
                dec.push(&buf[..n]);
            }
        };
        let hello = read_one(&mut s);
        for m in [
            SimToAgent::Imu(SimImu {
                t_ms: 1,
                gyro_z: 0.0,
                accel_x: 0.0,
                accel_y: 0.0,
            }),
            SimToAgent::Imu(SimImu {
                t_ms: 2,
                gyro_z: 0.5,
                accel_x: 0.0,
                accel_y: 0.0,
            }),
            SimToAgent::Gps(b"ab".to_vec()),
            SimToAgent::Gps(b"cd".to_vec()),
            SimToAgent::Scan(scan()),
            SimToAgent::Tick { now_ms: 100 },
        ] {
            write_message(&mut s, &m).expect("send");
        }
        s.flush().expect("flush");
        let motor = read_one(&mut s);
        write_message(&mut s, &SimToAgent::Shutdown).expect("send");
        (hello, motor)
    });
    let mut client = SimSensorClient::connect(&addr, 9).expect("connect");
    let tick = loop {
        match client.poll(Duration::from_millis(50)).expect("poll") {
            Some(SimEvent::Tick(t)) => break t,
            Some(SimEvent::Shutdown) => panic!("shutdown before tick"),
            None => {}
        }
    };
    assert_eq!(tick.now_ms, 100);
    assert_eq!(tick.gps, b"abcd");
    assert_eq!(
        tick.imu.map(|s| s.t_ms),
        Some(2),
        "the later IMU sample wins"
    );
    assert_eq!(tick.overwritten, 1);
    assert_eq!(tick.scan.as_ref().map(|s| s.ranges.len()), Some(200));
    client
        .send_motor(100, MotorCommand { v: 0.5, omega: 0.1 })
        .expect("motor");
    let shutdown = loop {
        if let Some(ev) = client.poll(Duration::from_millis(50)).expect("poll") {
            break ev;
        }
    };
    assert_eq!(shutdown, SimEvent::Shutdown);
    let (hello, motor) = server.join().expect("server");
    assert_eq!(hello, AgentToSim::Hello { agent_id: 9 });
    match motor {
        AgentToSim::Motor(m) => {
            assert_eq!((m.now_ms, m.v, m.omega), (100, 0.5, 0.1));
        }
        other => panic!("expected Motor, got {other:?}"),
    }
}
