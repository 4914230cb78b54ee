//! Goal adjustment in the world (paper III-F): the node-in-a-bush
//! scenario `examples/scenarios/bush.toml` — a bush of radius 2.55 m centred
//! on the scout's goal GJ — succeeds only through an alternative goal.
//!
//! The run report does not expose the executor's goal-attempt counter, so the
//! proof has two halves:
//!
//! 1. Geometry, with the firmware's own planner and configuration
//!    ([`AgentConfig::new`]'s planner inflation, goal radius and offset):
//!    a LIDAR map of the scenario's world, taken from perfectly known poses
//!    around the bush, leaves **no** usable cell in the 3 m region around GJ
//!    (`GridPlanner::plan` says `NoPath`), while the region around the first
//!    alternative goal (GJ.x + 0.5, GJ.y) has one, outside the original region.
//!    So a navigation attempt to the original goal cannot succeed; one to an
//!    alternative can.
//! 2. In the loop (noisy GPS/IMU/LIDAR, the real executor): the mission
//!    completes with the scout in its goal region (3 m + 1 m estimator
//!    tolerance), its true trajectory never inside the original 3 m region
//!    (the bush and its inflation keep it out) and its final position in the
//!    band the first alternative's region adds.
//!
//! The radius 2.75 m suggested by the inflation (2.75 + 0.5 ≥ 3) also blocks
//! the alternatives in the loop (noisy poses smear the bush in the map); 2.55 m
//! works because the LIDAR hit cells lie up to ~0.35 m inside the bush's rim.
//! Seed 3 is the scenario's seed. Across seeds 1–6 at r = 2.55 m: seeds 1 and 4
//! arrive at ~27 s as if there were no bush (the estimate, ~0.5 m off with the
//! simulated GPS noise, enters the original region: δ = 0.5 m is within the
//! estimator error), seeds 3, 5, 6 arrive at 43–122 s, and seed 2 fails all
//! five attempts (Stalled) — see the lead's report. (That survey predates issue
//! #18, which made the scout cruise at 2 m/s instead of ~1.1 m/s; seed 3 now
//! arrives at 81.9 s, against 18.0 s without the bush.)
//!
//! Weak point: half 2 cannot see which attempt the executor was on when it
//! declared "reached" (that needs the runner's attempt counter in the report);
//! with estimator error the estimate could in principle be inside the original
//! region while the truth is not — half 1 shows the planner never plans there.

use crate::support::{
    self, agent, assert_mission_consistent, events_with, node_enu, run, setup_of,
};
use agent_fw::agent::AgentConfig;
use agent_fw::executor::goal_adjust::alternative_goal;
use agent_fw::nav::gridplan::{GridPlanner, OPEN_LIST_CAPACITY, Path, PlanError};
use agent_fw::perception::map::{GRID_DIM, OccupancyGrid};
use agent_fw::types::Pose;
use hil_sim::sensors::lidar::{LidarParams, LidarSim};
use hil_sim::setup::Setup;
use shared_msgs::{AgentId, Enu, NodeId, VehicleClass};

const SCENARIO: &str = "examples/scenarios/bush.toml";
const GOAL: &str = "GJ";
/// Survey poses on a ring around the bush (inside the 7 m node clearing).
const SURVEY_RING_M: f64 = 4.5;
const SURVEY_POSES: usize = 24;
/// Scans per survey pose (a cell needs two hits to count as occupied).
const SCANS_PER_POSE: usize = 3;

/// How much later than without the bush the scout must arrive, s (seed 3 measured
/// 81.9 s against 18.0 s; 42.8 s against 26.x s before issue #18).
const MIN_ADJUST_DELAY_S: f64 = 5.0;

type Grid = OccupancyGrid<GRID_DIM, GRID_DIM>;
type Planner = GridPlanner<GRID_DIM, GRID_DIM, OPEN_LIST_CAPACITY>;

fn bush_setup() -> Setup {
    setup_of(support::scenario(SCENARIO))
}

/// The firmware's configuration (planner inflation, goal radius, offset).
fn firmware_config(setup: &Setup) -> AgentConfig {
    AgentConfig::new(
        AgentId(1),
        VehicleClass::Scout,
        setup.graph().datum,
        NodeId(0),
    )
}

/// A LIDAR map of the world around `centre`, surveyed from known poses.
fn survey(setup: &Setup, centre: (f64, f64)) -> Box<Grid> {
    let mut grid = Box::new(Grid::new((centre.0 as f32, centre.1 as f32)));
    let mut lidar = LidarSim::new(LidarParams::default(), setup.scenario.seed, 1);
    let mut now = 0;
    for k in 0..SURVEY_POSES {
        let a = std::f64::consts::TAU * k as f64 / SURVEY_POSES as f64;
        let (x, y) = (
            centre.0 + SURVEY_RING_M * a.cos(),
            centre.1 + SURVEY_RING_M * a.sin(),
        );
        assert!(!setup.world.is_blocked(x, y), "survey pose ({x}, {y})");
        for _ in 0..SCANS_PER_POSE {
            let scan = lidar
                .poll(now, &setup.world, x, y, 0.0)
                .expect("a scan every 100 ms");
            let pose = Pose {
                x: x as f32,
                y: y as f32,
                yaw: 0.0,
            };
            assert!(grid.insert_scan(&pose, &scan) > 0);
            now += 100;
        }
    }
    grid
}

