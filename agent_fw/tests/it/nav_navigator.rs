//! The navigation stack through the `Primitives` interface: reaches a goal region around
//! an obstacle with a simulated unicycle (replanning, MPPI), fails with `Stalled` when the
//! commands have no effect, `NoPath` when the goal is walled off, `Timeout` when the
//! attempt is too long; sense through the trait; garbage poses never panic.

use crate::support::nav::{integrate, set_cell};
use agent_fw::nav::limits::VehicleLimits;
use agent_fw::nav::navigator::{NavConfig, NavStack, NavStackConfig};
use agent_fw::perception::map::{CellState, GRID_RESOLUTION_M};
use agent_fw::primitives::Primitives;
use agent_fw::types::{LidarScan, NavFailure, NavStatus, Pose};
use proptest::prelude::*;
use shared_msgs::Enu;

/// A 30 m window and a smaller MPPI batch so debug-build tests stay quick.
type Stack = NavStack<120, 120, 300, 56>;
const DT_MS: u64 = 50;

fn stack(nav: NavConfig) -> Box<Stack> {
    let cfg = NavStackConfig {
        nav,
        ..NavStackConfig::default()
    };
    let mut s: Box<Stack> = Box::new(NavStack::new(&cfg, (0.0, 0.0)));
    let g = s.grid_mut();
    for cy in 0..120 {
        for cx in 0..120 {
            set_cell(g, cx, cy, CellState::Free);
        }
    }
    s
}

fn block(s: &mut Stack, (x0, y0): (f32, f32), (x1, y1): (f32, f32)) {
    s.grid_mut()
        .fill_rect((x0, y0), (x1, y1), CellState::Occupied);
}

/// Runs the loop; `moves` says whether commands move the vehicle. Returns the final
/// status, the pose and the time.
fn run(s: &mut Stack, start: Pose, goal: Enu, radius: f32, moves: bool) -> (NavStatus, Pose, u64) {
    let mut pose = start;
    s.nav_start(0, &pose, goal, radius);
    for tick in 1..=4000u64 {
        let now = tick * DT_MS;
        match s.nav_step(now, &pose) {
            NavStatus::Driving(cmd) => {
                assert!(
                    !s.grid().is_occupied(pose.x, pose.y),
                    "collided at {pose:?}"
                );
                if moves {
                    pose = integrate(pose, cmd, DT_MS as f32 / 1000.0);
                }
            }
            status => return (status, pose, now),
        }
    }
    panic!("navigation neither finished nor failed");
}

#[test]
fn reaches_the_goal_region_around_an_obstacle() {
    let mut s = stack(NavConfig::default());
    block(&mut s, (4.0, -2.0), (5.0, 2.0));
    let goal = Enu::new(10.0, 0.0);
    let (status, pose, t) = run(&mut s, Pose::default(), goal, 1.0, true);
    assert_eq!(status, NavStatus::Reached);
    assert!((pose.x - 10.0).hypot(pose.y) <= 1.0);
    assert!(t < 40_000, "took {t} ms");
    // The terminal status is sticky.
    assert_eq!(s.nav_step(t + DT_MS, &pose), NavStatus::Reached);
}

#[test]
fn stall_fires_when_commands_have_no_effect() {
    let nav = NavConfig {
        stall_timeout_ms: 3000,
        ..NavConfig::default()
    };
    let mut s = stack(nav);
    let (status, _, t) = run(&mut s, Pose::default(), Enu::new(10.0, 0.0), 1.0, false);
    assert_eq!(status, NavStatus::Failed(NavFailure::Stalled));
    assert!((3000..=3000 + 2 * DT_MS).contains(&t), "stalled at {t} ms");
}

#[test]
fn walled_off_goal_is_no_path() {
    let mut s = stack(NavConfig::default());
    // A closed box of 1 m walls around (8, 0).
    block(&mut s, (6.0, -2.0), (10.0, -1.5));
    block(&mut s, (6.0, 1.5), (10.0, 2.0));
    block(&mut s, (6.0, -2.0), (6.5, 2.0));
    block(&mut s, (9.5, -2.0), (10.0, 2.0));
    let (status, _, t) = run(&mut s, Pose::default(), Enu::new(8.0, 0.0), 0.5, true);
    assert_eq!(status, NavStatus::Failed(NavFailure::NoPath));
    let limit = u64::from(NavConfig::default().no_path_limit);
    assert_eq!(t, limit * DT_MS, "fails after exactly {limit} attempts");
}

#[test]
fn attempt_time_limit_is_timeout() {
    let nav = NavConfig {
        attempt_timeout_ms: 2000,
        attempt_time_slack: 0.0,
        ..NavConfig::default()
    };
    let mut s = stack(nav);
    let (status, _, t) = run(&mut s, Pose::default(), Enu::new(10.0, 0.0), 1.0, true);
    assert_eq!(status, NavStatus::Failed(NavFailure::Timeout));
    assert_eq!(t, 2000 + DT_MS);
}

