//! The daemon's operator interfaces (stdin, the control socket) and its UDP
//! links, against scripted agents; plus the pure parsers behind the CLI.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::process::Stdio;
use std::time::Duration;

use base_core::coordinator::OperatorCommand;
use base_daemon::runtime::operator::{
    LINK_SEND_QUEUE, Line, LineReader, MAX_CONTROL_CONNECTIONS, MAX_OPERATOR_LINE, OperatorGate,
    SubmitError,
};
use base_daemon::runtime::{LinkSpec, OperatorInput, TransportSpec, parse_operator};

use crate::support::daemon::*;
use crate::support::scripted_agent::{AgentThread, UdpPort};

fn without(args: Vec<String>, flag: &str) -> Vec<String> {
    args.into_iter().filter(|a| a != flag).collect()
}

fn commands_started(agents: &[AgentThread]) -> usize {
    agents.iter().map(|a| a.snapshot().executed.len()).sum()
}

#[test]
fn abort_on_stdin_ends_the_mission_with_a_summary() {
    let mut f = fixture();
    let args = without(f.args(), "--no-stdin");
    let mut d = f.spawn_daemon(&args, Stdio::piped());
    let agents = f.agents();
    wait_for("a first command", HANG_GUARD, || {
        commands_started(&agents) > 0
    });
    let mut stdin = d.stdin.take().unwrap();
    stdin.write_all(b"status\nfrobnicate\nabort\n").unwrap();
    let status = wait_exit(&mut d, Duration::from_secs(20));
    let out = stdout_of(&mut d);
    drop(agents);
    assert_eq!(status.and_then(|s| s.code()), Some(3), "{}", f.log());
    assert!(out.contains("aborted"), "{out}");
    assert!(out.contains("Graph distance traveled"), "{out}");
    assert!(f.log().contains("operator"), "{}", f.log());
}

struct Control {
    r: BufReader<UnixStream>,
    w: UnixStream,
}

impl Control {
    fn ask(&mut self, line: &str) -> String {
        self.w.write_all(format!("{line}\n").as_bytes()).unwrap();
        let mut answer = String::new();
        loop {
            let mut l = String::new();
            assert!(self.r.read_line(&mut l).unwrap() > 0, "socket closed");
            if l == "\n" {
                return answer;
            }
            answer.push_str(&l);
        }
    }
}

#[test]
fn the_control_socket_stops_resumes_and_aborts() {
    let mut f = fixture();
    let sock = f.dir.path().join("control.sock");
    let mut args = f.args();
    args.push("--control".into());
    args.push(sock.display().to_string());
    let mut d = f.daemon_with(&args);
    let agents = f.agents();
    wait_for("the control socket", HANG_GUARD, || sock.exists());
    let s = connect_socket(&sock);
    let mut c = Control {
        r: BufReader::new(s.try_clone().unwrap()),
        w: s,
    };
    assert_eq!(c.ask("stop"), "ok\n");
    let mut stopped = String::new();
    wait_for("a stopped status", Duration::from_secs(10), || {
        stopped = c.ask("status");
        stopped.contains("STOPPED")
    });
    assert!(
        stopped.contains("jackal") && stopped.contains("husky"),
        "{stopped}"
    );
    assert!(
        c.ask("bogus")
            .starts_with("error: unknown operator command")
    );
    assert!(c.ask("help").contains("resume"));
    // The husky's known-open H1-H2 (edge 5) reported blocked, by node names.
    assert_eq!(c.ask("report H1-H2 blocked"), "ok\n");
    let bad = c.ask("report H1 H9 blocked");
    assert!(bad.starts_with("error: report: unknown node `H9`"), "{bad}");
    assert_eq!(c.ask("resume"), "ok\n");
    wait_for("a running status", Duration::from_secs(10), || {
        !c.ask("status").contains("STOPPED")
    });
    assert_eq!(c.ask("abort"), "ok\n");
    let status = wait_exit(&mut d, HANG_GUARD).expect("exits");
    drop(agents);
    assert_eq!(status.code(), Some(3), "{}", f.log());
    assert!(
        f.log().contains("mission stopped by the operator"),
        "{}",
        f.log()
    );
    assert!(
        f.log()
            .contains("operator report: edge H1-H2 (e5) is BLOCKED; taken into the belief"),
        "{}",
        f.log()
    );
    // Journaled through the operator path, and in the belief a resume rebuilds.
    let (_, records) = base_core::journal::Journal::open(&f.journal).unwrap();
    let reported = OperatorCommand::Observe {
        edge: shared_msgs::EdgeId(5),
        traversable: false,
    };
    assert!(
        records
            .iter()
            .any(|r| matches!(r, base_core::coordinator::Record::Operator { command, .. } if *command == reported)),
        "{records:?}"
    );
    assert_eq!(
        f.journal_belief().state(shared_msgs::EdgeId(5)),
        base_core::belief::EdgeState::Blocked
    );
}

