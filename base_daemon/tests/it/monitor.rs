//! The operator's model (`base_core::monitor`) fed by a whole harness mission:
//! what the console and the recordings show must follow what the station did.

use base_core::belief::{Belief, EdgeState};
use base_core::monitor::{
    EVENT_QUEUE, Level, Monitor, MonitorEvent, Source, TRACK_POINTS, TRACK_STEP_M,
};
use base_core::planner::baseline::Baseline;
use base_core::station::{Input, Output};
use shared_msgs::{Enu, EstimatorHealth, Message, PrimitiveKind, Telemetry};

use crate::support::exec::Weather;
use crate::support::fig7_mission;
use crate::support::harness::{Harness, sim_config};

fn telemetry(x: f32, y: f32) -> Telemetry {
    Telemetry {
        pos: Enu { e: x, n: y },
        heading: 0.5,
        speed_mps: 1.5,
        primitive: PrimitiveKind::Navigate,
        command: None,
        path_index: 1,
        health: EstimatorHealth::Degraded,
    }
}

/// Runs fig7 with edge 2 blocked, feeding every output and a view after each step.
fn monitored_run() -> (Harness, Monitor, Vec<MonitorEvent>) {
    let m = fig7_mission();
    let w = Weather::with_blocked(&m.graph, &[2]);
    let mut monitor = Monitor::new(&m);
    monitor.enable_events();
    let mut h = Harness::new(m, Box::new(Baseline), w, sim_config());
    let mut seen = 0;
    let mut events = Vec::new();
    for step in 0..1000 {
        if h.coord().is_complete() {
            break;
        }
        h.input(0, Input::Telemetry(telemetry(step as f32 * 3.0, 0.0)));
        let more = h.step();
        for o in &h.actions[seen..] {
            monitor.handle_output(h.now, o);
            // The command shown is the one just sent, until its result.
            if let Output::Sent {
                agent,
                message: Message::MacroAction(a),
            } = o
            {
                let snap = monitor.snapshot();
                let r = &snap.robots[(agent.0 - 1) as usize];
                assert_eq!(r.command.as_ref().map(|c| c.id), Some(a.command.0));
            }
        }
        seen = h.actions.len();
        monitor.handle_view(h.now, h.station.view(h.now), h.coord().belief());
        while let Some(e) = monitor.poll_event() {
            events.push(e);
        }
        if !more {
            break;
        }
    }
    assert!(h.coord().is_complete());
    (h, monitor, events)
}

#[test]
fn the_monitor_follows_a_whole_mission() {
    let (h, monitor, events) = monitored_run();
    let snap = monitor.snapshot();
    assert_eq!(snap.team.phase, "complete");
    assert!(snap.team.complete);

    // Every observation of every result is a sense record, in order, named.
    let observed: Vec<(String, u16, bool)> = h
        .actions
        .iter()
        .filter_map(|o| match o {
            Output::Received {
                agent,
                message: Message::MacroResult(r),
            } => Some((monitor.name(*agent), r.observations.clone())),
            _ => None,
        })
        .flat_map(|(n, obs)| {
            obs.into_iter()
                .map(move |o| (n.clone(), o.edge.0, o.traversable))
        })
        .collect();
    assert!(
        !observed.is_empty(),
        "fig7 with a blocked edge senses something"
    );
    let sensed: Vec<(String, u16, bool)> = events
        .iter()
        .filter_map(|e| match e {
            MonitorEvent::Sensed(s) => Some((s.robot.clone(), s.edge, s.traversable)),
            _ => None,
        })
        .collect();
    assert_eq!(sensed, observed);
    assert_eq!(snap.sensed.len(), observed.len());

    // Edge states are the coordinator's belief; the sensed ones name the robot.
    let belief = h.coord().belief();
    for (i, e) in snap.edges.iter().enumerate() {
        let want = match belief.state(shared_msgs::EdgeId(i as u16)) {
            EdgeState::Open => "open",
            EdgeState::Blocked => "blocked",
            EdgeState::Unknown => "unknown",
        };
        assert_eq!(e.state, want, "edge {i}");
        if let Some((robot, _, _)) = observed.iter().find(|(_, edge, _)| *edge == i as u16) {
            assert_eq!(e.source, Source::Robot, "edge {i}");
            assert_eq!(e.by.as_deref(), Some(robot.as_str()));
            assert!(e.t_ms.is_some());
        }
    }
    assert_eq!(snap.edges[2].state, "blocked");

    // The log is numbered from 1 without gaps and tells of the plans.
    let log: Vec<_> = events
        .iter()
        .filter_map(|e| match e {
            MonitorEvent::Log(l) => Some(l.clone()),
            _ => None,
        })
        .collect();
    for (i, l) in log.iter().enumerate() {
        assert_eq!(l.seq, i as u64 + 1);
    }
    assert!(log.iter().any(|l| l.text.contains("replanned")));
    assert!(log.iter().any(|l| l.text.contains("finished: at goal")));
    assert_eq!(snap.log.last(), log.last());
    let plans = events
        .iter()
        .filter(|e| matches!(e, MonitorEvent::Planned(_)))
        .count();
    let replans = h
        .actions
        .iter()
        .filter(|o| matches!(o, Output::Replanned { .. }))
        .count();
    assert_eq!(plans, replans);
    assert!(plans >= 2);

    // Robot 0 reported telemetry: pose, health, a track spaced by the step.
    let r0 = &snap.robots[0];
    let pose = r0.pose.expect("pose from telemetry");
    assert_eq!(r0.health, Some("degraded"));
    assert!((pose.heading_rad - 0.5).abs() < 1e-6);
    assert!(r0.track.len() >= 2);
    for w in r0.track.windows(2) {
        assert!((w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) >= TRACK_STEP_M);
        assert!(w[1][2] >= w[0][2]);
    }
    assert!(r0.command.is_none(), "finished robots have no command");
    assert!(snap.robots[1].pose.is_none(), "robot 1 sent no telemetry");

    let json = serde_json::to_value(&snap).unwrap();
    for key in ["t_ms", "team", "robots", "edges", "sensed", "log"] {
        assert!(json.get(key).is_some(), "snapshot JSON lacks {key}");
    }
    let map = serde_json::to_value(monitor.map()).unwrap();
    assert_eq!(map["edges"].as_array().unwrap().len(), h.graph.edges.len());
    assert_eq!(map["robots"][0]["name"], "jackal");
}

