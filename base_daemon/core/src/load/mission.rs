//! The mission file (TOML): which graph, which agents, which planner.
//!
//! ```toml
//! name = "fig1"              # optional; default: the file stem
//! graph = "fig1.geojson"     # relative to this file; .geojson/.json, or a .graph CTP file
//!
//! [planner]                  # optional, and so is each key (defaults: PlannerSettings::default())
//! kind = "collab"            # one of planner::KNOWN
//! rollouts = 64              # PlannerSettings::ROLLOUTS: [1, 4096]
//! budget_ms = 200            # PlannerSettings::BUDGET_MS: [1, 600000]
//! seed = 1                   # any non-negative integer
//!
//! [[agent]]                  # one table per robot, at least one (at most MAX_AGENTS)
//! id = "jackal"              # unique, non-empty
//! speed_mps = 2.0            # AgentSpec::SPEED_MPS: [0.001, 100.0], finite
//! start = "SJ"               # node ids of the graph
//! goal = "GJ"
//! vehicle = "scout"          # optional: scout | heavy | other (default other)
//! ```
//!
//! Unknown keys are errors (so a mission has no warnings of its own; those of
//! its graph file are in [`LoadedMission::warnings`]). Errors carry the line of the offending key; errors
//! inside the graph file are wrapped with the line of the `graph` key. Numbers
//! are read as TOML integers or floats and checked against their ranges (the
//! constants on [`PlannerSettings`] and [`AgentSpec`]) before any is used, so
//! a huge count is an error naming it, never an allocation.

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use shared_msgs::{NodeId, VehicleClass};
use toml::Spanned;

use super::bounds::IntRange;
use super::error::{LoadError, Location, Problem};
use super::warning::{Loaded, Warning};
use super::{file_stem, read_text};
use crate::graph::{AgentSpec, Graph, Mission, PlannerSettings};

/// Most agents in a mission (`AgentId` is a `u8`, 0 being the base station).
pub const MAX_AGENTS: usize = u8::MAX as usize - 1;

fn other_class() -> VehicleClass {
    VehicleClass::Other
}

/// A mission plus what the file says beyond [`Mission`].
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedMission {
    pub mission: Mission,
    /// Per agent (same order as `mission.agents`): its vehicle kind.
    pub vehicles: Vec<VehicleClass>,
    /// The graph file, resolved against the mission's directory.
    pub graph_path: PathBuf,
    /// What the loaders ignored or changed (see [`super::warning`]).
    pub warnings: Vec<Warning>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MissionToml {
    name: Option<String>,
    graph: Spanned<String>,
    planner: Option<Spanned<PlannerToml>>,
    #[serde(default)]
    agent: Vec<Spanned<AgentToml>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlannerToml {
    kind: Option<Spanned<String>>,
    rollouts: Option<Spanned<i64>>,
    budget_ms: Option<Spanned<i64>>,
    seed: Option<Spanned<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AgentToml {
    id: Spanned<String>,
    speed_mps: Spanned<f64>,
    start: Spanned<String>,
    goal: Spanned<String>,
    #[serde(
        default = "other_class",
        deserialize_with = "VehicleClass::deserialize_name"
    )]
    vehicle: VehicleClass,
}

/// Parses a mission; `origin` (the file name) is used in errors and `base_dir`
/// resolves the relative graph path.
pub fn parse_mission(text: &str, origin: &str, base_dir: &Path) -> Result<Mission, LoadError> {
    parse_mission_full(text, origin, base_dir).map(|m| m.mission)
}

/// Reads and parses a mission file.
pub fn load_mission(path: &Path) -> Result<Mission, LoadError> {
    load_mission_full(path).map(|m| m.mission)
}

/// [`load_mission`] plus the warnings of its graph file.
pub fn load_mission_checked(path: &Path) -> Result<Loaded<Mission>, LoadError> {
    load_mission_full(path).map(|m| Loaded {
        value: m.mission,
        warnings: m.warnings,
    })
}

/// [`load_mission`] plus vehicle kinds, the resolved graph path and the warnings.
pub fn load_mission_full(path: &Path) -> Result<LoadedMission, LoadError> {
    let text = read_text(path, shared_msgs::files::MAX_MISSION_FILE)?;
    let base = path.parent().unwrap_or(Path::new("."));
    parse_mission_full(&text, &path.display().to_string(), base)
}

/// [`parse_mission`] plus vehicle kinds and the resolved graph path.
pub fn parse_mission_full(
    text: &str,
    origin: &str,
    base_dir: &Path,
) -> Result<LoadedMission, LoadError> {
    let at = |span: Range<usize>| Location::Line(line_of(text, span.start));
    let err = |span: Range<usize>, p: Problem| LoadError::invalid(origin, at(span), p);

    let file: MissionToml = toml::from_str(text).map_err(|e| {
        let loc = e.span().map_or(Location::File, at);
        LoadError::invalid(origin, loc, Problem::Syntax(e.message().to_string()))
    })?;

    // The planner's numbers are checked before the graph is even read.
    let planner = match file.planner {
        None => PlannerSettings::default(),
        Some(p) => planner_settings(p.into_inner()).map_err(|(span, p)| err(span, p))?,
    };

    let graph_span = file.graph.span();
    let graph_path = base_dir.join(file.graph.get_ref());
    let Loaded {
        value: graph,
        warnings,
    } = load_graph(&graph_path).map_err(|inner| LoadError::InGraph {
        file: origin.to_string(),
        at: at(graph_span.clone()),
        inner: Box::new(inner),
    })?;

    if file.agent.is_empty() {
        return Err(LoadError::invalid(
            origin,
            Location::File,
            Problem::Other("no agents (add at least one `[[agent]]` table)".into()),
        ));
    }
    if file.agent.len() > MAX_AGENTS {
        return Err(err(
            file.agent[MAX_AGENTS].span(),
            Problem::TooMany {
                what: "agents",
                count: file.agent.len(),
                max: MAX_AGENTS,
            },
        ));
    }
    let mut agents: Vec<AgentSpec> = Vec::with_capacity(file.agent.len());
    let mut vehicles = Vec::with_capacity(file.agent.len());
    for a in &file.agent {
        let a = a.get_ref();
        let id = a.id.get_ref().clone();
        if id.trim().is_empty() {
            return Err(err(a.id.span(), Problem::Other("agent id is empty".into())));
        }
        if agents.iter().any(|x| x.id == id) {
            return Err(err(a.id.span(), Problem::DuplicateAgent(id)));
        }
        let speed = *a.speed_mps.get_ref();
        AgentSpec::SPEED_MPS
            .check(&format!("agent `{id}`: speed_mps"), speed)
            .map_err(|r| err(a.speed_mps.span(), Problem::from(r)))?;
        let node = |role: &'static str, name: &Spanned<String>| -> Result<NodeId, LoadError> {
            graph.node_by_name(name.get_ref()).ok_or_else(|| {
                err(
                    name.span(),
                    Problem::UnknownAgentNode {
                        agent: id.clone(),
                        role,
                        node: name.get_ref().clone(),
                    },
                )
            })
        };
        let start = node("start", &a.start)?;
        let goal = node("goal", &a.goal)?;
        agents.push(AgentSpec {
            id,
            speed_mps: speed,
            start,
            goal,
        });
        vehicles.push(a.vehicle);
    }

    Ok(LoadedMission {
        mission: Mission {
            name: file.name.unwrap_or_else(|| file_stem(origin)),
            graph,
            agents,
            planner,
        },
        vehicles,
        graph_path,
        warnings,
    })
}

