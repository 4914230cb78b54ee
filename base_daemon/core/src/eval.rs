//! Offline evaluation of team planners over sampled weathers (`base_daemon
//! eval`). Trial `i` draws its weather from a seed derived from `(seed, i)`,
//! rejecting bad weathers (some goal unreachable) and counting them, so every
//! planner meets the same good weathers (common random numbers) and the
//! figures are conditioned on good weather as in the CTP literature. Trials run
//! on worker threads; the report depends only on the inputs and the seed,
//! except for the planning wall times.
//!
//! Besides the coordinator's planners (run in [`TeamSim`], which applies the
//! paper's interrupt rule to every team decision), evaluation knows policies
//! that need no team decisions: `clairvoyant` is the true
//! bound (every agent's fastest route in the true weather from t = 0, no
//! waits: [`crate::sim::optimistic::true_bound`]) and every report can be
//! divided by it; `baseline` is the asynchronous optimistic team policy
//! ([`crate::sim::optimistic::run_optimistic`]: shared observations, each
//! agent replans only itself at each node, nobody waits). The synchronous,
//! paper-faithful variants run in `TeamSim` as `baseline-sync` (the paper's
//! non-collaborative planner, the coordinator's `baseline`) and
//! `clairvoyant-sync` (the omniscient planner under the interrupt rule: not a
//! bound, since the rule makes agents wait).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use serde::Serialize;
use serde::ser::SerializeMap;
use shared_msgs::NodeId;

use crate::graph::{Graph, Mission, PlannerSettings};
use crate::load::bounds::{IntRange, OutOfRange};
use crate::plan::{PlanError, TeamPlanner};
use crate::planner::clairvoyant::Clairvoyant;
use crate::planner::{self};
use crate::sim::optimistic::{Unreachable, run_optimistic, true_bound};
use crate::sim::{PaceModel, SimError, SimLimits, TeamSim, Weather, derive_seed, rng, sample_good};
use crate::speeds::SpeedModel;

/// Every name `eval --planners` takes.
pub const EVAL_PLANNERS: &str =
    "collab, baseline, baseline-sync, clairvoyant, clairvoyant-sync, exact";

/// The index of the seed stream a trial's true pace is drawn from.
pub const PACE_STREAM: u64 = 0x7061_6365; // "pace"

/// Bad weathers drawn in a row before a trial gives up.
pub const MAX_BAD_WEATHERS: usize = 100_000;

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("no planners given")]
    NoPlanners,
    #[error("planner `{0}` is listed twice")]
    DuplicatePlanner(String),
    #[error("trials must be at least 1")]
    NoTrials,
    /// A trial count, thread count or planner setting outside its range.
    #[error(transparent)]
    OutOfRange(#[from] OutOfRange),
    #[error("mission `{0}` has no agents")]
    NoAgents(String),
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(
        "trial {trial}: no good weather in {tries} draws (some goal is almost never reachable)"
    )]
    NoGoodWeather { trial: usize, tries: usize },
    #[error("trial {trial}, planner `{planner}`: {source}")]
    Unreachable {
        trial: usize,
        planner: String,
        source: Unreachable,
    },
    #[error("trial {trial}, planner `{planner}`: {source}")]
    Sim {
        trial: usize,
        planner: String,
        source: SimError,
    },
}

/// What to evaluate.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalConfig {
    pub planners: Vec<String>,
    pub trials: usize,
    pub seed: u64,
    /// Overrides the mission's planner time budget (a safety cap).
    pub budget_ms: Option<u64>,
    /// Overrides the mission's rollouts per candidate.
    pub rollouts: Option<u32>,
    /// Worker threads (0 = one per core).
    pub threads: usize,
    /// How fast agents really drive (`None`: at their planned speeds). Each
    /// trial draws its factors from a seed derived from the trial's, so
    /// every planner meets the same ones.
    pub pace: Option<PaceModel>,
    /// The speeds planners are shown: the mission's, or each agent's learned
    /// one (from the trial's completed drives, as the coordinator learns it).
    pub speeds: SpeedModel,
}