#[test]
fn tracks_and_queues_stay_bounded() {
    let m = fig7_mission();
    let mut monitor = Monitor::new(&m);
    monitor.enable_events();
    let mut h = Harness::new(
        m.clone(),
        Box::new(Baseline),
        Weather::all_open(&m.graph),
        sim_config(),
    );
    for i in 0..(TRACK_POINTS * 3) {
        h.input(0, Input::Telemetry(telemetry(i as f32 * 2.5, 0.0)));
        monitor.handle_view(i as u64, h.station.view(i as u64), h.coord().belief());
    }
    let track = &monitor.snapshot().robots[0].track;
    assert!(track.len() <= TRACK_POINTS);
    assert!(track.len() > TRACK_POINTS / 4);
    assert_eq!(track[0][0], 0.0, "the first point is kept");
    let last = track.last().unwrap();
    assert!(
        last[0] >= (TRACK_POINTS * 3 - 2) as f64 * 2.5,
        "the newest point is kept"
    );

    while monitor.poll_event().is_some() {}
    for i in 0..(EVENT_QUEUE + 10) {
        monitor.handle_note(i as u64, Level::Info, format!("note {i}"));
    }
    let snap = monitor.snapshot();
    assert_eq!(snap.events_dropped, 10);
    assert!(snap.log.len() <= base_core::monitor::SNAPSHOT_LOG);
    assert_eq!(
        snap.log.last().unwrap().text,
        format!("note {}", EVENT_QUEUE + 9)
    );
    let mut n = 0;
    let mut first = None;
    while let Some(e) = monitor.poll_event() {
        if let MonitorEvent::Log(l) = e {
            first.get_or_insert(l.text);
        }
        n += 1;
    }
    assert_eq!(n, EVENT_QUEUE);
    assert_eq!(
        first.as_deref(),
        Some("note 10"),
        "the oldest events go first"
    );
}

#[test]
fn an_edge_settled_without_a_result_is_the_operators() {
    let m = fig7_mission();
    let mut monitor = Monitor::new(&m);
    let h = Harness::new(
        m.clone(),
        Box::new(Baseline),
        Weather::all_open(&m.graph),
        sim_config(),
    );
    let mut belief = Belief::prior(&m.graph);
    let e = (0..m.graph.edges.len())
        .find(|i| belief.state(shared_msgs::EdgeId(*i as u16)) == EdgeState::Unknown)
        .unwrap();
    assert!(belief.observe(shared_msgs::EdgeId(e as u16), false));
    monitor.handle_view(42, h.station.view(42), &belief);
    let v = &monitor.snapshot().edges[e];
    assert_eq!(
        (v.state, v.source, v.t_ms),
        ("blocked", Source::Operator, Some(42))
    );
    assert!(v.by.is_none());
}

#[test]
fn an_operator_report_is_shown_as_the_operators() {
    let m = fig7_mission();
    let mut monitor = Monitor::new(&m);
    let mut h = Harness::new(
        m.clone(),
        Box::new(Baseline),
        Weather::all_open(&m.graph),
        sim_config(),
    );
    let e = (0..m.graph.edges.len())
        .find(|i| h.coord().belief().state(shared_msgs::EdgeId(*i as u16)) == EdgeState::Unknown)
        .unwrap();
    let seen = h.actions.len();
    h.now = 7_000;
    h.operator(base_core::coordinator::OperatorCommand::Observe {
        edge: shared_msgs::EdgeId(e as u16),
        traversable: false,
    });
    for o in &h.actions[seen..] {
        monitor.handle_output(h.now, o);
    }
    monitor.handle_view(h.now, h.station.view(h.now), h.coord().belief());
    let snap = monitor.snapshot();
    let v = &snap.edges[e];
    assert_eq!((v.state, v.source), ("blocked", Source::Operator));
    assert_eq!((v.by.as_deref(), v.t_ms), (Some("operator"), Some(7_000)));
    assert!(
        snap.log
            .iter()
            .any(|l| l.text.contains("operator report: edge") && l.level == Level::Warn)
    );
}
