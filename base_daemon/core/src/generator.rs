//! The seeded mission generator (`base_daemon gen`): larger team missions than
//! anyone draws by hand, written as the operator's own files (a GeoJSON graph
//! and a mission TOML) so that every tool loads them as it loads `fig1`.
//!
//! A mission has `nodes` nodes uniform in a square around a datum, joined to
//! their nearest neighbours ([`crate::sim::random::Layout`]): a known-open
//! spanning tree (so every weather is good) and, among the other roads,
//! exactly `unknown` uncertain ones with `p_blocked` uniform in
//! [[`P_MIN`], [`P_MAX`]): first the shortcuts on the agents' shortest
//! routes (so that the uncertainty matters to the plan), then others. Agents cycle through the [`CLASSES`] (a fast scout,
//! a medium vehicle, a heavy one 8× slower than the scout, as in the paper),
//! with distinct starts and goals at least half the square apart where the
//! graph allows. Same spec, same files, byte for byte.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use shared_msgs::files::{FileError, write_atomic};
use shared_msgs::geo::LocalFrame;
use shared_msgs::{GeoPoint, NodeId};

use crate::graph::{AgentSpec, Graph, Mission, Node, PlannerSettings};
use crate::paths::{dijkstra, lengths_where};
use crate::sim::random::{Layout, SIDE_M};
use crate::sim::{SimRng, rng, uniform};

/// Uncertain roads' blocking probabilities are uniform in `[P_MIN, P_MAX)`.
pub const P_MIN: f64 = 0.2;
pub const P_MAX: f64 = 0.8;

/// The vehicle classes agents cycle through: speed (m/s) and the mission
/// file's `vehicle`.
pub const CLASSES: [(f64, &str); 3] = [(2.0, "scout"), (1.0, "other"), (0.25, "heavy")];

/// Largest team and graph the generator makes (the planner's limits are
/// checked again when the files are loaded).
pub const MAX_AGENTS: usize = 64;
pub const MAX_NODES: usize = 2000;

/// What to generate.
#[derive(Clone, Debug, PartialEq)]
pub struct GenSpec {
    pub nodes: usize,
    pub agents: usize,
    /// Exactly this many uncertain edges.
    pub unknown: usize,
    pub seed: u64,
    /// The mission's (and the files') name; default `team{agents}-{nodes}n-s{seed}`.
    pub name: Option<String>,
    /// The centre of the square.
    pub datum: GeoPoint,
}

impl GenSpec {
    pub fn new(nodes: usize, agents: usize, unknown: usize, seed: u64) -> Self {
        GenSpec {
            nodes,
            agents,
            unknown,
            seed,
            name: None,
            // Near the paper's test site.
            datum: GeoPoint::from_degrees(42.3566, -71.1018),
        }
    }

    pub fn name(&self) -> String {
        self.name
            .clone()
            .unwrap_or_else(|| format!("team{}-{}n-s{}", self.agents, self.nodes, self.seed))
    }
}

/// Why a spec cannot be generated.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GenError {
    #[error("--nodes {0}: a mission needs 2 to {MAX_NODES} nodes")]
    Nodes(usize),
    #[error("--agents {0}: a mission needs 1 to {MAX_AGENTS} agents")]
    Agents(usize),
    #[error(
        "--unknown {asked}: this {nodes}-node graph has only {available} roads off its spanning tree that can be uncertain"
    )]
    Unknown {
        asked: usize,
        available: usize,
        nodes: usize,
    },
    #[error("--name `{0}`: use letters, digits, `-`, `_` and `.` only")]
    Name(String),
}

