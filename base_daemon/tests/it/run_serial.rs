//! The real daemon process (`base_daemon run`) against scripted agents that
//! speak the wire protocol over pseudo-terminal serial links: a whole
//! mission, SIGKILL mid-mission and resume from the journal, and the clear
//! errors (missing key, wrong key, unknown agent, version mismatch, missing
//! serial device, unreadable journal).

use std::os::unix::fs::PermissionsExt;
use std::process::Child;
use std::time::{Duration, Instant};

use base_core::journal::Journal;
use shared_msgs::PROTOCOL_VERSION;

use crate::support::daemon::*;
use crate::support::files::{key_for, write_keys};
use crate::support::scripted_agent::AgentThread;

#[test]
fn the_daemon_completes_a_mission_over_pty_serial_links() {
    let mut f = fixture();
    let mut d = f.daemon();
    let agents = f.agents();
    let status = wait_exit(&mut d, HANG_GUARD);
    let out = stdout_of(&mut d);
    let logs: Vec<_> = agents.into_iter().map(AgentThread::stop).collect();
    assert!(
        status.is_some_and(|s| s.success()),
        "daemon: {status:?}\n{}",
        f.log()
    );
    assert!(out.contains("Graph distance traveled, jackal (m)"), "{out}");
    assert!(out.contains("completed"), "{out}");
    assert!(
        logs.iter().map(|l| l.interrupts).sum::<u32>() > 0,
        "interrupts flowed: {logs:?}"
    );
    assert_mission_done(&f, &logs);
}

/// When to SIGKILL the daemon.
#[derive(Clone, Copy, Debug)]
enum Kill {
    /// This long after it started.
    After(Duration),
    /// Once the agents have started this many commands in total.
    Started(usize),
    /// Once the agents have reported this many results in total.
    Results(usize),
}

