//! `hil_sim demo`: the paper's Fig. 1 mission, run in the loop with the
//! collaborative and the non-collaborative planner on the same weather; a
//! table in the format of the paper's Table I, `report.json` and an SVG plot.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::lockstep::{self, RunReport, RunSettings, Timing};
use crate::setup::Setup;
use crate::svg;

/// The demo's whole output (deterministic for a seed: no wall-clock values).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DemoReport {
    pub mission: String,
    pub seed: u64,
    pub blocked: Vec<String>,
    pub runs: Vec<RunReport>,
}

/// Human name of a planner in the table.
pub fn planner_title(name: &str) -> &str {
    match name {
        "collab" => "Collaborative",
        "baseline" => "Non-collaborative",
        "clairvoyant" => "Clairvoyant",
        other => other,
    }
}

/// Attaches what one run is watched and paced by (its index among the
/// planners, its planner): monitor sinks, an operator inbox, a time scale.
pub type AttachFor<'a> =
    dyn FnMut(usize, &str, &mut RunSettings) -> Result<(), lockstep::LockstepError> + 'a;

/// Where the recording of the `index`-th planner's run goes when `--record
/// FILE` was given: FILE for the first, `FILE` with `-<planner>` before its
/// extension for each other one (`demo.mcap`, `demo-baseline.mcap`).
pub fn recording_path(file: &Path, index: usize, planner: &str) -> PathBuf {
    if index == 0 {
        return file.to_path_buf();
    }
    let stem = file
        .file_stem()
        .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
    let name = match file.extension() {
        Some(ext) => format!("{stem}-{planner}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{planner}"),
    };
    file.with_file_name(name)
}

/// Runs every planner on the setup's weather; `attach` gives each run its
/// monitor sinks (recorders, a console; none changes the run), operator
/// inbox and pace.
pub fn run(
    setup: &Setup,
    planners: &[String],
    max_sim_s: f64,
    attach: &mut AttachFor<'_>,
    mut progress: impl FnMut(&str),
) -> Result<(DemoReport, Vec<Timing>), lockstep::LockstepError> {
    let mut runs = Vec::new();
    let mut timings = Vec::new();
    for (i, p) in planners.iter().enumerate() {
        progress(&format!("running {} ({}) ...", planner_title(p), p));
        let mut settings = RunSettings {
            planner: p.clone(),
            max_sim_s,
            ..RunSettings::default()
        };
        attach(i, p, &mut settings)?;
        let (r, t) = lockstep::run(setup, settings)?;
        progress(&format!(
            "  {}: makespan {} in {:.1} s wall ({:.0}x real time)",
            p,
            r.makespan_s.map_or("-".into(), |m| format!("{m:.1} s")),
            t.wall_s,
            r.sim_time_s / t.wall_s.max(1e-9)
        ));
        runs.push(r);
        timings.push(t);
    }
    Ok((
        DemoReport {
            mission: setup.loaded.mission.name.clone(),
            seed: setup.scenario.seed,
            blocked: setup.blocked_names(),
            runs,
        },
        timings,
    ))
}