/// A daemon with a control socket and no agents connected.
fn with_control() -> (Fixture, std::process::Child, std::path::PathBuf) {
    let mut f = fixture();
    let sock = f.dir.path().join("control.sock");
    let mut args = f.args();
    args.push("--control".into());
    args.push(sock.display().to_string());
    let d = f.daemon_with(&args);
    wait_for("the control socket", HANG_GUARD, || sock.exists());
    (f, d, sock)
}

/// Connects to the control socket. Its file appears at `bind`, a moment
/// before the daemon listens: a connection refused in between is retried.
fn connect_socket(sock: &std::path::Path) -> UnixStream {
    let until = std::time::Instant::now() + Duration::from_secs(10);
    loop {
        match UnixStream::connect(sock) {
            Err(e)
                if e.kind() == std::io::ErrorKind::ConnectionRefused
                    && std::time::Instant::now() < until =>
            {
                std::thread::sleep(Duration::from_millis(10));
            }
            r => return r.unwrap(),
        }
    }
}

fn connect(sock: &std::path::Path) -> Control {
    let s = connect_socket(sock);
    // Only so that a daemon that never answers fails the test instead of hanging it.
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    Control {
        r: BufReader::new(s.try_clone().unwrap()),
        w: s,
    }
}

/// Writes 64 MiB with no newline, then ends that line; hands the writer back.
fn flood<W: Write + Send + 'static>(mut w: W) -> W {
    std::thread::spawn(move || {
        let chunk = vec![b'a'; 1 << 20];
        for _ in 0..64 {
            w.write_all(&chunk).unwrap();
        }
        w.write_all(b"\n").unwrap();
        w
    })
    .join()
    .unwrap()
}

#[test]
fn an_over_long_control_line_is_refused_and_the_socket_stays_usable() {
    let (f, mut d, sock) = with_control();
    let mut c = connect(&sock);
    c.w = flood(c.w);
    let mut first = String::new();
    c.r.read_line(&mut first).unwrap();
    assert!(
        first.starts_with("error: operator line longer than")
            && first.contains(&MAX_OPERATOR_LINE.to_string()),
        "{}",
        &first[..first.len().min(200)]
    );
    let mut blank = String::new();
    c.r.read_line(&mut blank).unwrap();
    assert_eq!(blank, "\n");
    // The rest of the long line was discarded: the next answer is the next command's.
    assert!(c.ask("help").contains("resume"));
    assert_eq!(c.ask("stop"), "ok\n");
    assert_eq!(c.ask("abort"), "ok\n");
    let status = wait_exit(&mut d, HANG_GUARD).expect("exits");
    assert_eq!(status.code(), Some(3), "{}", f.log());
}

#[test]
fn an_over_long_stdin_line_is_refused_and_stdin_stays_usable() {
    let mut f = fixture();
    let args = without(f.args(), "--no-stdin");
    let mut d = f.spawn_daemon(&args, Stdio::piped());
    let mut stdin = flood(d.stdin.take().unwrap());
    stdin.write_all(b"abort\n").unwrap();
    let status = wait_exit(&mut d, HANG_GUARD);
    let log = f.log();
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(3),
        "{}",
        &log[..log.len().min(2000)]
    );
    assert!(
        log.contains("operator line longer than"),
        "{}",
        &log[..log.len().min(2000)]
    );
    // The long line is not echoed into the log.
    assert!(log.len() < 1 << 20, "log of {} bytes", log.len());
}

