//! SVG plots of a run, the operator's view of what happened: the simulated
//! terrain (drivable corridors, barriers across blocked roads, scenario
//! obstacles, slow ground), the graph (uncertain edges dashed, blocked ones
//! crossed), each robot's planned route, its driven track with time marks,
//! where it started, waited and was going; a scale bar, the north arrow, and a
//! legend of every style drawn. One panel per planner, side by side. Plain SVG
//! 1.1, no dependencies; the same input gives the same bytes.

use std::fmt::Write as _;

use base_core::graph::Graph;

use crate::lockstep::TrackPoint;
use crate::world::{Obstacle, World};

/// What one robot did in a run.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentTrace {
    pub id: String,
    /// Graph nodes visited, in order (the planned route as executed); the first is the start.
    pub route: Vec<usize>,
    /// The robot's goal node.
    pub goal: Option<usize>,
    /// Driven trajectory, with simulated time.
    pub driven: Vec<TrackPoint>,
    /// Where it waited: position and seconds.
    pub waits: Vec<((f64, f64), f64)>,
}

/// One panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    pub title: String,
    pub agents: Vec<AgentTrace>,
}

/// Width of one panel.
const PANEL_PX: f64 = 520.0;
/// The map's content is this far inside the panel's sides.
const PAD_PX: f64 = 30.0;
/// The map's frame is this far inside the panel's sides.
const FRAME_INSET_PX: f64 = 10.0;
/// Height of the title band above the maps.
const TITLE_PX: f64 = 30.0;
/// Smallest height of a map's content (a graph along one line).
const MIN_MAP_PX: f64 = 80.0;
const KEY_ROW_PX: f64 = 15.0;
const LEGEND_COL_PX: f64 = 230.0;
const LEGEND_ROW_PX: f64 = 17.0;
const SWATCH_PX: f64 = 28.0;
const FONT_PX: f64 = 11.0;
const TICK_FONT_PX: f64 = 9.0;
/// Round intervals between time marks, seconds.
const TICK_STEPS_S: [f64; 22] = [
    1.0, 2.0, 3.0, 4.0, 5.0, 10.0, 15.0, 20.0, 30.0, 60.0, 120.0, 180.0, 240.0, 300.0, 600.0,
    900.0, 1200.0, 1800.0, 3600.0, 7200.0, 14400.0, 28800.0,
];
/// At most this many time marks on a track (the interval is the smallest round
/// one that keeps to it, so a track has 6 to 12 of them when it lasts 6 s or more).
const MAX_TICKS: f64 = 12.0;
/// A track has ended once it stays within this distance of its final position.
const AT_REST_M: f64 = 0.1;
const COLORS: [&str; 6] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
];
/// Robot-coloured items drawn in the legend.
const LEGEND_ROBOT: &str = "#666";
const OPEN_ROAD: &str = r##"fill="none" stroke="#3a3" stroke-width="3" opacity="0.5""##;
const UNKNOWN_ROAD: &str =
    r##"fill="none" stroke="#c00" stroke-width="3" opacity="0.5" stroke-dasharray="6 4""##;
const IMPASSABLE: &str = "#e2e2e2";
const OBSTACLE: &str = r##"fill="#7b5a3c" stroke="#3d2b1c" stroke-width="1""##;
const SLOW: &str = r##"fill="#e8c66a" fill-opacity="0.45" stroke="#a07a20" stroke-width="1" stroke-dasharray="3 2""##;
const BARRIER: &str = "#222";
/// A white outline behind text, so labels stay readable over lines.
const HALO: &str =
    r##"stroke="white" stroke-width="3" stroke-linejoin="round" paint-order="stroke""##;
/// A five-pointed star of radius 7 px around the origin (the goal marker).
const STAR: [(f64, f64); 10] = [
    (0.0, -7.0),
    (1.76, -2.43),
    (6.66, -2.16),
    (2.85, 0.93),
    (4.11, 5.66),
    (0.0, 3.0),
    (-4.11, 5.66),
    (-2.85, 0.93),
    (-6.66, -2.16),
    (-1.76, -2.43),
];

/// ENU metres to the pixels of one panel's map.
#[derive(Clone, Copy, Debug)]
struct View {
    /// Pixel of ENU `(x0, y1)`, the top left of the content.
    ox: f64,
    oy: f64,
    x0: f64,
    y1: f64,
    /// Pixels per metre.
    scale: f64,
}

impl View {
    fn px(&self, p: (f64, f64)) -> (f64, f64) {
        (
            self.ox + (p.0 - self.x0) * self.scale,
            self.oy + (self.y1 - p.1) * self.scale,
        )
    }
}

/// What every panel shows the same: the graph, the run's weather and the world.
#[derive(Clone, Copy)]
struct Scene<'a> {
    graph: &'a Graph,
    blocked: &'a [bool],
    world: &'a World,
}

/// An axis-aligned box in pixels, `(x, y, w, h)`.
type Box2 = (f64, f64, f64, f64);