impl EvalConfig {
    /// Valid trial counts: every trial's result is kept for the report.
    pub const TRIALS: IntRange = IntRange::new(1, 100_000);
    /// Valid worker thread counts (0 = one per core).
    pub const THREADS: IntRange = IntRange::new(0, 256);

    /// Checks the counts and the overrides against their ranges (the
    /// planner's own in [`PlannerSettings`]).
    pub fn validate(&self) -> Result<(), OutOfRange> {
        if self.trials > 0 {
            Self::TRIALS.check("trials", self.trials as u64)?;
        }
        Self::THREADS.check("threads", self.threads as u64)?;
        if let Some(r) = self.rollouts {
            PlannerSettings::ROLLOUTS.check("rollouts", r)?;
        }
        if let Some(b) = self.budget_ms {
            PlannerSettings::BUDGET_MS.check("budget_ms", b)?;
        }
        if let Some(p) = &self.pace {
            p.validate()?;
        }
        Ok(())
    }
}

/// Per-agent means of one planner.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AgentReport {
    pub id: String,
    pub mean_distance_m: f64,
    pub mean_wait_s: f64,
}

/// One planner's figures over all trials.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlannerReport {
    pub name: String,
    pub mean_makespan: f64,
    /// Standard error of `mean_makespan`.
    pub stderr: f64,
    pub mean_plan_ms: f64,
    pub max_plan_ms: f64,
    pub agents: Vec<AgentReport>,
}

/// Planner name → value, serialized as a JSON object in planner order.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct PerPlanner(pub Vec<(String, f64)>);

impl PerPlanner {
    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }
}

impl Serialize for PerPlanner {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// One trial: its blocked edges (node names) and each planner's makespan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialReport {
    pub blocked: Vec<[String; 2]>,
    pub makespan: PerPlanner,
}

/// The whole evaluation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalReport {
    pub instance: String,
    pub trials: usize,
    pub bad_weather_fraction: f64,
    pub planners: Vec<PlannerReport>,
    pub per_trial: Vec<TrialReport>,
}

/// One planner's run on one trial.
struct Run {
    makespan: f64,
    distance: Vec<f64>,
    wait: Vec<f64>,
    plan_ms: Vec<f64>,
}

struct TrialResult {
    rejected: usize,
    blocked: Vec<[String; 2]>,
    runs: Vec<Run>,
}

/// Evaluates `planners` on `mission` over `trials` good weathers.
pub fn evaluate(
    mission: &Mission,
    planners: &[&str],
    trials: usize,
    seed: u64,
    budget_ms: Option<u64>,
    progress: impl FnMut(usize),
) -> Result<EvalReport, EvalError> {
    let config = EvalConfig {
        planners: planners.iter().map(|s| s.to_string()).collect(),
        trials,
        seed,
        budget_ms,
        rollouts: None,
        threads: 0,
        pace: None,
        speeds: SpeedModel::Nominal,
    };
    evaluate_with(mission, &config, progress)
}

/// A planner for one trial: the named one (reused across trials, reset by
/// `new_trial`) in the team simulator, a clairvoyant for the trial's weather in
/// the team simulator (`clairvoyant-sync`), or a policy without team
/// decisions: the true bound, the asynchronous optimistic team.
enum Slot {
    Named(Box<dyn TeamPlanner>),
    ClairvoyantSync,
    Bound,
    Optimistic,
}

impl Slot {
    fn for_name(name: &str, settings: &PlannerSettings) -> Result<Slot, PlanError> {
        Ok(match name {
            "clairvoyant" => Slot::Bound,
            "baseline" => Slot::Optimistic,
            "clairvoyant-sync" => Slot::ClairvoyantSync,
            "baseline-sync" => Slot::Named(planner::by_name("baseline", settings)?),
            n => Slot::Named(planner::by_name(n, settings).map_err(|e| match e {
                PlanError::UnknownPlanner { name, .. } => PlanError::UnknownPlanner {
                    name,
                    known: EVAL_PLANNERS,
                },
                other => other,
            })?),
        })
    }
}