#[test]
fn control_connections_beyond_the_limit_are_refused_and_the_others_work() {
    let (f, mut d, sock) = with_control();
    let mut held: Vec<Control> = (0..MAX_CONTROL_CONNECTIONS)
        .map(|_| connect(&sock))
        .collect();
    for c in &mut held {
        assert!(c.ask("help").contains("resume"));
    }
    let mut extra = connect(&sock);
    let mut line = String::new();
    extra.r.read_line(&mut line).unwrap();
    assert!(
        line.starts_with("error: too many control connections")
            && line.contains(&MAX_CONTROL_CONNECTIONS.to_string()),
        "{line}"
    );
    let mut rest = String::new();
    assert_eq!(
        extra.r.read_line(&mut rest).unwrap(),
        0,
        "closed after refusal: {rest}"
    );
    for c in &mut held {
        assert!(c.ask("help").contains("resume"));
    }
    // A freed slot is usable again.
    drop(held.pop());
    let mut again = None;
    wait_for("a freed connection slot", Duration::from_secs(10), || {
        let mut c = connect(&sock);
        let mut first = String::new();
        c.w.write_all(b"help\n").unwrap();
        c.r.read_line(&mut first).unwrap();
        let ok = !first.starts_with("error: too many");
        if ok {
            again = Some(c);
        }
        ok
    });
    assert_eq!(held[0].ask("abort"), "ok\n");
    let status = wait_exit(&mut d, HANG_GUARD).expect("exits");
    assert_eq!(status.code(), Some(3), "{}", f.log());
}

#[test]
fn operator_commands_are_refused_busy_while_messages_to_the_agents_back_up() {
    // No agent is connected: every stop and resume queues a control message
    // per agent that cannot be delivered.
    let (f, mut d, sock) = with_control();
    let mut c = connect(&sock);
    let mut busy = None;
    for i in 0..20 * LINK_SEND_QUEUE {
        let cmd = if i % 2 == 0 { "stop" } else { "resume" };
        let answer = c.ask(cmd);
        if answer.starts_with("error: busy") {
            busy = Some((i, answer));
            break;
        }
        assert_eq!(answer, "ok\n", "command {i}");
    }
    let (i, answer) = busy.expect("refused as busy at some point");
    assert!(
        i >= LINK_SEND_QUEUE / 2,
        "refused early, after {i}: {answer}"
    );
    assert!(answer.contains("try again"), "{answer}");
    // Abort is never refused.
    assert_eq!(c.ask("abort"), "ok\n");
    let status = wait_exit(&mut d, HANG_GUARD).expect("exits");
    assert_eq!(status.code(), Some(3), "{}", f.log());
}

/// The fixture's daemon arguments with every link on a UDP socket bound to
/// port 0: the daemon takes the port, so nothing can take it in between.
fn udp_args(f: &Fixture) -> Vec<String> {
    let mut args: Vec<String> = f
        .args()
        .into_iter()
        .filter(|a| !a.contains("=serial:"))
        .collect();
    while let Some(i) = args.iter().position(|a| a == "--link") {
        args.remove(i);
    }
    for a in &f.mission.agents {
        args.push("--link".into());
        args.push(format!("{}=udp:127.0.0.1:0", a.id));
    }
    args
}

/// The addresses the daemon's UDP links were bound to, in mission order, from
/// its "link open" log lines.
fn bound_ports(f: &Fixture) -> Vec<std::net::SocketAddr> {
    let mut ports = Vec::new();
    wait_for("every link's bound address", HANG_GUARD, || {
        let log = f.log();
        ports = f
            .mission
            .agents
            .iter()
            .filter_map(|a| {
                let line = log
                    .lines()
                    .find(|l| l.contains("link open") && l.contains(&format!("agent={}", a.id)))?;
                line.split("bound=")
                    .nth(1)?
                    .split_whitespace()
                    .next()?
                    .parse()
                    .ok()
            })
            .collect();
        ports.len() == f.mission.agents.len()
    });
    ports
}

#[test]
fn a_mission_over_udp_links_completes() {
    let mut f = fixture();
    let args = udp_args(&f);
    let mut d = f.daemon_with(&args);
    let ports = bound_ports(&f);
    let agents: Vec<AgentThread> = ports
        .iter()
        .enumerate()
        .map(|(i, addr)| f.agent_on(i, UdpPort::new(*addr)))
        .collect();
    let status = wait_exit(&mut d, HANG_GUARD);
    let out = stdout_of(&mut d);
    let logs: Vec<_> = agents.into_iter().map(AgentThread::stop).collect();
    assert!(
        status.is_some_and(|s| s.success()),
        "{status:?}\n{}",
        f.log()
    );
    assert!(out.contains("completed"), "{out}");
    assert_mission_done(&f, &logs);
}