fn overlaps(a: Box2, b: Box2) -> bool {
    a.0 < b.0 + b.2 && b.0 < a.0 + a.2 && a.1 < b.1 + b.3 && b.1 < a.1 + a.3
}

fn inside(a: Box2, frame: Box2) -> bool {
    a.0 >= frame.0
        && a.1 >= frame.1
        && a.0 + a.2 <= frame.0 + frame.2
        && a.1 + a.3 <= frame.1 + frame.3
}

/// Estimated width of `t` in a sans-serif font of `size` px.
fn text_w(t: &str, size: f64) -> f64 {
    t.chars().count() as f64 * size * 0.6
}

/// Renders the panels for `graph` in `world` with the run's weather (`blocked[e]`).
pub fn render(graph: &Graph, blocked: &[bool], world: &World, panels: &[Panel]) -> String {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    let mut grow = |(x, y): (f64, f64)| {
        x0 = x0.min(x);
        y0 = y0.min(y);
        x1 = x1.max(x);
        y1 = y1.max(y);
    };
    graph.nodes.iter().for_each(|n| grow(n.enu));
    graph
        .edges
        .iter()
        .flat_map(|e| e.polyline.iter())
        .for_each(|p| grow(*p));
    panels
        .iter()
        .flat_map(|p| p.agents.iter())
        .flat_map(|a| a.driven.iter())
        .for_each(|p| grow(p.enu));
    if x0 > x1 {
        (x0, y0, x1, y1) = (0.0, 0.0, 1.0, 1.0);
    }
    let map_w = PANEL_PX - 2.0 * PAD_PX;
    let span = (x1 - x0).max(y1 - y0).max(1.0);
    let scale = map_w / span;
    let map_h = ((y1 - y0) * scale).max(MIN_MAP_PX);
    let inner = PAD_PX - FRAME_INSET_PX;
    let frame_h = map_h + 2.0 * inner;
    let frame_bottom = TITLE_PX + frame_h;
    let key_top = frame_bottom + 38.0;
    let key_rows = panels.iter().map(|p| p.agents.len()).max().unwrap_or(0);
    let width = PANEL_PX * panels.len().max(1) as f64;
    let scene = Scene {
        graph,
        blocked,
        world,
    };
    let legend = legend_entries(scene, panels);
    let legend_top = key_top + KEY_ROW_PX * key_rows as f64 + 12.0;
    let cols = (((width - 2.0 * PAD_PX) / LEGEND_COL_PX).floor() as usize).max(1);
    let rows = legend.len().div_ceil(cols);
    let notes_top = legend_top + 28.0 + LEGEND_ROW_PX * rows as f64;
    let height = notes_top + 2.0 * 14.0 + 8.0;

    let mut s = String::new();
    let _ = writeln!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif" font-size="{FONT_PX:.0}">"##
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="white"/>"##);
    for (pi, panel) in panels.iter().enumerate() {
        let ox = pi as f64 * PANEL_PX;
        let v = View {
            ox: ox + PAD_PX,
            // A flat map sits in the middle of its minimum height.
            oy: TITLE_PX + inner + (map_h - (y1 - y0) * scale) / 2.0,
            x0,
            y1,
            scale,
        };
        let frame: Box2 = (
            ox + FRAME_INSET_PX,
            TITLE_PX,
            PANEL_PX - 2.0 * FRAME_INSET_PX,
            frame_h,
        );
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="20" font-size="14" font-weight="bold">{}</text>"##,
            ox + PAD_PX,
            escape(&panel.title)
        );
        map(&mut s, pi, scene, panel, v, frame);
        scale_and_north(&mut s, ox, frame_bottom, scale);
        for (ai, a) in panel.agents.iter().enumerate() {
            let color = COLORS[ai % COLORS.len()];
            let y = key_top + KEY_ROW_PX * ai as f64;
            let x = ox + PAD_PX;
            route_line(&mut s, &[(x, y), (x + SWATCH_PX, y)], color);
            track_line(&mut s, &[(x, y), (x + SWATCH_PX, y)], color);
            let marks = tick_every(&a.driven).map_or_else(
                || "did not move".into(),
                |every| format!("time marks every {every:.0} s"),
            );
            let _ = writeln!(
                s,
                r##"<text x="{:.1}" y="{:.1}">{}: {marks}</text>"##,
                x + SWATCH_PX + 8.0,
                y + 4.0,
                escape(&a.id)
            );
        }
    }
    // The legend, column by column.
    let _ = writeln!(
        s,
        r##"<text x="{PAD_PX:.1}" y="{:.1}" font-weight="bold">Legend</text>"##,
        legend_top + 12.0
    );
    for (i, (mark, text)) in legend.iter().enumerate() {
        let x = PAD_PX + LEGEND_COL_PX * (i / rows) as f64;
        let y = legend_top + 28.0 + LEGEND_ROW_PX * (i % rows) as f64;
        swatch(&mut s, *mark, x, y);
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="{:.1}" class="legend">{}</text>"##,
            x + SWATCH_PX + 8.0,
            y + 4.0,
            escape(text)
        );
    }
    for (i, note) in [
        "Routes, tracks, markers and time marks are in each robot's colour (key under each panel).",
        "Positions are ENU metres from the mission datum; north is up.",
    ]
    .iter()
    .enumerate()
    {
        let _ = writeln!(
            s,
            r##"<text x="{PAD_PX:.1}" y="{:.1}" font-size="10" fill="#444">{}</text>"##,
            notes_top + 10.0 + 14.0 * i as f64,
            escape(note)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// One panel's map, clipped to its frame.
fn map(s: &mut String, pi: usize, scene: Scene, panel: &Panel, v: View, frame: Box2) {
    let Scene {
        graph,
        blocked,
        world,
    } = scene;
    let (fx, fy, fw, fh) = frame;
    let _ = writeln!(
        s,
        r##"<clipPath id="map{pi}"><rect x="{fx:.1}" y="{fy:.1}" width="{fw:.1}" height="{fh:.1}"/></clipPath>"##
    );
    let _ = writeln!(
        s,
        r##"<rect x="{fx:.1}" y="{fy:.1}" width="{fw:.1}" height="{fh:.1}" fill="{IMPASSABLE}" stroke="#999"/>"##
    );
    let _ = writeln!(s, r##"<g clip-path="url(#map{pi})">"##);
    // The terrain: corridors and node clearings are drivable, the rest is not.
    let cfg = world.config();
    for e in &graph.edges {
        let pts = polyline(e.polyline.iter().map(|p| v.px(*p)));
        let _ = writeln!(
            s,
            r##"<polyline points="{pts}" fill="none" stroke="white" stroke-width="{:.1}" stroke-linecap="round" stroke-linejoin="round"/>"##,
            cfg.corridor_width_m * v.scale
        );
    }
    for n in &graph.nodes {
        let (x, y) = v.px(n.enu);
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}" fill="white"/>"##,
            cfg.node_clearing_m * v.scale
        );
    }
    for z in world.slow_zones() {
        let (x, y) = v.px((z.x, z.y));
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}" class="slow" {SLOW}><title>slow ground: speed × {}</title></circle>"##,
            z.r * v.scale,
            z.speed_factor
        );
    }
    for o in world.obstacles() {
        obstacle(s, o, &v);
    }
    for b in world.barriers() {
        barrier(s, v.px(b.a), v.px(b.b), b.thickness_m * v.scale);
    }
    // The graph.
    for (ei, e) in graph.edges.iter().enumerate() {
        let pts = polyline(e.polyline.iter().map(|p| v.px(*p)));
        let style = if e.p_blocked > 0.0 {
            UNKNOWN_ROAD
        } else {
            OPEN_ROAD
        };
        let _ = writeln!(s, r##"<polyline points="{pts}" {style}/>"##);
        if blocked.get(ei).copied().unwrap_or(false) {
            let mid = crate::world::point_along(&e.polyline, e.length_m / 2.0, false).0;
            cross(s, v.px(mid));
        }
    }
    for n in &graph.nodes {
        node(s, v.px(n.enu));
    }
    // The robots: routes, tracks, time marks, waits, start and goal.
    let mut taken: Vec<Box2> = Vec::new();
    for n in &graph.nodes {
        let (x, y) = v.px(n.enu);
        taken.push((
            x + 6.0,
            y - 6.0 - FONT_PX,
            text_w(&n.name, FONT_PX),
            FONT_PX + 2.0,
        ));
    }
    let mut markers: Vec<(usize, bool)> = Vec::new();
    let mut marker_at = |node: usize, goal: bool| {
        let k = markers.iter().filter(|m| **m == (node, goal)).count();
        markers.push((node, goal));
        graph.nodes.get(node).map(|n| {
            let (x, y) = v.px(n.enu);
            (x + 12.0 * k as f64, y)
        })
    };
    let mut ends: Vec<(bool, (f64, f64), &str)> = Vec::new();
    for (ai, a) in panel.agents.iter().enumerate() {
        let color = COLORS[ai % COLORS.len()];
        let route: Vec<(f64, f64)> = a
            .route
            .iter()
            .filter_map(|&i| graph.nodes.get(i))
            .map(|n| v.px(n.enu))
            .collect();
        route_line(s, &route, color);
        let driven: Vec<(f64, f64)> = a.driven.iter().map(|p| v.px(p.enu)).collect();
        track_line(s, &driven, color);
        for &(p, secs) in &a.waits {
            let r = 5.0 + secs.sqrt().min(20.0);
            wait_ring(
                s,
                v.px(p),
                r,
                color,
                &format!("{} waited {secs:.1} s", a.id),
            );
        }
        if let Some(at) = a.route.first().and_then(|&n| marker_at(n, false)) {
            ends.push((false, at, color));
        }
        if let Some(at) = a.goal.and_then(|n| marker_at(n, true)) {
            ends.push((true, at, color));
        }
    }
    for &(goal, (x, y), color) in &ends {
        if goal {
            goal_marker(s, (x, y), color);
        } else {
            start_marker(s, (x, y), color);
        }
        taken.push((x - 7.0, y - 7.0, 14.0, 14.0));
    }
    let mut labels = String::new();
    for (ai, a) in panel.agents.iter().enumerate() {
        let color = COLORS[ai % COLORS.len()];
        let side = if ai % 2 == 0 { 1.0 } else { -1.0 };
        for t in ticks(&a.driven, &v) {
            let label = format!("{:.0} s", t.t_s);
            tick_mark(s, t.at, t.dir, color, &format!("{} at {label}", a.id));
            let (w, h) = (text_w(&label, TICK_FONT_PX), TICK_FONT_PX);
            let normal = (-t.dir.1, t.dir.0);
            for sd in [side, -side] {
                let reach = 6.0 + (normal.0 * w / 2.0).abs() + (normal.1 * h / 2.0).abs();
                let c = (
                    t.at.0 + sd * normal.0 * reach,
                    t.at.1 + sd * normal.1 * reach,
                );
                let b = (c.0 - w / 2.0, c.1 - h / 2.0, w, h);
                if inside(b, frame) && !taken.iter().any(|o| overlaps(*o, b)) {
                    taken.push(b);
                    let _ = writeln!(
                        labels,
                        r##"<text x="{:.1}" y="{:.1}" font-size="{TICK_FONT_PX:.0}" text-anchor="middle" fill="{color}" class="tick" {HALO}>{}</text>"##,
                        c.0,
                        c.1 + 0.35 * h,
                        escape(&label)
                    );
                    break;
                }
            }
        }
    }
    for n in &graph.nodes {
        let (x, y) = v.px(n.enu);
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="{:.1}" {HALO}>{}</text>"##,
            x + 6.0,
            y - 6.0,
            escape(&n.name)
        );
    }
    s.push_str(&labels);
    s.push_str("</g>\n");
}

