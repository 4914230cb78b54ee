//! Test fixtures shared by the unit tests of this crate.

use base_core::graph::{Edge, Graph, Node};
use shared_msgs::{GeoPoint, NodeId};

/// Nodes on the East axis at the given `(name, x)`, joined in order by straight
/// edges with `p_blocked`.
pub fn line_graph(nodes: &[(&str, f64)], p_blocked: f64) -> Graph {
    let ns = nodes
        .iter()
        .map(|(name, x)| Node {
            name: (*name).into(),
            geo: GeoPoint::default(),
            enu: (*x, 0.0),
        })
        .collect();
    let es = nodes
        .windows(2)
        .enumerate()
        .map(|(i, w)| Edge {
            a: NodeId(i as u16),
            b: NodeId(i as u16 + 1),
            length_m: (w[1].1 - w[0].1).abs(),
            p_blocked,
            polyline: vec![(w[0].1, 0.0), (w[1].1, 0.0)],
        })
        .collect();
    Graph::new(GeoPoint::default(), ns, es)
}