/// Another socket sends a junk byte to each link's UDP port every 50 ms all
/// mission long. The reply address follows only authenticated frames of the
/// live session, so the junk sender receives nothing and the mission completes.
#[test]
fn junk_datagrams_from_elsewhere_never_redirect_a_udp_link() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let mut f = fixture();
    let args = udp_args(&f);
    let mut d = f.daemon_with(&args);
    let ports = bound_ports(&f);
    let stop = Arc::new(AtomicBool::new(false));
    let received = Arc::new(AtomicUsize::new(0));
    let attacker = {
        let (stop, received, ports) = (stop.clone(), received.clone(), ports.clone());
        std::thread::spawn(move || {
            let junk = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
            junk.set_read_timeout(Some(Duration::from_millis(50)))
                .unwrap();
            let mut buf = [0u8; 2048];
            while !stop.load(Ordering::Relaxed) {
                for p in &ports {
                    let _ = junk.send_to(&[0x42], p);
                }
                if let Ok(n) = junk.recv(&mut buf) {
                    received.fetch_add(n, Ordering::Relaxed);
                }
            }
        })
    };
    let agents: Vec<AgentThread> = ports
        .iter()
        .enumerate()
        .map(|(i, addr)| f.agent_on(i, UdpPort::new(*addr)))
        .collect();
    let status = wait_exit(&mut d, HANG_GUARD);
    stop.store(true, Ordering::Relaxed);
    attacker.join().unwrap();
    let out = stdout_of(&mut d);
    let logs: Vec<_> = agents.into_iter().map(AgentThread::stop).collect();
    assert!(
        status.is_some_and(|s| s.success()),
        "{status:?}\n{}",
        f.log()
    );
    assert!(out.contains("completed"), "{out}");
    assert_mission_done(&f, &logs);
    assert_eq!(
        received.load(Ordering::Relaxed),
        0,
        "the daemon sent frames to the junk sender"
    );
    assert!(!f.log().contains(": link lost"), "{}", f.log());
}

#[test]
fn link_specs_parse_and_bad_ones_are_named() {
    let l: LinkSpec = "jackal=serial:/dev/ttyUSB0@57600".parse().unwrap();
    assert_eq!(l.agent, "jackal");
    assert_eq!(
        l.transport,
        TransportSpec::Serial {
            path: "/dev/ttyUSB0".into(),
            baud: 57600
        }
    );
    let l: LinkSpec = "husky=serial:/dev/ttyACM1".parse().unwrap();
    assert!(matches!(
        l.transport,
        TransportSpec::Serial { baud: 115_200, .. }
    ));
    let l: LinkSpec = "husky=udp:0.0.0.0:14550".parse().unwrap();
    assert_eq!(
        l.transport,
        TransportSpec::Udp {
            bind: "0.0.0.0:14550".parse().unwrap(),
            peer: None
        }
    );
    let l: LinkSpec = "husky=udp:0.0.0.0:14550,10.0.0.2:14551".parse().unwrap();
    assert!(matches!(
        l.transport,
        TransportSpec::Udp { peer: Some(_), .. }
    ));
    for bad in [
        "jackal",
        "=serial:/dev/x",
        "jackal=tcp:1.2.3.4:5",
        "jackal=serial:/dev/x@fast",
        "jackal=udp:nowhere",
    ] {
        let e = bad.parse::<LinkSpec>().unwrap_err();
        assert!(e.to_string().contains(bad), "{e}");
    }
}

/// Nodes: 0 A, 1 B, 2 C, 3 North-Gate, 4 Depot, 5 pad, 6 PAD. Edges: 0 A-B,
/// 1 and 2 B-C (parallel), 3 A-North-Gate, 4 North-Gate-Depot, 5 pad-A.
fn report_graph() -> base_core::graph::Graph {
    crate::support::graph(
        &[
            ("A", 0.0, 0.0),
            ("B", 10.0, 0.0),
            ("C", 20.0, 0.0),
            ("North-Gate", 0.0, 10.0),
            ("Depot", 0.0, 20.0),
            ("pad", -10.0, 0.0),
            ("PAD", -20.0, 0.0),
        ],
        &[
            (0, 1, 0.0),
            (1, 2, 0.5),
            (1, 2, 0.5),
            (0, 3, 0.0),
            (3, 4, 0.3),
            (5, 0, 0.0),
        ],
    )
}

