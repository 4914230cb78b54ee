//! Test support for the executor tests: a small world (nodes in ENU, turned into
//! macro-actions through the real `LocalFrame`) and a scripted `Primitives` mock that
//! drives a fake pose toward the goal at a speed, fails navigation on programmed
//! goals and answers senses per probe point, logging every call.

use agent_fw::executor::{ExecutorConfig, MacroRunner, RunnerOutput};
use agent_fw::primitives::Primitives;
use agent_fw::types::{MotorCommand, NavFailure, NavStatus, Pose};
use shared_msgs::geo::LocalFrame;
use shared_msgs::{
    CommandId, EdgeId, Enu, Epoch, GeoPoint, MacroAction, MacroKind, MacroResult, NodeId, PathNode,
    SenseTarget,
};

/// Control period of the simulated loop, ms.
pub const DT_MS: u64 = 100;
/// Tolerance when matching goals and probes computed through WGS84, metres.
pub const MATCH_M: f32 = 0.1;

pub fn datum() -> GeoPoint {
    GeoPoint::from_degrees(42.3601, -71.0942)
}

/// Nodes at ENU positions; node `i` has id `NodeId(i)`.
pub struct World {
    pub frame: LocalFrame,
    pub nodes: Vec<Enu>,
}

impl World {
    pub fn new(nodes: &[(f32, f32)]) -> Self {
        World {
            frame: LocalFrame::new(datum()),
            nodes: nodes.iter().map(|&(e, n)| Enu::new(e, n)).collect(),
        }
    }

    pub fn geo(&self, p: Enu) -> GeoPoint {
        self.frame.to_geo(p)
    }

    pub fn pose_at(&self, node: usize) -> Pose {
        Pose {
            x: self.nodes[node].e,
            y: self.nodes[node].n,
            yaw: 0.0,
        }
    }

    /// A path node; `senses` are (edge id, ENU point the edge heads to).
    pub fn path_node(&self, node: usize, via: Option<u16>, senses: &[(u16, Enu)]) -> PathNode {
        let mut sense = heapless::Vec::new();
        for &(edge, toward) in senses {
            sense
                .push(SenseTarget {
                    edge: EdgeId(edge),
                    toward: self.geo(toward),
                })
                .expect("test lists at most MAX_SENSE_PER_NODE senses");
        }
        PathNode {
            node: NodeId(node as u16),
            via: via.map(EdgeId),
            pos: self.geo(self.nodes[node]),
            sense,
        }
    }

    /// Index of the node nearest to `p`.
    pub fn nearest(&self, p: Enu) -> usize {
        let mut best = 0;
        for (i, n) in self.nodes.iter().enumerate() {
            if n.distance(&p) < self.nodes[best].distance(&p) {
                best = i;
            }
        }
        best
    }
}

pub fn action(
    command: u32,
    kind: MacroKind,
    path: Vec<PathNode>,
    sense_target: Option<u16>,
    wait_ms: u32,
) -> MacroAction {
    let mut p = heapless::Vec::new();
    for n in path {
        p.push(n).expect("test paths fit MAX_PATH_NODES");
    }
    MacroAction {
        command: CommandId(command),
        epoch: Epoch(1),
        kind,
        path: p,
        sense_target: sense_target.map(EdgeId),
        wait_ms,
    }
}

/// One logged primitive call, with the index of the step it happened in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    NavStart { step: u64, goal: Enu },
    Sense { step: u64, probe: Enu, answer: bool },
    Cancel { step: u64 },
}

/// The scripted primitives.
pub struct MockPrims {
    pub pose: Pose,
    pub speed_mps: f32,
    /// Goals that cannot be reached, and how the attempt fails.
    pub blocked_goals: Vec<(Enu, NavFailure)>,
    /// Steps a blocked attempt drives before it reports failure.
    pub fail_after_steps: u32,
    /// Sense answers by probe point (default: traversable).
    pub sense_answers: Vec<(Enu, bool)>,
    pub log: Vec<Event>,
    /// Index of the current step (the test loop sets it).
    pub step: u64,
    goal: Option<(Enu, f32, bool)>,
    steps_on_goal: u32,
    last_ms: Option<u64>,
}

impl MockPrims {
    pub fn new(pose: Pose, speed_mps: f32) -> Self {
        MockPrims {
            pose,
            speed_mps,
            blocked_goals: Vec::new(),
            fail_after_steps: 3,
            sense_answers: Vec::new(),
            log: Vec::new(),
            step: 0,
            goal: None,
            steps_on_goal: 0,
            last_ms: None,
        }
    }