/// A generated mission (the files hold the same, to 1e-7° of position).
pub fn generate(spec: &GenSpec) -> Result<Mission, GenError> {
    if !(2..=MAX_NODES).contains(&spec.nodes) {
        return Err(GenError::Nodes(spec.nodes));
    }
    if !(1..=MAX_AGENTS).contains(&spec.agents) {
        return Err(GenError::Agents(spec.agents));
    }
    let name = spec.name();
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
    {
        return Err(GenError::Name(name));
    }
    let mut r = rng(spec.seed);
    let mut layout = Layout::random(spec.nodes, &mut r);
    if spec.unknown > layout.extra.len() {
        return Err(GenError::Unknown {
            asked: spec.unknown,
            available: layout.extra.len(),
            nodes: spec.nodes,
        });
    }
    // Centre the square on the datum; round positions to what the file holds.
    let frame = LocalFrame::new(spec.datum);
    let half = SIDE_M / 2.0;
    let mut nodes = Vec::with_capacity(spec.nodes);
    for (i, p) in layout.pts.iter_mut().enumerate() {
        let (lat, lon) = frame.to_geo_deg(p.0 - half, p.1 - half);
        let geo = GeoPoint::from_degrees(lat, lon);
        let enu = frame.to_enu_deg(geo.lat_deg(), geo.lon_deg());
        *p = enu;
        nodes.push(Node {
            name: format!("n{i}"),
            geo,
            enu,
        });
    }
    let agents = place_agents(&mut r, &layout.pts, spec.agents);
    let uncertain = uncertain_roads(&mut r, &layout, &nodes, &agents, spec);
    let mut edges: Vec<_> = layout
        .tree
        .iter()
        .map(|&(a, b)| layout.edge(a, b, 0.0))
        .collect();
    for (k, &(a, b)) in layout.extra.iter().enumerate() {
        let p = if uncertain.contains(&k) {
            round(P_MIN + (P_MAX - P_MIN) * uniform(&mut r), 100.0)
        } else {
            0.0
        };
        edges.push(layout.edge(a, b, p));
    }
    for e in &mut edges {
        e.length_m = round(e.length_m, 100.0);
    }
    Ok(Mission {
        name,
        graph: Graph::new(spec.datum, nodes, edges),
        agents,
        planner: PlannerSettings::default(),
    })
}

/// Which of the layout's off-tree roads are uncertain (indices into
/// `layout.extra`): first the shortcuts on the agents' all-open shortest
/// routes (where uncertainty matters to the plan), then others at random.
fn uncertain_roads(
    r: &mut SimRng,
    layout: &Layout,
    nodes: &[Node],
    agents: &[AgentSpec],
    spec: &GenSpec,
) -> Vec<usize> {
    let tree = layout.tree.len();
    let open: Vec<_> = layout
        .tree
        .iter()
        .chain(&layout.extra)
        .map(|&(a, b)| layout.edge(a, b, 0.0))
        .collect();
    let g = Graph::new(spec.datum, nodes.to_vec(), open);
    let mut on_route: Vec<usize> = Vec::new();
    for a in agents {
        let sp = dijkstra(&g, a.start, lengths_where(&g, |_| true));
        for e in sp.edges_to(a.goal).unwrap_or_default() {
            if let Some(k) = (e.0 as usize).checked_sub(tree)
                && !on_route.contains(&k)
            {
                on_route.push(k);
            }
        }
    }
    let first = spec.unknown.min(on_route.len());
    let mut picked: Vec<usize> = choose(r, on_route.len(), first)
        .into_iter()
        .map(|i| on_route[i])
        .collect();
    let rest: Vec<usize> = (0..layout.extra.len())
        .filter(|k| !on_route.contains(k))
        .collect();
    picked.extend(
        choose(r, rest.len(), spec.unknown - first)
            .into_iter()
            .map(|i| rest[i]),
    );
    picked
}

fn round(x: f64, per_unit: f64) -> f64 {
    (x * per_unit).round() / per_unit
}

/// `k` distinct indices below `n`, by a seeded partial Fisher–Yates shuffle.
fn choose(r: &mut SimRng, n: usize, k: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..k.min(n) {
        let j = i + ((uniform(r) * (n - i) as f64) as usize).min(n - i - 1);
        idx.swap(i, j);
    }
    idx.truncate(k.min(n));
    idx
}

/// Distinct starts (while nodes last), each goal the farthest of a few random
/// picks at least half the square from the start.
fn place_agents(r: &mut SimRng, pts: &[(f64, f64)], agents: usize) -> Vec<AgentSpec> {
    let n = pts.len();
    let starts = choose(r, n, agents.min(n));
    (0..agents)
        .map(|k| {
            let start = starts.get(k).copied().unwrap_or(k % n);
            let mut goal = (start + 1) % n;
            let mut best = -1.0;
            for _ in 0..8 {
                let g = ((uniform(r) * n as f64) as usize).min(n - 1);
                let d = (pts[g].0 - pts[start].0).hypot(pts[g].1 - pts[start].1);
                if g != start && d > best {
                    (goal, best) = (g, d);
                }
                if best >= SIDE_M / 2.0 {
                    break;
                }
            }
            let (speed_mps, vehicle) = CLASSES[k % CLASSES.len()];
            AgentSpec {
                id: format!("{vehicle}{k}"),
                speed_mps,
                start: NodeId(start as u16),
                goal: NodeId(goal as u16),
            }
        })
        .collect()
}

