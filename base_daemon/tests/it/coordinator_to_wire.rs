//! PlannedAction → MacroAction: coordinates, per-node sense targets, long
//! paths cut at a node boundary (and the replan continuing), paths through
//! unknown edges cut and sensed, planner bugs refused.

use base_core::belief::Belief;
use base_core::coordinator::{MissionEvent, WireError, to_wire};
use base_core::plan::PlannedAction;
use base_core::station::Output;
use shared_msgs::limits::MAX_PATH_NODES;
use shared_msgs::{CommandId, EdgeId, Epoch, MacroKind, NodeId};

use crate::support::exec::Weather;
use crate::support::harness::{Harness, sim_config};
use crate::support::planners::{Scripted, path};
use crate::support::{fig7_mission, graph, mission};

#[test]
fn sense_action_carries_positions_vias_and_sense_targets() {
    let m = fig7_mission();
    let belief = Belief::prior(&m.graph);
    let w = to_wire(
        &m.graph,
        &belief,
        NodeId(0),
        &PlannedAction::Sense {
            path: path(&[0, 1, 2]),
            edge: EdgeId(2),
        },
        CommandId(7),
        Epoch(3),
    )
    .unwrap()
    .unwrap();
    let a = w.action;
    assert_eq!(
        (a.command, a.epoch, a.kind),
        (CommandId(7), Epoch(3), MacroKind::Sense)
    );
    assert_eq!(a.sense_target, Some(EdgeId(2)));
    let nodes: Vec<_> = a.path.iter().map(|p| p.node).collect();
    assert_eq!(nodes, path(&[0, 1, 2]));
    let vias: Vec<_> = a.path.iter().map(|p| p.via).collect();
    assert_eq!(vias, vec![None, Some(EdgeId(0)), Some(EdgeId(1))]);
    for p in &a.path {
        assert_eq!(p.pos, m.graph.nodes[p.node.0 as usize].geo);
    }
    assert!(a.path[0].sense.is_empty() && a.path[1].sense.is_empty());
    assert_eq!(a.path[2].sense.len(), 1);
    assert_eq!(a.path[2].sense[0].edge, EdgeId(2));
    // Toward D: the point 20 m along C–D (or D itself if the edge is shorter).
    let frame = shared_msgs::geo::LocalFrame::new(m.graph.datum);
    let probe = frame.to_enu(a.path[2].sense[0].toward);
    let (c, d) = (m.graph.nodes[2].enu, m.graph.nodes[3].enu);
    let cd = (d.0 - c.0).hypot(d.1 - c.1);
    let along = ((probe.e as f64) - c.0).hypot((probe.n as f64) - c.1);
    assert!(
        (along - cd.min(20.0)).abs() < 0.1,
        "probe {along} m from C, edge {cd} m"
    );
    let off_line =
        ((probe.e as f64 - c.0) * (d.1 - c.1) - (probe.n as f64 - c.1) * (d.0 - c.0)).abs() / cd;
    assert!(off_line < 0.1, "probe {off_line} m off the edge");
    assert!(!w.truncated);
}

#[test]
fn wait_and_idle_convert() {
    let m = fig7_mission();
    let belief = Belief::prior(&m.graph);
    let w = to_wire(
        &m.graph,
        &belief,
        NodeId(1),
        &PlannedAction::Wait { max_s: 10.0 },
        CommandId(1),
        Epoch(1),
    )
    .unwrap()
    .unwrap();
    assert_eq!(w.action.kind, MacroKind::Wait);
    assert_eq!(w.action.wait_ms, 10_000);
    assert_eq!(w.action.path.len(), 1);
    assert_eq!(w.action.path[0].node, NodeId(1));
    let idle = PlannedAction::Idle {
        goal_unreachable: false,
    };
    assert_eq!(
        to_wire(&m.graph, &belief, NodeId(1), &idle, CommandId(1), Epoch(1)),
        Ok(None)
    );
    let wait = |max_s: f64| {
        to_wire(
            &m.graph,
            &belief,
            NodeId(1),
            &PlannedAction::Wait { max_s },
            CommandId(1),
            Epoch(1),
        )
        .unwrap()
        .map(|w| w.action.wait_ms)
    };
    // No wait at all: nothing to send.
    for nothing in [0.0, -3.0, f64::NAN, f64::INFINITY] {
        assert_eq!(wait(nothing), None, "{nothing}");
    }
    // Rounded to the millisecond, at most what the wire holds.
    assert_eq!(wait(0.0016), Some(2));
    assert_eq!(wait(5.0e6), Some(u32::MAX));
}

