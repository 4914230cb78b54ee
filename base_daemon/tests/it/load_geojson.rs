//! The GeoJSON graph loader: the DESIGN.md file contract, geodesic lengths,
//! polyline orientation, and an error naming the feature for each bad input.

use std::path::Path;

use base_core::load::geojson::{ENDPOINT_TOLERANCE_M, geodesic_length_m};
use base_core::load::{LoadError, Location, Problem, load_geojson, parse_geojson};
use serde_json::{Value, json};
use shared_msgs::NodeId;

/// Metres per degree of longitude at the equator on WGS84 (a·π/180).
const M_PER_DEG_LON_EQUATOR: f64 = 111_319.490_8;
/// Metres per degree of latitude at 45° on WGS84 (meridional radius · π/180).
const M_PER_DEG_LAT_45: f64 = 111_132.954;
/// About 10 m of latitude, in degrees.
const TEN_M_DEG: f64 = 10.0 / 111_132.954;

fn point(name: Value, lon: f64, lat: f64) -> Value {
    json!({"type": "Feature", "properties": {"node": name},
           "geometry": {"type": "Point", "coordinates": [lon, lat]}})
}

fn line(props: Value, coords: Value) -> Value {
    json!({"type": "Feature", "properties": props,
           "geometry": {"type": "LineString", "coordinates": coords}})
}

fn fc(features: Vec<Value>) -> String {
    json!({"type": "FeatureCollection", "features": features}).to_string()
}

/// Three nodes on a north-south line 100 m apart (about), near Boston.
fn three_nodes() -> Vec<Value> {
    vec![
        point(json!("A"), -71.09, 42.36),
        point(json!("B"), -71.09, 42.36 + 10.0 * TEN_M_DEG),
        point(json!("C"), -71.09, 42.36 + 20.0 * TEN_M_DEG),
    ]
}

fn ab_coords() -> Value {
    json!([[-71.09, 42.36], [-71.09, 42.36 + 10.0 * TEN_M_DEG]])
}

fn with_edge(props: Value, coords: Value) -> String {
    let mut f = three_nodes();
    f.push(line(props, coords));
    fc(f)
}

fn err_of(text: &str) -> LoadError {
    parse_geojson(text, "bad.geojson").expect_err("input must be rejected")
}

/// Asserts the error names the file, the feature index (and id) and `needle`.
fn assert_feature_err(text: &str, index: usize, id: Option<&str>, needle: &str) -> LoadError {
    let e = err_of(text);
    let msg = e.to_string();
    assert!(
        msg.starts_with(&format!("bad.geojson: feature #{index}")),
        "{msg}"
    );
    if let Some(id) = id {
        assert!(
            msg.contains(&format!("(`{id}`)")),
            "id `{id}` not in: {msg}"
        );
    }
    assert!(msg.contains(needle), "`{needle}` not in: {msg}");
    assert!(matches!(e.location(), Some(Location::Feature { index: i, .. }) if *i == index));
    e
}

#[test]
fn fig1_graph_loads() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fig1/fig1.geojson");
    let g = load_geojson(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(g.nodes.len(), 9);
    assert_eq!(g.edges.len(), 9);
    assert_eq!(g.edges.iter().filter(|e| e.is_uncertain()).count(), 1);
    // Datum = the first node, so it sits at the ENU origin.
    assert_eq!(g.nodes[0].name, "SH");
    assert_eq!(g.datum, g.nodes[0].geo);
    assert!(g.nodes[0].enu.0.abs() < 1e-6 && g.nodes[0].enu.1.abs() < 1e-6);
}

#[test]
fn nodes_and_edges_follow_file_order() {
    let text = with_edge(
        json!({"from": "A", "to": "B", "p_blocked": 0.25}),
        ab_coords(),
    );
    let g = parse_geojson(&text, "ok.geojson").unwrap();
    let names: Vec<_> = g.nodes.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(names, ["A", "B", "C"]);
    assert_eq!(g.node_by_name("C"), Some(NodeId(2)));
    let e = &g.edges[0];
    assert_eq!((e.a, e.b, e.p_blocked), (NodeId(0), NodeId(1), 0.25));
    assert!((e.length_m - 100.0).abs() < 0.5, "{}", e.length_m);
    // B is ~100 m north of the datum A.
    let b = g.nodes[1].enu;
    assert!(b.0.abs() < 0.01 && (b.1 - 100.0).abs() < 0.5, "{b:?}");
}

