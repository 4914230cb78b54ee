//! Occupancy grid: ray-casting a synthetic scan, rolling recentre, robustness.

use agent_fw::perception::map::{CellState, OccupancyGrid, RECENTRE_MARGIN_M};
use agent_fw::types::{LidarScan, MAX_BEAMS, Pose};
use proptest::prelude::*;

fn scan(angle_min: f32, inc: f32, ranges: &[f32], range_max: f32) -> LidarScan {
    LidarScan {
        t_ms: 0,
        angle_min,
        angle_increment: inc,
        range_max,
        ranges: heapless::Vec::from_slice(ranges).unwrap(),
    }
}

#[test]
fn a_beam_frees_its_path_and_occupies_its_return() {
    let mut g: Box<OccupancyGrid<100, 100>> = Box::new(OccupancyGrid::new((0.0, 0.0)));
    let pose = Pose {
        x: 0.1,
        y: 0.1,
        yaw: 0.0,
    };
    // Beam 0 straight ahead hits at 5 m; beam 1 (90° left) sees nothing within 8 m.
    let s = scan(0.0, std::f32::consts::FRAC_PI_2, &[5.0, f32::INFINITY], 8.0);
    for _ in 0..2 {
        assert_eq!(g.insert_scan(&pose, &s), 2);
    }
    for i in 0..20 {
        let x = 0.125 + 0.25 * i as f32;
        assert_eq!(g.state_at(x, 0.1), CellState::Free, "x = {x}");
    }
    assert_eq!(g.state_at(5.1, 0.1), CellState::Occupied);
    assert_eq!(
        g.state_at(5.4, 0.1),
        CellState::Unknown,
        "nothing seen behind the return"
    );
    for i in 1..31 {
        let y = 0.125 + 0.25 * i as f32;
        assert_eq!(g.state_at(0.1, y), CellState::Free, "y = {y}");
    }
    assert_eq!(g.state_at(0.1, 8.3), CellState::Unknown, "beyond range_max");
    assert_eq!(g.state_at(-1.0, -1.0), CellState::Unknown);
}

#[test]
fn the_scan_is_rotated_by_the_heading() {
    let mut g: Box<OccupancyGrid<100, 100>> = Box::new(OccupancyGrid::new((0.0, 0.0)));
    let pose = Pose {
        x: 0.1,
        y: 0.1,
        yaw: std::f32::consts::FRAC_PI_2,
    };
    let s = scan(0.0, 0.0, &[3.0], 8.0);
    g.insert_scan(&pose, &s);
    g.insert_scan(&pose, &s);
    assert!(g.is_occupied(0.1, 3.1));
    assert!(!g.is_occupied(3.1, 0.1));
}

#[test]
fn beams_stop_at_the_grid_edge() {
    let mut g: Box<OccupancyGrid<20, 20>> = Box::new(OccupancyGrid::new((0.0, 0.0)));
    let pose = Pose {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    };
    let s = scan(-std::f32::consts::PI, 0.0175, &[30.0; MAX_BEAMS], 40.0);
    assert_eq!(g.insert_scan(&pose, &s), MAX_BEAMS);
    assert_eq!(g.state_at(0.0, 0.0), CellState::Free);
}

#[test]
fn recentre_keeps_world_anchored_content() {
    let mut g: Box<OccupancyGrid<100, 100>> = Box::new(OccupancyGrid::new((0.0, 0.0)));
    g.set_occupied(3.0, 4.0);
    g.set_free(-10.0, -10.0);
    // Within the margin nothing moves.
    assert!(!g.recentre((RECENTRE_MARGIN_M * 0.9, 0.0)));
    let before = g.world_to_cell(3.0, 4.0).unwrap();
    assert!(g.recentre((10.0, -7.0)));
    let after = g.world_to_cell(3.0, 4.0).unwrap();
    assert_eq!((before.0 - after.0, after.1 - before.1), (40, 28));
    assert!(g.is_occupied(3.0, 4.0), "content follows the world");
    let (cx, cy) = g.centre_world();
    assert!((cx - 10.0).abs() <= 0.25 && (cy + 7.0).abs() <= 0.25);
    // (-10, -10) left the window; newly exposed cells are unknown.
    assert!(g.world_to_cell(-10.0, -10.0).is_none());
    assert_eq!(g.state_at(20.0, -15.0), CellState::Unknown);
    // Going back: the forgotten cell comes back unknown, the kept one stays.
    assert!(g.recentre((0.0, 0.0)));
    assert_eq!(g.state_at(-10.0, -10.0), CellState::Unknown);
    assert!(g.is_occupied(3.0, 4.0));
    // A jump farther than the window clears it.
    assert!(g.recentre((500.0, 500.0)));
    assert!(g.recentre((0.0, 0.0)));
    assert!(!g.is_occupied(3.0, 4.0));
}

#[test]
fn log_odds_are_clamped_and_can_change_their_mind() {
    let mut g: Box<OccupancyGrid<100, 100>> = Box::new(OccupancyGrid::new((0.0, 0.0)));
    let pose = Pose::default();
    let hit = scan(0.0, 0.0, &[2.0], 8.0);
    for _ in 0..100 {
        g.insert_scan(&pose, &hit);
    }
    assert!(g.is_occupied(2.1, 0.1));
    let open = scan(0.0, 0.0, &[f32::INFINITY], 8.0);
    for _ in 0..30 {
        g.insert_scan(&pose, &open);
    }
    assert_eq!(
        g.state_at(2.1, 0.1),
        CellState::Free,
        "a moved obstacle clears"
    );
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(f32::MAX),
        Just(-f32::MAX),
        -100.0f32..100.0,
        any::<f32>(),
    ]
}

proptest! {
    #[test]
    fn garbage_scans_and_poses_never_panic(
        x in any_f32(), y in any_f32(), yaw in any_f32(),
        amin in any_f32(), inc in any_f32(), rmax in any_f32(),
        ranges in prop::collection::vec(any_f32(), 0..MAX_BEAMS),
        centre in (any_f32(), any_f32()),
    ) {
        let mut g: Box<OccupancyGrid<64, 64>> = Box::new(OccupancyGrid::new((0.0, 0.0)));
        let s = scan(amin, inc, &ranges, rmax);
        g.insert_scan(&Pose { x, y, yaw }, &s);
        g.insert_scan(&Pose { x: 0.0, y: 0.0, yaw: 0.0 }, &s);
        g.recentre(centre);
        let _ = g.is_occupied(x, y);
        let _ = g.cost(x, y);
        g.set_occupied(x, y);
    }
}
