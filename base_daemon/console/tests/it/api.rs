//! The page, the map, the state and the command endpoint.

use base_console::MAX_BODY;
use base_core::coordinator::OperatorCommand;
use hyper::StatusCode;
use tokio::sync::mpsc::error::TryRecvError;

use crate::support::*;

#[tokio::test]
async fn the_page_is_served_whole_and_loads_nothing_from_elsewhere() {
    let live = Live::start(None);
    let a = get(&live.url("/")).await;
    assert_eq!(a.status, StatusCode::OK);
    assert!(
        a.headers["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/html")
    );
    let csp = a.headers["content-security-policy"].to_str().unwrap();
    assert!(csp.contains("default-src 'none'"), "{csp}");
    assert_eq!(a.headers["referrer-policy"], "no-referrer");
    // Script and style are embedded: no placeholders left, no external references.
    assert!(!a.body.contains("/*CSS*/") && !a.body.contains("/*JS*/"));
    assert!(a.body.contains("new EventSource("), "the script is inline");
    assert!(a.body.contains("#status"), "the style is inline");
    for bad in ["http://", "https://", "<link", " src=", "@import", "url("] {
        assert!(
            !a.body
                .replace("http://www.w3.org/2000/svg", "")
                .contains(bad),
            "the page references something outside: {bad}"
        );
    }
    for id in [
        "id=\"map\"",
        "id=\"team\"",
        "id=\"status\"",
        "id=\"conn\"",
        "id=\"btn-stop\"",
        "id=\"btn-resume\"",
        "id=\"btn-abort\"",
        "id=\"report-edge\"",
        "id=\"report-state\"",
        "id=\"btn-report\"",
        "id=\"cmd-result\"",
        "id=\"fig-makespan\"",
        "id=\"fig-decision\"",
        "id=\"sensed\"",
        "id=\"log\"",
    ] {
        assert!(a.body.contains(id), "the page has {id}");
    }
}

