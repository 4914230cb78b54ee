//! Test support: a scripted mission driven through a monitor into a sink.

use base_core::coordinator::{Coordinator, CoordinatorConfig};
use base_core::graph::Mission;
use base_core::monitor::{Monitor, MonitorSink};
use base_core::station::{Input, Output, Station};
use shared_msgs::geo::Enu;
use shared_msgs::{
    EstimatorHealth, MacroAction, MacroResult, Message, Observation, Outcome, PrimitiveKind,
    Telemetry,
};

/// The shipped Fig. 1 mission.
pub(crate) fn mission() -> Mission {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/fig1/fig1.toml");
    base_core::load::load_any(&p).expect("the shipped mission")
}

/// A scripted mission driving a monitor and a sink `rec` as a driver would: each
/// command ends 3 s after it was sent, at the last node of its path,
/// every edge it sensed open; telemetry places each robot at the node it
/// was last sent towards. Views every 200 ms, until `until_ms`; the monitor is returned (for
/// [`MonitorSink::finish`]).
pub(crate) fn drive(rec: &mut dyn MonitorSink, m: &Mission, until_ms: u64) -> Monitor {
    let cfg = CoordinatorConfig {
        wait_for_hello: false,
        ..CoordinatorConfig::default()
    };
    let mut planner = base_core::planner::by_name("collab", &m.planner).expect("planner");
    let mut station: Station = Station::new(Coordinator::new(m.clone(), "collab", cfg, 0), vec![]);
    let mut monitor = Monitor::new(m);
    monitor.enable_events();
    let mut running: Vec<Option<(u64, MacroAction)>> = vec![None; m.agents.len()];
    let mut events = Vec::new();
    for now in (0..=until_ms).step_by(100) {
        for (i, slot) in running.iter_mut().enumerate() {
            let id = Coordinator::agent_id(i);
            if let Some((sent, a)) = slot.take_if(|(sent, _)| now >= *sent + 3000) {
                let _ = sent;
                let mut observations = heapless::Vec::new();
                for s in a.path.iter().flat_map(|p| p.sense.iter()) {
                    let _ = observations.push(Observation {
                        edge: s.edge,
                        traversable: true,
                    });
                }
                let result = MacroResult {
                    command: a.command,
                    epoch: a.epoch,
                    outcome: Outcome::Succeeded,
                    final_node: a.path.last().map_or(m.agents[i].start, |p| p.node),
                    observations,
                    elapsed_ms: 3000,
                    waited_ms: 0,
                    distance_dm: 0,
                    failure: None,
                };
                station.handle_input(now, id, Input::Result(result));
            }
            let node = running_node(slot.as_ref(), m, i);
            let (e, n) = m.graph.node(node).enu;
            let t = Telemetry {
                pos: Enu {
                    e: e as f32,
                    n: n as f32,
                },
                heading: 0.5,
                speed_mps: 1.0,
                primitive: PrimitiveKind::Navigate,
                command: slot.as_ref().map(|(_, a)| a.command),
                path_index: 0,
                health: EstimatorHealth::Ok,
            };
            station.handle_input(now, id, Input::Telemetry(t));
        }
        station.poll(now);
        while let Some(out) = station.poll_output() {
            if let Output::Plan(job) = &out {
                let outcome = job.run(planner.as_mut());
                station.handle_plan(now, job.ticket, outcome).expect("plan");
                monitor.handle_decision(now, 1.5);
            }
            if let Output::Sent {
                agent,
                message: Message::MacroAction(a),
            } = &out
            {
                running[(agent.0 - 1) as usize] = Some((now, a.clone()));
            }
            monitor.handle_output(now, &out);
        }
        if now % 200 == 0 {
            monitor.handle_view(now, station.view(now), station.coordinator().belief());
            events.clear();
            while let Some(e) = monitor.poll_event() {
                events.push(e);
            }
            rec.update(now, &monitor, &events).expect("update");
        }
    }
    monitor
}

fn running_node(slot: Option<&(u64, MacroAction)>, m: &Mission, i: usize) -> shared_msgs::NodeId {
    slot.and_then(|(_, a)| a.path.last().map(|p| p.node))
        .unwrap_or(m.agents[i].start)
}
