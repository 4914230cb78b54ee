//! The JSON Schemas of the recordings' channels. Foxglove and Lichtblick
//! recognise a message by its schema *name*: the `foxglove.*` names below are
//! their well-known schemas (map, 3D, log and plot panels show them without
//! configuration); the `outrider.*` ones are this project's own. The schema
//! texts are written here from the field lists of Foxglove's schema
//! documentation (JSON encoding: a time is `{sec, nsec}`, an enum its integer
//! value) and describe exactly what [`crate::message`] serialises.

use serde_json::{Value, json};

/// Schema encoding of every channel (MCAP's well-known name).
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";

pub const LOCATION_FIX: &str = "foxglove.LocationFix";
pub const POSE_IN_FRAME: &str = "foxglove.PoseInFrame";
pub const GEOJSON: &str = "foxglove.GeoJSON";
pub const LOG: &str = "foxglove.Log";
pub const PLAN: &str = "outrider.Plan";
pub const SENSE: &str = "outrider.Sense";
pub const LINK_STATS: &str = "outrider.LinkStats";
pub const PLANNER: &str = "outrider.Planner";

/// Every schema a recording registers, by name.
pub fn all() -> Vec<(&'static str, Value)> {
    vec![
        (LOCATION_FIX, location_fix()),
        (POSE_IN_FRAME, pose_in_frame()),
        (GEOJSON, geojson()),
        (LOG, log()),
        (PLAN, plan()),
        (SENSE, sense()),
        (LINK_STATS, link_stats()),
        (PLANNER, planner()),
    ]
}

fn time(what: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "description": what,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}
        },
        "required": ["sec", "nsec"]
    })
}

fn number(what: &str) -> Value {
    json!({"type": "number", "description": what})
}

fn integer(what: &str) -> Value {
    json!({"type": "integer", "minimum": 0, "description": what})
}

fn string(what: &str) -> Value {
    json!({"type": "string", "description": what})
}

fn nullable(what: &str, ty: &str) -> Value {
    json!({"type": [ty, "null"], "description": what})
}

fn enumeration(title: &str, what: &str, values: &[(&str, u8)]) -> Value {
    let one_of: Vec<Value> = values
        .iter()
        .map(|(name, v)| json!({"title": name, "const": v}))
        .collect();
    json!({"title": title, "description": what, "oneOf": one_of})
}

fn xyz(title: &str, what: &str) -> Value {
    json!({
        "title": title,
        "description": what,
        "type": "object",
        "properties": {"x": number("x"), "y": number("y"), "z": number("z")},
        "required": ["x", "y", "z"]
    })
}

fn object(title: &str, what: &str, properties: Value, required: &[&str]) -> Value {
    json!({
        "title": title,
        "description": what,
        "type": "object",
        "properties": properties,
        "required": required
    })
}

/// `foxglove.LocationFix`: a WGS84 position (the Map panel draws it).
pub fn location_fix() -> Value {
    object(
        LOCATION_FIX,
        "A robot's position as latitude and longitude (WGS84)",
        json!({
            "timestamp": time("When the position was current"),
            "frame_id": string("The frame whose origin the position is of (the robot)"),
            "latitude": number("Latitude, degrees"),
            "longitude": number("Longitude, degrees"),
            "altitude": number("Altitude, metres (0: the mission graph is planar)"),
            "position_covariance": {
                "type": "array",
                "items": {"type": "number"},
                "minItems": 9,
                "maxItems": 9,
                "description": "ENU position covariance, m², row-major (unknown here: zeros)"
            },
            "position_covariance_type": enumeration(
                "foxglove.PositionCovarianceType",
                "How position_covariance was obtained",
                &[("UNKNOWN", 0), ("APPROXIMATED", 1), ("DIAGONAL_KNOWN", 2), ("KNOWN", 3)],
            ),
            "heading": number("Heading, radians clockwise from north"),
            "color": {
                "title": "foxglove.Color",
                "description": "The robot's colour on the map",
                "type": "object",
                "properties": {
                    "r": number("red, 0 to 1"),
                    "g": number("green, 0 to 1"),
                    "b": number("blue, 0 to 1"),
                    "a": number("alpha, 0 to 1")
                },
                "required": ["r", "g", "b", "a"]
            }
        }),
        &[
            "timestamp",
            "frame_id",
            "latitude",
            "longitude",
            "altitude",
            "position_covariance",
            "position_covariance_type",
        ],
    )
}

/// `foxglove.PoseInFrame`: a pose in the mission's ENU frame `map`.
pub fn pose_in_frame() -> Value {
    object(
        POSE_IN_FRAME,
        "A robot's pose in the mission frame (REP 103: x east, y north, z up)",
        json!({
            "timestamp": time("When the pose was current"),
            "frame_id": string("Frame of the pose (`map`: ENU metres from the mission datum)"),
            "pose": object(
                "foxglove.Pose",
                "Position and orientation",
                json!({
                    "position": xyz("foxglove.Vector3", "Position, metres"),
                    "orientation": {
                        "title": "foxglove.Quaternion",
                        "description": "Orientation (a rotation about z by the heading)",
                        "type": "object",
                        "properties": {
                            "x": number("x"),
                            "y": number("y"),
                            "z": number("z"),
                            "w": number("w")
                        },
                        "required": ["x", "y", "z", "w"]
                    }
                }),
                &["position", "orientation"],
            )
        }),
        &["timestamp", "frame_id", "pose"],
    )
}

