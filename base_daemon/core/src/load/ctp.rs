//! The standard CTP benchmark format (Eyerich, Keller & Helmert 2010), as in
//! `benchmarks/ctp/`:
//!
//! ```text
//! p N M              N nodes, M edges
//! e u v p_open cost  one line per undirected edge, nodes 1-indexed
//! ```
//!
//! Blank lines and lines starting with `c` or `#` are comments. The result is a
//! one-agent [`Mission`]: agent `agent`, speed 1.0 m/s (so time = cost), start
//! node `1`, goal node `N`; node names are `"1"..="N"`; `p_blocked = 1 - p_open`,
//! `length_m = cost`. The file has no geometry, so the nodes get synthetic
//! positions for drawing only: node `i` (1-based) sits on a circle of radius
//! [`CIRCLE_RADIUS_M`] around the datum (0°, 0°) at angle 2π(i-1)/N, and its
//! `geo` is that ENU point converted back to WGS84 through the datum's local
//! frame. Edge polylines are the two end points. Lengths always come from `cost`.
//! A second edge between the same two nodes is kept, with a warning
//! ([`super::warning`]).

use std::collections::HashMap;
use std::path::Path;

use shared_msgs::geo::LocalFrame;
use shared_msgs::{GeoPoint, NodeId};

use super::error::{LoadError, Location, Problem};
use super::warning::{Loaded, Warning, WarningKind};
use super::{EDGE_LENGTH_M, MAX_EDGES, MAX_NODES, P_BLOCKED, P_OPEN, file_stem, read_text};
use crate::graph::{AgentSpec, Edge, Graph, Mission, Node, PlannerSettings};

/// Radius of the circle the synthetic node positions lie on, metres.
pub const CIRCLE_RADIUS_M: f64 = 100.0;

/// Parses a CTP benchmark; `origin` (the file name) is used in errors and,
/// through its stem, as the mission name.
pub fn parse_ctp(text: &str, origin: &str) -> Result<Mission, LoadError> {
    parse_ctp_checked(text, origin).map(|l| l.value)
}

/// [`parse_ctp`] plus the warnings (a second edge between two nodes).
pub fn parse_ctp_checked(text: &str, origin: &str) -> Result<Loaded<Mission>, LoadError> {
    let err =
        |line: usize, problem: Problem| LoadError::invalid(origin, Location::Line(line), problem);
    let mut header: Option<(usize, usize, usize)> = None; // (line, N, M)
    let mut edges: Vec<(usize, usize, f64, f64)> = Vec::new();
    let mut warnings = Vec::new();
    // The line of the first edge between each pair of nodes (lower first).
    let mut pairs: HashMap<(usize, usize), usize> = HashMap::new();

    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('c') || line.starts_with('#') {
            continue;
        }
        let tokens: Vec<&str> = line.split_whitespace().collect();
        match tokens.first().copied() {
            Some("p") => {
                if header.is_some() {
                    return Err(err(line_no, Problem::Syntax("second `p` header".into())));
                }
                let [_, n, m] = tokens[..] else {
                    return Err(err(
                        line_no,
                        Problem::Syntax("header must be `p N M`".into()),
                    ));
                };
                let n = parse_count(n, "N").map_err(|p| err(line_no, p))?;
                let m = parse_count(m, "M").map_err(|p| err(line_no, p))?;
                if n == 0 {
                    return Err(err(
                        line_no,
                        Problem::Syntax("header declares 0 nodes".into()),
                    ));
                }
                if n > MAX_NODES {
                    return Err(err(line_no, too_many("nodes", n, MAX_NODES)));
                }
                if m > MAX_EDGES {
                    return Err(err(line_no, too_many("edges", m, MAX_EDGES)));
                }
                header = Some((line_no, n, m));
            }
            Some("e") => {
                let Some((_, n, _)) = header else {
                    return Err(err(
                        line_no,
                        Problem::Syntax("edge line before the `p N M` header".into()),
                    ));
                };
                let [_, u, v, p_open, cost] = tokens[..] else {
                    return Err(err(
                        line_no,
                        Problem::Syntax("edge line must be `e u v p_open cost`".into()),
                    ));
                };
                let u = parse_node(u, n).map_err(|p| err(line_no, p))?;
                let v = parse_node(v, n).map_err(|p| err(line_no, p))?;
                if u == v {
                    return Err(err(line_no, Problem::SelfLoop(u.to_string())));
                }
                let p_open = parse_f64(p_open, "p_open").map_err(|p| err(line_no, p))?;
                P_OPEN
                    .check("p_open", p_open)
                    .map_err(|r| err(line_no, Problem::from(r)))?;
                // A p_open so small that 1 - p_open rounds to 1 would make an edge
                // certainly blocked, which no graph may hold.
                P_BLOCKED
                    .check("p_blocked (1 - p_open)", 1.0 - p_open)
                    .map_err(|r| err(line_no, Problem::from(r)))?;
                let cost = parse_f64(cost, "cost").map_err(|p| err(line_no, p))?;
                EDGE_LENGTH_M
                    .check("cost", cost)
                    .map_err(|r| err(line_no, Problem::from(r)))?;
                if edges.len() >= MAX_EDGES {
                    return Err(err(line_no, too_many("edges", edges.len() + 1, MAX_EDGES)));
                }
                match pairs.get(&(u.min(v), u.max(v))) {
                    Some(&first) => warnings.push(Warning::new(
                        origin,
                        Location::Line(line_no),
                        WarningKind::DuplicateEdge {
                            a: u.min(v).to_string(),
                            b: u.max(v).to_string(),
                            first: Location::Line(first),
                        },
                    )),
                    None => {
                        pairs.insert((u.min(v), u.max(v)), line_no);
                    }
                }
                edges.push((u, v, p_open, cost));
            }
            Some(other) => {
                return Err(err(
                    line_no,
                    Problem::Syntax(format!("unknown line type `{other}` (expected `p` or `e`)")),
                ));
            }
            None => {}
        }
    }

    let Some((header_line, n, m)) = header else {
        return Err(LoadError::invalid(
            origin,
            Location::File,
            Problem::Syntax("no `p N M` header".into()),
        ));
    };
    if edges.len() != m {
        return Err(err(
            header_line,
            Problem::CountMismatch {
                what: "edges",
                declared: m,
                found: edges.len(),
            },
        ));
    }
    Ok(Loaded {
        value: build_mission(origin, n, &edges),
        warnings,
    })
}