#[test]
fn reversed_linestring_is_turned_round() {
    let coords = json!([
        [-71.09, 42.36 + 10.0 * TEN_M_DEG],
        [-71.0901, 42.36 + 5.0 * TEN_M_DEG],
        [-71.09, 42.36]
    ]);
    let g = parse_geojson(
        &with_edge(json!({"from": "A", "to": "B"}), coords),
        "rev.geojson",
    )
    .unwrap();
    let e = &g.edges[0];
    assert_eq!((e.a, e.b), (NodeId(0), NodeId(1)));
    assert_eq!(e.polyline.len(), 3);
    assert_eq!(e.polyline[0], g.nodes[0].enu);
    assert_eq!(e.polyline[2], g.nodes[1].enu);
    assert!(
        e.polyline[1].0 < -5.0,
        "middle vertex kept: {:?}",
        e.polyline[1]
    );
}

#[test]
fn polyline_ends_snap_onto_nodes_within_tolerance() {
    // Ends 2 m off the nodes: accepted, snapped.
    let off = 2.0 / 111_132.954;
    let coords = json!([
        [-71.09, 42.36 + off],
        [-71.09, 42.36 + 10.0 * TEN_M_DEG - off]
    ]);
    let g = parse_geojson(
        &with_edge(json!({"from": "A", "to": "B"}), coords),
        "s.geojson",
    )
    .unwrap();
    assert_eq!(g.edges[0].polyline[0], g.nodes[0].enu);
    assert_eq!(g.edges[0].polyline[1], g.nodes[1].enu);
}

#[test]
fn length_override_wins() {
    let text = with_edge(
        json!({"from": "A", "to": "B", "length_m": 321.5}),
        ab_coords(),
    );
    assert_eq!(
        parse_geojson(&text, "l.geojson").unwrap().edges[0].length_m,
        321.5
    );
    // Numeric strings (QGIS text fields) are accepted too.
    let text = with_edge(
        json!({"from": "A", "to": "B", "length_m": "12.5", "p_blocked": "0.5"}),
        ab_coords(),
    );
    let e = &parse_geojson(&text, "l.geojson").unwrap().edges[0];
    assert_eq!((e.length_m, e.p_blocked), (12.5, 0.5));
}

#[test]
fn geodesic_length_of_known_segments() {
    // 0.001° of longitude on the equator and of latitude at 45°N (WGS84 tables).
    let l = geodesic_length_m(&[(0.0, 10.0), (0.0, 10.001)]);
    let want = M_PER_DEG_LON_EQUATOR / 1000.0;
    assert!((l - want).abs() / want < 0.005, "{l} vs {want}");
    assert!((l - want).abs() / want < 1e-4, "{l} vs {want}");
    let l = geodesic_length_m(&[(44.9995, 5.0), (45.0005, 5.0)]);
    let want = M_PER_DEG_LAT_45 / 1000.0;
    assert!((l - want).abs() / want < 1e-4, "{l} vs {want}");
    // A polyline sums its segments.
    let l2 = geodesic_length_m(&[(0.0, 10.0), (0.0, 10.0005), (0.0, 10.001)]);
    assert!((l2 - M_PER_DEG_LON_EQUATOR / 1000.0).abs() < 0.01);
}

#[test]
fn datum_foreign_member_is_used() {
    let mut v: Value =
        serde_json::from_str(&with_edge(json!({"from": "A", "to": "B"}), ab_coords())).unwrap();
    v["datum"] = json!([-71.09, 42.36 - 10.0 * TEN_M_DEG]);
    let g = parse_geojson(&v.to_string(), "d.geojson").unwrap();
    assert!(
        (g.nodes[0].enu.1 - 100.0).abs() < 0.5,
        "{:?}",
        g.nodes[0].enu
    );
    v["datum"] = json!([-71.09]);
    let e = parse_geojson(&v.to_string(), "d.geojson").unwrap_err();
    assert!(e.to_string().contains("property `datum`"), "{e}");
}

