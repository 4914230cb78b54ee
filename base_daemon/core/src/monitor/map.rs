//! The mission's fixed picture: nodes, edges (with geometry in ENU and
//! WGS84, and `p_blocked`) and the robots' names, starts and goals. Built
//! once; a console sends it to each viewer once and a recorder writes it
//! once, so the live stream carries only what changes.

use serde::Serialize;
use shared_msgs::geo::LocalFrame;

use crate::graph::Mission;

/// A node as drawn.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapNode {
    pub name: String,
    /// ENU metres (x east, y north) from the datum.
    pub enu: [f64; 2],
    /// `[longitude, latitude]` degrees, GeoJSON order.
    pub lonlat: [f64; 2],
}

/// An edge as drawn.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapEdge {
    /// Dense index (the wire's `EdgeId`).
    pub id: u16,
    /// `A-B` by node names.
    pub name: String,
    pub a: u16,
    pub b: u16,
    pub length_m: f64,
    pub p_blocked: f64,
    /// ENU metres, from `a` to `b`.
    pub polyline: Vec<[f64; 2]>,
    /// `[longitude, latitude]` degrees, from `a` to `b`.
    pub lonlat: Vec<[f64; 2]>,
}

/// A robot of the mission.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapRobot {
    /// The wire's agent id (1-based).
    pub id: u8,
    pub name: String,
    pub speed_mps: f64,
    pub start: u16,
    pub goal: u16,
}

/// The fixed picture of a mission.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MissionMap {
    pub mission: String,
    /// `[longitude, latitude]` of the ENU datum.
    pub datum: [f64; 2],
    pub nodes: Vec<MapNode>,
    pub edges: Vec<MapEdge>,
    pub robots: Vec<MapRobot>,
}

impl MissionMap {
    pub fn new(mission: &Mission) -> Self {
        let g = &mission.graph;
        let frame = LocalFrame::new(g.datum);
        let lonlat = |p: (f64, f64)| {
            let (lat, lon) = frame.to_geo_deg(p.0, p.1);
            [lon, lat]
        };
        MissionMap {
            mission: mission.name.clone(),
            datum: [g.datum.lon_deg(), g.datum.lat_deg()],
            nodes: g
                .nodes
                .iter()
                .map(|n| MapNode {
                    name: n.name.clone(),
                    enu: [n.enu.0, n.enu.1],
                    lonlat: [n.geo.lon_deg(), n.geo.lat_deg()],
                })
                .collect(),
            edges: g
                .edges
                .iter()
                .enumerate()
                .map(|(i, e)| MapEdge {
                    id: i as u16,
                    name: g.edge_label(shared_msgs::EdgeId(i as u16)),
                    a: e.a.0,
                    b: e.b.0,
                    length_m: e.length_m,
                    p_blocked: e.p_blocked,
                    polyline: e.polyline.iter().map(|p| [p.0, p.1]).collect(),
                    lonlat: e.polyline.iter().map(|p| lonlat(*p)).collect(),
                })
                .collect(),
            robots: mission
                .agents
                .iter()
                .enumerate()
                .map(|(i, a)| MapRobot {
                    id: (i + 1) as u8,
                    name: a.id.clone(),
                    speed_mps: a.speed_mps,
                    start: a.start.0,
                    goal: a.goal.0,
                })
                .collect(),
        }
    }
}
