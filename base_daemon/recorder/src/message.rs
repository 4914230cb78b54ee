//! The payloads the recorder writes, one serialisable type per schema of
//! [`crate::schema`] (field names and JSON shapes are the schemas'), and the
//! GeoJSON documents of the map: the fixed graph and the belief over it.

use base_core::monitor::{EdgeView, Level, MissionMap};
use serde::Serialize;
use serde_json::{Value, json};

/// A time as Foxglove's JSON schemas have it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Time {
    pub sec: u64,
    pub nsec: u32,
}

impl Time {
    pub fn from_ms(ms: u64) -> Self {
        Time {
            sec: ms / 1000,
            nsec: ((ms % 1000) * 1_000_000) as u32,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

/// Robot colours, in mission order (repeating), as `#rrggbb`.
pub const ROBOT_COLORS: [&str; 6] = [
    "#1f77b4", "#ff7f0e", "#9467bd", "#17becf", "#8c564b", "#e377c2",
];

/// The colour of the mission's `i`-th robot.
pub fn robot_color(i: usize) -> Color {
    let hex = ROBOT_COLORS[i % ROBOT_COLORS.len()];
    let c = |k: usize| {
        f64::from(u8::from_str_radix(hex.get(k..k + 2).unwrap_or("80"), 16).unwrap_or(128)) / 255.0
    };
    Color {
        r: c(1),
        g: c(3),
        b: c(5),
        a: 1.0,
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LocationFix<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub position_covariance: [f64; 9],
    /// 0: unknown.
    pub position_covariance_type: u8,
    /// Radians clockwise from north.
    pub heading: f64,
    pub color: Color,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    /// A rotation by `yaw` about z (REP 103: counter-clockwise from x = east).
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (yaw / 2.0).sin_cos();
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PoseInFrame {
    pub timestamp: Time,
    pub frame_id: &'static str,
    pub pose: Pose,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GeoJson {
    pub geojson: String,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Log<'a> {
    pub timestamp: Time,
    pub level: u8,
    pub message: &'a str,
    pub name: &'static str,
    pub file: &'static str,
    pub line: u32,
}

/// Foxglove's log level of a monitor line.
pub fn log_level(l: Level) -> u8 {
    match l {
        Level::Debug => 1,
        Level::Info => 2,
        Level::Warn => 3,
        Level::Error => 4,
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanAction<'a> {
    pub robot: &'a str,
    pub action: &'a str,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanMsg<'a> {
    pub timestamp: Time,
    pub epoch: u32,
    pub expected_makespan_s: Option<f64>,
    pub actions: Vec<PlanAction<'a>>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SenseMsg<'a> {
    pub timestamp: Time,
    pub robot: &'a str,
    pub edge: u16,
    pub edge_name: &'a str,
    pub traversable: bool,
    pub state: &'static str,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LinkStats<'a> {
    pub timestamp: Time,
    pub robot: &'a str,
    pub state: &'static str,
    pub state_code: u8,
    pub established: bool,
    pub srtt_ms: u32,
    pub loss_permille: u16,
    pub retransmits: u32,
    pub rejected: u32,
    pub pending: usize,
    pub heard_ago_ms: Option<u64>,
}

/// A link state as a number for plots.
pub fn link_state_code(state: &str) -> u8 {
    match state {
        "ok" => 0,
        "degraded" => 1,
        _ => 2,
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlannerMsg {
    pub timestamp: Time,
    pub epoch: u32,
    pub decision_ms: Option<f64>,
    pub expected_makespan_s: Option<f64>,
    pub mean_decision_ms: Option<f64>,
    pub decisions: u32,
}

/// Map colours: an edge the team knows open, known blocked, not yet known.
pub const OPEN_COLOR: &str = "#2ca02c";
pub const BLOCKED_COLOR: &str = "#d62728";
pub const UNKNOWN_COLOR: &str = "#f0a30a";
/// An edge of the fixed graph, and its nodes.
pub const GRAPH_COLOR: &str = "#4d5b6a";

fn line(coords: &[[f64; 2]], properties: Value) -> Value {
    json!({
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": coords},
        "properties": properties
    })
}

/// The fixed graph: every edge (a line with its prior `p_blocked`; dashed if
/// it may be blocked) and every node (a point), named for the map's tooltips.
pub fn graph_geojson(map: &MissionMap) -> String {
    let mut features: Vec<Value> = map
        .edges
        .iter()
        .map(|e| {
            let uncertain = e.p_blocked > 0.0;
            line(
                &e.lonlat,
                json!({
                    "name": format!("{} ({:.0} m, p_blocked {:.2})", e.name, e.length_m, e.p_blocked),
                    "kind": "edge",
                    "edge": e.id,
                    "a": e.a,
                    "b": e.b,
                    "length_m": e.length_m,
                    "p_blocked": e.p_blocked,
                    "style": {
                        "color": GRAPH_COLOR,
                        "weight": 3,
                        "opacity": 0.8,
                        "dashArray": if uncertain { "6 4" } else { "" }
                    }
                }),
            )
        })
        .collect();
    features.extend(map.nodes.iter().enumerate().map(|(i, n)| {
        json!({
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": n.lonlat},
            "properties": {"name": n.name, "kind": "node", "node": i, "style": {"color": GRAPH_COLOR}}
        })
    }));
    json!({
        "type": "FeatureCollection",
        "properties": {"mission": map.mission, "datum": map.datum},
        "features": features
    })
    .to_string()
}

/// The belief: every edge coloured by its state (open green, blocked red,
/// unknown amber and dashed), with who settled it and when.
pub fn belief_geojson(map: &MissionMap, edges: &[EdgeView]) -> String {
    let features: Vec<Value> = map
        .edges
        .iter()
        .zip(edges)
        .map(|(e, v)| {
            let (color, dash) = match v.state {
                "open" => (OPEN_COLOR, ""),
                "blocked" => (BLOCKED_COLOR, ""),
                _ => (UNKNOWN_COLOR, "6 4"),
            };
            let by =
                v.by.as_deref()
                    .map_or(String::new(), |b| format!(" by {b}"));
            line(
                &e.lonlat,
                json!({
                    "name": format!("{}: {}{by}", e.name, v.state),
                    "kind": "edge",
                    "edge": e.id,
                    "state": v.state,
                    "source": v.source,
                    "by": v.by,
                    "t_ms": v.t_ms,
                    "p_blocked": e.p_blocked,
                    "style": {"color": color, "weight": 5, "opacity": 0.9, "dashArray": dash}
                }),
            )
        })
        .collect();
    json!({"type": "FeatureCollection", "features": features}).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_splits_milliseconds() {
        assert_eq!(
            Time::from_ms(12_345),
            Time {
                sec: 12,
                nsec: 345_000_000
            }
        );
    }

    #[test]
    fn yaw_quaternion_is_a_rotation_about_z() {
        let q = Quaternion::from_yaw(std::f64::consts::FRAC_PI_2);
        assert!((q.z - q.w).abs() < 1e-12 && (q.z * q.z + q.w * q.w - 1.0).abs() < 1e-12);
    }

    #[test]
    fn robot_colours_are_parsed() {
        let c = robot_color(0);
        assert!((c.r - 0x1f as f64 / 255.0).abs() < 1e-12 && c.a == 1.0);
    }
}