#[test]
fn numeric_ids_and_single_part_multilinestring() {
    let mut f = vec![
        point(json!(1), -71.09, 42.36),
        point(json!("2"), -71.09, 42.36 + 10.0 * TEN_M_DEG),
    ];
    f.push(
        json!({"type": "Feature", "properties": {"from": 1, "to": 2},
        "geometry": {"type": "MultiLineString", "coordinates": [ab_coords()]}}),
    );
    // Other geometries are ignored (with a warning, see below).
    f.push(json!({"type": "Feature", "properties": {},
        "geometry": {"type": "Polygon", "coordinates": [[[-71.09, 42.36], [-71.08, 42.36], [-71.08, 42.37], [-71.09, 42.36]]]}}));
    let g = parse_geojson(&fc(f), "n.geojson").unwrap();
    assert_eq!(g.nodes[0].name, "1");
    assert_eq!(g.edges.len(), 1);
}

#[test]
fn unknown_node_names_feature_and_node() {
    let e = assert_feature_err(
        &with_edge(json!({"from": "A", "to": "Z"}), ab_coords()),
        3,
        Some("A-Z"),
        "unknown node `Z`",
    );
    assert!(matches!(e.problem(), Some(Problem::UnknownNode(n)) if n == "Z"));
}

#[test]
fn duplicate_node_is_rejected() {
    let mut f = three_nodes();
    f.push(point(json!("B"), -71.0, 42.0));
    assert_feature_err(&fc(f), 3, Some("B"), "duplicate node id `B`");
}

#[test]
fn p_blocked_out_of_range_is_rejected() {
    for p in [1.0, 1.5, -0.1] {
        let text = with_edge(json!({"from": "A", "to": "B", "p_blocked": p}), ab_coords());
        assert_feature_err(&text, 3, Some("A-B"), "p_blocked");
        assert!(matches!(
            err_of(&text).problem(),
            Some(Problem::OutOfRange { .. })
        ));
    }
}

#[test]
fn self_loop_is_rejected() {
    let coords = json!([[-71.09, 42.36], [-71.0901, 42.3601], [-71.09, 42.36]]);
    assert_feature_err(
        &with_edge(json!({"from": "A", "to": "A"}), coords),
        3,
        None,
        "self-loop",
    );
}

#[test]
fn unreadable_geometry_is_rejected() {
    let one = json!([[-71.09, 42.36]]);
    assert_feature_err(
        &with_edge(json!({"from": "A", "to": "B"}), one),
        3,
        Some("A-B"),
        "unreadable geometry",
    );
    let bad_lat = json!([[-71.09, 42.36], [-71.09, 142.0]]);
    assert_feature_err(
        &with_edge(json!({"from": "A", "to": "B"}), bad_lat),
        3,
        None,
        "not a WGS84",
    );
    let mut f = three_nodes();
    f.push(
        json!({"type": "Feature", "properties": {"from": "A", "to": "B"},
        "geometry": {"type": "MultiLineString", "coordinates": [ab_coords(), ab_coords()]}}),
    );
    assert_feature_err(&fc(f), 3, None, "2 parts");
}

#[test]
fn non_finite_numbers_are_rejected() {
    let text = with_edge(
        json!({"from": "A", "to": "B", "p_blocked": "NaN"}),
        ab_coords(),
    );
    assert_feature_err(&text, 3, None, "p_blocked is not a finite number");
    let text = with_edge(
        json!({"from": "A", "to": "B", "length_m": "inf"}),
        ab_coords(),
    );
    assert_feature_err(&text, 3, None, "length_m is not a finite number");
    let text = with_edge(json!({"from": "A", "to": "B", "length_m": 0}), ab_coords());
    assert_feature_err(&text, 3, None, "length_m = 0");
}

#[test]
fn point_without_node_is_rejected() {
    let mut f = three_nodes();
    f.insert(
        1,
        json!({"type": "Feature", "id": "p7", "properties": {"name": "x"},
        "geometry": {"type": "Point", "coordinates": [-71.0, 42.0]}}),
    );
    assert_feature_err(&fc(f), 1, Some("p7"), "missing property `node`");
}

#[test]
fn missing_from_is_rejected() {
    assert_feature_err(
        &with_edge(json!({"to": "B"}), ab_coords()),
        3,
        None,
        "missing property `from`",
    );
}

