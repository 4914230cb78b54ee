//! The navigation graph as RFC 7946 GeoJSON (DESIGN.md, "File contracts"), as
//! QGIS and geojson.io write it.
//!
//! - A FeatureCollection. Optional top-level foreign member `"datum": [lon, lat]`
//!   anchors the local ENU frame; without it the datum is the first node.
//! - Node: a `Point` feature with property `node` (a string; a number is taken
//!   as its decimal text). Node ids become dense `NodeId`s in file order.
//! - Edge: a `LineString` (or single-part `MultiLineString`) feature with
//!   properties `from`, `to` (node ids, strings or numbers), optional
//!   `p_blocked` (0 ≤ p < 1, absent or null = 0) and optional `length_m`
//!   (> 0). Numbers may also be written as numeric strings (QGIS text fields).
//!   Edges are undirected; `EdgeId`s follow file order (edge features only).
//! - The polyline must start within [`ENDPOINT_TOLERANCE_M`] of `from` and end
//!   within it of `to`; a line drawn `to` → `from` is reversed. Its end vertices
//!   are snapped onto the node positions (a warning when one moves more than
//!   [`SNAP_REPORT_M`]).
//! - Length, unless `length_m` is given: the sum over segments of the horizontal
//!   distance in a local ENU frame anchored at each segment's first vertex
//!   (`shared_msgs::geo::LocalFrame`: exact WGS84 geodetic → ECEF → ENU), which
//!   matches the ellipsoidal geodesic to better than 1e-6 for segments of a few
//!   kilometres.
//! - Two edges may join the same two nodes (parallel roads); the second gets a
//!   warning, since it is more often a feature drawn twice.
//! - Features with other geometries (polygons, multipoints, no geometry) are
//!   ignored with a warning; so are properties other than the ones above and
//!   the [`ANNOTATION_PROPERTIES`] (see [`super::warning`]).

use std::collections::HashMap;
use std::path::Path;

use geojson::{Feature, GeoJson, GeometryValue, JsonObject, JsonValue, Position};
use shared_msgs::geo::LocalFrame;
use shared_msgs::{GeoPoint, NodeId};

use super::error::{LoadError, Location, Problem};
use super::warning::{FeatureRole, Loaded, Warning, WarningKind};
use super::{EDGE_LENGTH_M, MAX_EDGES, MAX_NODES, P_BLOCKED, read_text};
use crate::graph::{Edge, Graph, Node};

/// How far a polyline end may be from its node, metres.
pub const ENDPOINT_TOLERANCE_M: f64 = 5.0;

/// A polyline end snapped farther than this onto its node is reported, metres
/// (about the precision of seven decimals of a degree: a line drawn with
/// snapping on moves by less).
pub const SNAP_REPORT_M: f64 = 0.01;

/// Properties for people (labels, notes) that any feature may carry: read by
/// nobody, and not reported as unknown.
pub const ANNOTATION_PROPERTIES: &[&str] = &["name", "role", "description", "comment"];
/// The properties a node feature is read for.
pub const NODE_PROPERTIES: &[&str] = &["node"];
/// The properties an edge feature is read for.
pub const EDGE_PROPERTIES: &[&str] = &["from", "to", "p_blocked", "length_m"];

/// Parses a GeoJSON graph; `origin` (the file name) is used in errors.
pub fn parse_geojson(text: &str, origin: &str) -> Result<Graph, LoadError> {
    parse_geojson_checked(text, origin).map(|l| l.value)
}