/// The Table I style summary.
pub fn table(report: &DemoReport, timings: &[Timing]) -> String {
    let mut s = String::new();
    let ids: Vec<String> = report
        .runs
        .first()
        .map(|r| r.agents.iter().map(|a| a.id.clone()).collect())
        .unwrap_or_default();
    let _ = writeln!(
        s,
        "mission {} (seed {}), blocked in this run: {}",
        report.mission,
        report.seed,
        if report.blocked.is_empty() {
            "none".into()
        } else {
            report.blocked.join(", ")
        }
    );
    let _ = write!(s, "{:<20}", "");
    for id in &ids {
        let _ = write!(s, " {:>12}", format!("dist {id}"));
    }
    for id in &ids {
        let _ = write!(s, " {:>14}", format!("wait {id}"));
    }
    let _ = writeln!(
        s,
        " {:>10} {:>14} {:>8}",
        "makespan", "plan ms avg/max", "decide"
    );
    for (r, t) in report.runs.iter().zip(timings) {
        let _ = write!(s, "{:<20}", planner_title(&r.planner));
        for a in &r.agents {
            let _ = write!(s, " {:>10.2} m", a.graph_distance_m);
        }
        for a in &r.agents {
            let _ = write!(
                s,
                " {:>14}",
                format!("{:.1}/{:.1} s", a.planned_wait_s, a.wait_s)
            );
        }
        let _ = writeln!(
            s,
            " {:>8} s {:>7.1}/{:<6.1} {:>8}",
            r.makespan_s.map_or("-".into(), |m| format!("{m:.1}")),
            t.mean_plan_ms(),
            t.max_plan_ms(),
            r.decisions
        );
    }
    let _ = writeln!(
        s,
        "(waits: planned by the team planner / measured: standing still while not at the goal)"
    );
    for r in report
        .runs
        .iter()
        .filter(|r| r.outcome == lockstep::TIMED_OUT)
    {
        let _ = writeln!(
            s,
            "{}: TIMED OUT: the mission had not ended when the simulation cap of {:.0} s stopped it (--max-sim-s)",
            planner_title(&r.planner),
            r.sim_time_s
        );
    }
    let _ = writeln!(
        s,
        "\nsimulated robots (driven distance, time to goal, final distance to goal):"
    );
    for r in &report.runs {
        for a in &r.agents {
            let _ = writeln!(
                s,
                "  {:<18} {:<8} drove {:>7.1} m, finished at {:>7} s, {:.2} m from its goal{}  route {}",
                planner_title(&r.planner),
                a.id,
                a.driven_m,
                a.finished_at_s.map_or("-".into(), |t| format!("{t:.1}")),
                a.final_goal_distance_m,
                if a.reached_goal_region {
                    ""
                } else {
                    " (NOT in the goal region)"
                },
                a.route.join("→")
            );
        }
    }
    let _ = writeln!(
        s,
        "\nplanned against realised (speeds: nominal = the mission's, learned = from the robots' results):"
    );
    for r in &report.runs {
        let _ = writeln!(
            s,
            "  {:<18} {} speeds: expected makespan at the first decision {}, realised {}",
            planner_title(&r.planner),
            r.speeds,
            r.expected_makespan_s
                .map_or("-".into(), |e| format!("{e:.1} s")),
            r.makespan_s.map_or("-".into(), |m| format!("{m:.1} s")),
        );
        for a in &r.agents {
            let _ = writeln!(
                s,
                "  {:<18} {:<8} nominal {:.3} m/s, effective {:.3} m/s ({:.0}%)",
                "",
                a.id,
                a.nominal_speed_mps,
                a.effective_speed_mps,
                100.0 * a.effective_speed_mps / a.nominal_speed_mps.max(1e-9)
            );
        }
    }
    s
}

/// Writes `report.json`, `timing.json` and `demo.svg` into `out`.
pub fn write_outputs(
    out: &Path,
    setup: &Setup,
    report: &DemoReport,
    timings: &[Timing],
) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    let json = serde_json::to_string_pretty(report).map_err(std::io::Error::other)?;
    std::fs::write(out.join("report.json"), json + "\n")?;
    let timing: Vec<_> = report
        .runs
        .iter()
        .zip(timings)
        .map(|(r, t)| serde_json::json!({"planner": r.planner, "wall_s": t.wall_s, "plan_ms": t.plan_ms}))
        .collect();
    std::fs::write(
        out.join("timing.json"),
        serde_json::to_string_pretty(&timing).map_err(std::io::Error::other)? + "\n",
    )?;
    let graph = setup.graph();
    let goal_of = |id: &str| {
        let m = &setup.loaded.mission;
        m.agents
            .iter()
            .find(|a| a.id == id)
            .map(|a| a.goal.0 as usize)
    };
    let panels: Vec<svg::Panel> = report
        .runs
        .iter()
        .map(|r| svg::Panel {
            title: format!(
                "{} — makespan {}",
                planner_title(&r.planner),
                r.makespan_s.map_or("-".into(), |m| format!("{m:.0} s"))
            ),
            agents: r
                .agents
                .iter()
                .map(|a| svg::AgentTrace {
                    id: a.id.clone(),
                    route: a
                        .route
                        .iter()
                        .filter_map(|n| graph.node_by_name(n))
                        .map(|n| n.0 as usize)
                        .collect(),
                    goal: goal_of(&a.id),
                    driven: a.trajectory.clone(),
                    waits: a.waits.iter().map(|w| (w.at, w.duration_s)).collect(),
                })
                .collect(),
        })
        .collect();
    std::fs::write(
        out.join("demo.svg"),
        svg::render(graph, &setup.blocked, &setup.world, &panels),
    )
}