#[test]
fn operator_lines_parse() {
    let g = report_graph();
    assert_eq!(
        parse_operator(" STOP \n", &g),
        Ok(OperatorInput::Command(OperatorCommand::Stop))
    );
    assert_eq!(
        parse_operator("resume", &g),
        Ok(OperatorInput::Command(OperatorCommand::Resume))
    );
    assert_eq!(
        parse_operator("abort", &g),
        Ok(OperatorInput::Command(OperatorCommand::Abort))
    );
    assert_eq!(parse_operator("status", &g), Ok(OperatorInput::Status));
    assert_eq!(
        parse_operator("explode", &g),
        Err(
            "unknown operator command `explode` (stop, resume, abort, report, status, help)".into()
        )
    );
    assert_eq!(
        parse_operator("stop now", &g),
        Err(
            "unknown operator command `stop now` (stop, resume, abort, report, status, help)"
                .into()
        )
    );
}

#[test]
fn report_lines_name_an_edge_by_its_nodes_or_its_index() {
    let g = report_graph();
    let observe = |edge: u16, traversable: bool| {
        Ok(OperatorInput::Command(OperatorCommand::Observe {
            edge: shared_msgs::EdgeId(edge),
            traversable,
        }))
    };
    for (line, want) in [
        ("report A B blocked", observe(0, false)),
        ("report B A open", observe(0, true)),
        ("  Report  A-B  Blocked \r", observe(0, false)),
        ("REPORT a-b BLOCKED", observe(0, false)),
        ("report e3 open", observe(3, true)),
        ("report E03 blocked", observe(3, false)),
        ("report e1 open", observe(1, true)),
        // A name with a `-` in it: the one split into two node names.
        ("report North-Gate-Depot blocked", observe(4, false)),
        ("report Depot-North-Gate open", observe(4, true)),
        ("report north-gate depot blocked", observe(4, false)),
        // An exact name first, then the one name equal ignoring case.
        ("report pad A blocked", observe(5, false)),
        ("report A-pad open", observe(5, true)),
    ] {
        assert_eq!(parse_operator(line, &g), want, "{line:?}");
    }
    for (line, needles) in [
        ("report", &["report A B blocked|open", "e<N>"][..]),
        ("report blocked", &["name the edge"][..]),
        ("report A B", &["`B`", "blocked", "open"][..]),
        ("report A B closed", &["`closed`", "blocked", "open"][..]),
        ("report A Q blocked", &["unknown node `Q`"][..]),
        ("report Q-A blocked", &["unknown node `Q`"][..]),
        ("report A-Q blocked", &["unknown node `Q`"][..]),
        ("report North open", &["unknown node `North`"][..]),
        ("report Depot open", &["`Depot` is one node"][..]),
        ("report North-Gate open", &["`North-Gate` is one node"][..]),
        (
            "report A Depot blocked",
            &["no edge between `A` and `Depot`"][..],
        ),
        ("report A A blocked", &["no edge between `A` and `A`"][..]),
        ("report B C open", &["2 edges", "e1, e2", "index"][..]),
        ("report C-B open", &["e1, e2"][..]),
        ("report e6 open", &["no edge e6", "e0 to e5"][..]),
        ("report e99999999999999999999 open", &["no edge e9999"][..]),
        ("report e+3 open", &["unknown node `e+3`"][..]),
        ("report A B C blocked", &["too many words"][..]),
        (
            "report PAD A blocked",
            &["no edge between `PAD` and `A`"][..],
        ),
        (
            "report Pad A blocked",
            &["`Pad` names more than one node"][..],
        ),
    ] {
        let e = parse_operator(line, &g).unwrap_err();
        assert!(e.starts_with("report: "), "{line:?}: {e}");
        for n in needles {
            assert!(e.contains(n), "{line:?}: `{n}` missing from {e}");
        }
    }
    // A graph without edges says so.
    let empty = base_core::graph::Graph::default();
    let e = parse_operator("report e0 open", &empty).unwrap_err();
    assert!(e.contains("no edges"), "{e}");
}