/// [`parse_geojson`] plus the warnings: ignored features and properties,
/// parallel edges, snapped polyline ends.
pub fn parse_geojson_checked(text: &str, origin: &str) -> Result<Loaded<Graph>, LoadError> {
    let fc = match text.parse::<GeoJson>() {
        Ok(GeoJson::FeatureCollection(fc)) => fc,
        Ok(other) => {
            let kind = match other {
                GeoJson::Geometry(_) => "a Geometry",
                GeoJson::Feature(_) => "a single Feature",
                GeoJson::FeatureCollection(_) => "a FeatureCollection",
            };
            return Err(file_err(
                origin,
                Problem::Syntax(format!("expected a FeatureCollection, found {kind}")),
            ));
        }
        Err(e) => return Err(json_err(origin, e)),
    };

    // Pass 1: nodes, in file order.
    let mut warnings: Vec<Warning> = Vec::new();
    let mut raw_nodes: Vec<(String, f64, f64)> = Vec::new(); // (name, lat, lon)
    let mut ids: HashMap<String, NodeId> = HashMap::new();
    for (index, f) in fc.features.iter().enumerate() {
        let Some(GeometryValue::Point { coordinates }) = f.geometry.as_ref().map(|g| &g.value)
        else {
            continue;
        };
        let at = || feature_loc(index, f);
        let name = match f.properties.as_ref().and_then(|p| p.get("node")) {
            None | Some(JsonValue::Null) => {
                return Err(feat_err(origin, at(), Problem::MissingProperty("node")));
            }
            Some(v) => id_text(v).ok_or_else(|| {
                feat_err(
                    origin,
                    at(),
                    Problem::BadProperty {
                        field: "node",
                        why: "must be a string or a number".into(),
                    },
                )
            })?,
        };
        if ids.contains_key(&name) {
            return Err(feat_err(origin, at(), Problem::DuplicateNode(name)));
        }
        if raw_nodes.len() >= MAX_NODES {
            return Err(feat_err(
                origin,
                at(),
                Problem::TooMany {
                    what: "nodes",
                    count: raw_nodes.len() + 1,
                    max: MAX_NODES,
                },
            ));
        }
        let (lat, lon) = position(coordinates).map_err(|p| feat_err(origin, at(), p))?;
        unknown_properties(f, FeatureRole::Node, NODE_PROPERTIES, &mut |kind| {
            warnings.push(Warning::new(origin, at(), kind));
        });
        ids.insert(name.clone(), NodeId(raw_nodes.len() as u16));
        raw_nodes.push((name, lat, lon));
    }

    let datum = match fc.foreign_members.as_ref().and_then(|m| m.get("datum")) {
        Some(v) => datum_from(v).map_err(|p| file_err(origin, p))?,
        None => match raw_nodes.first() {
            Some(&(_, lat, lon)) => GeoPoint::from_degrees(lat, lon),
            None => {
                return Err(file_err(
                    origin,
                    Problem::Other(
                        "the graph has no nodes (no `Point` features with `node`)".into(),
                    ),
                ));
            }
        },
    };
    let frame = LocalFrame::new(datum);
    let nodes: Vec<Node> = raw_nodes
        .iter()
        .map(|(name, lat, lon)| Node {
            name: name.clone(),
            geo: GeoPoint::from_degrees(*lat, *lon),
            enu: frame.to_enu_deg(*lat, *lon),
        })
        .collect();

    // Pass 2: edges, in file order.
    let mut edges: Vec<Edge> = Vec::new();
    // The first edge feature between each pair of nodes (lower id first).
    let mut pairs: HashMap<(NodeId, NodeId), Location> = HashMap::new();
    for (index, f) in fc.features.iter().enumerate() {
        let line = match f.geometry.as_ref().map(|g| &g.value) {
            Some(GeometryValue::Point { .. }) => continue,
            Some(GeometryValue::LineString { coordinates }) => coordinates,
            Some(GeometryValue::MultiLineString { coordinates }) => match coordinates.as_slice() {
                [single] => single,
                parts => {
                    return Err(feat_err(
                        origin,
                        feature_loc(index, f),
                        Problem::Geometry(format!(
                            "MultiLineString with {} parts (an edge needs exactly one)",
                            parts.len()
                        )),
                    ));
                }
            },
            other => {
                let geometry = other.map_or("no geometry".into(), |g| g.type_name().to_string());
                warnings.push(Warning::new(
                    origin,
                    feature_loc(index, f),
                    WarningKind::IgnoredFeature { geometry },
                ));
                continue;
            }
        };
        if edges.len() >= MAX_EDGES {
            return Err(feat_err(
                origin,
                feature_loc(index, f),
                Problem::TooMany {
                    what: "edges",
                    count: edges.len() + 1,
                    max: MAX_EDGES,
                },
            ));
        }
        let at = feature_loc(index, f);
        let mut warn = |kind| warnings.push(Warning::new(origin, at.clone(), kind));
        let edge = parse_edge(f, line, &nodes, &ids, &raw_nodes, &frame, &mut warn)
            .map_err(|p| feat_err(origin, at.clone(), p))?;
        unknown_properties(f, FeatureRole::Edge, EDGE_PROPERTIES, &mut warn);
        let key = (edge.a.min(edge.b), edge.a.max(edge.b));
        match pairs.get(&key) {
            Some(first) => warn(WarningKind::DuplicateEdge {
                a: nodes[key.0.0 as usize].name.clone(),
                b: nodes[key.1.0 as usize].name.clone(),
                first: first.clone(),
            }),
            None => {
                pairs.insert(key, at.clone());
            }
        }
        edges.push(edge);
    }
    Ok(Loaded {
        value: Graph::new(datum, nodes, edges),
        warnings,
    })
}

/// Reads and parses a GeoJSON graph file.
pub fn load_geojson(path: &Path) -> Result<Graph, LoadError> {
    load_geojson_checked(path).map(|l| l.value)
}

