//! Helpers shared by the whole-system tests: loading scenarios from the
//! repository, running them in lockstep, and the checks every mission result
//! must pass (complete, every robot in its goal region, routes that are walks
//! on the graph, a finite makespan).

use std::path::{Path, PathBuf};

use base_core::graph::Graph;
use hil_sim::lockstep::{self, AgentReport, RunReport, RunSettings};
use hil_sim::scenario::Scenario;
use hil_sim::setup::{Setup, edge_by_name};

/// Simulated-time limit of every test run, s (the slowest fig1 mission needs ~1050 s).
pub const MAX_SIM_S: f64 = 2400.0;

/// The repository root (the workspace directory).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// Loads the scenario file at `rel` (relative to the repository root).
pub fn scenario(rel: &str) -> Scenario {
    let path = repo_root().join(rel);
    Scenario::load(&path).unwrap_or_else(|e| panic!("scenario {}: {e}", path.display()))
}

/// Builds the setup of a scenario (after the test has edited it).
pub fn setup_of(sc: Scenario) -> Setup {
    let name = sc.path.display().to_string();
    Setup::from_scenario(sc).unwrap_or_else(|e| panic!("setup {name}: {e}"))
}

/// The scenario at `rel` with its seed (and, if given, its weather) replaced.
pub fn setup_with(rel: &str, seed: u64, blocked: Option<&[&str]>) -> Setup {
    let mut sc = scenario(rel);
    sc.seed = seed;
    if let Some(b) = blocked {
        sc.blocked = Some(b.iter().map(|s| s.to_string()).collect());
    }
    setup_of(sc)
}

/// Stack of the thread a lockstep run gets: the firmware `Agent` (grid, planner
/// scratch, MPPI batch: several hundred KiB) is built by value, which overflows
/// the test harness's 2 MiB threads; the `hil_sim` binary runs it on the 8 MiB
/// main thread.
pub const RUN_STACK_BYTES: usize = 64 << 20;

/// Runs `setup` in lockstep with `planner` (on a thread with [`RUN_STACK_BYTES`]).
pub fn run(setup: &Setup, planner: &str) -> RunReport {
    let settings = RunSettings {
        planner: planner.into(),
        max_sim_s: MAX_SIM_S,
        ..RunSettings::default()
    };
    match with_big_stack(|| lockstep::run(setup, settings)) {
        Ok((report, _timing)) => report,
        Err(e) => panic!("lockstep run with {planner}: {e}"),
    }
}

/// The report of robot `id`.
pub fn agent<'a>(report: &'a RunReport, id: &str) -> &'a AgentReport {
    report
        .agents
        .iter()
        .find(|a| a.id == id)
        .unwrap_or_else(|| panic!("no agent `{id}` in the report"))
}

/// ENU position of the node `name`.
pub fn node_enu(graph: &Graph, name: &str) -> (f64, f64) {
    let n = graph
        .node_by_name(name)
        .unwrap_or_else(|| panic!("no node `{name}`"));
    graph.node(n).enu
}

/// Final belief about the edge `name` (`open` / `blocked` / `unknown`).
pub fn belief_of<'a>(setup: &Setup, report: &'a RunReport, name: &str) -> &'a str {
    let e = edge_by_name(setup.graph(), name).unwrap_or_else(|why| panic!("edge {name}: {why}"));
    report
        .belief
        .get(e)
        .map(String::as_str)
        .unwrap_or_else(|| panic!("the belief has no entry for edge {name}"))
}

/// Panics unless consecutive nodes of `route` are joined by an edge of `graph`
/// (a robot never teleports, and no node is repeated back to back).
pub fn assert_walk(graph: &Graph, who: &str, route: &[String]) {
    assert!(!route.is_empty(), "{who}: empty route");
    for w in route.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        assert!(
            edge_by_name(graph, &format!("{a}-{b}")).is_ok(),
            "{who}: route {} steps {a}→{b}, which is no edge of the graph",
            route.join("→")
        );
    }
}