#[test]
fn run_help_documents_the_operator_commands() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_base_daemon"))
        .args(["run", "--help"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    for word in [
        "stop",
        "resume",
        "abort",
        "report A B blocked|open",
        "e<N>",
        "--control",
        "--journal",
        "--journal-truncate-corrupt",
        "--key-dir",
        "serial:",
        "udp:",
    ] {
        assert!(text.contains(word), "`{word}` missing from --help:\n{text}");
    }
}

fn block_on<F: std::future::Future>(f: F) -> F::Output {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
        .block_on(f)
}

/// All lines of `input`, read through a buffer of `chunk` bytes with a line limit of `limit`.
fn lines_of(input: &[u8], chunk: usize, limit: usize) -> Vec<Line> {
    block_on(async {
        let mut r = LineReader::new(tokio::io::BufReader::with_capacity(chunk, input), limit);
        let mut out = Vec::new();
        while let Some(l) = r.next_line().await.unwrap() {
            out.push(l);
        }
        out
    })
}

#[test]
fn the_line_reader_caps_lines_at_every_chunk_size() {
    let text = |s: &str| Line::Text(s.to_string());
    for chunk in [1, 2, 3, 5, 64] {
        assert_eq!(
            // 7 bytes (a `\r` before the newline counts) pass, 8 do not.
            lines_of(b"stop\nabcdefgh\nresume\r\n\nabcdefg\nstatus", chunk, 7),
            [
                text("stop"),
                Line::TooLong,
                text("resume"),
                text(""),
                text("abcdefg"),
                text("status"),
            ],
            "chunk {chunk}"
        );
        // An over-long last line without a newline is reported once, then EOF.
        assert_eq!(
            lines_of(b"help\nxxxxxxxxxxxxxxxx", chunk, 6),
            [text("help"), Line::TooLong],
            "chunk {chunk}"
        );
        // Invalid UTF-8 is a line like any other (then refused by the parser).
        assert_eq!(
            lines_of(b"\xff\xfe\nstop\n", chunk, 6),
            [text("\u{fffd}\u{fffd}"), text("stop")],
            "chunk {chunk}"
        );
    }
}

#[test]
fn the_gate_refuses_stop_and_resume_when_the_queue_is_full_but_waits_for_abort() {
    block_on(async {
        let (tx, mut rx) = tokio::sync::mpsc::channel(1);
        let gate = OperatorGate::new(tx, Vec::new(), std::sync::Arc::new(report_graph()));
        gate.submit(OperatorCommand::Stop).await.unwrap();
        let busy = gate.submit(OperatorCommand::Resume).await.unwrap_err();
        assert_eq!(busy, SubmitError::QueueFull);
        assert!(busy.to_string().starts_with("busy"), "{busy}");
        // Abort waits for room instead of being refused.
        let abort = tokio::spawn({
            let gate = gate.clone();
            async move { gate.submit(OperatorCommand::Abort).await }
        });
        assert_eq!(rx.recv().await, Some(OperatorCommand::Stop));
        abort.await.unwrap().unwrap();
        assert_eq!(rx.recv().await, Some(OperatorCommand::Abort));
        drop(rx);
        assert_eq!(
            gate.submit(OperatorCommand::Stop).await,
            Err(SubmitError::MissionOver)
        );
    });
}

#[test]
fn the_gate_refuses_stop_and_resume_while_a_link_is_backed_up() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicUsize, Ordering};
    block_on(async {
        let (tx, mut rx) = tokio::sync::mpsc::channel(4);
        let links = vec![Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0))];
        let gate = OperatorGate::new(tx, links.clone(), Arc::new(report_graph()));
        links[1].store(LINK_SEND_QUEUE, Ordering::Relaxed);
        assert_eq!(
            gate.submit(OperatorCommand::Stop).await,
            Err(SubmitError::LinkBacklog {
                link: 2,
                queued: LINK_SEND_QUEUE
            })
        );
        let report = OperatorCommand::Observe {
            edge: shared_msgs::EdgeId(0),
            traversable: false,
        };
        assert_eq!(
            gate.submit(report).await,
            Err(SubmitError::LinkBacklog {
                link: 2,
                queued: LINK_SEND_QUEUE
            }),
            "a report is refused as stop and resume are"
        );
        gate.submit(OperatorCommand::Abort).await.unwrap();
        links[1].store(LINK_SEND_QUEUE - 1, Ordering::Relaxed);
        gate.submit(OperatorCommand::Stop).await.unwrap();
        assert_eq!(rx.recv().await, Some(OperatorCommand::Abort));
        assert_eq!(rx.recv().await, Some(OperatorCommand::Stop));
    });
}