/// The scale bar (a round length about a fifth of the map's width) and the
/// north arrow, under a map.
fn scale_and_north(s: &mut String, ox: f64, frame_bottom: f64, scale: f64) {
    let len_m = nice_length((PANEL_PX - 2.0 * PAD_PX) / 5.0 / scale);
    let len_px = len_m * scale;
    let (x, y) = (ox + PAD_PX, frame_bottom + 16.0);
    let _ = writeln!(
        s,
        r##"<rect class="scale-bar" x="{x:.1}" y="{y:.1}" width="{len_px:.1}" height="4" fill="#333"/>"##
    );
    let _ = writeln!(
        s,
        r##"<path d="M{x:.1},{:.1}v10M{:.1},{:.1}v10" stroke="#333" stroke-width="1"/>"##,
        y - 3.0,
        x + len_px,
        y - 3.0
    );
    let _ = writeln!(
        s,
        r##"<text x="{:.1}" y="{:.1}" class="scale-label">{}</text>"##,
        x + len_px + 6.0,
        y + 5.0,
        metres(len_m)
    );
    let ax = ox + PANEL_PX - PAD_PX - 4.0;
    let _ = writeln!(
        s,
        r##"<path d="M{ax:.1},{:.1}v-16" stroke="#333" stroke-width="1.5"/><path d="M{ax:.1},{:.1}l-4,8h8z" fill="#333"/>"##,
        y + 8.0,
        y - 12.0
    );
    let _ = writeln!(
        s,
        r##"<text x="{:.1}" y="{:.1}" text-anchor="end" font-weight="bold" class="north">N</text>"##,
        ax - 6.0,
        y - 4.0
    );
    let _ = writeln!(
        s,
        r##"<text x="{:.1}" y="{:.1}" text-anchor="end" font-size="10" fill="#444">ENU frame: x east, y north</text>"##,
        ax - 20.0,
        y + 5.0
    );
}