#[test]
fn far_endpoint_names_the_node() {
    let coords = json!([[-71.09, 42.36], [-71.09, 42.36 + 8.0 * TEN_M_DEG]]); // ends 20 m short of B
    let e = assert_feature_err(
        &with_edge(json!({"from": "A", "to": "B"}), coords),
        3,
        Some("A-B"),
        "from node `B`",
    );
    match e.problem() {
        Some(Problem::EndpointFar { distance_m, .. }) => {
            assert!(*distance_m > ENDPOINT_TOLERANCE_M && (*distance_m - 20.0).abs() < 0.5)
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn whole_file_problems_are_named() {
    let e = err_of("{\"type\": \"FeatureCollection\",\n \"features\": [ oops ]}");
    assert!(
        matches!(e.location(), Some(Location::LineColumn { line: 2, .. })),
        "{e}"
    );
    assert!(e.to_string().starts_with("bad.geojson:2:"), "{e}");
    let e = err_of(r#"{"type": "Point", "coordinates": [1, 2]}"#);
    assert!(
        e.to_string().contains("expected a FeatureCollection"),
        "{e}"
    );
    let e = err_of(&fc(vec![]));
    assert!(e.to_string().contains("no nodes"), "{e}");
    let e = load_geojson(Path::new("/nonexistent/g.geojson")).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("/nonexistent/g.geojson: cannot read"),
        "{e}"
    );
}

mod no_panic {
    use super::*;
    use proptest::prelude::*;

    fn num() -> impl Strategy<Value = Value> {
        prop_oneof![
            (-200.0f64..200.0).prop_map(|x| json!(x)),
            Just(json!("NaN")),
            Just(json!(null)),
            Just(json!([])),
            (0u8..4).prop_map(|x| json!(x.to_string())),
        ]
    }

    fn feature() -> impl Strategy<Value = Value> {
        let coords =
            proptest::collection::vec(proptest::collection::vec(-100.0f64..100.0, 0..4), 0..4);
        prop_oneof![
            (0u8..4, -100.0f64..100.0, -100.0f64..100.0).prop_map(|(n, x, y)| point(
                json!(n.to_string()),
                x,
                y
            )),
            (num(), num(), num(), num(), coords.clone()).prop_map(|(f, t, p, l, c)| line(
                json!({"from": f, "to": t, "p_blocked": p, "length_m": l}),
                json!(c)
            )),
            coords.prop_map(|c| json!({"type": "Feature", "properties": null,
                "geometry": {"type": "MultiLineString", "coordinates": [c]}})),
        ]
    }

    proptest! {
        #[test]
        fn arbitrary_text(s in "(?s).{0,300}") {
            let _ = parse_geojson(&s, "fuzz.geojson");
        }

        #[test]
        fn arbitrary_feature_collections(features in proptest::collection::vec(feature(), 0..8)) {
            if let Ok(g) = parse_geojson(&fc(features), "fuzz.geojson") {
                for e in &g.edges {
                    prop_assert!((0.0..1.0).contains(&e.p_blocked));
                    prop_assert!(e.length_m > 0.0 && e.length_m.is_finite());
                    prop_assert!(e.a != e.b);
                }
            }
        }
    }
}

// ------------------------------------------------------------------ warnings

use base_core::load::warning::FeatureRole;
use base_core::load::{Warning, WarningKind, parse_geojson_checked};

fn warnings_of(text: &str) -> Vec<Warning> {
    parse_geojson_checked(text, "w.geojson")
        .unwrap_or_else(|e| panic!("{e}"))
        .warnings
}

#[test]
fn a_polygon_feature_is_ignored_with_a_warning() {
    let mut f = three_nodes();
    f.push(line(json!({"from": "A", "to": "B"}), ab_coords()));
    f.push(json!({"type": "Feature", "id": "pond", "properties": {},
        "geometry": {"type": "Polygon", "coordinates": [[[-71.09, 42.36], [-71.08, 42.36], [-71.08, 42.37], [-71.09, 42.36]]]}}));
    let loaded = parse_geojson_checked(&fc(f), "w.geojson").unwrap();
    assert_eq!(loaded.value.edges.len(), 1);
    assert_eq!(
        loaded.warnings,
        vec![Warning {
            origin: "w.geojson".into(),
            location: Location::Feature {
                index: 4,
                id: Some("pond".into())
            },
            kind: WarningKind::IgnoredFeature {
                geometry: "Polygon".into()
            },
        }]
    );
    assert_eq!(
        loaded.warnings[0].to_string(),
        "w.geojson: feature #4 (`pond`): ignored a feature with Polygon \
         (only Point nodes and LineString edges are read)"
    );
}

#[test]
fn unknown_properties_on_nodes_and_edges_are_reported_once_each() {
    let mut f = three_nodes();
    f[1] = json!({"type": "Feature", "properties": {"node": "B", "elevation": 12, "role": "a label"},
                  "geometry": {"type": "Point", "coordinates": [-71.09, 42.36 + 10.0 * TEN_M_DEG]}});
    // A misspelt p_blocked: the edge is read as known open, which the user should hear of.
    f.push(line(
        json!({"from": "A", "to": "B", "p_blokced": 0.5, "name": "a label"}),
        ab_coords(),
    ));
    let w = warnings_of(&fc(f));
    let kinds: Vec<_> = w.iter().map(|w| (&w.location, &w.kind)).collect();
    assert_eq!(
        kinds,
        [
            (
                &Location::Feature {
                    index: 1,
                    id: Some("B".into())
                },
                &WarningKind::UnknownProperty {
                    property: "elevation".into(),
                    role: FeatureRole::Node
                }
            ),
            (
                &Location::Feature {
                    index: 3,
                    id: Some("A-B".into())
                },
                &WarningKind::UnknownProperty {
                    property: "p_blokced".into(),
                    role: FeatureRole::Edge
                }
            ),
        ]
    );
    assert_eq!(
        w[1].to_string(),
        "w.geojson: feature #3 (`A-B`): ignored unknown property `p_blokced` on an edge feature"
    );
}

#[test]
fn a_second_edge_between_the_same_nodes_is_kept_with_a_warning() {
    let mut f = three_nodes();
    f.push(line(json!({"from": "A", "to": "B"}), ab_coords()));
    f.push(line(
        json!({"from": "B", "to": "C"}),
        json!([
            [-71.09, 42.36 + 10.0 * TEN_M_DEG],
            [-71.09, 42.36 + 20.0 * TEN_M_DEG]
        ]),
    ));
    // Drawn the other way round: still the same pair.
    f.push(line(
        json!({"from": "B", "to": "A", "p_blocked": 0.3}),
        ab_coords(),
    ));
    let loaded = parse_geojson_checked(&fc(f), "w.geojson").unwrap();
    assert_eq!(loaded.value.edges.len(), 3);
    assert_eq!(loaded.warnings.len(), 1, "{:?}", loaded.warnings);
    assert_eq!(
        loaded.warnings[0].to_string(),
        "w.geojson: feature #5 (`B-A`): a second edge between `A` and `B` \
         (the first is feature #3 (`A-B`)); both are kept"
    );
}

#[test]
fn a_snapped_polyline_end_reports_its_distance() {
    // The start 2 m south of A, the end exactly on B.
    let off = 2.0 / M_PER_DEG_LAT_45;
    let coords = json!([[-71.09, 42.36 - off], [-71.09, 42.36 + 10.0 * TEN_M_DEG]]);
    let w = warnings_of(&with_edge(json!({"from": "A", "to": "B"}), coords));
    assert_eq!(w.len(), 1, "{w:?}");
    let WarningKind::SnappedEnd {
        end,
        node,
        distance_m,
    } = &w[0].kind
    else {
        panic!("{w:?}");
    };
    assert_eq!((*end, node.as_str()), ("start", "A"));
    assert!((distance_m - 2.0).abs() < 0.02, "{distance_m}");
    assert_eq!(
        w[0].to_string(),
        format!(
            "w.geojson: feature #3 (`A-B`): polyline start snapped {distance_m:.2} m onto node `A`"
        )
    );
    assert!(w[0].to_string().contains("snapped 2.0"), "{}", w[0]);
}

#[test]
fn a_well_formed_graph_has_no_warnings() {
    // Documented defaults (no p_blocked, a reversed line, numeric strings, no
    // datum) and annotation properties are not warnings.
    let mut f = three_nodes();
    f.push(line(
        json!({"from": "B", "to": "A", "length_m": "100", "name": "road", "description": "gravel"}),
        ab_coords(),
    ));
    assert_eq!(warnings_of(&fc(f)), []);
}
