//! Everything a simulated run is built from: the mission, the scenario, the
//! weather of this run (which uncertain edges are blocked) and the world raster.

use std::path::Path;

use base_core::graph::Graph;
use base_core::load::{self, LoadedMission};
use base_core::sim::weather::{derive_seed, rng, uniform};

use crate::scenario::{ObstaclePlace, Scenario, ScenarioError};
use crate::world::{Obstacle, World, WorldConfig};

#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Mission(#[from] load::LoadError),
    #[error(transparent)]
    Strict(#[from] load::StrictError),
    #[error("{scenario}: blocked edge `{name}`: {why}")]
    BlockedEdge {
        scenario: String,
        name: String,
        why: String,
    },
    #[error("{scenario}: obstacle at node `{node}`: no such node in the mission graph")]
    ObstacleNode { scenario: String, node: String },
    #[error("{0}: a simulated mission needs at least one agent")]
    NoAgents(String),
    #[error("{mission}: {count} agents, but the link addresses 1..=254 allow at most 254")]
    TooManyAgents { mission: String, count: usize },
}

/// The default simulation cap as a multiple of the mission's longest route
/// time ([`Setup::default_cap_s`]).
pub const CAP_FACTOR: f64 = 4.0;
/// The shortest default simulation cap, seconds (boot, links, first plan).
pub const CAP_FLOOR_S: f64 = 300.0;

/// A ready-to-run setup.
#[derive(Clone, Debug)]
pub struct Setup {
    pub loaded: LoadedMission,
    pub scenario: Scenario,
    /// Per edge: blocked in this run.
    pub blocked: Vec<bool>,
    pub world: World,
}

/// Resolves an edge name `A-B` (either order) to its index.
pub fn edge_by_name(graph: &Graph, name: &str) -> Result<usize, String> {
    let (a, b) = name
        .split_once('-')
        .ok_or_else(|| "expected `FROM-TO` node names".to_string())?;
    let (na, nb) = (
        graph
            .node_by_name(a.trim())
            .ok_or_else(|| format!("no node `{}`", a.trim()))?,
        graph
            .node_by_name(b.trim())
            .ok_or_else(|| format!("no node `{}`", b.trim()))?,
    );
    graph
        .edges
        .iter()
        .position(|e| (e.a == na && e.b == nb) || (e.a == nb && e.b == na))
        .ok_or_else(|| format!("no edge between `{a}` and `{b}`"))
}

/// The name `A-B` of edge `e`.
pub fn edge_name(graph: &Graph, e: usize) -> String {
    graph.edge_label(shared_msgs::EdgeId(e as u16))
}

impl Setup {
    /// Loads `scenario` (or a plain run of `mission`) and fixes the weather.
    pub fn load(
        scenario: Option<&Path>,
        mission: Option<&Path>,
        seed: Option<u64>,
    ) -> Result<Setup, SetupError> {
        let mut sc = match (scenario, mission) {
            (Some(s), _) => Scenario::load(s)?,
            (None, Some(m)) => Scenario::plain(m, seed.unwrap_or(1)),
            (None, None) => {
                Scenario::plain(Path::new("examples/fig1/fig1.toml"), seed.unwrap_or(1))
            }
        };
        if let Some(m) = mission {
            sc.mission = m.to_path_buf();
        }
        if let Some(s) = seed {
            sc.seed = s;
        }
        Self::from_scenario(sc)
    }

    /// [`Setup::load`] as a program starts: the mission's loader warnings are
    /// logged once each ([`load::report_warnings`]), or under `strict` refuse
    /// the setup, naming them.
    pub fn load_checked(
        scenario: Option<&Path>,
        mission: Option<&Path>,
        seed: Option<u64>,
        strict: bool,
    ) -> Result<Setup, SetupError> {
        let setup = Self::load(scenario, mission, seed)?;
        load::report_warnings(&setup.loaded.warnings, strict)?;
        Ok(setup)
    }

    pub fn from_scenario(sc: Scenario) -> Result<Setup, SetupError> {
        let loaded = load::load_mission_full(&sc.mission)?;
        let name = sc.path.display().to_string();
        let graph = &loaded.mission.graph;
        if loaded.mission.agents.is_empty() {
            return Err(SetupError::NoAgents(sc.mission.display().to_string()));
        }
        if loaded.mission.agents.len() > 254 {
            return Err(SetupError::TooManyAgents {
                mission: sc.mission.display().to_string(),
                count: loaded.mission.agents.len(),
            });
        }
        let blocked = match &sc.blocked {
            Some(names) => {
                let mut b = vec![false; graph.edges.len()];
                for n in names {
                    let e = edge_by_name(graph, n).map_err(|why| SetupError::BlockedEdge {
                        scenario: name.clone(),
                        name: n.clone(),
                        why,
                    })?;
                    if graph.edges[e].p_blocked <= 0.0 {
                        return Err(SetupError::BlockedEdge {
                            scenario: name.clone(),
                            name: n.clone(),
                            why: "the edge is known open (p_blocked = 0)".into(),
                        });
                    }
                    b[e] = true;
                }
                b
            }
            None => {
                let mut r = rng(derive_seed(sc.seed, 0x05EA_74E5));
                graph
                    .edges
                    .iter()
                    .map(|e| uniform(&mut r) < e.p_blocked)
                    .collect()
            }
        };
        let mut obstacles = Vec::new();
        for o in &sc.obstacles {
            obstacles.push(match o {
                ObstaclePlace::Fixed(ob) => ob.clone(),
                ObstaclePlace::AtNode { node, r } => {
                    let n = graph
                        .node_by_name(node)
                        .ok_or_else(|| SetupError::ObstacleNode {
                            scenario: name.clone(),
                            node: node.clone(),
                        })?;
                    let (x, y) = graph.node(n).enu;
                    Obstacle::Disc { x, y, r: *r }
                }
            });
        }
        let world = World::build(
            graph,
            &blocked,
            &WorldConfig::default(),
            &obstacles,
            &sc.slow,
        );
        Ok(Setup {
            loaded,
            scenario: sc,
            blocked,
            world,
        })
    }

    pub fn graph(&self) -> &Graph {
        &self.loaded.mission.graph
    }

    /// The default simulation cap, seconds: [`CAP_FACTOR`] × the longest
    /// agent's route at its nominal speed (the guaranteed route where there is
    /// one, the optimistic one otherwise), and at least [`CAP_FLOOR_S`]. A run
    /// that needs more has gone wrong; a cap of a fixed hour would either cut
    /// a long mission short or let a short one spin for an hour.
    pub fn default_cap_s(&self) -> f64 {
        let m = &self.loaded.mission;
        let longest_s = m
            .agents
            .iter()
            .zip(m.route_bounds())
            .filter_map(|(a, b)| Some(b.guaranteed_m.or(b.optimistic_m)? / a.speed_mps))
            .fold(0.0, f64::max);
        (CAP_FACTOR * longest_s).max(CAP_FLOOR_S)
    }

    /// Names of the blocked edges of this run.
    pub fn blocked_names(&self) -> Vec<String> {
        (0..self.blocked.len())
            .filter(|&e| self.blocked[e])
            .map(|e| edge_name(self.graph(), e))
            .collect()
    }
}