/// [`load_geojson`] plus the warnings (see [`parse_geojson_checked`]).
pub fn load_geojson_checked(path: &Path) -> Result<Loaded<Graph>, LoadError> {
    let text = read_text(path, shared_msgs::files::MAX_GRAPH_FILE)?;
    parse_geojson_checked(&text, &path.display().to_string())
}

/// Reports each property of `f` that is neither in `known` nor an annotation.
fn unknown_properties(
    f: &Feature,
    role: FeatureRole,
    known: &[&str],
    warn: &mut impl FnMut(WarningKind),
) {
    let Some(props) = f.properties.as_ref() else {
        return;
    };
    for key in props.keys() {
        if !known.contains(&key.as_str()) && !ANNOTATION_PROPERTIES.contains(&key.as_str()) {
            warn(WarningKind::UnknownProperty {
                property: key.clone(),
                role,
            });
        }
    }
}

/// One edge feature; `warn` hears of the ends it snaps.
fn parse_edge(
    f: &Feature,
    line: &[Position],
    nodes: &[Node],
    ids: &HashMap<String, NodeId>,
    raw: &[(String, f64, f64)],
    frame: &LocalFrame,
    warn: &mut impl FnMut(WarningKind),
) -> Result<Edge, Problem> {
    let empty = JsonObject::new();
    let props = f.properties.as_ref().unwrap_or(&empty);
    let end = |field: &'static str| -> Result<NodeId, Problem> {
        let v = props
            .get(field)
            .filter(|v| !v.is_null())
            .ok_or(Problem::MissingProperty(field))?;
        let name = id_text(v).ok_or_else(|| Problem::BadProperty {
            field,
            why: "must be a node id (string or number)".into(),
        })?;
        ids.get(&name).copied().ok_or(Problem::UnknownNode(name))
    };
    let a = end("from")?;
    let b = end("to")?;
    if a == b {
        return Err(Problem::SelfLoop(nodes[a.0 as usize].name.clone()));
    }
    let p_blocked = match number_prop(props, "p_blocked")? {
        None => 0.0,
        Some(p) => P_BLOCKED.check("p_blocked", p).map_err(Problem::from)?,
    };
    let length_override = number_prop(props, "length_m")?
        .map(|l| EDGE_LENGTH_M.check("length_m", l))
        .transpose()
        .map_err(Problem::from)?;

    if line.len() < 2 {
        return Err(Problem::Geometry(format!(
            "LineString has {} position(s), needs at least 2",
            line.len()
        )));
    }
    let mut geo: Vec<(f64, f64)> = line.iter().map(position).collect::<Result<_, _>>()?;
    let enu = |&(lat, lon): &(f64, f64)| frame.to_enu_deg(lat, lon);
    let (na, nb) = (&nodes[a.0 as usize], &nodes[b.0 as usize]);
    let first = enu(&geo[0]);
    let last = enu(&geo[geo.len() - 1]);
    let fwd = (dist(first, na.enu), dist(last, nb.enu));
    let rev = (dist(last, na.enu), dist(first, nb.enu));
    // (distance of the `from` end, of the `to` end) in the orientation that fits best.
    let (d_start, d_end) = if fwd.0.max(fwd.1) > rev.0.max(rev.1) {
        geo.reverse();
        rev
    } else {
        fwd
    };
    for (end, node, d) in [("start", na, d_start), ("end", nb, d_end)] {
        if d > ENDPOINT_TOLERANCE_M {
            return Err(Problem::EndpointFar {
                end,
                node: node.name.clone(),
                distance_m: d,
                limit_m: ENDPOINT_TOLERANCE_M,
            });
        }
    }
    // Snap the ends onto the nodes.
    for (end, node, d) in [("start", na, d_start), ("end", nb, d_end)] {
        if d > SNAP_REPORT_M {
            warn(WarningKind::SnappedEnd {
                end,
                node: node.name.clone(),
                distance_m: d,
            });
        }
    }
    let (ia, ib) = (&raw[a.0 as usize], &raw[b.0 as usize]);
    let last_i = geo.len() - 1;
    geo[0] = (ia.1, ia.2);
    geo[last_i] = (ib.1, ib.2);

    let length_m = match length_override {
        Some(l) => l,
        None => {
            let l = geodesic_length_m(&geo);
            if !(l > 0.0 && l.is_finite()) {
                return Err(Problem::Geometry(format!(
                    "polyline has zero length between `{}` and `{}`; give `length_m`",
                    na.name, nb.name
                )));
            }
            l
        }
    };
    let polyline = geo.iter().map(enu).collect();
    Ok(Edge {
        a,
        b,
        length_m,
        p_blocked,
        polyline,
    })
}