/// Reads and parses a CTP benchmark file.
pub fn load_ctp(path: &Path) -> Result<Mission, LoadError> {
    load_ctp_checked(path).map(|l| l.value)
}

/// [`load_ctp`] plus the warnings.
pub fn load_ctp_checked(path: &Path) -> Result<Loaded<Mission>, LoadError> {
    let text = read_text(path, shared_msgs::files::MAX_GRAPH_FILE)?;
    parse_ctp_checked(&text, &path.display().to_string())
}

fn build_mission(origin: &str, n: usize, edges: &[(usize, usize, f64, f64)]) -> Mission {
    let datum = GeoPoint::default();
    let frame = LocalFrame::new(datum);
    let nodes: Vec<Node> = (0..n)
        .map(|i| {
            let angle = std::f64::consts::TAU * i as f64 / n as f64;
            let enu = (CIRCLE_RADIUS_M * angle.cos(), CIRCLE_RADIUS_M * angle.sin());
            let (lat, lon) = frame.to_geo_deg(enu.0, enu.1);
            Node {
                name: (i + 1).to_string(),
                geo: GeoPoint::from_degrees(lat, lon),
                enu,
            }
        })
        .collect();
    let edges: Vec<Edge> = edges
        .iter()
        .map(|&(u, v, p_open, cost)| Edge {
            a: NodeId((u - 1) as u16),
            b: NodeId((v - 1) as u16),
            length_m: cost,
            p_blocked: (1.0 - p_open).max(0.0),
            polyline: vec![nodes[u - 1].enu, nodes[v - 1].enu],
        })
        .collect();
    let graph = Graph::new(datum, nodes, edges);
    Mission {
        name: file_stem(origin),
        graph,
        agents: vec![AgentSpec {
            id: "agent".into(),
            speed_mps: 1.0,
            start: NodeId(0),
            goal: NodeId((n - 1) as u16),
        }],
        planner: PlannerSettings::default(),
    }
}

fn too_many(what: &'static str, count: usize, max: usize) -> Problem {
    Problem::TooMany { what, count, max }
}

fn parse_count(token: &str, field: &'static str) -> Result<usize, Problem> {
    token
        .parse::<usize>()
        .map_err(|_| Problem::Syntax(format!("{field} = `{token}` is not a non-negative integer")))
}

fn parse_node(token: &str, n: usize) -> Result<usize, Problem> {
    match token.parse::<usize>() {
        Ok(v) if (1..=n).contains(&v) => Ok(v),
        _ => Err(Problem::UnknownNode(token.to_string())),
    }
}

fn parse_f64(token: &str, field: &'static str) -> Result<f64, Problem> {
    let v: f64 = token
        .parse()
        .map_err(|_| Problem::Syntax(format!("{field} = `{token}` is not a number")))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Problem::NonFinite { field })
    }
}