/// The round length (1, 2 or 5 × 10^k) nearest to `target` metres.
fn nice_length(target: f64) -> f64 {
    let k = target.log10().floor();
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * 10f64.powf(k))
        .min_by(|a, b| (a / target).ln().abs().total_cmp(&(b / target).ln().abs()))
        .unwrap_or(target)
}

/// `len` metres as a label: `200 m`, `0.5 m`.
fn metres(len: f64) -> String {
    let decimals = (-len.log10().floor()).max(0.0) as usize;
    format!("{len:.decimals$} m")
}

/// When a track stops for good: the first sample after which it stays within
/// [`AT_REST_M`] of its final position (`None` if it never moved).
fn active_end(track: &[TrackPoint]) -> Option<f64> {
    let last = track.last()?.enu;
    let moving = track
        .iter()
        .rposition(|p| (p.enu.0 - last.0).hypot(p.enu.1 - last.1) > AT_REST_M)?;
    track.get(moving + 1).map(|p| p.t_s)
}

/// Seconds between the time marks of a track (`None` if it never moved).
fn tick_every(track: &[TrackPoint]) -> Option<f64> {
    Some(tick_interval(active_end(track)? - track.first()?.t_s))
}

/// Seconds between time marks on a track that moves for `active_s`.
fn tick_interval(active_s: f64) -> f64 {
    TICK_STEPS_S
        .iter()
        .copied()
        .find(|&n| active_s / n <= MAX_TICKS)
        .unwrap_or(TICK_STEPS_S[TICK_STEPS_S.len() - 1])
}