#[test]
fn the_time_limit_grows_with_the_distance_to_drive() {
    // 10 m at the default 1 m/s top speed, slack 1.5: 15 s, longer than the 2 s floor.
    // The vehicle never moves (stall detection is off), so only the time limit ends it.
    let nav = NavConfig {
        attempt_timeout_ms: 2000,
        attempt_time_slack: 1.5,
        stall_timeout_ms: 600_000,
        ..NavConfig::default()
    };
    let mut s = stack(nav);
    let (status, _, t) = run(&mut s, Pose::default(), Enu::new(10.0, 0.0), 1.0, false);
    assert_eq!(status, NavStatus::Failed(NavFailure::Timeout));
    assert_eq!(t, 15_000 + DT_MS);
}

#[test]
fn starting_inside_the_region_is_reached_at_once() {
    let mut s = stack(NavConfig::default());
    let pose = Pose {
        x: 0.5,
        y: 0.0,
        yaw: 0.0,
    };
    s.nav_start(0, &pose, Enu::new(0.0, 0.0), 3.0);
    assert_eq!(s.nav_step(DT_MS, &pose), NavStatus::Reached);
}

#[test]
fn cancel_stops_and_idles() {
    let mut s = stack(NavConfig::default());
    let pose = Pose::default();
    s.nav_start(0, &pose, Enu::new(10.0, 0.0), 1.0);
    assert!(matches!(s.nav_step(DT_MS, &pose), NavStatus::Driving(_)));
    s.nav_cancel();
    assert_eq!(
        s.nav_step(2 * DT_MS, &pose),
        NavStatus::Driving(agent_fw::types::MotorCommand::STOP)
    );
    assert!(!s.navigator().is_active());
}

#[test]
fn sense_through_the_trait() {
    let mut s = stack(NavConfig::default());
    let pose = Pose::default();
    assert!(s.sense(&pose, Enu::new(10.0, 0.0)));
    // A wall across the whole window east of the robot blocks the edge.
    let half = 60.0 * GRID_RESOLUTION_M;
    block(&mut s, (3.0, -half), (3.5, half));
    assert!(!s.sense(&pose, Enu::new(10.0, 0.0)));
    assert_eq!(s.last_sense().unwrap().plan_cost, None);
    // The edge west is still open.
    assert!(s.sense(&pose, Enu::new(-10.0, 0.0)));
}

/// Range to the first obstacle of `world` along a beam (ray-marched at 2 cm), or ∞.
fn lidar(
    world: &impl Fn(f32, f32) -> bool,
    pose: &Pose,
    beams: usize,
    range_max: f32,
) -> LidarScan {
    let inc = std::f32::consts::TAU / beams as f32;
    let mut ranges = heapless::Vec::new();
    for i in 0..beams {
        let a = pose.yaw + i as f32 * inc;
        let (s, c) = a.sin_cos();
        let mut r = f32::INFINITY;
        let mut d = 0.0;
        while d < range_max {
            if world(pose.x + d * c, pose.y + d * s) {
                r = d;
                break;
            }
            d += 0.02;
        }
        ranges.push(r).unwrap();
    }
    LidarScan {
        t_ms: 0,
        angle_min: 0.0,
        angle_increment: inc,
        range_max,
        ranges,
    }
}

#[test]
fn maps_with_a_simulated_lidar_and_drives_round_a_hidden_wall() {
    // Unknown map at the start; a 6 m wall across the straight line at x = 5 and a post.
    let world = |x: f32, y: f32| {
        ((4.75..=5.25).contains(&x) && (-3.0..=3.0).contains(&y)) || (x - 8.0).hypot(y + 2.0) < 0.4
    };
    let cfg = NavStackConfig::default();
    let mut s: Box<Stack> = Box::new(NavStack::new(&cfg, (0.0, 0.0)));
    let mut pose = Pose::default();
    let goal = Enu::new(10.0, 0.0);
    s.nav_start(0, &pose, goal, 1.0);
    let mut status = NavStatus::Driving(agent_fw::types::MotorCommand::STOP);
    let mut replanned_round = false;
    for tick in 1..=1600u64 {
        if tick % 2 == 1 {
            let scan = lidar(&world, &pose, 180, 12.0);
            s.grid_mut().insert_scan(&pose, &scan);
        }
        status = s.nav_step(tick * DT_MS, &pose);
        match status {
            NavStatus::Driving(cmd) => {
                assert!(!world(pose.x, pose.y), "collided at {pose:?}");
                pose = integrate(pose, cmd, DT_MS as f32 / 1000.0);
            }
            _ => break,
        }
        if s.navigator().path().iter().any(|w| w.1.abs() > 3.0) {
            replanned_round = true;
        }
    }
    assert_eq!(status, NavStatus::Reached, "ended at {pose:?}");
    assert!(
        replanned_round,
        "the plan must have gone round the discovered wall"
    );
    // The map learnt the wall.
    assert!(s.grid().is_occupied(4.9, 0.0) || s.grid().is_occupied(4.8, 0.0));
}