/// Length of a WGS84 polyline of `(lat, lon)` degrees: the sum over segments of
/// the horizontal distance in an ENU frame anchored at the segment's start.
pub fn geodesic_length_m(points: &[(f64, f64)]) -> f64 {
    points
        .windows(2)
        .map(|w| {
            let (lat0, lon0) = w[0];
            let (lat1, lon1) = w[1];
            let frame = LocalFrame::new(GeoPoint::from_degrees(lat0, lon0));
            let (e0, n0) = frame.to_enu_deg(lat0, lon0);
            let (e1, n1) = frame.to_enu_deg(lat1, lon1);
            (e1 - e0).hypot(n1 - n0)
        })
        .sum()
}

fn dist(p: (f64, f64), q: (f64, f64)) -> f64 {
    (p.0 - q.0).hypot(p.1 - q.1)
}

/// A GeoJSON position `[lon, lat, ...]` → `(lat, lon)`, checked.
fn position(p: &Position) -> Result<(f64, f64), Problem> {
    let [lon, lat, ..] = p.as_slice() else {
        return Err(Problem::Geometry(format!(
            "position has {} coordinate(s), needs [lon, lat]",
            p.len()
        )));
    };
    lon_lat(*lon, *lat)
}

fn lon_lat(lon: f64, lat: f64) -> Result<(f64, f64), Problem> {
    if !lon.is_finite() || !lat.is_finite() {
        return Err(Problem::NonFinite {
            field: "coordinates",
        });
    }
    if !(-180.0..=180.0).contains(&lon) || !(-90.0..=90.0).contains(&lat) {
        return Err(Problem::Geometry(format!(
            "[{lon}, {lat}] is not a WGS84 [lon, lat] position"
        )));
    }
    Ok((lat, lon))
}

fn datum_from(v: &JsonValue) -> Result<GeoPoint, Problem> {
    let bad = |why: String| Problem::BadProperty {
        field: "datum",
        why,
    };
    let JsonValue::Array(items) = v else {
        return Err(bad("must be [lon, lat]".into()));
    };
    let nums: Vec<f64> = items.iter().filter_map(JsonValue::as_f64).collect();
    let [lon, lat] = nums[..] else {
        return Err(bad("must be [lon, lat]".into()));
    };
    if items.len() != 2 {
        return Err(bad("must be [lon, lat]".into()));
    }
    let (lat, lon) = lon_lat(lon, lat).map_err(|p| bad(p.to_string()))?;
    Ok(GeoPoint::from_degrees(lat, lon))
}

/// A node id given as a string or a number.
fn id_text(v: &JsonValue) -> Option<String> {
    match v {
        JsonValue::String(s) => Some(s.clone()),
        JsonValue::Number(n) => Some(n.to_string()),
        _ => None,
    }
}

/// An optional numeric property (a JSON number or a numeric string).
fn number_prop(props: &JsonObject, field: &'static str) -> Result<Option<f64>, Problem> {
    let v = match props.get(field) {
        None | Some(JsonValue::Null) => return Ok(None),
        Some(JsonValue::Number(n)) => n.as_f64(),
        Some(JsonValue::String(s)) => s.trim().parse::<f64>().ok(),
        Some(_) => None,
    };
    match v {
        None => Err(Problem::BadProperty {
            field,
            why: "must be a number".into(),
        }),
        Some(x) if !x.is_finite() => Err(Problem::NonFinite { field }),
        Some(x) => Ok(Some(x)),
    }
}

/// The error location of a feature: index plus the best id it has.
fn feature_loc(index: usize, f: &Feature) -> Location {
    let props = f.properties.as_ref();
    let prop = |k: &str| props.and_then(|p| p.get(k)).and_then(id_text);
    let id = match &f.id {
        Some(geojson::feature::Id::String(s)) => Some(s.clone()),
        Some(geojson::feature::Id::Number(n)) => Some(n.to_string()),
        None => prop("node").or_else(|| match (prop("from"), prop("to")) {
            (Some(a), Some(b)) => Some(format!("{a}-{b}")),
            _ => None,
        }),
    };
    Location::Feature { index, id }
}

fn feat_err(origin: &str, at: Location, p: Problem) -> LoadError {
    LoadError::invalid(origin, at, p)
}

fn file_err(origin: &str, p: Problem) -> LoadError {
    LoadError::invalid(origin, Location::File, p)
}

fn json_err(origin: &str, e: geojson::Error) -> LoadError {
    match e {
        geojson::Error::MalformedGeoJson(j) => LoadError::invalid(
            origin,
            Location::LineColumn {
                line: j.line(),
                column: j.column(),
            },
            Problem::Syntax(j.to_string()),
        ),
        other => file_err(origin, Problem::Syntax(other.to_string())),
    }
}