fn dist(a: (f32, f32), b: (f32, f32)) -> f32 {
    (a.0 - b.0).hypot(a.1 - b.1)
}

/// Half 1: the original goal region is unusable, the first alternative's is not.
#[test]
fn only_an_alternative_goal_is_reachable_on_the_bush_map() {
    support::with_big_stack(|| {
        let setup = bush_setup();
        let cfg = firmware_config(&setup);
        let radius = cfg.executor.goal_radius_m;
        let offset = cfg.executor.goal_offset_m;
        let node = node_enu(setup.graph(), GOAL);
        let from = node_enu(setup.graph(), "SJ");
        // Start on the approach from SJ, 5.5 m out.
        let len = (from.0 - node.0).hypot(from.1 - node.1);
        let start = (
            (node.0 + 5.5 * (from.0 - node.0) / len) as f32,
            (node.1 + 5.5 * (from.1 - node.1) / len) as f32,
        );
        let grid = survey(&setup, node);
        let mut planner = Box::new(Planner::new(cfg.nav.planner));
        let mut path = Path::new();
        let base = Enu::new(node.0 as f32, node.1 as f32);
        let n = (base.e, base.n);

        // Sanity: without the bush the original region is reachable from `start`.
        let mut plain = support::scenario(SCENARIO);
        plain.obstacles.clear();
        let open_grid = survey(&setup_of(plain), node);
        // A planner of its own: the cost layer caches on (grid revision, origin),
        // which two surveys share.
        let mut open_planner = Box::new(Planner::new(cfg.nav.planner));
        let open = open_planner.plan(&open_grid, start, n, radius, &mut path);
        assert!(open.is_ok(), "without the bush: {open:?}");

        let original = planner.plan(&grid, start, n, radius, &mut path);
        assert_eq!(
            original.map(|r| r.end),
            Err(PlanError::NoPath),
            "the original goal region must have no usable cell"
        );
        let alt = alternative_goal(base, 1, offset).expect("a first alternative");
        let r = planner
            .plan(&grid, start, (alt.e, alt.n), radius, &mut path)
            .expect("the first alternative goal must be reachable");
        assert!(r.goal_in_grid);
        assert!(
            dist(r.end, (alt.e, alt.n)) <= radius + 1e-3,
            "plan ends {:?}, outside the alternative region",
            r.end
        );
        assert!(
            dist(r.end, n) > radius,
            "plan ends {:?}, {} m from the node: inside the original region",
            r.end,
            dist(r.end, n)
        );
    });
}

/// Half 2: the mission in the loop completes, the scout stopping in the band
/// only the alternative goal's region covers.
#[test]
fn bush_mission_completes_through_goal_adjustment() {
    let setup = bush_setup();
    let cfg = firmware_config(&setup);
    let radius = f64::from(cfg.executor.goal_radius_m);
    let offset = f64::from(cfg.executor.goal_offset_m);
    let r = run(&setup, "baseline");
    let node = node_enu(setup.graph(), GOAL);
    let jackal = agent(&r, "jackal");
    let closest = jackal
        .trajectory
        .iter()
        .map(|p| (p.enu.0 - node.0).hypot(p.enu.1 - node.1))
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "bush: scout stopped {:.2} m from {GOAL} (closest {closest:.2} m) at {:?} s",
        jackal.final_goal_distance_m, jackal.finished_at_s
    );
    assert_mission_consistent(&setup, &r);
    // Control: the same seed without the bush arrives sooner; the failed first
    // attempt (and the walk round the bush it takes to find the region enclosed)
    // costs time.
    let mut plain = support::scenario(SCENARIO);
    plain.obstacles.clear();
    let plain_setup = setup_of(plain);
    let c = run(&plain_setup, "baseline");
    assert_mission_consistent(&plain_setup, &c);
    let (with_bush, without) = (
        jackal.finished_at_s.unwrap_or(f64::INFINITY),
        agent(&c, "jackal").finished_at_s.unwrap_or(f64::INFINITY),
    );
    eprintln!("bush: finished at {with_bush} s, without the bush at {without} s");
    assert!(
        with_bush > without + MIN_ADJUST_DELAY_S,
        "with the bush the scout finished at {with_bush} s, without it at {without} s"
    );
    let log = r.events.join("\n");
    assert!(
        events_with(&r, "Failed").is_empty(),
        "no macro-action may fail:\n{log}"
    );
    assert_eq!(jackal.route, ["SJ", GOAL]);
    assert!(
        closest > radius,
        "the scout came {closest:.2} m from {GOAL}: inside the original region"
    );
    assert!(
        jackal.final_goal_distance_m <= radius + offset + hil_sim::lockstep::GOAL_TRUTH_TOLERANCE_M,
        "the scout stopped {:.2} m from {GOAL}",
        jackal.final_goal_distance_m
    );
}
