//! Executor step cost, excluding the primitives (target: ≤ 50 µs per step).
//!
//! Primitives are trivial stand-ins here, so the figures are the runner's own work:
//! a step while driving, a whole Fig. 7 macro-action (accept + every step, with a
//! sense), accepting the largest command, and writing the NV record.

use std::hint::black_box;

use agent_fw::executor::persist::PERSIST_CAPACITY;
use agent_fw::executor::{ExecutorConfig, MacroRunner};
use agent_fw::primitives::Primitives;
use agent_fw::types::{MotorCommand, NavStatus, Pose};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use shared_msgs::geo::LocalFrame;
use shared_msgs::limits::{MAX_PATH_NODES, MAX_SENSE_PER_NODE};
use shared_msgs::{
    CommandId, EdgeId, Enu, Epoch, GeoPoint, MacroAction, MacroKind, NodeId, PathNode, SenseTarget,
};

/// Drives forever; reaches after `reach_after` steps when set.
struct Stub {
    steps: u32,
    reach_after: Option<u32>,
}

impl Primitives for Stub {
    fn nav_start(&mut self, _now_ms: u64, _pose: &Pose, _goal: Enu, _radius_m: f32) {
        self.steps = 0;
    }
    fn nav_step(&mut self, _now_ms: u64, _pose: &Pose) -> NavStatus {
        self.steps += 1;
        match self.reach_after {
            Some(n) if self.steps >= n => NavStatus::Reached,
            _ => NavStatus::Driving(MotorCommand { v: 1.0, omega: 0.1 }),
        }
    }
    fn nav_cancel(&mut self) {}
    fn sense(&mut self, _pose: &Pose, probe: Enu) -> bool {
        probe.e > 0.0
    }
}

fn frame() -> LocalFrame {
    LocalFrame::new(GeoPoint::from_degrees(42.3601, -71.0942))
}

/// The largest command: MAX_PATH_NODES nodes 30 m apart, MAX_SENSE_PER_NODE senses each.
fn big_action(frame: &LocalFrame) -> MacroAction {
    let mut path = heapless::Vec::new();
    for i in 0..MAX_PATH_NODES {
        let c = Enu::new(30.0 * i as f32, 0.0);
        let mut sense = heapless::Vec::new();
        for k in 0..MAX_SENSE_PER_NODE {
            let _ = sense.push(SenseTarget {
                edge: EdgeId((100 + i * 10 + k) as u16),
                toward: frame.to_geo(Enu::new(c.e + k as f32, c.n + 25.0)),
            });
        }
        let _ = path.push(PathNode {
            node: NodeId(i as u16),
            via: (i > 0).then_some(EdgeId(i as u16)),
            pos: frame.to_geo(c),
            sense,
        });
    }
    MacroAction {
        command: CommandId(1),
        epoch: Epoch(1),
        kind: MacroKind::GoToGoal,
        path,
        sense_target: None,
        wait_ms: 0,
    }
}

fn fig7(frame: &LocalFrame) -> MacroAction {
    let mut a = big_action(frame);
    a.path.truncate(3);
    for n in a.path.iter_mut().take(2) {
        n.sense.clear();
    }
    a.path[2].sense.truncate(1);
    a
}

fn bench(c: &mut Criterion) {
    eprintln!(
        "size_of::<MacroRunner>() = {} bytes; PERSIST_CAPACITY = {PERSIST_CAPACITY} bytes",
        std::mem::size_of::<MacroRunner>()
    );
    let frame = frame();
    let pose = Pose::default();

    c.bench_function("executor/step_navigating", |b| {
        let mut runner = MacroRunner::new(ExecutorConfig::default());
        runner.set_node(NodeId(0));
        runner
            .accept(0, &big_action(&frame), &frame, &pose)
            .expect("valid");
        let mut prims = Stub {
            steps: 0,
            reach_after: None,
        };
        let mut now = 0u64;
        // Senses at node 0, then the drive to node 1 starts.
        for _ in 0..MAX_SENSE_PER_NODE + 2 {
            now += 100;
            runner.step(now, &pose, &mut prims);
        }
        b.iter(|| {
            now += 100;
            black_box(runner.step(now, black_box(&pose), &mut prims))
        })
    });

    // One Fig. 7 run: accept, then 2 hops of 3 nav steps each, the sense, the result
    // (9 steps).
    c.bench_function("executor/fig7_macro_accept_and_all_steps", |b| {
        let action = fig7(&frame);
        b.iter_batched(
            || {
                let mut r = MacroRunner::new(ExecutorConfig::default());
                r.set_node(NodeId(0));
                r
            },
            |mut runner| {
                let mut prims = Stub {
                    steps: 0,
                    reach_after: Some(3),
                };
                runner.accept(0, &action, &frame, &pose).expect("valid");
                let mut now = 0u64;
                let mut steps = 0u32;
                loop {
                    now += 100;
                    steps += 1;
                    if runner.step(now, &pose, &mut prims).result.is_some() || steps > 100 {
                        break;
                    }
                }
                black_box(steps)
            },
            BatchSize::SmallInput,
        )
    });

    c.bench_function("executor/accept_largest_command", |b| {
        let action = big_action(&frame);
        b.iter_batched(
            || {
                let mut r = MacroRunner::new(ExecutorConfig::default());
                r.set_node(NodeId(0));
                r
            },
            |mut runner| black_box(runner.accept(0, black_box(&action), &frame, &pose)),
            BatchSize::SmallInput,
        )
    });

    c.bench_function("executor/persist_encode", |b| {
        let mut runner = MacroRunner::new(ExecutorConfig::default());
        runner.set_node(NodeId(0));
        runner
            .accept(0, &big_action(&frame), &frame, &pose)
            .expect("valid");
        let mut prims = Stub {
            steps: 0,
            reach_after: None,
        };
        for i in 0..MAX_SENSE_PER_NODE + 2 {
            runner.step(i as u64 * 100, &pose, &mut prims);
        }
        let mut buf = [0u8; PERSIST_CAPACITY];
        b.iter(|| {
            let state = runner.persisted();
            black_box(state.encode(&mut buf).map(|s| s.len()).unwrap_or(0))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