/// A time mark on a track: when, where (pixels) and the track's direction there
/// (a unit vector in pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Tick {
    t_s: f64,
    at: (f64, f64),
    dir: (f64, f64),
}

/// The time marks of a track, every [`tick_interval`] seconds while it moves.
fn ticks(track: &[TrackPoint], v: &View) -> Vec<Tick> {
    let (Some(first), Some(end), Some(every)) =
        (track.first(), active_end(track), tick_every(track))
    else {
        return Vec::new();
    };
    let px: Vec<(f64, f64)> = track.iter().map(|p| v.px(p.enu)).collect();
    let dir_of = |j: usize| {
        let (a, b) = (px[j], px[j + 1]);
        let len = (b.0 - a.0).hypot(b.1 - a.1);
        (len > 1e-6).then(|| ((b.0 - a.0) / len, (b.1 - a.1) / len))
    };
    let segments = px.len().saturating_sub(1);
    let mut out = Vec::new();
    let mut j = 0;
    let mut k = (first.t_s / every).floor() + 1.0;
    while k * every <= end + 1e-9 && segments > 0 {
        let t = k * every;
        while j + 1 < segments && track[j + 1].t_s < t {
            j += 1;
        }
        let (a, b) = (&track[j], &track[j + 1]);
        let f = if b.t_s > a.t_s {
            ((t - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let at = (
            px[j].0 + (px[j + 1].0 - px[j].0) * f,
            px[j].1 + (px[j + 1].1 - px[j].1) * f,
        );
        let dir = (j..segments)
            .find_map(dir_of)
            .or_else(|| (0..j).rev().find_map(dir_of))
            .unwrap_or((1.0, 0.0));
        out.push(Tick { t_s: t, at, dir });
        k += 1.0;
    }
    out
}

/// What a legend entry shows.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Mark {
    OpenRoad,
    UnknownRoad,
    Blocked,
    Barrier,
    Terrain,
    Obstacle,
    Slow,
    Node,
    Route,
    Track,
    Start,
    Goal,
    Wait,
    Tick,
}

/// The legend: every style the picture uses.
fn legend_entries(scene: Scene, panels: &[Panel]) -> Vec<(Mark, &'static str)> {
    let Scene {
        graph,
        blocked,
        world,
    } = scene;
    let agents = || panels.iter().flat_map(|p| p.agents.iter());
    let all = [
        (Mark::Terrain, "corridor (white) / impassable", true),
        (
            Mark::Obstacle,
            "obstacle (scenario)",
            !world.obstacles().is_empty(),
        ),
        (
            Mark::Slow,
            "slow ground (speed × factor)",
            !world.slow_zones().is_empty(),
        ),
        (
            Mark::Barrier,
            "barrier across a blocked road",
            !world.barriers().is_empty(),
        ),
        (
            Mark::OpenRoad,
            "road, known open",
            graph.edges.iter().any(|e| e.p_blocked <= 0.0),
        ),
        (
            Mark::UnknownRoad,
            "road, unknown (p_blocked > 0)",
            graph.edges.iter().any(|e| e.p_blocked > 0.0),
        ),
        (
            Mark::Blocked,
            "blocked in this run (truth)",
            blocked.iter().any(|b| *b),
        ),
        (Mark::Node, "graph node", !graph.nodes.is_empty()),
        (Mark::Route, "planned graph route", true),
        (Mark::Track, "driven track (true pose)", true),
        (Mark::Start, "start", true),
        (Mark::Goal, "goal", agents().any(|a| a.goal.is_some())),
        (
            Mark::Wait,
            "waited or held (radius ~ √s)",
            agents().any(|a| !a.waits.is_empty()),
        ),
        (
            Mark::Tick,
            "time mark, simulated seconds",
            agents().any(|a| active_end(&a.driven).is_some()),
        ),
    ];
    all.into_iter()
        .filter(|(_, _, used)| *used)
        .map(|(m, t, _)| (m, t))
        .collect()
}

/// A legend swatch with its left end at `(x, y)`.
fn swatch(s: &mut String, mark: Mark, x: f64, y: f64) {
    let line = [(x, y), (x + SWATCH_PX, y)];
    let mid = (x + SWATCH_PX / 2.0, y);
    match mark {
        Mark::OpenRoad => {
            let _ = writeln!(
                s,
                r##"<polyline points="{}" {OPEN_ROAD}/>"##,
                polyline(line.into_iter())
            );
        }
        Mark::UnknownRoad => {
            let _ = writeln!(
                s,
                r##"<polyline points="{}" {UNKNOWN_ROAD}/>"##,
                polyline(line.into_iter())
            );
        }
        Mark::Blocked => cross(s, mid),
        Mark::Barrier => barrier(s, (mid.0, y - 7.0), (mid.0, y + 7.0), 3.0),
        Mark::Terrain => {
            let _ = writeln!(
                s,
                r##"<rect x="{x:.1}" y="{:.1}" width="{SWATCH_PX:.1}" height="14" fill="{IMPASSABLE}" stroke="#999"/><rect x="{x:.1}" y="{:.1}" width="{SWATCH_PX:.1}" height="6" fill="white"/>"##,
                y - 7.0,
                y - 3.0
            );
        }
        Mark::Obstacle => {
            let _ = writeln!(
                s,
                r##"<circle cx="{:.1}" cy="{y:.1}" r="6" {OBSTACLE}/>"##,
                mid.0 - 6.0
            );
            let _ = writeln!(
                s,
                r##"<rect x="{:.1}" y="{:.1}" width="10" height="10" {OBSTACLE}/>"##,
                mid.0 + 2.0,
                y - 5.0
            );
        }
        Mark::Slow => {
            let _ = writeln!(
                s,
                r##"<circle cx="{:.1}" cy="{y:.1}" r="7" {SLOW}/>"##,
                mid.0
            );
        }
        Mark::Node => node(s, mid),
        Mark::Route => route_line(s, &line, LEGEND_ROBOT),
        Mark::Track => track_line(s, &line, LEGEND_ROBOT),
        Mark::Start => start_marker(s, mid, LEGEND_ROBOT),
        Mark::Goal => goal_marker(s, mid, LEGEND_ROBOT),
        Mark::Wait => wait_ring(s, mid, 6.0, LEGEND_ROBOT, "waited"),
        Mark::Tick => {
            track_line(s, &line, LEGEND_ROBOT);
            tick_mark(s, mid, (1.0, 0.0), LEGEND_ROBOT, "time mark");
        }
    }
}

fn route_line(s: &mut String, pts: &[(f64, f64)], color: &str) {
    let _ = writeln!(
        s,
        r##"<polyline points="{}" fill="none" stroke="{color}" stroke-width="8" opacity="0.25"/>"##,
        polyline(pts.iter().copied())
    );
}

fn track_line(s: &mut String, pts: &[(f64, f64)], color: &str) {
    let _ = writeln!(
        s,
        r##"<polyline points="{}" fill="none" stroke="{color}" stroke-width="1.5"/>"##,
        polyline(pts.iter().copied())
    );
}

fn node(s: &mut String, (x, y): (f64, f64)) {
    let _ = writeln!(
        s,
        r##"<circle cx="{x:.1}" cy="{y:.1}" r="4" fill="#333"/>"##
    );
}

/// The cross on a road blocked in this run.
fn cross(s: &mut String, (x, y): (f64, f64)) {
    let _ = writeln!(
        s,
        r##"<path d="M{:.1},{:.1}l12,12m0,-12l-12,12" stroke="#c00" stroke-width="3"/>"##,
        x - 6.0,
        y - 6.0
    );
}

/// A barrier: the capsule of `width` pixels around `a`–`b`.
fn barrier(s: &mut String, a: (f64, f64), b: (f64, f64), width: f64) {
    let _ = writeln!(
        s,
        r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{BARRIER}" stroke-width="{:.1}" stroke-linecap="round" class="barrier"/>"##,
        a.0,
        a.1,
        b.0,
        b.1,
        width.max(2.5)
    );
}

fn obstacle(s: &mut String, o: &Obstacle, v: &View) {
    match *o {
        Obstacle::Disc { x, y, r } => {
            let (cx, cy) = v.px((x, y));
            let _ = writeln!(
                s,
                r##"<circle cx="{cx:.1}" cy="{cy:.1}" r="{:.1}" class="obstacle" {OBSTACLE}/>"##,
                r * v.scale
            );
        }
        Obstacle::Rect { x0, y0, x1, y1 } => {
            let (px, py) = v.px((x0.min(x1), y0.max(y1)));
            let _ = writeln!(
                s,
                r##"<rect x="{px:.1}" y="{py:.1}" width="{:.1}" height="{:.1}" class="obstacle" {OBSTACLE}/>"##,
                (x1 - x0).abs() * v.scale,
                (y1 - y0).abs() * v.scale
            );
        }
    }
}

fn start_marker(s: &mut String, (x, y): (f64, f64), color: &str) {
    let _ = writeln!(
        s,
        r##"<rect x="{:.1}" y="{:.1}" width="10" height="10" fill="{color}" stroke="#222" class="start"/>"##,
        x - 5.0,
        y - 5.0
    );
}

fn goal_marker(s: &mut String, (x, y): (f64, f64), color: &str) {
    let pts = polyline(STAR.iter().map(|(dx, dy)| (x + dx, y + dy)));
    let _ = writeln!(
        s,
        r##"<polygon points="{pts}" fill="none" stroke="white" stroke-width="4" stroke-linejoin="round"/><polygon points="{pts}" fill="none" stroke="{color}" stroke-width="2" stroke-linejoin="round" class="goal"/>"##
    );
}

fn wait_ring(s: &mut String, (x, y): (f64, f64), r: f64, color: &str, title: &str) {
    let _ = writeln!(
        s,
        r##"<circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" fill="none" stroke="{color}" stroke-width="2"><title>{}</title></circle>"##,
        escape(title)
    );
}

/// A time mark across a track whose direction is `dir`.
fn tick_mark(s: &mut String, (x, y): (f64, f64), dir: (f64, f64), color: &str, title: &str) {
    let (nx, ny) = (-dir.1 * 5.0, dir.0 * 5.0);
    let _ = writeln!(
        s,
        r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{color}" stroke-width="2" class="tick"><title>{}</title></line>"##,
        x - nx,
        y - ny,
        x + nx,
        y + ny,
        escape(title)
    );
}

fn polyline(pts: impl Iterator<Item = (f64, f64)>) -> String {
    let mut s = String::new();
    for (x, y) in pts {
        let _ = write!(s, "{x:.1},{y:.1} ");
    }
    s.trim_end().to_string()
}

/// Text for XML content and attribute values.
fn escape(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{SlowZone, WorldConfig};

    /// A(0 m) — B(50 m) — C(100 m): the first edge known open, the second
    /// uncertain; a robot drives A→B at 0.5 m/s (100 s), then rests at B.
    fn fixture() -> (Graph, AgentTrace) {
        let mut g = crate::testkit::line_graph(&[("A<1>", 0.0), ("B", 50.0), ("C", 100.0)], 0.5);
        g.edges[0].p_blocked = 0.0;
        let mut driven: Vec<TrackPoint> = (0..=200)
            .map(|i| TrackPoint {
                t_s: f64::from(i) * 0.5,
                enu: (f64::from(i) * 0.25, 0.0),
            })
            .collect();
        driven.extend((201..=800).map(|i| TrackPoint {
            t_s: f64::from(i) * 0.5,
            enu: (50.0, 0.0),
        }));
        let trace = AgentTrace {
            id: "husky".into(),
            route: vec![0, 1],
            goal: Some(1),
            driven,
            waits: vec![((0.0, 0.0), 10.0)],
        };
        (g, trace)
    }

    fn world(g: &Graph, blocked: &[bool], obstacles: &[Obstacle], slow: &[SlowZone]) -> World {
        World::build(g, blocked, &WorldConfig::default(), obstacles, slow)
    }

    fn panel(title: &str, trace: &AgentTrace) -> Panel {
        Panel {
            title: title.into(),
            agents: vec![trace.clone()],
        }
    }

    fn legend(svg: &str) -> Vec<&str> {
        svg.split(r#"class="legend">"#)
            .skip(1)
            .filter_map(|t| t.split('<').next())
            .collect()
    }

    #[test]
    fn renders_terrain_graph_traces_and_legend() {
        let (g, trace) = fixture();
        let obstacles = [
            Obstacle::Disc {
                x: 20.0,
                y: 0.0,
                r: 1.5,
            },
            Obstacle::Rect {
                x0: 34.0,
                y0: -2.0,
                x1: 30.0,
                y1: 1.0,
            },
        ];
        let slow = [SlowZone {
            x: 10.0,
            y: 0.0,
            r: 4.0,
            speed_factor: 0.5,
        }];
        let blocked = [false, true];
        let w = world(&g, &blocked, &obstacles, &slow);
        let panels = [panel("collab & co's", &trace), panel("baseline", &trace)];
        let svg = render(&g, &blocked, &w, &panels);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(
            svg.matches(UNKNOWN_ROAD).count(),
            3,
            "uncertain edge dashed in both panels and the legend"
        );
        assert!(svg.contains("A&lt;1&gt;"), "names escaped");
        assert!(svg.contains("collab &amp; co&apos;s"), "titles escaped");
        assert!(svg.contains("husky waited 10.0 s"));
        assert_eq!(
            svg.matches("l12,12").count(),
            3,
            "blocked edge crossed in both panels and the legend"
        );
        assert_eq!(
            legend(&svg),
            [
                "corridor (white) / impassable",
                "obstacle (scenario)",
                "slow ground (speed × factor)",
                "barrier across a blocked road",
                "road, known open",
                "road, unknown (p_blocked &gt; 0)",
                "blocked in this run (truth)",
                "graph node",
                "planned graph route",
                "driven track (true pose)",
                "start",
                "goal",
                "waited or held (radius ~ √s)",
                "time mark, simulated seconds",
            ]
        );
        // 460 px for 100 m: 4.6 px/m; a fifth of the width is 20 m.
        assert_eq!(
            svg.matches(r#"class="scale-bar" x="30.0" y="#).count()
                + svg.matches(r#"class="scale-bar" x="550.0" y="#).count(),
            2,
            "a scale bar under each panel"
        );
        assert_eq!(svg.matches(r#"width="92.0" height="4""#).count(), 2);
        assert_eq!(svg.matches(r#"class="scale-label">20 m<"#).count(), 2);
        assert_eq!(svg.matches(r#"class="north">N<"#).count(), 2, "north arrow");
        // Obstacles as filled shapes at the map's scale, barriers across the blocked road.
        assert_eq!(
            svg.matches(r#"r="6.9" class="obstacle""#).count(),
            2,
            "the disc, 1.5 m"
        );
        assert_eq!(
            svg.matches(r#"width="18.4" height="13.8" class="obstacle""#)
                .count(),
            2,
            "the box, 4 m × 3 m"
        );
        assert_eq!(svg.matches(r#"class="slow""#).count(), 2);
        assert_eq!(
            svg.matches(r#"class="barrier""#).count(),
            2 * 2 + 1,
            "two barriers per panel and the legend's"
        );
        assert_eq!(svg.matches(r#"class="start""#).count(), 2 + 1);
        assert_eq!(svg.matches(r#"class="goal""#).count(), 2 + 1);
    }

    #[test]
    fn time_marks_every_round_interval_while_the_robot_moves() {
        let (g, trace) = fixture();
        let w = world(&g, &[false, false], &[], &[]);
        let svg = render(&g, &[false, false], &w, &[panel("collab", &trace)]);
        // It moves for 100 s: a mark every 10 s, none while it rests at B.
        assert!(svg.contains("husky: time marks every 10 s"), "the key");
        for t in (10..=100).step_by(10) {
            assert!(
                svg.contains(&format!("<title>husky at {t} s</title>")),
                "mark at {t} s"
            );
        }
        assert_eq!(svg.matches(r#"class="tick"><title>husky at"#).count(), 10);
        assert!(!svg.contains("husky at 110 s"), "no marks once at rest");
        // Labelled where there is room: 46 px apart along the road; the 100 s
        // mark sits on B, under its label and the goal star.
        for t in (10..=90).step_by(10) {
            assert!(
                svg.contains(&format!(r#"class="tick" {HALO}>{t} s</text>"#)),
                "label {t} s"
            );
        }
        assert!(!svg.contains(&format!(r#"{HALO}>100 s</text>"#)));
        // The mark at 50 s is at x = 25 m, across the (horizontal) road.
        assert!(svg.contains(r#"<line x1="145.0" y1="#), "{svg}");
        // What is not drawn is not in the legend.
        let entries = legend(&svg);
        for absent in [
            "obstacle (scenario)",
            "slow ground (speed × factor)",
            "barrier across a blocked road",
            "blocked in this run (truth)",
        ] {
            assert!(!entries.contains(&absent), "{absent} in {entries:?}");
        }
        assert!(entries.contains(&"time mark, simulated seconds"));
        assert_eq!(
            svg,
            render(&g, &[false, false], &w, &[panel("collab", &trace)]),
            "deterministic"
        );
    }

    #[test]
    fn a_robot_that_never_moves_has_no_time_marks() {
        let (g, mut trace) = fixture();
        for p in &mut trace.driven {
            p.enu = (0.0, 0.0);
        }
        let w = world(&g, &[false, false], &[], &[]);
        let svg = render(&g, &[false, false], &w, &[panel("collab", &trace)]);
        assert!(svg.contains("husky: did not move"));
        assert!(!svg.contains(r#"class="tick""#));
        assert!(!legend(&svg).contains(&"time mark, simulated seconds"));
    }

    #[test]
    fn round_tick_intervals_give_6_to_12_marks() {
        for d in [
            6.0, 7.5, 13.0, 24.1, 61.0, 100.0, 361.0, 718.1, 1134.1, 3601.0, 20000.0,
        ] {
            let n = (d / tick_interval(d)).floor();
            assert!((6.0..=12.0).contains(&n), "{d} s: {n} marks");
        }
        assert_eq!(tick_interval(100.0), 10.0);
        assert_eq!(tick_interval(1134.1), 120.0);
    }

    #[test]
    fn scale_bar_lengths_are_round() {
        for (target, len, label) in [
            (10.0, 10.0, "10 m"),
            (9.2, 10.0, "10 m"),
            (3.1, 2.0, "2 m"),
            (4.0, 5.0, "5 m"),
            (140.0, 100.0, "100 m"),
            (160.0, 200.0, "200 m"),
            (0.3, 0.2, "0.2 m"),
        ] {
            let got = nice_length(target);
            assert!((got - len).abs() < 1e-9, "{target}: {got}");
            assert_eq!(metres(got), label);
        }
    }
}
