//! Cost of one whole-agent tick (`Agent::step`): sensors into the estimator, GPS
//! parsing, the link session, telemetry, and — every control period — the runner.
//!
//! - `agent_step/idle_tick_with_sensors`: a 10 ms tick with IMU + odometry and, every
//!   20th tick, a GGA+RMC pair; no macro-action, so no MPPI (the "executor step
//!   excluding MPPI" figure).
//! - `agent_step/control_tick_navigating`: one control tick of the flight agent while
//!   a GoToGoal runs (grid plan + MPPI 2000 × 56 included).

use std::hint::black_box;

use agent_fw::agent::{FlightAgent, SensorInputs};
use agent_fw::types::{ImuSample, OdomSample};
use criterion::{Criterion, criterion_group, criterion_main};
use shared_msgs::frame::LinkKey;
use shared_msgs::geo::LocalFrame;
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::nvstore::RamStore;
use shared_msgs::schema::SCHEMA_HASH;
use shared_msgs::session::{LINK_WINDOW, Session, SessionConfig};
use shared_msgs::{
    AgentId, CommandId, EdgeId, Enu, Epoch, GeoPoint, MacroAction, MacroKind, Message, NodeId,
    PROTOCOL_VERSION, PathNode, VehicleClass, Welcome,
};

const GPS: &[u8] = b"$GPRMC,000001.00,A,4221.6060,N,07105.6520,W,0.00,90.0,131226,,,A*46\r\n$GPGGA,000001.00,4221.6060,N,07105.6520,W,1,08,0.8,10.0,M,0.0,M,,*79\r\n";

fn boot() -> Box<FlightAgent> {
    let datum = GeoPoint::from_degrees(42.3601, -71.0942);
    let mut cfg =
        agent_fw::agent::AgentConfig::new(AgentId(1), VehicleClass::Scout, datum, NodeId(0));
    cfg.initial_pose = Some(Default::default());
    let mut nv = RamStore::new();
    Box::new(FlightAgent::new(cfg, LinkKey::new([1; 32]), [7; 32], &mut nv, 0).expect("boot"))
}

fn inputs(now: u64, gps: bool) -> SensorInputs<'static> {
    SensorInputs {
        gps_bytes: if gps { GPS } else { &[] },
        gps_fix: None,
        imu: Some(ImuSample {
            t_ms: now,
            gyro_z: 0.01,
            accel_x: 0.0,
            accel_y: 0.0,
        }),
        odom: Some(OdomSample {
            t_ms: now,
            v: 0.0,
            omega: 0.0,
        }),
        scan: None,
    }
}

/// Hands the agent a GoToGoal 30 m east through a base session.
fn start_goto(agent: &mut FlightAgent, now: u64) {
    let frame = LocalFrame::new(GeoPoint::from_degrees(42.3601, -71.0942));
    let mut base = Session::<LINK_WINDOW>::new(
        SessionConfig::new(AgentId::BASE, AgentId(1)),
        LinkKey::new([1; 32]),
        [9; 32],
        now,
    );
    let node = |id: u16, via: Option<u16>, e: f32| PathNode {
        node: NodeId(id),
        via: via.map(EdgeId),
        pos: frame.to_geo(Enu::new(e, 0.0)),
        sense: heapless::Vec::new(),
    };
    let mut path = heapless::Vec::new();
    let _ = path.push(node(0, None, 0.0));
    let _ = path.push(node(1, Some(0), 30.0));
    let w = Welcome {
        protocol_version: PROTOCOL_VERSION,
        schema_hash: SCHEMA_HASH,
        epoch: Epoch(1),
        result_accepted: None,
    };
    let _ = base.send(now, Message::Welcome(w));
    let action = MacroAction {
        command: CommandId(1),
        epoch: Epoch(1),
        kind: MacroKind::GoToGoal,
        path,
        sense_target: None,
        wait_ms: 0,
    };
    let _ = base.send(now, Message::MacroAction(action));
    let mut buf = [0u8; MAX_WIRE_FRAME];
    while let Some(n) = base.poll_transmit(now, &mut buf) {
        agent.handle_link_bytes(now, &buf[..n]);
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("agent_step");
    let mut agent = boot();
    let mut now = 0u64;
    g.bench_function("idle_tick_with_sensors", |b| {
        b.iter(|| {
            now += 10;
            let act = agent.step(now, &inputs(now, now.is_multiple_of(200)));
            black_box(act);
            let mut buf = [0u8; MAX_WIRE_FRAME];
            while let Some(n) = agent.poll_transmit(now, &mut buf) {
                black_box(n);
            }
        })
    });
    assert!(agent.stats().gps_fixes > 0, "the GPS sentences parse");
    let mut agent = boot();
    start_goto(&mut agent, 0);
    agent.step(1, &inputs(1, false));
    assert!(
        agent.runner().active_command().is_some(),
        "the GoToGoal runs"
    );
    let mut now = 0u64;
    g.sample_size(20);
    g.bench_function("control_tick_navigating", |b| {
        b.iter(|| {
            // Exactly one control period per iteration: every call runs the runner.
            now += agent.config().control_period_ms;
            black_box(agent.step(now, &inputs(now, false)));
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