    pub fn nav_starts(&self) -> Vec<Enu> {
        self.log
            .iter()
            .filter_map(|e| match e {
                Event::NavStart { goal, .. } => Some(*goal),
                _ => None,
            })
            .collect()
    }

    pub fn senses(&self) -> Vec<Enu> {
        self.log
            .iter()
            .filter_map(|e| match e {
                Event::Sense { probe, .. } => Some(*probe),
                _ => None,
            })
            .collect()
    }

    pub fn position(&self) -> Enu {
        Enu::new(self.pose.x, self.pose.y)
    }
}

impl Primitives for MockPrims {
    fn nav_start(&mut self, now_ms: u64, _pose: &Pose, goal: Enu, radius_m: f32) {
        let blocked = self
            .blocked_goals
            .iter()
            .any(|(g, _)| g.distance(&goal) < MATCH_M);
        self.goal = Some((goal, radius_m, blocked));
        self.steps_on_goal = 0;
        self.last_ms = Some(now_ms);
        self.log.push(Event::NavStart {
            step: self.step,
            goal,
        });
    }

    fn nav_step(&mut self, now_ms: u64, _pose: &Pose) -> NavStatus {
        let Some((goal, radius, blocked)) = self.goal else {
            return NavStatus::Failed(NavFailure::NoPath);
        };
        self.steps_on_goal += 1;
        if blocked && self.steps_on_goal > self.fail_after_steps {
            self.goal = None;
            let how = self
                .blocked_goals
                .iter()
                .find(|(g, _)| g.distance(&goal) < MATCH_M)
                .map_or(NavFailure::NoPath, |(_, f)| *f);
            return NavStatus::Failed(how);
        }
        let dt = now_ms.saturating_sub(self.last_ms.unwrap_or(now_ms)) as f32 / 1000.0;
        self.last_ms = Some(now_ms);
        let here = self.position();
        let d = here.distance(&goal);
        if d <= radius && !blocked {
            self.goal = None;
            return NavStatus::Reached;
        }
        let stepped = (self.speed_mps * dt).min(d);
        if d > 0.0 {
            self.pose.x += (goal.e - here.e) / d * stepped;
            self.pose.y += (goal.n - here.n) / d * stepped;
        }
        NavStatus::Driving(MotorCommand {
            v: self.speed_mps,
            omega: 0.0,
        })
    }

    fn nav_cancel(&mut self) {
        self.goal = None;
        self.log.push(Event::Cancel { step: self.step });
    }

    fn sense(&mut self, _pose: &Pose, probe: Enu) -> bool {
        let answer = self
            .sense_answers
            .iter()
            .find(|(p, _)| p.distance(&probe) < MATCH_M)
            .is_none_or(|(_, a)| *a);
        self.log.push(Event::Sense {
            step: self.step,
            probe,
            answer,
        });
        answer
    }
}

/// The simulated control loop.
pub struct Sim {
    pub runner: MacroRunner,
    pub prims: MockPrims,
    pub now_ms: u64,
    pub step: u64,
    pub results: Vec<MacroResult>,
    pub outputs: Vec<RunnerOutput>,
}

impl Sim {
    pub fn new(world: &World, at: usize, speed_mps: f32) -> Self {
        let mut runner = MacroRunner::new(ExecutorConfig::default());
        runner.set_node(NodeId(at as u16));
        Sim {
            runner,
            prims: MockPrims::new(world.pose_at(at), speed_mps),
            now_ms: 1_000,
            step: 0,
            results: Vec::new(),
            outputs: Vec::new(),
        }
    }

    pub fn accept(
        &mut self,
        world: &World,
        a: &MacroAction,
    ) -> Result<(), agent_fw::executor::Reject> {
        let pose = self.prims.pose;
        self.runner.accept(self.now_ms, a, &world.frame, &pose)
    }

    /// One control tick; returns the output.
    pub fn tick(&mut self) -> RunnerOutput {
        self.prims.step = self.step;
        let pose = self.prims.pose;
        let out = self.runner.step(self.now_ms, &pose, &mut self.prims);
        if let Some(r) = &out.result {
            self.results.push(r.clone());
        }
        self.outputs.push(out.clone());
        self.now_ms += DT_MS;
        self.step += 1;
        out
    }

    /// Ticks until a result appears (at most `max_steps`), calling `before` ahead of
    /// every tick with the sim.
    pub fn run_until_result(
        &mut self,
        max_steps: u64,
        mut before: impl FnMut(&mut Sim),
    ) -> Option<MacroResult> {
        for _ in 0..max_steps {
            before(self);
            if let Some(r) = self.tick().result {
                return Some(r);
            }
        }
        None
    }
}