fn check(
    mission: &Mission,
    config: &EvalConfig,
    settings: &PlannerSettings,
) -> Result<(), EvalError> {
    if config.planners.is_empty() {
        return Err(EvalError::NoPlanners);
    }
    if config.trials == 0 {
        return Err(EvalError::NoTrials);
    }
    config.validate()?;
    settings.validate()?;
    if mission.agents.is_empty() {
        return Err(EvalError::NoAgents(mission.name.clone()));
    }
    for (i, p) in config.planners.iter().enumerate() {
        if config.planners[..i].contains(p) {
            return Err(EvalError::DuplicatePlanner(p.clone()));
        }
        if p == "exact" {
            planner::exact::supports(&mission.graph, mission.agents.len())?;
        }
        drop(Slot::for_name(p, settings)?);
    }
    Ok(())
}

fn node_name(graph: &Graph, n: NodeId) -> String {
    graph
        .nodes
        .get(n.0 as usize)
        .map_or_else(|| n.0.to_string(), |x| x.name.clone())
}

fn run_trial(
    mission: &Mission,
    config: &EvalConfig,
    slots: &mut [Slot],
    trial: usize,
) -> Result<TrialResult, EvalError> {
    let graph = &mission.graph;
    let pairs: Vec<(NodeId, NodeId)> = mission.agents.iter().map(|a| (a.start, a.goal)).collect();
    let trial_seed = derive_seed(config.seed, trial as u64);
    let mut r = rng(trial_seed);
    let good =
        sample_good(graph, &pairs, &mut r, MAX_BAD_WEATHERS).ok_or(EvalError::NoGoodWeather {
            trial,
            tries: MAX_BAD_WEATHERS,
        })?;
    let weather: Weather = good.weather;
    // Drawn from a stream of its own, so the weathers do not depend on it.
    let pace = config.pace.as_ref().filter(|p| !p.is_exact()).map(|p| {
        p.draw(
            graph.edges.len(),
            &mut rng(derive_seed(trial_seed, PACE_STREAM)),
        )
    });
    let limits = SimLimits::for_problem(graph, &mission.agents);
    let mut runs = Vec::with_capacity(slots.len());
    for (slot, name) in slots.iter_mut().zip(&config.planners) {
        let mut clair;
        let planner: &mut dyn TeamPlanner = match slot {
            Slot::Bound | Slot::Optimistic => {
                let run = match slot {
                    Slot::Bound => true_bound(graph, &weather, &mission.agents, pace.as_ref()),
                    _ => run_optimistic(graph, &weather, &mission.agents, pace.as_ref()),
                }
                .map_err(|u| EvalError::Unreachable {
                    trial,
                    planner: name.clone(),
                    source: u,
                })?;
                runs.push(Run {
                    makespan: run.makespan_s(),
                    distance: run.agents.iter().map(|a| a.distance_m).collect(),
                    wait: vec![0.0; run.agents.len()],
                    plan_ms: Vec::new(),
                });
                continue;
            }
            Slot::Named(p) => {
                p.new_trial(trial_seed);
                p.as_mut()
            }
            Slot::ClairvoyantSync => {
                clair = match &pace {
                    Some(p) => Clairvoyant::with_pace(weather.clone(), p.clone()),
                    None => Clairvoyant::new(weather.clone()),
                };
                &mut clair
            }
        };
        let mut sim = TeamSim::new(graph, &weather, &mission.agents, limits);
        if let Some(p) = &pace {
            sim = sim.with_pace(p.clone());
        }
        let mut plan_ms = Vec::new();
        sim.run_with(planner, config.speeds, |d: Duration| {
            plan_ms.push(d.as_secs_f64() * 1e3)
        })
        .map_err(|source| EvalError::Sim {
            trial,
            planner: name.clone(),
            source,
        })?;
        let makespan = sim.makespan_s();
        runs.push(Run {
            makespan,
            distance: sim.agents.iter().map(|a| a.distance_m).collect(),
            wait: sim.agents.iter().map(|a| a.wait_s(makespan)).collect(),
            plan_ms,
        });
    }
    let blocked = weather
        .blocked_edges()
        .map(|e| {
            let ed = graph.edge(e);
            [node_name(graph, ed.a), node_name(graph, ed.b)]
        })
        .collect();
    Ok(TrialResult {
        rejected: good.rejected,
        blocked,
        runs,
    })
}