/// The vehicle class of a generated agent's speed.
fn vehicle_of(speed_mps: f64) -> &'static str {
    CLASSES
        .iter()
        .find(|(s, _)| *s == speed_mps)
        .map_or("other", |(_, v)| v)
}

/// `s` as a JSON string literal (quoted and escaped).
fn json_str(s: &str) -> String {
    geojson::JsonValue::from(s).to_string()
}

/// `s` as a TOML basic string (quoted and escaped).
fn toml_str(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// The mission's graph as RFC 7946 GeoJSON, as `load::geojson` reads it:
/// nodes first, then the edges with `p_blocked` and `length_m`, 7 decimals of
/// a degree (about 1 cm).
pub fn to_geojson(m: &Mission) -> String {
    let g = &m.graph;
    let pos = |n: &Node| format!("[{:.7}, {:.7}]", n.geo.lon_deg(), n.geo.lat_deg());
    let mut out = format!(
        "{{\"type\": \"FeatureCollection\", \"name\": {}, \"datum\": [{:.7}, {:.7}], \"features\": [\n",
        json_str(&m.name),
        g.datum.lon_deg(),
        g.datum.lat_deg()
    );
    let mut lines = Vec::with_capacity(g.nodes.len() + g.edges.len());
    for n in &g.nodes {
        lines.push(format!(
            "  {{\"type\": \"Feature\", \"properties\": {{\"node\": {}}}, \"geometry\": {{\"type\": \"Point\", \"coordinates\": {}}}}}",
            json_str(&n.name),
            pos(n)
        ));
    }
    for e in &g.edges {
        let (a, b) = (&g.nodes[e.a.0 as usize], &g.nodes[e.b.0 as usize]);
        lines.push(format!(
            "  {{\"type\": \"Feature\", \"properties\": {{\"from\": {}, \"to\": {}, \"p_blocked\": {}, \"length_m\": {}}}, \"geometry\": {{\"type\": \"LineString\", \"coordinates\": [{}, {}]}}}}",
            json_str(&a.name),
            json_str(&b.name),
            e.p_blocked,
            e.length_m,
            pos(a),
            pos(b)
        ));
    }
    out.push_str(&lines.join(",\n"));
    out.push_str("\n]}\n");
    out
}

/// The mission TOML for a graph file named `graph_file` (beside it); with the
/// generator's `spec`, a header naming the command and each agent's vehicle.
pub fn to_toml(m: &Mission, graph_file: &str, spec: Option<&GenSpec>) -> String {
    let mut out = String::new();
    if let Some(s) = spec {
        let _ = writeln!(
            out,
            "# Generated by `base_daemon gen --nodes {} --agents {} --unknown {} --seed {}`:\n\
             # {} nodes, {} edges ({} uncertain), {} agents. Regenerate rather than edit.",
            s.nodes,
            s.agents,
            s.unknown,
            s.seed,
            m.graph.nodes.len(),
            m.graph.edges.len(),
            m.graph.edges.iter().filter(|e| e.p_blocked > 0.0).count(),
            m.agents.len()
        );
    }
    let p = &m.planner;
    let _ = write!(
        out,
        "name = {}\ngraph = {}\n\n[planner]\nkind = {}\nrollouts = {}\nbudget_ms = {}\nseed = {}\n",
        toml_str(&m.name),
        toml_str(graph_file),
        toml_str(&p.kind),
        p.rollouts,
        p.budget_ms,
        p.seed
    );
    for a in &m.agents {
        let _ = write!(
            out,
            "\n[[agent]]\nid = {}\nspeed_mps = {}\nstart = {}\ngoal = {}\n",
            toml_str(&a.id),
            a.speed_mps,
            toml_str(&m.graph.nodes[a.start.0 as usize].name),
            toml_str(&m.graph.nodes[a.goal.0 as usize].name),
        );
        // A generated agent's class follows from its speed; others have none.
        if spec.is_some() {
            let _ = writeln!(out, "vehicle = \"{}\"", vehicle_of(a.speed_mps));
        }
    }
    out
}

/// Writes `DIR/NAME.geojson` and `DIR/NAME.toml` (each atomically); returns
/// the TOML's path.
pub fn write(dir: &Path, m: &Mission, spec: Option<&GenSpec>) -> Result<PathBuf, FileError> {
    let graph_file = format!("{}.geojson", m.name);
    write_atomic(&dir.join(&graph_file), to_geojson(m).as_bytes())?;
    let toml = dir.join(format!("{}.toml", m.name));
    write_atomic(&toml, to_toml(m, &graph_file, spec).as_bytes())?;
    Ok(toml)
}
