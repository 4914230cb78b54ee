//! Team planners behind one trait (DESIGN.md, "Three planning levels", level 1).
//!
//! A planner is asked for one macro-action per agent whenever the whole team
//! stands at graph nodes (the coordinator and the offline simulator guarantee
//! that). The same trait serves `eval`, the live coordinator and the simulator.

pub mod baseline;
pub mod clairvoyant;
pub mod collab;
pub mod exact;
pub mod route;

use crate::graph::PlannerSettings;
use crate::plan::{PlanError, TeamPlanner};

/// Names `by_name` accepts.
pub const KNOWN: &str = "collab, baseline, clairvoyant, exact";

/// Builds a planner by name (see [`KNOWN`]). `clairvoyant` needs the true
/// weather, so it is built with [`clairvoyant::Clairvoyant::new`] instead.
pub fn by_name(name: &str, settings: &PlannerSettings) -> Result<Box<dyn TeamPlanner>, PlanError> {
    match name {
        "collab" => Ok(Box::new(collab::Collab::new(settings))),
        "baseline" => Ok(Box::new(baseline::Baseline)),
        "exact" => Ok(Box::new(exact::Exact::new())),
        "clairvoyant" => Err(PlanError::Unsupported {
            planner: "clairvoyant",
            why: "it needs the true weather: build it with Clairvoyant::new(weather) (eval does so per trial)".into(),
        }),
        other => Err(PlanError::UnknownPlanner {
            name: other.to_string(),
            known: KNOWN,
        }),
    }
}
