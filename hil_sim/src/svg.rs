//! SVG plots of a run: the graph (uncertain edges dashed, blocked ones crossed),
//! each robot's planned graph route and driven trajectory, and where it waited.
//! One panel per planner, side by side. Plain SVG 1.1, no dependencies.

use std::fmt::Write as _;

use base_core::graph::Graph;

/// What one robot did in a run.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentTrace {
    pub id: String,
    /// Graph nodes visited, in order (the planned route as executed).
    pub route: Vec<usize>,
    /// Driven trajectory, ENU metres.
    pub driven: Vec<(f64, f64)>,
    /// Where it waited: position and seconds.
    pub waits: Vec<((f64, f64), f64)>,
}

/// One panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    pub title: String,
    pub agents: Vec<AgentTrace>,
}

const PANEL_PX: f64 = 520.0;
const PAD_PX: f64 = 30.0;
const COLORS: [&str; 6] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
];

/// Renders the panels for `graph` with the run's weather (`blocked[e]`).
pub fn render(graph: &Graph, blocked: &[bool], panels: &[Panel]) -> String {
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
        .for_each(|p| grow(*p));
    if x0 > x1 {
        (x0, y0, x1, y1) = (0.0, 0.0, 1.0, 1.0);
    }
    let span = (x1 - x0).max(y1 - y0).max(1.0);
    let scale = (PANEL_PX - 2.0 * PAD_PX) / span;
    let width = PANEL_PX * panels.len().max(1) as f64;
    let height = PANEL_PX + 40.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif" font-size="11">"##
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="white"/>"##);
    for (pi, panel) in panels.iter().enumerate() {
        let ox = pi as f64 * PANEL_PX;
        let tx = |p: (f64, f64)| {
            (
                ox + PAD_PX + (p.0 - x0) * scale,
                30.0 + PAD_PX + (y1 - p.1) * scale,
            )
        };
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="20" font-size="14" font-weight="bold">{}</text>"##,
            ox + PAD_PX,
            escape(&panel.title)
        );
        for (ei, e) in graph.edges.iter().enumerate() {
            let pts = polyline(e.polyline.iter().map(|p| tx(*p)));
            let uncertain = e.p_blocked > 0.0;
            let (color, dash) = if uncertain {
                ("#c00", r##" stroke-dasharray="6 4""##)
            } else {
                ("#3a3", "")
            };
            let _ = writeln!(
                s,
                r##"<polyline points="{pts}" fill="none" stroke="{color}" stroke-width="3" opacity="0.5"{dash}/>"##
            );
            if blocked.get(ei).copied().unwrap_or(false) {
                let mid = crate::world::point_along(&e.polyline, e.length_m / 2.0, false).0;
                let (mx, my) = tx(mid);
                let _ = writeln!(
                    s,
                    r##"<path d="M{:.1},{:.1}l12,12m0,-12l-12,12" stroke="#c00" stroke-width="3"/>"##,
                    mx - 6.0,
                    my - 6.0
                );
            }
        }
        for n in &graph.nodes {
            let (x, y) = tx(n.enu);
            let _ = writeln!(
                s,
                r##"<circle cx="{x:.1}" cy="{y:.1}" r="4" fill="#333"/>"##
            );
            let _ = writeln!(
                s,
                r##"<text x="{:.1}" y="{:.1}">{}</text>"##,
                x + 6.0,
                y - 6.0,
                escape(&n.name)
            );
        }
        for (ai, a) in panel.agents.iter().enumerate() {
            let color = COLORS[ai % COLORS.len()];
            let route = polyline(
                a.route
                    .iter()
                    .filter_map(|&i| graph.nodes.get(i))
                    .map(|n| tx(n.enu)),
            );
            let _ = writeln!(
                s,
                r##"<polyline points="{route}" fill="none" stroke="{color}" stroke-width="8" opacity="0.25"/>"##
            );
            let driven = polyline(a.driven.iter().map(|p| tx(*p)));
            let _ = writeln!(
                s,
                r##"<polyline points="{driven}" fill="none" stroke="{color}" stroke-width="1.5"/>"##
            );
            for &(p, secs) in &a.waits {
                let (x, y) = tx(p);
                let r = 5.0 + secs.sqrt().min(20.0);
                let _ = writeln!(
                    s,
                    r##"<circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" fill="none" stroke="{color}" stroke-width="2"><title>{} waited {secs:.1} s</title></circle>"##,
                    escape(&a.id)
                );
            }
            let _ = writeln!(
                s,
                r##"<text x="{:.1}" y="{:.1}" fill="{color}">━ {}</text>"##,
                ox + PAD_PX,
                height - 20.0 + 12.0 * ai as f64 - 12.0,
                escape(&a.id)
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

fn polyline(pts: impl Iterator<Item = (f64, f64)>) -> String {
    let mut s = String::new();
    for (x, y) in pts {
        let _ = write!(s, "{x:.1},{y:.1} ");
    }
    s.trim_end().to_string()
}

fn escape(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_nodes_edges_and_traces() {
        let g = crate::testkit::line_graph(&[("A<1>", 0.0), ("B", 50.0)], 0.5);
        let panel = Panel {
            title: "collab".into(),
            agents: vec![AgentTrace {
                id: "husky".into(),
                route: vec![0, 1],
                driven: vec![(0.0, 0.0), (25.0, 1.0), (50.0, 0.0)],
                waits: vec![((0.0, 0.0), 10.0)],
            }],
        };
        let svg = render(&g, &[true], &[panel.clone(), panel]);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(
            svg.matches("stroke-dasharray").count(),
            2,
            "uncertain edge dashed in both panels"
        );
        assert!(svg.contains("A&lt;1&gt;"), "names escaped");
        assert!(svg.contains("husky waited 10.0 s"));
        assert_eq!(
            svg.matches("l12,12").count(),
            2,
            "blocked edge crossed in both panels"
        );
    }
}
