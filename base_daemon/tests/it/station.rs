//! The base station as every driver sees it: effects in order (journal before
//! send), plans as an effect with agent inputs held while one is out, and real
//! link sessions end to end (handshake, Hello, Welcome, commands, a wrong key).

use base_core::coordinator::{Coordinator, CoordinatorConfig, Record};
use base_core::plan::TeamPlanner;
use base_core::planner::baseline::Baseline;
use base_core::station::{BaseLink, Input, LinkNote, Output, Station};
use shared_msgs::frame::LinkKey;
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::session::{Event, LINK_WINDOW, Session, SessionConfig};
use shared_msgs::{
    AgentId, CommandId, Enu, EstimatorHealth, MacroResult, Message, NodeId, Outcome,
    PROTOCOL_VERSION, PrimitiveKind, Telemetry, VehicleClass,
};

use crate::support::exec::Weather;
use crate::support::fig7_mission;
use crate::support::harness::{Harness, MAX_OUTPUTS_PER_PUMP, hello, sim_config};

const JACKAL: AgentId = AgentId(1);
const HUSKY: AgentId = AgentId(2);

fn stray_result(command: u32) -> MacroResult {
    MacroResult {
        command: CommandId(command),
        epoch: shared_msgs::Epoch(1),
        outcome: Outcome::Succeeded,
        final_node: NodeId(0),
        observations: heapless::Vec::new(),
        elapsed_ms: 1,
        waited_ms: 0,
        distance_dm: 0,
        failure: None,
    }
}

#[test]
fn every_command_is_journaled_before_it_is_sent() {
    let m = fig7_mission();
    let w = Weather::with_blocked(&m.graph, &[2]);
    let mut h = Harness::new(m, Box::new(Baseline), w, sim_config());
    assert!(h.run(1000));
    let mut journaled = std::collections::HashSet::new();
    let mut sent = 0;
    for o in &h.actions {
        match o {
            Output::Journal(Record::Plan { commands, .. }) => {
                journaled.extend(commands.iter().map(|(_, a)| a.command));
            }
            Output::Sent {
                message: Message::MacroAction(a),
                ..
            } => {
                assert!(
                    journaled.contains(&a.command),
                    "{:?} sent unjournaled",
                    a.command
                );
                sent += 1;
            }
            _ => {}
        }
    }
    assert!(sent >= 4, "{sent} commands");
}

#[test]
fn inputs_wait_while_a_plan_is_out_and_reach_the_coordinator_after_the_answer() {
    let coord = Coordinator::new(fig7_mission(), "baseline", sim_config(), 0);
    let mut station: Station = Station::new(coord, Vec::new());
    let mut job = None;
    while let Some(o) = station.poll_output() {
        if let Output::Plan(j) = o {
            job = Some(j);
        }
    }
    let job = job.expect("the first plan is asked for at once");
    assert!(station.coordinator().is_planning());
    // A result naming no outstanding command arrives while the plan is out.
    station.handle_input(5, HUSKY, Input::Result(stray_result(999)));
    let during: Vec<Output> = std::iter::from_fn(|| station.poll_output()).collect();
    assert!(
        during
            .iter()
            .any(|o| matches!(o, Output::Received { agent: HUSKY, .. })),
        "{during:?}"
    );
    assert_eq!(
        station.coordinator().stale_results(),
        0,
        "held, not delivered"
    );
    // Telemetry is not held: the console sees it at once.
    let t = Telemetry {
        pos: Enu::new(3.0, 4.0),
        heading: 0.5,
        speed_mps: 1.0,
        primitive: PrimitiveKind::Navigate,
        command: None,
        path_index: 1,
        health: EstimatorHealth::Ok,
    };
    station.handle_input(5, HUSKY, Input::Telemetry(t));
    let view = station.view(5);
    assert!(view.planning);
    assert_eq!(view.team.agents[1].telemetry, Some(t));
    assert_eq!(
        station.poll_timeout(),
        None,
        "coordinator timeouts wait too"
    );
    let outcome = job.run(&mut Baseline);
    station.handle_plan(6, job.ticket, outcome).unwrap();
    assert_eq!(station.coordinator().epoch().0, 1);
    assert_eq!(
        station.coordinator().stale_results(),
        1,
        "delivered after the plan"
    );
    // The same ticket again is refused, and says so.
    let again = station.handle_plan(7, job.ticket, job.run(&mut Baseline));
    assert!(again.unwrap_err().to_string().contains("was not asked for"));
}

