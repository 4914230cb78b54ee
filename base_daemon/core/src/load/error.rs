//! The one error type of every loader: where (file, line or feature) and what.
//!
//! Loaders never panic on input; every rejection is a [`LoadError`] whose
//! `Display` names the file, the place in it, and the offending item, so an
//! operator can fix the file from the message alone.

use std::fmt;
use std::path::PathBuf;

use shared_msgs::files::FileError;

use super::bounds::OutOfRange;

/// Where in a file a problem is.
#[derive(Clone, Debug, PartialEq)]
pub enum Location {
    /// The file as a whole (e.g. a count that does not match).
    File,
    /// A 1-based line (CTP, TOML, and GeoJSON syntax errors).
    Line(usize),
    /// A 1-based line and column (JSON syntax errors).
    LineColumn { line: usize, column: usize },
    /// A GeoJSON feature: 0-based index in `features`, plus its id when it has
    /// one (the feature `id`, its `node` property, or `from-to`).
    Feature { index: usize, id: Option<String> },
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::File => Ok(()),
            Location::Line(l) => write!(f, ":{l}"),
            Location::LineColumn { line, column } => write!(f, ":{line}:{column}"),
            Location::Feature { index, id: None } => write!(f, ": feature #{index}"),
            Location::Feature {
                index,
                id: Some(id),
            } => write!(f, ": feature #{index} (`{id}`)"),
        }
    }
}

/// What is wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Problem {
    #[error("syntax error: {0}")]
    Syntax(String),
    #[error("unknown node `{0}`")]
    UnknownNode(String),
    #[error("duplicate node id `{0}`")]
    DuplicateNode(String),
    #[error("duplicate agent id `{0}`")]
    DuplicateAgent(String),
    /// A number outside its documented range (see [`super::bounds`]).
    #[error("{0}")]
    OutOfRange(Box<OutOfRange>),
    #[error("{field} is not a finite number")]
    NonFinite { field: &'static str },
    #[error("self-loop: edge from `{0}` to itself")]
    SelfLoop(String),
    #[error("unreadable geometry: {0}")]
    Geometry(String),
    #[error("polyline {end} is {distance_m:.1} m from node `{node}` (limit {limit_m} m)")]
    EndpointFar {
        end: &'static str,
        node: String,
        distance_m: f64,
        limit_m: f64,
    },
    #[error("missing property `{0}`")]
    MissingProperty(&'static str),
    #[error("property `{field}`: {why}")]
    BadProperty { field: &'static str, why: String },
    #[error("header declares {declared} {what} but the file has {found}")]
    CountMismatch {
        what: &'static str,
        declared: usize,
        found: usize,
    },
    #[error("too many {what}: {count} (at most {max})")]
    TooMany {
        what: &'static str,
        count: usize,
        max: usize,
    },
    #[error("agent `{agent}`: {role} node `{node}` is not in the graph")]
    UnknownAgentNode {
        agent: String,
        role: &'static str,
        node: String,
    },
    #[error("{0}")]
    Other(String),
}

impl From<OutOfRange> for Problem {
    fn from(r: OutOfRange) -> Self {
        Problem::OutOfRange(Box::new(r))
    }
}

/// A loader error.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be read, is larger than its kind's cap (see
    /// `shared_msgs::files`), or is not UTF-8.
    #[error("{}: cannot read: {}", path.display(), file_problem(source))]
    Io {
        path: PathBuf,
        #[source]
        source: FileError,
    },
    /// The file was read but its content is invalid.
    #[error("{file}{at}: {problem}")]
    Invalid {
        file: String,
        at: Location,
        problem: Problem,
    },
    /// An error in a file another file refers to (a mission's graph).
    #[error("{file}{at}: in the graph it names: {inner}")]
    InGraph {
        file: String,
        at: Location,
        inner: Box<LoadError>,
    },
}

impl LoadError {
    pub(crate) fn invalid(file: &str, at: Location, problem: Problem) -> Self {
        LoadError::Invalid {
            file: file.to_string(),
            at,
            problem,
        }
    }
    pub(crate) fn file(source: FileError) -> Self {
        LoadError::Io {
            path: source.path().to_path_buf(),
            source,
        }
    }
    /// The problem, looking through a mission's graph error; `None` for I/O errors.
    pub fn problem(&self) -> Option<&Problem> {
        match self {
            LoadError::Io { .. } => None,
            LoadError::Invalid { problem, .. } => Some(problem),
            LoadError::InGraph { inner, .. } => inner.problem(),
        }
    }
    /// Where the problem is (in the innermost file); `None` for I/O errors.
    pub fn location(&self) -> Option<&Location> {
        match self {
            LoadError::Io { .. } => None,
            LoadError::Invalid { at, .. } => Some(at),
            LoadError::InGraph { inner, .. } => inner.location(),
        }
    }
}

/// What is wrong with a file, without its path (the error prints the path once).
fn file_problem(e: &FileError) -> String {
    match e {
        FileError::Io { source, .. } => source.to_string(),
        FileError::TooLarge { cap, .. } => {
            format!("file is larger than the {cap}-byte limit for this kind of file")
        }
        FileError::NotUtf8 { .. } => "file is not valid UTF-8".into(),
        FileError::Permissions { mode, .. } => {
            format!("permissions {mode:04o} are too open for a secret")
        }
    }
}
