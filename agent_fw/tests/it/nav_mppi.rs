//! MPPI in closed loop with a simulated unicycle: reaches a goal 10 m away in free space
//! and around an obstacle without touching an inflated cell; escape mode when boxed in;
//! determinism; garbage inputs.

use crate::support::nav::{free_grid, integrate, set_cell};
use agent_fw::nav::gridplan::{GridPlanner, Path, PlannerConfig};
use agent_fw::nav::limits::VehicleLimits;
use agent_fw::nav::mppi::{Mppi, MppiConfig};
use agent_fw::nav::navigator::carrot;
use agent_fw::perception::map::{COST_INSCRIBED, COST_LETHAL, CellState, CostMap, OccupancyGrid};
use agent_fw::types::{MotorCommand, Pose};
use proptest::prelude::*;

/// Test batch: big enough to behave like the default, small enough for debug builds.
type TestMppi = Mppi<300, 56>;

fn controller() -> Box<TestMppi> {
    Box::new(Mppi::new(MppiConfig::default(), VehicleLimits::default()))
}

struct Run {
    reached: bool,
    steps: usize,
    min_clearance_code_ok: bool,
    path: Path,
}

/// Plans once, then closes the loop at the model rate until within 0.5 m of the goal.
fn drive(g: &OccupancyGrid<200, 200>, start: Pose, goal: (f32, f32), max_steps: usize) -> Run {
    let mut planner: Box<GridPlanner<200, 200>> =
        Box::new(GridPlanner::new(PlannerConfig::default()));
    let mut path = Path::new();
    planner
        .plan(g, (start.x, start.y), goal, 0.5, &mut path)
        .expect("plan");
    let mut mppi = controller();
    let dt = mppi.config().model_dt;
    let (mut pose, mut cmd) = (start, MotorCommand::STOP);
    let mut ok = true;
    for step in 0..max_steps {
        let c = carrot(&path, (pose.x, pose.y), 3.0, goal);
        let out = mppi.compute(&pose, cmd, planner.costmap(), &path, c);
        assert!(!out.all_blocked, "step {step}: all blocked at {pose:?}");
        cmd = out.cmd;
        pose = integrate(pose, cmd, dt);
        let code = planner.costmap().code_at(pose.x, pose.y);
        if code == COST_LETHAL || code == COST_INSCRIBED {
            ok = false;
        }
        if (pose.x - goal.0).hypot(pose.y - goal.1) < 0.5 {
            return Run {
                reached: true,
                steps: step,
                min_clearance_code_ok: ok,
                path,
            };
        }
    }
    Run {
        reached: false,
        steps: max_steps,
        min_clearance_code_ok: ok,
        path,
    }
}

#[test]
fn reaches_a_goal_10_m_away_in_free_space() {
    let g = free_grid::<200, 200>();
    // Facing away from the goal at (6, 8): the controller must turn first.
    let start = Pose {
        x: 0.0,
        y: 0.0,
        yaw: -2.0,
    };
    let run = drive(&g, start, (6.0, 8.0), 600);
    assert!(run.reached, "not reached in {} steps", run.steps);
    assert!(run.min_clearance_code_ok);
    // At 1 m/s top speed 10 m takes ≥ 10 s (200 steps); it should not dawdle.
    assert!(run.steps > 200 && run.steps < 500, "{} steps", run.steps);
}

#[test]
fn drives_around_an_obstacle_without_collision() {
    let mut g = free_grid::<200, 200>();
    // A 4 m wide block across the straight line (0,0) → (10,0).
    for cy in 92..=108 {
        for cx in 115..=118 {
            set_cell(&mut g, cx, cy, CellState::Occupied);
        }
    }
    let run = drive(&g, Pose::default(), (10.0, 0.0), 900);
    assert!(run.reached, "not reached in {} steps", run.steps);
    assert!(run.min_clearance_code_ok, "entered an inflated cell");
    assert!(
        run.path.iter().any(|w| w.1.abs() > 2.0),
        "the plan goes round"
    );
}