#[test]
fn planner_bugs_are_refused_not_sent() {
    let m = fig7_mission();
    let mut belief = Belief::prior(&m.graph);
    let at = NodeId(0);
    let go = |p: &[u16]| PlannedAction::GoToGoal { path: path(p) };
    let conv = |b: &Belief, a: &PlannedAction| to_wire(&m.graph, b, at, a, CommandId(1), Epoch(1));
    assert_eq!(conv(&belief, &go(&[])), Err(WireError::EmptyPath));
    assert!(matches!(
        conv(&belief, &go(&[1, 2])),
        Err(WireError::StartsElsewhere { .. })
    ));
    assert_eq!(
        conv(&belief, &go(&[0, 99])),
        Err(WireError::UnknownNode(NodeId(99)))
    );
    assert!(matches!(
        conv(&belief, &go(&[0, 2])),
        Err(WireError::NoEdge { .. })
    ));
    belief.observe(EdgeId(0), false);
    assert!(matches!(
        conv(&belief, &go(&[0, 1])),
        Err(WireError::NoEdge { .. })
    ));
    let s = PlannedAction::Sense {
        path: path(&[0, 1]),
        edge: EdgeId(2),
    };
    assert!(matches!(
        conv(&Belief::prior(&m.graph), &s),
        Err(WireError::SenseNotAtNode { .. })
    ));
}

#[test]
fn a_path_through_an_unknown_edge_is_cut_before_it_and_senses_it() {
    let m = fig7_mission();
    let belief = Belief::prior(&m.graph);
    let w = to_wire(
        &m.graph,
        &belief,
        NodeId(0),
        &PlannedAction::GoToGoal {
            path: path(&[0, 1, 2, 3, 4]),
        },
        CommandId(1),
        Epoch(1),
    )
    .unwrap()
    .unwrap();
    assert!(w.truncated);
    assert_eq!(w.action.path.len(), 3);
    assert_eq!(w.action.path.last().unwrap().node, NodeId(2));
    assert_eq!(w.action.path[2].sense[0].edge, EdgeId(2));
}

#[test]
fn a_long_path_is_cut_at_a_node_boundary_and_the_replan_continues() {
    // A straight line of 30 nodes, 10 m apart.
    let n = 30;
    let nodes: Vec<(String, f64, f64)> = (0..n)
        .map(|i| (format!("n{i}"), i as f64 * 10.0, 0.0))
        .collect();
    let node_refs: Vec<(&str, f64, f64)> = nodes
        .iter()
        .map(|(s, e, nn)| (s.as_str(), *e, *nn))
        .collect();
    let edges: Vec<(usize, usize, f64)> = (0..n - 1).map(|i| (i, i + 1, 0.0)).collect();
    let g = graph(&node_refs, &edges);
    let m = mission("line", g, &[("rover", 5.0, 0, n - 1)]);
    let full: Vec<u16> = (0..n as u16).collect();
    let (planner, _) = Scripted::new(vec![vec![PlannedAction::GoToGoal { path: path(&full) }]]);
    let w = Weather::all_open(&m.graph);
    let mut h = Harness::new(m, Box::new(planner), w, sim_config());
    let first = h
        .coord()
        .outstanding(shared_msgs::AgentId(1))
        .unwrap()
        .clone();
    assert_eq!(first.path.len(), MAX_PATH_NODES);
    assert_eq!(
        first.path.last().unwrap().node,
        NodeId(MAX_PATH_NODES as u16 - 1)
    );
    assert_eq!(first.kind, MacroKind::GoToGoal);
    assert!(
        h.actions
            .iter()
            .any(|a| matches!(a, Output::Mission(MissionEvent::PathTruncated { .. })))
    );
    assert!(h.run(100));
    let s = h.coord().summary();
    assert_eq!(s.agents[0].node, NodeId(n as u16 - 1));
    assert!((s.agents[0].graph_distance_m - 290.0).abs() < 1e-6);
    assert!(s.epochs >= 3, "needed several macro-actions: {}", s.epochs);
}

