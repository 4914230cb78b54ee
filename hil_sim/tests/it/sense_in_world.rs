//! The onboard sense test against the simulated world: from either end of an
//! uncertain edge, a blocked edge (barrier within its first 20 m) must read
//! untraversable and an open one traversable — the firmware learns it only
//! from LIDAR, as a real robot would. From the node the paper's plain rule
//! reads both right; from the rim of the goal region, where the simulated
//! robots stop, only the pessimistic unseen-cell cost does (why `hil_sim`
//! sets it).

use agent_fw::nav::navigator::{NavStack, NavStackConfig};
use agent_fw::nav::sense::SenseConfig;
use agent_fw::primitives::probe_point;
use agent_fw::types::Pose;
use hil_sim::scenario::Scenario;
use hil_sim::sensors::lidar::{LidarParams, LidarSim};
use hil_sim::setup::{Setup, edge_by_name};
use shared_msgs::Enu;
use std::path::Path;

type Stack = NavStack<200, 200, 64, 16>;

fn sense_from(setup: &Setup, edge: &str, from_name: &str) -> (bool, Option<f32>, f32) {
    sense_near(setup, edge, from_name, None)
}

/// `sense_near` with a given sense configuration.
fn sense_near(
    setup: &Setup,
    edge: &str,
    from_name: &str,
    approach: Option<(&str, f64)>,
) -> (bool, Option<f32>, f32) {
    sense_with(SenseConfig::pessimistic(), setup, edge, from_name, approach)
}

/// Senses from a point `offset` metres from the node toward `approach` (where a robot
/// arriving from that neighbour stops: the goal region's edge).
fn sense_with(
    sense: SenseConfig,
    setup: &Setup,
    edge: &str,
    from_name: &str,
    approach: Option<(&str, f64)>,
) -> (bool, Option<f32>, f32) {
    let g = setup.graph();
    let e = &g.edges[edge_by_name(g, edge).unwrap()];
    let from = g.node_by_name(from_name).unwrap();
    let to = e.other(from);
    let node = g.node(from).enu;
    let p = match approach {
        Some((n, off)) => {
            let a = g.node(g.node_by_name(n).unwrap()).enu;
            let d = (a.0 - node.0).hypot(a.1 - node.1);
            (
                node.0 + (a.0 - node.0) / d * off,
                node.1 + (a.1 - node.1) / d * off,
            )
        }
        None => node,
    };
    let q = g.node(to).enu;
    let pose = Pose {
        x: p.0 as f32,
        y: p.1 as f32,
        yaw: ((q.1 - p.1).atan2(q.0 - p.0)) as f32,
    };
    let cfg = NavStackConfig {
        sense,
        ..NavStackConfig::default()
    };
    let mut stack: Box<Stack> = Box::new(NavStack::new(&cfg, (pose.x, pose.y)));
    let mut lidar = LidarSim::new(LidarParams::default(), 1, 1);
    for t in 0..5u64 {
        if let Some(scan) = lidar.poll(t * 100, &setup.world, p.0, p.1, pose.yaw as f64) {
            stack.grid_mut().insert_scan(&pose, &scan);
        }
    }
    let probe = probe_point(
        Enu::new(node.0 as f32, node.1 as f32),
        Enu::new(q.0 as f32, q.1 as f32),
        20.0,
    )
    .map_or((node.0 as f32, node.1 as f32), |p| (p.e, p.n));
    let out = stack.sense_at((pose.x, pose.y), probe);
    (out.traversable, out.plan_cost, out.euclid)
}

fn fig1(blocked: &[&str]) -> Setup {
    let mut sc = Scenario::plain(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1/fig1.toml"),
        1,
    );
    sc.blocked = Some(blocked.iter().map(|s| s.to_string()).collect());
    Setup::from_scenario(sc).unwrap()
}

#[test]
fn a_blocked_edge_reads_blocked_from_both_ends() {
    let s = fig1(&["N1-N2"]);
    for end in ["N1", "N2"] {
        let (ok, cost, euclid) = sense_from(&s, "N1-N2", end);
        assert!(
            !ok,
            "from {end}: blocked edge sensed traversable (cost {cost:?}, euclid {euclid})"
        );
    }
}

#[test]
fn an_open_edge_reads_open_from_both_ends() {
    let s = fig1(&[]);
    for end in ["N1", "N2"] {
        let (ok, cost, euclid) = sense_from(&s, "N1-N2", end);
        assert!(
            ok,
            "from {end}: open edge sensed blocked (cost {cost:?}, euclid {euclid})"
        );
    }
}

#[test]
fn a_blocked_edge_reads_blocked_from_the_edge_of_the_goal_region() {
    let s = fig1(&["N1-N2"]);
    for (end, from, off) in [("N2", "SJ", 2.9), ("N2", "GH", 2.9), ("N1", "SH", 2.9)] {
        let (ok, cost, euclid) = sense_near(&s, "N1-N2", end, Some((from, off)));
        assert!(
            !ok,
            "at {end}, {off} m toward {from}: blocked edge sensed traversable (cost {cost:?}, euclid {euclid})"
        );
    }
}

#[test]
fn an_open_edge_reads_open_from_the_edge_of_the_goal_region() {
    let s = fig1(&[]);
    for (end, from, off) in [("N2", "SJ", 2.9), ("N2", "GH", 2.9), ("N1", "SH", 2.9)] {
        let (ok, cost, euclid) = sense_near(&s, "N1-N2", end, Some((from, off)));
        assert!(
            ok,
            "at {end}, {off} m toward {from}: open edge sensed blocked (cost {cost:?}, euclid {euclid})"
        );
    }
}

#[test]
fn the_plain_rule_reads_right_from_the_node_and_misreads_a_barrier_from_the_rim() {
    let blocked = fig1(&["N1-N2"]);
    let open = fig1(&[]);
    let plain = SenseConfig::default;
    for end in ["N1", "N2"] {
        assert!(
            !sense_with(plain(), &blocked, "N1-N2", end, None).0,
            "{end}"
        );
        assert!(sense_with(plain(), &open, "N1-N2", end, None).0, "{end}");
    }
    // Where the scout stops coming from SJ: a barrier, and a cheap way round
    // its end through ground the LIDAR has not seen.
    let (ok, cost, euclid) = sense_with(plain(), &blocked, "N1-N2", "N2", Some(("SJ", 2.9)));
    assert!(
        ok,
        "the plain rule now reads the rim case right (cost {cost:?}, euclid {euclid}): \
         the pessimistic option may no longer be needed"
    );
}