/// Drives from (−12, 0) to a 1 m goal region around (12, 0) on the free grid with the
/// vehicle `limits` (the unicycle applies each command at once); returns the mean speed
/// over the middle half of the drive (x in [−6, 6]: acceleration and braking excluded)
/// and the pose it stopped at.
fn straight_cruise(limits: VehicleLimits) -> (f32, Pose) {
    let cfg = NavStackConfig {
        limits,
        ..NavStackConfig::default()
    };
    let mut s = stack(NavConfig::default());
    *s = NavStack::new(&cfg, (0.0, 0.0));
    let g = s.grid_mut();
    for cy in 0..120 {
        for cx in 0..120 {
            set_cell(g, cx, cy, CellState::Free);
        }
    }
    let mut pose = Pose {
        x: -12.0,
        y: 0.0,
        yaw: 0.0,
    };
    let goal = Enu::new(12.0, 0.0);
    s.nav_start(0, &pose, goal, 1.0);
    let (mut enter, mut leave) = (None, None);
    for tick in 1..=4000u64 {
        let now = tick * DT_MS;
        match s.nav_step(now, &pose) {
            NavStatus::Driving(cmd) => {
                assert!(cmd.v <= limits.max_v + 1e-4, "{cmd:?} over the limit");
                pose = integrate(pose, cmd, DT_MS as f32 / 1000.0);
                if pose.x >= -6.0 && enter.is_none() {
                    enter = Some((now, pose.x));
                }
                if pose.x <= 6.0 {
                    leave = Some((now, pose.x));
                }
            }
            NavStatus::Reached => {
                let ((t0, x0), (t1, x1)) = (enter.unwrap(), leave.unwrap());
                return ((x1 - x0) / ((t1 - t0) as f32 / 1000.0), pose);
            }
            other => panic!("{other:?} at {pose:?}"),
        }
    }
    panic!("navigation neither finished nor failed");
}

/// Issue #18: the carrot and the goal critic scale with the vehicle's speed limit and
/// MPPI's horizon, so a fast scout and a slow heavy vehicle both cruise at ≥ 90 % of
/// `max_v` on a straight clear path, and still stop in the goal region (1 m here).
#[test]
fn cruises_at_the_speed_limit_on_a_straight_path() {
    let runs = [
        VehicleLimits {
            max_v: 2.0,
            max_omega: 1.5,
            max_accel: 1.0,
            max_alpha: 3.0,
            track_width: 0.43,
        },
        VehicleLimits {
            max_v: 0.25,
            max_omega: 0.75,
            max_accel: 0.5,
            max_alpha: 3.0,
            track_width: 0.67,
        },
        VehicleLimits::default(),
    ]
    .map(|limits| (limits, straight_cruise(limits)));
    for &(limits, (v, end)) in &runs {
        eprintln!(
            "max_v {}: cruise {v:.3} m/s, stopped at {end:?}",
            limits.max_v
        );
        assert!(
            v >= 0.9 * limits.max_v,
            "max_v {}: cruised at {v:.3} m/s (all: {runs:?})",
            limits.max_v
        );
        assert!(
            (end.x - 12.0).hypot(end.y) <= 1.0,
            "max_v {}: stopped at {end:?}",
            limits.max_v
        );
    }
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        -40.0f32..40.0,
        any::<f32>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn garbage_poses_and_goals_never_panic(
        poses in prop::collection::vec((any_f32(), any_f32(), any_f32()), 1..6),
        ge in any_f32(), gn in any_f32(), radius in any_f32(),
    ) {
        let cfg = NavStackConfig::default();
        let mut s: Box<NavStack<48, 48, 16, 8>> = Box::new(NavStack::new(&cfg, (0.0, 0.0)));
        let (x, y, yaw) = poses[0];
        s.nav_start(0, &Pose { x, y, yaw }, Enu::new(ge, gn), radius);
        for (i, &(x, y, yaw)) in poses.iter().enumerate() {
            let pose = Pose { x, y, yaw };
            if let NavStatus::Driving(cmd) = s.nav_step(50 * (i as u64 + 1), &pose) {
                prop_assert!(cmd.v.is_finite() && cmd.omega.is_finite());
            }
            let _ = s.sense(&pose, Enu::new(ge, gn));
        }
    }
}
