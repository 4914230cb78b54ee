//! Static RAM of the navigation stack (`size_of`), held to budgets so growth is noticed.
//! Run with `--nocapture` to print the figures.

use agent_fw::nav::gridplan::GridPlanner;
use agent_fw::nav::mppi::Mppi;
use agent_fw::nav::navigator::{DefaultNavStack, Navigator};
use agent_fw::perception::map::{CostMap, GRID_DIM, OccupancyGrid};

#[test]
fn ram_budgets() {
    let grid = size_of::<OccupancyGrid<GRID_DIM, GRID_DIM>>();
    let costmap = size_of::<CostMap<GRID_DIM, GRID_DIM>>();
    let planner = size_of::<GridPlanner<GRID_DIM, GRID_DIM>>();
    let mppi = size_of::<Mppi<2000, 56>>();
    let navigator = size_of::<Navigator<2000, 56>>();
    let stack = size_of::<DefaultNavStack>();
    println!(
        "grid {grid} B, costmap {costmap} B, planner (incl. costmap) {planner} B, \
         Mppi<2000,56> {mppi} B, Navigator {navigator} B, DefaultNavStack {stack} B"
    );
    assert!(grid <= GRID_DIM * GRID_DIM + 16, "one byte per cell");
    // g (4 B) + flags (1 B) + cost layer (1 B) per cell, 8 B per open-list entry, + LUTs.
    assert!(planner < GRID_DIM * GRID_DIM * 6 + 8 * 8192 + 4096);
    // No K × T buffer: the controller's size does not grow with the batch.
    assert_eq!(mppi, size_of::<Mppi<8000, 56>>());
    assert!(mppi < 24 * 1024);
    assert!(stack < 400 * 1024);
}