/// A mission's graph: GeoJSON, or the graph of a CTP benchmark file.
fn load_graph(path: &Path) -> Result<Loaded<Graph>, LoadError> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("graph") => super::ctp::load_ctp_checked(path).map(|l| l.map(|m| m.graph)),
        _ => super::geojson::load_geojson_checked(path),
    }
}

fn planner_settings(p: PlannerToml) -> Result<PlannerSettings, (Range<usize>, Problem)> {
    let d = PlannerSettings::default();
    let kind = match p.kind {
        None => d.kind,
        Some(k) => {
            let known = crate::planner::KNOWN.split(',').map(str::trim);
            if !known.clone().any(|n| n == k.get_ref()) {
                return Err((
                    k.span(),
                    Problem::BadProperty {
                        field: "kind",
                        why: format!(
                            "unknown planner `{}` (known: {})",
                            k.get_ref(),
                            crate::planner::KNOWN
                        ),
                    },
                ));
            }
            k.into_inner()
        }
    };
    let int = |v: Option<Spanned<i64>>, field: &str, range: IntRange, default: u64| match v {
        None => Ok(default),
        Some(v) => range
            .check_into::<u64>(field, *v.get_ref())
            .map_err(|r| (v.span(), Problem::from(r))),
    };
    let rollouts = int(
        p.rollouts,
        "rollouts",
        PlannerSettings::ROLLOUTS,
        u64::from(d.rollouts),
    )?;
    let settings = PlannerSettings {
        kind,
        // In range, so it fits.
        rollouts: u32::try_from(rollouts).unwrap_or(u32::MAX),
        budget_ms: int(
            p.budget_ms,
            "budget_ms",
            PlannerSettings::BUDGET_MS,
            d.budget_ms,
        )?,
        seed: int(p.seed, "seed", SEED, d.seed)?,
    };
    Ok(settings)
}

/// Valid mission seeds: any non-negative TOML integer.
pub const SEED: IntRange = IntRange::new(0, i64::MAX as i128);

/// The 1-based line of byte offset `pos` in `text`.
fn line_of(text: &str, pos: usize) -> usize {
    let pos = pos.min(text.len());
    text.as_bytes()[..pos]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}