/// The checks every finished mission passes: complete, a finite makespan equal
/// to the last robot's finish time, every robot finished inside its goal region
/// with a route that is a walk on the graph from its start to its goal.
pub fn assert_mission_consistent(setup: &Setup, report: &RunReport) {
    let what = format!(
        "{} run (events:\n{})",
        report.planner,
        report.events.join("\n")
    );
    assert!(
        report.complete,
        "{what}: incomplete, outcome {}",
        report.outcome
    );
    let makespan = report
        .makespan_s
        .unwrap_or_else(|| panic!("{what}: no makespan"));
    assert!(
        makespan.is_finite() && makespan > 0.0,
        "{what}: makespan {makespan}"
    );
    let mission = &setup.loaded.mission;
    let graph = setup.graph();
    let mut last_finish: f64 = 0.0;
    for spec in &mission.agents {
        let a = agent(report, &spec.id);
        let finished = a
            .finished_at_s
            .unwrap_or_else(|| panic!("{what}: {} never finished", a.id));
        last_finish = last_finish.max(finished);
        assert!(
            a.reached_goal_region,
            "{what}: {} ended {:.2} m from its goal",
            a.id, a.final_goal_distance_m
        );
        assert_walk(graph, &a.id, &a.route);
        assert_eq!(
            a.route.first().map(String::as_str),
            Some(graph.node(spec.start).name.as_str()),
            "{}: route does not begin at its start",
            a.id
        );
        assert_eq!(
            a.route.last().map(String::as_str),
            Some(graph.node(spec.goal).name.as_str()),
            "{}: route does not end at its goal",
            a.id
        );
        // The recorded trajectory ends where the report says the robot ended.
        let end = a.trajectory.last().map(|p| p.enu).unwrap_or_default();
        let goal = graph.node(spec.goal).enu;
        let d = (end.0 - goal.0).hypot(end.1 - goal.1);
        assert!(
            (d - a.final_goal_distance_m).abs() < 0.01,
            "{}: trajectory ends {d:.2} m from the goal, report says {:.2}",
            a.id,
            a.final_goal_distance_m
        );
        // Its samples carry simulated time, in order, the last at the end of the run.
        assert!(
            a.trajectory.windows(2).all(|w| w[0].t_s <= w[1].t_s),
            "{}: trajectory times go backwards",
            a.id
        );
        assert_eq!(
            a.trajectory.last().map(|p| p.t_s),
            Some(report.sim_time_s),
            "{}: the trajectory does not end at the end of the run",
            a.id
        );
    }
    assert!(
        (makespan - last_finish).abs() < 1e-6,
        "{what}: makespan {makespan} but the last robot finished at {last_finish}"
    );
}

/// Total time robot `a` waited within `radius` metres of `at` (ENU), s.
pub fn wait_near(a: &AgentReport, at: (f64, f64), radius: f64) -> f64 {
    a.waits
        .iter()
        .filter(|w| (w.at.0 - at.0).hypot(w.at.1 - at.1) <= radius)
        .map(|w| w.duration_s)
        .sum()
}

/// Index of the first occurrence of `node` in `route`.
pub fn first_visit(route: &[String], node: &str) -> Option<usize> {
    route.iter().position(|n| n == node)
}

/// Events of the log that mention `needle`.
pub fn events_with<'a>(report: &'a RunReport, needle: &str) -> Vec<&'a str> {
    report
        .events
        .iter()
        .filter(|e| e.contains(needle))
        .map(String::as_str)
        .collect()
}

/// Runs `f` on a thread with [`RUN_STACK_BYTES`] of stack (for tests that build
/// firmware pieces, e.g. a grid planner, by value), re-raising its panic.
pub fn with_big_stack<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    let outcome = std::thread::scope(|s| {
        std::thread::Builder::new()
            .stack_size(RUN_STACK_BYTES)
            .spawn_scoped(s, f)
            .expect("spawn a test thread")
            .join()
    });
    match outcome {
        Ok(v) => v,
        Err(panic) => std::panic::resume_unwind(panic),
    }
}