fn boxed_costmap() -> Box<CostMap<200, 200>> {
    // Walls 0.9 m from the robot on all four sides: inflated by 0.5 m they leave a
    // 0.8 m square of free cells around it.
    let mut g = free_grid::<200, 200>();
    let c = g.world_to_cell(0.1, 0.1).unwrap();
    for d in 0..=8usize {
        for s in [c.0 - 4 + d, c.0 + 4 - d] {
            set_cell(&mut g, s, c.1 + 4, CellState::Occupied);
            set_cell(&mut g, s, c.1 - 4, CellState::Occupied);
        }
        for s in [c.1 - 4 + d, c.1 + 4 - d] {
            set_cell(&mut g, c.0 + 4, s, CellState::Occupied);
            set_cell(&mut g, c.0 - 4, s, CellState::Occupied);
        }
    }
    let mut cm = Box::new(CostMap::new(PlannerConfig::default().cost));
    cm.rebuild(&g);
    cm
}

#[test]
fn escape_mode_when_every_sample_collides() {
    let cm = boxed_costmap();
    let mut mppi = controller();
    let pose = Pose {
        x: 0.1,
        y: 0.1,
        yaw: 0.0,
    };
    // At full speed inside the box no sample can stop in time.
    let current = MotorCommand { v: 1.0, omega: 0.0 };
    let out = mppi.compute(&pose, current, &cm, &[], (5.0, 0.0));
    assert!(out.all_blocked, "{out:?}");
    assert!(out.cmd.v < current.v, "escape brakes: {out:?}");
    assert!(out.cmd.v.is_finite() && out.cmd.omega.is_finite());
    // Following the escape commands never enters an occupied cell.
    let mut p = pose;
    let mut cmd = out.cmd;
    for _ in 0..40 {
        p = integrate(p, cmd, 0.05);
        assert_ne!(cm.code_at(p.x, p.y), COST_LETHAL, "{p:?}");
        cmd = mppi.compute(&p, cmd, &cm, &[], (5.0, 0.0)).cmd;
    }
}

#[test]
fn at_rest_in_the_box_it_is_not_blocked() {
    let cm = boxed_costmap();
    let mut mppi = controller();
    let out = mppi.compute(
        &Pose {
            x: 0.1,
            y: 0.1,
            yaw: 0.0,
        },
        MotorCommand::STOP,
        &cm,
        &[],
        (5.0, 0.0),
    );
    assert!(!out.all_blocked, "staying put is always safe: {out:?}");
}

#[test]
fn same_seed_same_commands() {
    let g = free_grid::<200, 200>();
    let mut cm = Box::new(CostMap::new(PlannerConfig::default().cost));
    cm.rebuild(&g);
    let path = [(0.0, 0.0), (5.0, 5.0)];
    let run = || {
        let mut m = controller();
        let mut out = Vec::new();
        let mut cmd = MotorCommand::STOP;
        for i in 0..5 {
            let pose = Pose {
                x: 0.1 * i as f32,
                y: 0.0,
                yaw: 0.3,
            };
            cmd = m.compute(&pose, cmd, &cm, &path, (5.0, 5.0)).cmd;
            out.push(cmd);
        }
        out
    };
    assert_eq!(run(), run());
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(f32::MAX),
        -50.0f32..50.0,
        any::<f32>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn garbage_inputs_never_panic_and_commands_stay_in_limits(
        x in any_f32(), y in any_f32(), yaw in any_f32(),
        v in any_f32(), w in any_f32(),
        gx in any_f32(), gy in any_f32(),
        path in prop::collection::vec((any_f32(), any_f32()), 0..6),
    ) {
        let mut cm: Box<CostMap<64, 64>> = Box::new(CostMap::new(PlannerConfig::default().cost));
        cm.rebuild(&OccupancyGrid::<64, 64>::new((0.0, 0.0)));
        let mut m: Box<Mppi<16, 8>> =
            Box::new(Mppi::new(MppiConfig::default(), VehicleLimits::default()));
        let out = m.compute(&Pose { x, y, yaw }, MotorCommand { v, omega: w }, &cm, &path, (gx, gy));
        let lim = VehicleLimits::default();
        prop_assert!(out.cmd.v.is_finite() && out.cmd.omega.is_finite());
        prop_assert!(out.cmd.v.abs() <= lim.max_v + 1e-4);
        prop_assert!(out.cmd.omega.abs() <= lim.max_omega + 1e-4);
    }
}