#[tokio::test]
async fn map_and_state_are_the_monitor_types_as_json() {
    let mut live = Live::start(None);
    let m = mission();

    // Before the first snapshot: a clear 503.
    let a = get(&live.url("/api/state")).await;
    assert_eq!(a.status, StatusCode::SERVICE_UNAVAILABLE);
    assert!(a.error().contains("no snapshot yet"), "{}", a.body);

    let map = get(&live.url("/api/map")).await;
    assert_eq!(map.status, StatusCode::OK);
    assert_eq!(map.headers["content-type"], "application/json");
    let map = map.json();
    assert_eq!(map["mission"], "fig1");
    assert_eq!(map["nodes"].as_array().unwrap().len(), m.graph.nodes.len());
    let edges = map["edges"].as_array().unwrap();
    assert_eq!(edges.len(), m.graph.edges.len());
    let shortcut = edges
        .iter()
        .find(|e| e["p_blocked"].as_f64() == Some(0.6))
        .expect("fig1's uncertain shortcut");
    assert!(shortcut["name"].as_str().unwrap().contains('-'));
    assert!(shortcut["polyline"].as_array().unwrap().len() >= 2);
    assert!(shortcut["lonlat"][0].as_array().unwrap().len() == 2);
    let robots: Vec<&str> = map["robots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(robots, ["jackal", "husky"]);

    let t = live.step();
    let s = get(&live.url("/api/state")).await;
    assert_eq!(s.status, StatusCode::OK);
    let s = s.json();
    assert_eq!(s["t_ms"], t);
    for k in [
        "epoch",
        "phase",
        "stopped",
        "expected_makespan_s",
        "decision_ms",
    ] {
        assert!(s["team"].get(k).is_some(), "team.{k} in {}", s["team"]);
    }
    assert_eq!(s["robots"].as_array().unwrap().len(), 2);
    assert_eq!(s["robots"][0]["name"], "jackal");
    for k in [
        "phase", "pose", "link", "health", "track", "command", "eta_s",
    ] {
        assert!(s["robots"][0].get(k).is_some(), "robot.{k}");
    }
    assert!(s["robots"][0]["link"].get("srtt_ms").is_some());
    assert_eq!(s["edges"].as_array().unwrap().len(), m.graph.edges.len());
    assert!(s["log"].is_array() && s["sensed"].is_array());
    // The state is the same bytes the stream carries: the next step changes it.
    let t2 = live.step();
    assert_eq!(get(&live.url("/api/state")).await.json()["t_ms"], t2);
}

#[tokio::test]
async fn a_command_reaches_the_driver_and_its_answer_comes_back() {
    let mut live = Live::start(None);
    let url = live.url("/api/command");
    let req = tokio::spawn({
        let url = url.clone();
        async move { post(&url, r#"{"command":"stop"}"#, &[]).await }
    });
    let c = tokio::time::timeout(WAIT, live.console.commands().recv())
        .await
        .expect("the command arrives")
        .expect("channel open");
    assert_eq!(c.command, OperatorCommand::Stop);
    assert!(c.peer.ip().is_loopback());
    c.answer(Ok(()));
    let a = req.await.unwrap();
    assert_eq!(a.status, StatusCode::OK, "{}", a.body);
    assert_eq!(a.json(), serde_json::json!({"ok": true}));

    // The driver's refusal is the browser's error.
    let req = tokio::spawn(async move { post(&url, r#"{"command":"resume"}"#, &[]).await });
    let c = live.console.commands().recv().await.unwrap();
    assert_eq!(c.command, OperatorCommand::Resume);
    c.answer(Err("busy: try again".into()));
    let a = req.await.unwrap();
    assert_eq!(a.status, StatusCode::CONFLICT);
    assert_eq!(a.error(), "busy: try again");
}

#[tokio::test]
async fn an_abort_is_delivered_too() {
    let mut live = Live::start(None);
    let url = live.url("/api/command");
    let req = tokio::spawn(async move { post(&url, r#"{ "command" : "abort" }"#, &[]).await });
    let c = live.console.commands().recv().await.unwrap();
    assert_eq!(c.command, OperatorCommand::Abort);
    c.answer(Ok(()));
    assert_eq!(req.await.unwrap().status, StatusCode::OK);
}

/// Posts `body`, expects it to reach the driver as `want`, answers ok.
async fn delivered(live: &mut Live, body: &str) -> OperatorCommand {
    let url = live.url("/api/command");
    let body = body.to_string();
    let req = tokio::spawn(async move { post(&url, &body, &[]).await });
    let c = tokio::time::timeout(WAIT, live.console.commands().recv())
        .await
        .expect("the command arrives")
        .unwrap();
    let command = c.command;
    c.answer(Ok(()));
    let a = req.await.unwrap();
    assert_eq!(a.status, StatusCode::OK, "{}", a.body);
    command
}

#[tokio::test]
async fn an_edge_report_names_the_edge_by_its_nodes_or_its_index() {
    let mut live = Live::start(None);
    let m = mission();
    let shortcut = m
        .graph
        .edges
        .iter()
        .position(|e| e.p_blocked == 0.6)
        .unwrap();
    let want = |traversable| OperatorCommand::Observe {
        edge: shared_msgs::EdgeId(shortcut as u16),
        traversable,
    };
    for (body, w) in [
        (
            r#"{"command":"report","edge":"N1-N2","state":"blocked"}"#,
            want(false),
        ),
        (
            r#"{"command":"report","edge":"N2-N1","state":"open"}"#,
            want(true),
        ),
        (
            r#"{"command":"report","edge":"n2 n1","state":"open"}"#,
            want(true),
        ),
        (
            &format!(r#"{{"command":"report","edge":{shortcut},"state":"blocked"}}"#),
            want(false),
        ),
        (
            &format!(r#"{{"state":"open","edge":"e{shortcut}","command":"report"}}"#),
            want(true),
        ),
    ] {
        assert_eq!(delivered(&mut live, body).await, w, "{body}");
    }
    let n = m.graph.edges.len();
    let url = live.url("/api/command");
    for (body, msg) in [
        (
            r#"{"command":"report","edge":"N1-Q9","state":"blocked"}"#,
            "unknown node `Q9`".to_string(),
        ),
        (
            r#"{"command":"report","edge":"SJ-GH","state":"blocked"}"#,
            "no edge between `SJ` and `GH`".into(),
        ),
        (
            r#"{"command":"report","edge":"N1","state":"blocked"}"#,
            "`N1` is one node".into(),
        ),
        (
            &format!(r#"{{"command":"report","edge":{n},"state":"blocked"}}"#),
            format!(
                "no edge e{n} in the mission graph (its edges are e0 to e{})",
                n - 1
            ),
        ),
        (
            r#"{"command":"report","edge":-1,"state":"blocked"}"#,
            "a whole number".into(),
        ),
        (
            r#"{"command":"report","edge":"N1-N2","state":"closed"}"#,
            "not \"closed\"".into(),
        ),
        (
            r#"{"command":"report","edge":"N1-N2"}"#,
            "needs a `state`".into(),
        ),
        (
            r#"{"command":"report","state":"open"}"#,
            "needs an `edge`".into(),
        ),
    ] {
        let a = post(&url, body, &[]).await;
        assert_eq!(a.status, StatusCode::BAD_REQUEST, "{body}: {}", a.body);
        assert!(a.error().contains(&msg), "{body}: {}", a.body);
    }
    assert!(matches!(
        live.console.commands().try_recv(),
        Err(TryRecvError::Empty)
    ));
}

#[tokio::test]
async fn bad_commands_get_a_clear_error_and_never_reach_the_driver() {
    let mut live = Live::start(None);
    let url = live.url("/api/command");
    let cases: &[(&str, StatusCode, &str)] = &[
        (r#"{"command":"#, StatusCode::BAD_REQUEST, "bad JSON"),
        ("not json at all", StatusCode::BAD_REQUEST, "bad JSON"),
        (r#"["stop"]"#, StatusCode::BAD_REQUEST, "bad JSON"),
        (r#"{}"#, StatusCode::BAD_REQUEST, "missing field `command`"),
        (
            r#"{"command":"explode"}"#,
            StatusCode::BAD_REQUEST,
            "unknown command `explode`",
        ),
        (
            r#"{"command":"stop","please":true}"#,
            StatusCode::BAD_REQUEST,
            "unknown field `please`",
        ),
        (
            r#"{"command":"stop","edge":"N1-N2"}"#,
            StatusCode::BAD_REQUEST,
            "takes no `edge`",
        ),
    ];
    for (body, status, msg) in cases {
        let a = post(&url, body, &[]).await;
        assert_eq!(a.status, *status, "{body}: {}", a.body);
        assert!(a.error().contains(msg), "{body}: {}", a.body);
    }

    let big = format!(r#"{{"command":"stop","x":"{}"}}"#, "a".repeat(MAX_BODY));
    let a = post(&url, &big, &[]).await;
    assert_eq!(a.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert!(a.error().contains(&MAX_BODY.to_string()), "{}", a.body);

    let a = send(
        hyper::Request::post(&url)
            .header("content-type", "text/plain")
            .body(http_body_util::Full::new(hyper::body::Bytes::from(
                r#"{"command":"stop"}"#,
            )))
            .unwrap(),
    )
    .await;
    assert_eq!(a.status, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    assert!(a.error().contains("application/json"), "{}", a.body);

    let a = get(&url).await;
    assert_eq!(a.status, StatusCode::METHOD_NOT_ALLOWED);
    assert!(a.error().contains("POST"), "{}", a.body);
    let a = get(&live.url("/api/nothing")).await;
    assert_eq!(a.status, StatusCode::NOT_FOUND);
    assert!(a.error().contains("/api/nothing"), "{}", a.body);

    // A page of another site cannot command (a browser names its origin).
    let a = post(
        &url,
        r#"{"command":"stop"}"#,
        &[("origin", "http://evil.example")],
    )
    .await;
    assert_eq!(a.status, StatusCode::FORBIDDEN);
    assert!(a.error().contains("another origin"), "{}", a.body);
    // Nor a request for another host name (DNS rebinding) of a console without tokens.
    let a = get_with(&live.url("/api/map"), &[("host", "evil.example")]).await;
    assert_eq!(a.status, StatusCode::FORBIDDEN);
    assert!(a.error().contains("evil.example"), "{}", a.body);

    assert!(matches!(
        live.console.commands().try_recv(),
        Err(TryRecvError::Empty)
    ));
}

#[test]
fn a_synchronous_driver_runs_the_console_on_its_own_thread() {
    let m = mission();
    let config = base_console::ConsoleConfig::new(loopback(), None).unwrap();
    // No runtime here: start refuses, spawn brings its own.
    let err = base_console::Console::start(config.clone(), &m).unwrap_err();
    assert!(err.to_string().contains("Console::spawn"), "{err}");
    let (console, sink) = base_console::Console::spawn(config, &m).unwrap();
    let mut live = Live::around(console, sink, m);
    let t = live.step();
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let state_url = live.url("/api/state");
    let cmd_url = live.url("/api/command");
    let s = rt.block_on(async { get(&state_url).await.json() });
    assert_eq!(s["t_ms"], t);
    // A command posted from another thread; the driver polls once per tick.
    let poster = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async { post(&cmd_url, r#"{"command":"stop"}"#, &[]).await })
    });
    let until = std::time::Instant::now() + WAIT;
    let c = loop {
        if let Ok(c) = live.console.commands().try_recv() {
            break c;
        }
        assert!(std::time::Instant::now() < until, "no command");
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    assert_eq!(c.command, OperatorCommand::Stop);
    c.answer(Ok(()));
    assert_eq!(poster.join().unwrap().status, StatusCode::OK);
}