fn mean(xs: impl Iterator<Item = f64>) -> (f64, usize) {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (if n == 0 { 0.0 } else { s / n as f64 }, n)
}

/// [`evaluate`] with every option.
pub fn evaluate_with(
    mission: &Mission,
    config: &EvalConfig,
    mut progress: impl FnMut(usize),
) -> Result<EvalReport, EvalError> {
    let mut settings = mission.planner.clone();
    if let Some(b) = config.budget_ms {
        settings.budget_ms = b;
    }
    if let Some(r) = config.rollouts {
        settings.rollouts = r;
    }
    check(mission, config, &settings)?;
    let threads = match config.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    }
    .clamp(1, config.trials);
    let next = AtomicUsize::new(0);
    let abort = AtomicBool::new(false);
    let mut results: Vec<Option<TrialResult>> = (0..config.trials).map(|_| None).collect();
    let mut first_err: Option<(usize, EvalError)> = None;
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel();
        for _ in 0..threads {
            let tx = tx.clone();
            let (next, abort, settings) = (&next, &abort, &settings);
            scope.spawn(move || {
                let mut slots: Vec<Slot> = Vec::new();
                for name in &config.planners {
                    match Slot::for_name(name, settings) {
                        Ok(s) => slots.push(s),
                        Err(e) => {
                            let _ = tx.send((0, Err(EvalError::from(e))));
                            return;
                        }
                    }
                }
                while !abort.load(Ordering::Relaxed) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= config.trials {
                        break;
                    }
                    let r = run_trial(mission, config, &mut slots, i);
                    if tx.send((i, r)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut done = 0;
        for (i, r) in rx {
            match r {
                Ok(t) => {
                    if let Some(slot) = results.get_mut(i) {
                        *slot = Some(t);
                    }
                    done += 1;
                    progress(done);
                }
                Err(e) => {
                    abort.store(true, Ordering::Relaxed);
                    if first_err.as_ref().is_none_or(|(j, _)| i < *j) {
                        first_err = Some((i, e));
                    }
                }
            }
        }
    });
    if let Some((_, e)) = first_err {
        return Err(e);
    }
    let results: Vec<TrialResult> = results.into_iter().flatten().collect();
    let rejected: usize = results.iter().map(|t| t.rejected).sum();
    let n = results.len();
    let planners = config
        .planners
        .iter()
        .enumerate()
        .map(|(p, name)| {
            let runs = || results.iter().filter_map(move |t| t.runs.get(p));
            let (m, k) = mean(runs().map(|r| r.makespan));
            let var = if k > 1 {
                runs().map(|r| (r.makespan - m).powi(2)).sum::<f64>() / (k - 1) as f64
            } else {
                0.0
            };
            let (mean_plan_ms, _) = mean(runs().flat_map(|r| r.plan_ms.iter().copied()));
            let max_plan_ms = runs()
                .flat_map(|r| r.plan_ms.iter().copied())
                .fold(0.0, f64::max);
            let agents = mission
                .agents
                .iter()
                .enumerate()
                .map(|(a, spec)| AgentReport {
                    id: spec.id.clone(),
                    mean_distance_m: mean(runs().filter_map(|r| r.distance.get(a).copied())).0,
                    mean_wait_s: mean(runs().filter_map(|r| r.wait.get(a).copied())).0,
                })
                .collect();
            PlannerReport {
                name: name.clone(),
                mean_makespan: m,
                stderr: (var / k.max(1) as f64).sqrt(),
                mean_plan_ms,
                max_plan_ms,
                agents,
            }
        })
        .collect();
    let per_trial = results
        .into_iter()
        .map(|t| TrialReport {
            blocked: t.blocked,
            makespan: PerPlanner(
                config
                    .planners
                    .iter()
                    .cloned()
                    .zip(t.runs.iter().map(|r| r.makespan))
                    .collect(),
            ),
        })
        .collect();
    Ok(EvalReport {
        instance: mission.name.clone(),
        trials: n,
        bad_weather_fraction: if n + rejected == 0 {
            0.0
        } else {
            rejected as f64 / (n + rejected) as f64
        },
        planners,
        per_trial,
    })
}