#[test]
fn sigkill_mid_mission_resumes_from_the_journal() {
    let plans: [&[Kill]; 6] = [
        &[Kill::After(Duration::from_millis(20))],
        &[Kill::Started(1)],
        &[Kill::Results(1)],
        &[Kill::Started(3)],
        &[Kill::Results(2), Kill::Results(3)],
        &[Kill::Results(4)],
    ];
    let mut resumed = 0;
    for plan in plans {
        let mut journaled = false;
        let mut f = fixture();
        let agents = f.agents();
        let count = |agents: &[AgentThread]| -> (usize, usize) {
            agents.iter().fold((0, 0), |(s, r), a| {
                let l = a.snapshot();
                (s + l.executed.len(), r + l.results.len())
            })
        };
        let mut d = f.daemon();
        for kill in plan {
            let t0 = Instant::now();
            loop {
                if d.try_wait().unwrap().is_some() || t0.elapsed() > HANG_GUARD {
                    break;
                }
                let (s, r) = count(&agents);
                let due = match *kill {
                    Kill::After(t) => t0.elapsed() >= t,
                    Kill::Started(n) => s >= n,
                    Kill::Results(n) => r >= n,
                };
                if due {
                    break;
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            let killed = d.try_wait().unwrap().is_none();
            d.kill().unwrap(); // SIGKILL
            let _ = d.wait();
            let (s, r) = count(&agents);
            let records = Journal::open(&f.journal).map(|(_, r)| r.len()).unwrap_or(0);
            eprintln!(
                "{kill:?}: killed={killed} (commands started {s}, results {r}, records {records})"
            );
            d = f.daemon();
            if killed && records > 0 {
                resumed += 1;
                journaled = true;
            }
        }
        let status = wait_exit(&mut d, HANG_GUARD);
        let out = stdout_of(&mut d);
        let logs: Vec<_> = agents.into_iter().map(AgentThread::stop).collect();
        assert!(
            status.is_some_and(|s| s.success()),
            "{plan:?}: restarted daemon: {status:?}\n{}",
            f.log()
        );
        assert!(out.contains("completed"), "{plan:?}: {out}");
        if journaled {
            assert!(
                f.log().contains("resuming from the journal"),
                "{plan:?}: {}",
                f.log()
            );
        }
        assert_mission_done(&f, &logs);
    }
    assert!(resumed >= 4, "most kills landed mid-mission: {resumed}");
}

fn run_expect_error(f: &mut Fixture, args: &[String], needle: &str) {
    let mut d = f.daemon_with(args);
    let status = wait_exit(&mut d, Duration::from_secs(30)).expect("exits");
    assert_eq!(status.code(), Some(1), "{}", f.log());
    let log = f.log();
    assert!(log.contains(needle), "expected `{needle}` in:\n{log}");
    assert!(!log.contains("panicked"), "{log}");
}

#[test]
fn setup_errors_name_the_thing_at_fault() {
    let mut f = fixture();
    // Missing key file.
    let mut args = f.args();
    std::fs::remove_file(f.key_dir.join("husky.key")).unwrap();
    run_expect_error(&mut f, &args, "husky.key");
    write_keys(f.dir.path(), &f.mission);
    // A bad key file.
    std::fs::write(f.key_dir.join("jackal.key"), "abc\n").unwrap();
    run_expect_error(&mut f, &args, "jackal.key");
    write_keys(f.dir.path(), &f.mission);
    // A key file its group or others may read is refused, naming it and its mode.
    let jackal_key = f.key_dir.join("jackal.key");
    std::fs::set_permissions(&jackal_key, std::fs::Permissions::from_mode(0o644)).unwrap();
    run_expect_error(&mut f, &args, "jackal.key: permissions 0644 are too open");
    write_keys(f.dir.path(), &f.mission);
    // A malformed key: the error never shows the file's content.
    let secret = "5ec7e75ec7e75ec7e75ec7e75ec7e75ec7e75ec7e75ec7e75ec7e75ec7e75ecX";
    std::fs::write(&jackal_key, secret).unwrap();
    run_expect_error(&mut f, &args, "position 63");
    assert!(!f.log().contains("5ec7"), "key material in:\n{}", f.log());
    // A raw 32-byte key is accepted: the run gets past the keys to the devices.
    std::fs::write(&jackal_key, key_for(0)).unwrap();
    // Missing serial device.
    let i = args
        .iter()
        .position(|a| a.starts_with("husky=serial:"))
        .unwrap();
    let good = args[i].clone();
    args[i] = "husky=serial:/dev/does-not-exist-outrider@115200".into();
    run_expect_error(&mut f, &args, "/dev/does-not-exist-outrider");
    args[i] = good;
    // Unknown agent on a link.
    let mut bad = args.clone();
    bad.push("--link".into());
    bad.push("rover=udp:127.0.0.1:0".into());
    run_expect_error(&mut f, &bad, "rover");
    // Unreadable journal: a directory, then a file that is not a journal.
    let j = args.iter().position(|a| a == "--journal").unwrap() + 1;
    let mut bad = args.clone();
    let dir = f.dir.path().display().to_string();
    bad[j] = dir.clone();
    run_expect_error(&mut f, &bad, &dir);
    let not_journal = f.dir.path().join("notes.txt");
    std::fs::write(&not_journal, "not a journal at all").unwrap();
    bad[j] = not_journal.display().to_string();
    run_expect_error(&mut f, &bad, "notes.txt");
}

fn expect_in_log(f: &Fixture, d: &mut Child, needle: &str) {
    let log_path = f.log_path(f.runs);
    wait_for(needle, Duration::from_secs(30), || {
        std::fs::read_to_string(&log_path)
            .unwrap_or_default()
            .contains(needle)
    });
    d.kill().unwrap();
    let _ = d.wait();
    assert!(!f.log().contains("panicked"), "{}", f.log());
}

#[test]
fn a_wrong_key_is_reported_as_an_authentication_failure() {
    let mut f = fixture();
    let mut d = f.daemon();
    let _a = f.agent(0, [0xEE; 32], PROTOCOL_VERSION);
    let _b = f.agent(1, key_for(1), PROTOCOL_VERSION);
    expect_in_log(&f, &mut d, "frames from jackal fail authentication");
}

#[test]
fn a_protocol_version_mismatch_is_refused_clearly() {
    let mut f = fixture();
    let mut d = f.daemon();
    let _a = f.agent(0, key_for(0), PROTOCOL_VERSION + 1);
    let _b = f.agent(1, key_for(1), PROTOCOL_VERSION);
    expect_in_log(&f, &mut d, "protocol version mismatch");
    assert!(f.log().contains("jackal"), "{}", f.log());
}

#[test]
fn an_agent_with_another_id_on_a_link_is_named() {
    let mut f = fixture();
    let mut d = f.daemon();
    // The husky's firmware (agent id 2) plugged into the jackal's link.
    let mut script = f.script(0, key_for(0), PROTOCOL_VERSION);
    script.id = shared_msgs::AgentId(2);
    let port = crate::support::scripted_agent::pty_port(f.masters[0].take().unwrap());
    let _a = crate::support::scripted_agent::spawn(script, port);
    expect_in_log(
        &f,
        &mut d,
        "frames on the jackal link are addressed from another agent id",
    );
}