/// `foxglove.GeoJSON`: a GeoJSON document as a string (the Map panel draws
/// it; a feature's `properties.style` holds Leaflet path options and
/// `properties.name` its tooltip).
pub fn geojson() -> Value {
    object(
        GEOJSON,
        "GeoJSON (RFC 7946) for the map",
        json!({"geojson": string("A GeoJSON FeatureCollection, UTF-8 text")}),
        &["geojson"],
    )
}

/// `foxglove.Log`: one line of the base's log.
pub fn log() -> Value {
    object(
        LOG,
        "A line of the base station's log",
        json!({
            "timestamp": time("When it was logged"),
            "level": enumeration(
                "foxglove.LogLevel",
                "How much it matters",
                &[("UNKNOWN", 0), ("DEBUG", 1), ("INFO", 2), ("WARNING", 3), ("ERROR", 4), ("FATAL", 5)],
            ),
            "message": string("The line"),
            "name": string("Who logged it (`base`)"),
            "file": string("Source file (empty)"),
            "line": integer("Source line (0)")
        }),
        &["timestamp", "level", "message", "name", "file", "line"],
    )
}

/// `outrider.Plan`: one team decision.
pub fn plan() -> Value {
    object(
        PLAN,
        "A team plan: one macro-action per robot",
        json!({
            "timestamp": time("When the plan was made"),
            "epoch": integer("The planning round"),
            "expected_makespan_s": nullable("The planner's expected remaining makespan, seconds", "number"),
            "actions": {
                "type": "array",
                "description": "One entry per robot, in mission order",
                "items": object(
                    "outrider.PlanAction",
                    "A robot's macro-action",
                    json!({
                        "robot": string("The robot"),
                        "action": string("What it was told to do")
                    }),
                    &["robot", "action"],
                )
            }
        }),
        &["timestamp", "epoch", "expected_makespan_s", "actions"],
    )
}

/// `outrider.Sense`: one edge observation a robot reported.
pub fn sense() -> Value {
    object(
        SENSE,
        "An edge a robot looked at, and what it saw",
        json!({
            "timestamp": time("When the result reached the base"),
            "robot": string("The robot that sensed"),
            "edge": integer("The edge's index in the mission graph"),
            "edge_name": string("The edge, `A-B` by node names"),
            "traversable": {"type": "boolean", "description": "Whether the edge is passable"},
            "state": string("`open` or `blocked`")
        }),
        &[
            "timestamp",
            "robot",
            "edge",
            "edge_name",
            "traversable",
            "state",
        ],
    )
}

/// `outrider.LinkStats`: one robot's radio link (plottable numbers).
pub fn link_stats() -> Value {
    object(
        LINK_STATS,
        "The base's session with one robot",
        json!({
            "timestamp": time("When the statistics were read"),
            "robot": string("The robot"),
            "state": string("`ok`, `degraded` or `lost`"),
            "state_code": integer("The state as a number for plots: 0 ok, 1 degraded, 2 lost"),
            "established": {"type": "boolean", "description": "A session key is in use"},
            "srtt_ms": integer("Smoothed round-trip time, ms"),
            "loss_permille": integer("Recent frame loss, per mille"),
            "retransmits": integer("Retransmissions so far"),
            "rejected": integer("Frames refused so far (authentication, address, replay)"),
            "pending": integer("Reliable messages not yet acknowledged"),
            "heard_ago_ms": nullable("Time since the last authenticated frame, ms", "integer")
        }),
        &[
            "timestamp",
            "robot",
            "state",
            "state_code",
            "established",
            "srtt_ms",
            "loss_permille",
            "retransmits",
            "rejected",
            "pending",
            "heard_ago_ms",
        ],
    )
}

/// `outrider.Planner`: the planner's figures per decision (plottable numbers).
pub fn planner() -> Value {
    object(
        PLANNER,
        "One planner decision",
        json!({
            "timestamp": time("When the decision was made"),
            "epoch": integer("The planning round the decision opened (0 if it made no plan)"),
            "decision_ms": nullable("Wall-clock time the decision took, ms (null in journal exports)", "number"),
            "expected_makespan_s": nullable("The planner's expected remaining makespan, seconds", "number"),
            "mean_decision_ms": nullable("Mean decision time so far, ms", "number"),
            "decisions": integer("Decisions so far")
        }),
        &[
            "timestamp",
            "epoch",
            "decision_ms",
            "expected_makespan_s",
            "mean_decision_ms",
            "decisions",
        ],
    )
}
