//! What a loader accepted but did not read as written: the typed warnings.
//!
//! A loader refuses what it cannot use ([`super::LoadError`]); what it can use
//! but ignores, or changes, it reports as a [`Warning`] beside the value
//! ([`Loaded`]), once per item, so that a user sees a Polygon that was
//! dropped, a misspelt property, a parallel edge or a polyline end moved onto
//! its node. A well-formed file loads with no warnings: documented defaults
//! (a missing `p_blocked` is 0, a line drawn `to` → `from` is reversed, the
//! datum is the first node) and the annotation properties
//! ([`super::geojson::ANNOTATION_PROPERTIES`]) are not reported.
//!
//! Programs that face users print them (`base_daemon validate`) or log them
//! once through [`report_warnings`], which also implements `--strict`.

use std::fmt;

use super::error::Location;

/// Which kind of GeoJSON feature a property was found on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FeatureRole {
    /// A `Point` feature (a node).
    Node,
    /// A `LineString` feature (an edge).
    Edge,
}

impl FeatureRole {
    fn article(self) -> &'static str {
        match self {
            FeatureRole::Node => "a",
            FeatureRole::Edge => "an",
        }
    }
}

impl fmt::Display for FeatureRole {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FeatureRole::Node => "node",
            FeatureRole::Edge => "edge",
        })
    }
}

/// What was ignored or changed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WarningKind {
    /// A GeoJSON feature whose geometry is neither a node nor an edge (a
    /// Polygon, a MultiPoint, no geometry, ...): the feature is ignored.
    #[error("ignored a feature with {geometry} (only Point nodes and LineString edges are read)")]
    IgnoredFeature { geometry: String },
    /// A property the loader does not read, on a node or an edge feature.
    #[error("ignored unknown property `{property}` on {} {role} feature", role.article())]
    UnknownProperty { property: String, role: FeatureRole },
    /// A second edge joining the same two nodes. It is kept (parallel roads
    /// exist; the planners choose by `paths::edge_between`), but it is often a
    /// feature drawn twice.
    #[error("a second edge between `{a}` and `{b}` (the first is {}); both are kept", place(.first))]
    DuplicateEdge {
        a: String,
        b: String,
        /// Where the first edge between them is (a feature or a line).
        first: Location,
    },
    /// A polyline end more than [`super::geojson::SNAP_REPORT_M`] from its
    /// node (but within the tolerance), moved onto the node.
    #[error("polyline {end} snapped {distance_m:.2} m onto node `{node}`")]
    SnappedEnd {
        end: &'static str,
        node: String,
        distance_m: f64,
    },
}

/// One warning: the file, the place in it, and what.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{origin}{location}: {kind}")]
pub struct Warning {
    /// The file, as the loader was given it (as in [`super::LoadError`]).
    pub origin: String,
    pub location: Location,
    pub kind: WarningKind,
}

impl Warning {
    pub(crate) fn new(origin: &str, location: Location, kind: WarningKind) -> Self {
        Warning {
            origin: origin.to_string(),
            location,
            kind,
        }
    }
}

/// A loaded value and the warnings of its files, in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct Loaded<T> {
    pub value: T,
    pub warnings: Vec<Warning>,
}

impl<T> Loaded<T> {
    /// Changes the value, keeping the warnings.
    pub fn map<U>(self, f: impl FnOnce(T) -> U) -> Loaded<U> {
        Loaded {
            value: f(self.value),
            warnings: self.warnings,
        }
    }
}

/// Warnings refused by `--strict`: its `Display` names every one.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("--strict: {}", list(.warnings))]
pub struct StrictError {
    pub warnings: Vec<Warning>,
}

/// A place in a file, as a phrase: `feature #9 (`SH-N1`)`, `line 4`.
fn place(at: &Location) -> String {
    match at {
        Location::File => "elsewhere in the file".into(),
        Location::Line(l) => format!("line {l}"),
        Location::LineColumn { line, column } => format!("line {line}, column {column}"),
        Location::Feature { .. } => at.to_string().trim_start_matches(": ").to_string(),
    }
}

fn list(warnings: &[Warning]) -> String {
    let texts: Vec<String> = warnings.iter().map(Warning::to_string).collect();
    format!("warning: {}", texts.join("; warning: "))
}

/// What a program does with the warnings of its input at start: under
/// `strict` any warning is an error naming them all; otherwise each is logged
/// once with `tracing::warn!`.
pub fn report_warnings(warnings: &[Warning], strict: bool) -> Result<(), StrictError> {
    if strict && !warnings.is_empty() {
        return Err(StrictError {
            warnings: warnings.to_vec(),
        });
    }
    for w in warnings {
        tracing::warn!("{w}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn polygon() -> Warning {
        Warning::new(
            "g.geojson",
            Location::Feature {
                index: 3,
                id: Some("pond".into()),
            },
            WarningKind::IgnoredFeature {
                geometry: "Polygon".into(),
            },
        )
    }

    #[test]
    fn a_warning_names_file_feature_and_what() {
        assert_eq!(
            polygon().to_string(),
            "g.geojson: feature #3 (`pond`): ignored a feature with Polygon \
             (only Point nodes and LineString edges are read)"
        );
    }

    #[test]
    fn strict_refuses_any_warning_and_names_it() {
        let e = report_warnings(&[polygon()], true).unwrap_err();
        assert_eq!(e.warnings, vec![polygon()]);
        assert_eq!(e.to_string(), format!("--strict: warning: {}", polygon()));
        assert_eq!(report_warnings(&[], true), Ok(()));
        assert_eq!(report_warnings(&[polygon()], false), Ok(()));
    }
}