#[test]
fn actions_with_nothing_to_do_are_not_sent() {
    let m = fig7_mission();
    let mut belief = Belief::prior(&m.graph);
    let conv = |b: &Belief, at: u16, a: &PlannedAction| {
        to_wire(&m.graph, b, NodeId(at), a, CommandId(1), Epoch(1)).unwrap()
    };
    assert_eq!(conv(&belief, 1, &PlannedAction::Wait { max_s: 0.0 }), None);
    let stay = PlannedAction::GoToGoal { path: path(&[1]) };
    assert_eq!(conv(&belief, 1, &stay), None);
    // Sensing from where the agent stands is something to do, until it is known.
    let sense = PlannedAction::Sense {
        path: path(&[2]),
        edge: EdgeId(2),
    };
    assert!(conv(&belief, 2, &sense).is_some());
    belief.observe(EdgeId(2), true);
    let w = conv(&belief, 2, &sense).unwrap();
    assert_eq!(
        w.action.path[0].sense[0].edge,
        EdgeId(2),
        "an explicit target is kept"
    );
}

/// The probe point of a long edge is the point 20 m along it, not its far end
/// (fig1's N1–N2 is 28.4 m long, sensed from N2).
#[test]
fn a_long_edge_is_probed_20_m_along_it() {
    let path_of = |p: &str| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(p);
    let m = base_core::load::load_mission(&path_of("../examples/fig1/fig1.toml")).unwrap();
    let g = &m.graph;
    let id = |n: &str| g.node_by_name(n).unwrap();
    let e = g
        .edges
        .iter()
        .position(|e| (e.a, e.b) == (id("N1"), id("N2")) || (e.a, e.b) == (id("N2"), id("N1")))
        .unwrap();
    let w = to_wire(
        g,
        &Belief::prior(g),
        id("SJ"),
        &PlannedAction::Sense {
            path: vec![id("SJ"), id("N2")],
            edge: EdgeId(e as u16),
        },
        CommandId(1),
        Epoch(1),
    )
    .unwrap()
    .unwrap();
    let target = w.action.path[1].sense[0];
    let frame = shared_msgs::geo::LocalFrame::new(g.datum);
    let probe = frame.to_enu(target.toward);
    let n2 = g.node(id("N2")).enu;
    let d = ((probe.e as f64) - n2.0).hypot((probe.n as f64) - n2.1);
    assert!((d - 20.0).abs() < 0.1, "probe {d} m from N2");
    assert!(g.edges[e].length_m > 25.0);
}

/// A node with more unknown edges than a path node's sense list holds: the
/// sense target comes first, the rest fill the list, the others are counted
/// as dropped.
#[test]
fn unknown_edges_beyond_the_sense_list_are_counted_dropped() {
    use shared_msgs::limits::MAX_SENSE_PER_NODE;
    // A hub with six unknown spokes.
    let spokes = MAX_SENSE_PER_NODE + 2;
    let mut nodes = vec![("hub".to_string(), 0.0, 0.0)];
    let mut edges = Vec::new();
    for k in 0..spokes {
        let a = k as f64 * std::f64::consts::TAU / spokes as f64;
        nodes.push((format!("s{k}"), 50.0 * a.cos(), 50.0 * a.sin()));
        edges.push((0, k + 1, 0.3));
    }
    let named: Vec<(&str, f64, f64)> = nodes.iter().map(|(n, e, x)| (n.as_str(), *e, *x)).collect();
    let g = graph(&named, &edges);
    let belief = Belief::prior(&g);
    let target = EdgeId(3);
    let w = to_wire(
        &g,
        &belief,
        NodeId(0),
        &PlannedAction::Sense {
            path: path(&[0]),
            edge: target,
        },
        CommandId(1),
        Epoch(1),
    )
    .unwrap()
    .expect("something to sense");
    let sensed: Vec<EdgeId> = w.action.path[0].sense.iter().map(|s| s.edge).collect();
    assert_eq!(sensed.len(), MAX_SENSE_PER_NODE);
    assert_eq!(sensed[0], target);
    assert_eq!(w.sense_dropped, spokes - MAX_SENSE_PER_NODE);
    assert_eq!(w.action.sense_target, Some(target));
}