#[test]
fn an_operator_stop_overtakes_a_plan_in_flight() {
    let coord = Coordinator::new(fig7_mission(), "baseline", sim_config(), 0);
    let mut station: Station = Station::new(coord, Vec::new());
    let job = std::iter::from_fn(|| station.poll_output())
        .find_map(|o| match o {
            Output::Plan(j) => Some(j),
            _ => None,
        })
        .unwrap();
    station
        .handle_operator(1, base_core::coordinator::OperatorCommand::Stop)
        .unwrap();
    let outcome = job.run(&mut Baseline);
    station.handle_plan(2, job.ticket, outcome).unwrap();
    let after: Vec<Output> = std::iter::from_fn(|| station.poll_output()).collect();
    assert!(
        !after
            .iter()
            .any(|o| matches!(o, Output::Plan(_) | Output::Replanned { .. })),
        "a stopped mission neither uses the stale plan nor asks again: {after:?}"
    );
    assert_eq!(station.coordinator().epoch().0, 0);
}

/// An agent's end of a real link.
struct FakeAgent {
    id: AgentId,
    session: Session<LINK_WINDOW>,
    hello_sent: bool,
    inbox: Vec<Message>,
}

fn run_linked(
    agent_keys: [[u8; 32]; 2],
    base_keys: [[u8; 32]; 2],
) -> (Vec<FakeAgent>, Vec<Output>) {
    let config = CoordinatorConfig {
        link_timeout_ms: 60_000,
        ..CoordinatorConfig::default()
    };
    let coord = Coordinator::new(fig7_mission(), "baseline", config, 0);
    let links = [JACKAL, HUSKY]
        .iter()
        .zip(base_keys)
        .map(|(id, k)| BaseLink::new(*id, LinkKey::new(k), [id.0; 32], 1, 0))
        .collect();
    let mut station: Station = Station::new(coord, links);
    let mut agents: Vec<FakeAgent> = [JACKAL, HUSKY]
        .iter()
        .zip(agent_keys)
        .map(|(id, k)| FakeAgent {
            id: *id,
            session: Session::new(
                SessionConfig::new(*id, AgentId::BASE),
                LinkKey::new(k),
                [0x40 + id.0; 32],
                0,
            ),
            hello_sent: false,
            inbox: Vec::new(),
        })
        .collect();
    let mut planner: Box<dyn TeamPlanner> = Box::new(Baseline);
    let mut outputs = Vec::new();
    let mut buf = [0u8; MAX_WIRE_FRAME];
    for t in (0..8_000u64).step_by(10) {
        for a in agents.iter_mut() {
            a.session.handle_timeout(t);
            if a.session.is_established() && !a.hello_sent {
                let mut h = hello(a.id, None);
                h.vehicle = VehicleClass::Other;
                assert_eq!(h.protocol_version, PROTOCOL_VERSION);
                a.session.send(t, Message::Hello(h)).unwrap();
                a.hello_sent = true;
            }
            while let Some(n) = a.session.poll_transmit(t, &mut buf) {
                station.handle_bytes(t, a.id, &buf[..n]).unwrap();
            }
        }
        station.poll(t);
        let mut polled = 0;
        while let Some(o) = station.poll_output() {
            polled += 1;
            assert!(
                polled <= MAX_OUTPUTS_PER_PUMP,
                "the station never settles at {t} ms (last: {o:?})"
            );
            if let Output::Plan(job) = &o {
                let outcome = job.run(planner.as_mut());
                station.handle_plan(t, job.ticket, outcome).unwrap();
            }
            outputs.push(o);
        }
        for a in agents.iter_mut() {
            while let Some((n, _)) = station.poll_transmit(t, a.id, &mut buf) {
                a.session.handle_bytes(t, &buf[..n]);
            }
            while let Some(ev) = a.session.poll_event() {
                if let Event::Message(m) = ev {
                    a.inbox.push(m);
                }
            }
        }
    }
    (agents, outputs)
}

#[test]
fn real_sessions_carry_hello_welcome_and_the_first_commands() {
    let (agents, outputs) = run_linked([[1; 32], [2; 32]], [[1; 32], [2; 32]]);
    for a in &agents {
        // The first plan waits for every Hello, so the Welcome comes first.
        assert!(
            matches!(a.inbox.first(), Some(Message::Welcome(_))),
            "{:?}: {:?}",
            a.id,
            a.inbox
        );
        assert!(
            a.inbox
                .iter()
                .filter(|m| matches!(m, Message::MacroAction(_)))
                .count()
                == 1,
            "{:?} got one command: {:?}",
            a.id,
            a.inbox
        );
    }
    assert!(
        outputs
            .iter()
            .any(|o| matches!(o, Output::Replanned { .. }))
    );
    assert!(!outputs.iter().any(|o| matches!(o, Output::Refused { .. })));
}

#[test]
fn a_wrong_key_is_reported_on_its_link_and_nothing_reaches_that_agent() {
    let (agents, outputs) = run_linked([[1; 32], [9; 32]], [[1; 32], [2; 32]]);
    assert!(
        outputs.iter().any(|o| matches!(
            o,
            Output::Link {
                agent: HUSKY,
                note: LinkNote::AuthFailures { .. }
            }
        )),
        "no auth report"
    );
    assert!(agents[1].inbox.is_empty(), "{:?}", agents[1].inbox);
    assert!(matches!(agents[0].inbox.first(), Some(Message::Welcome(_))));
}
