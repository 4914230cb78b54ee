//! `base_daemon run --console`: the real daemon serves the live console
//! while a mission runs (page, state, stream), takes commands and an edge
//! report from it through the operator path (journaled, shown in the
//! console's log), and
//! refuses to start on a non-loopback address without a token file.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use base_core::coordinator::{OperatorCommand, Record};
use base_core::journal::Journal;

use crate::support::daemon::*;

/// One HTTP/1.1 exchange (`Connection: close`); status and body.
fn http(addr: &str, method: &str, path: &str, body: Option<&str>) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut req = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n");
    if let Some(b) = body {
        req.push_str(&format!(
            "Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{b}",
            b.len()
        ));
    } else {
        req.push_str("\r\n");
    }
    s.write_all(req.as_bytes()).unwrap();
    let mut out = Vec::new();
    s.read_to_end(&mut out).unwrap();
    let text = String::from_utf8_lossy(&out).into_owned();
    let (head, body) = text.split_once("\r\n\r\n").expect("an HTTP answer");
    let status = head.split(' ').nth(1).unwrap().parse().unwrap();
    (status, body.to_string())
}

fn json(body: &str) -> serde_json::Value {
    serde_json::from_str(body).unwrap_or_else(|e| panic!("{e}: {body}"))
}

/// The console's address from the daemon's log.
fn console_addr(f: &Fixture) -> String {
    let mut addr = String::new();
    wait_for("the console's address", HANG_GUARD, || {
        let log = f.log();
        match log.split("url=http://").nth(1) {
            Some(rest) => {
                addr = rest.split('/').next().unwrap().to_string();
                true
            }
            None => false,
        }
    });
    addr
}

#[test]
fn the_console_shows_a_running_mission_and_takes_its_commands() {
    let mut f = fixture();
    let mut args = f.args();
    args.extend(["--console".into(), "127.0.0.1:0".into()]);
    let mut d = f.daemon_with(&args);
    let agents = f.agents();
    let addr = console_addr(&f);

    let (status, page) = http(&addr, "GET", "/", None);
    assert_eq!(status, 200);
    assert!(page.contains("id=\"btn-stop\""), "{page}");
    let (status, map) = http(&addr, "GET", "/api/map", None);
    assert_eq!(status, 200);
    assert_eq!(json(&map)["robots"][0]["name"], "jackal");

    // The mission is running: a command has gone out to a robot.
    let mut state = serde_json::Value::Null;
    wait_for("a command in the console's state", HANG_GUARD, || {
        let (status, body) = http(&addr, "GET", "/api/state", None);
        if status != 200 {
            return false;
        }
        state = json(&body);
        state["robots"]
            .as_array()
            .unwrap()
            .iter()
            .any(|r| !r["command"].is_null())
    });
    let phase = state["team"]["phase"].as_str().unwrap();
    assert!(["executing", "gathering"].contains(&phase), "{state}");
    assert!(state["team"]["decisions"].as_u64().unwrap() >= 1, "{state}");
    assert!(
        state["log"]
            .as_array()
            .unwrap()
            .iter()
            .any(|l| l["text"].as_str().unwrap().contains("base → ")),
        "{state}"
    );

    // The live stream carries the snapshot.
    let mut s = TcpStream::connect(&addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    write!(s, "GET /api/events HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut seen = Vec::new();
    let mut buf = [0u8; 4096];
    while !String::from_utf8_lossy(&seen).contains("event: state\ndata: {") {
        let n = s.read(&mut buf).unwrap();
        assert!(n > 0, "stream closed");
        seen.extend_from_slice(&buf[..n]);
    }
    drop(s);

    // A bad command changes nothing; stop is journaled and shown.
    let (status, body) = http(&addr, "POST", "/api/command", Some(r#"{"command":"halt"}"#));
    assert_eq!(status, 400);
    assert!(json(&body)["error"].as_str().unwrap().contains("halt"));
    let (status, body) = http(&addr, "POST", "/api/command", Some(r#"{"command":"stop"}"#));
    assert_eq!(
        (status, json(&body)),
        (200, serde_json::json!({"ok": true}))
    );
    wait_for("the console to show the stop", HANG_GUARD, || {
        let (_, body) = http(&addr, "GET", "/api/state", None);
        let s = json(&body);
        s["team"]["stopped"] == true
            && s["log"].as_array().unwrap().iter().any(|l| {
                l["text"]
                    .as_str()
                    .unwrap()
                    .contains("operator command from the console")
            })
    });
    // An edge report: the husky's known-open H1-H2 (edge 5), blocked.
    let report = r#"{"command":"report","edge":"H1-H2","state":"blocked"}"#;
    let (status, body) = http(&addr, "POST", "/api/command", Some(report));
    assert_eq!(status, 200, "{body}");
    wait_for("the report in the console's state", HANG_GUARD, || {
        let (_, body) = http(&addr, "GET", "/api/state", None);
        let s = json(&body);
        s["edges"][5]["state"] == "blocked" && s["edges"][5]["source"] == "operator"
    });
    let (status, _) = http(
        &addr,
        "POST",
        "/api/command",
        Some(r#"{"command":"abort"}"#),
    );
    assert_eq!(status, 200);
    let exit = wait_exit(&mut d, HANG_GUARD);
    drop(agents);
    assert_eq!(exit.and_then(|s| s.code()), Some(3), "{}", f.log());
    let (_, records) = Journal::open(&f.journal).unwrap();
    let operator: Vec<OperatorCommand> = records
        .iter()
        .filter_map(|r| match r {
            Record::Operator { command, .. } => Some(*command),
            _ => None,
        })
        .collect();
    assert_eq!(
        operator,
        [
            OperatorCommand::Stop,
            OperatorCommand::Observe {
                edge: shared_msgs::EdgeId(5),
                traversable: false
            },
            OperatorCommand::Abort
        ],
        "{}",
        f.log()
    );
    // The daemon's log has the same lines as the console's.
    assert!(f.log().contains("mission stopped by the operator"));
    assert!(f.log().contains("operator command from the console"));
    assert!(
        f.log()
            .contains("operator report: edge H1-H2 (e5) is BLOCKED"),
        "{}",
        f.log()
    );
}

#[test]
fn a_console_off_loopback_needs_a_token_file() {
    let mut f = fixture();
    let mut args = f.args();
    args.extend(["--console".into(), "0.0.0.0:0".into()]);
    let mut d = f.daemon_with(&args);
    let status = wait_exit(&mut d, Duration::from_secs(30));
    let log = f.log();
    assert_eq!(status.and_then(|s| s.code()), Some(1), "{log}");
    assert!(
        log.contains("not a loopback address") && log.contains("--console-token"),
        "{log}"
    );

    let tokens = f.dir.path().join("tokens.toml");
    std::fs::write(&tokens, "read = \"\"\n").unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&tokens, std::fs::Permissions::from_mode(0o600)).unwrap();
    args.extend(["--console-token".into(), tokens.display().to_string()]);
    let mut d = f.daemon_with(&args);
    let status = wait_exit(&mut d, Duration::from_secs(30));
    let log = f.log();
    assert_eq!(status.and_then(|s| s.code()), Some(1), "{log}");
    assert!(
        log.contains("tokens.toml") && log.contains("read token is empty"),
        "{log}"
    );
}
