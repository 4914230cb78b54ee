//! The mission summary in the layout of the paper's Table I (graph distance
//! travelled and wait time per agent), plus makespan and how each agent ended.

use std::fmt;

use shared_msgs::{AgentId, NodeId};

use super::record::FinishReason;
use crate::belief::Belief;
use crate::speeds::SpeedEstimate;

/// How the mission ended.
#[derive(Clone, Debug, PartialEq)]
pub enum MissionOutcome {
    /// Every agent finished (at its goal or otherwise, see each agent).
    Completed,
    Aborted,
    PlannerFailed(String),
}

/// One agent's line of the summary.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentSummary {
    pub id: AgentId,
    pub name: String,
    /// Graph length of the edges driven (sum of edge lengths, as Table I), metres.
    pub graph_distance_m: f64,
    /// Time it stood still while not finished, seconds: waiting or holding
    /// as it reported it, plus standing between a result and its next command
    /// (the team gathering, the planner thinking).
    pub wait_s: f64,
    /// The Wait durations the planner gave it, seconds (the paper's Table I
    /// reports these).
    pub planned_wait_s: f64,
    /// Odometric distance the agent reported, metres.
    pub driven_m: f64,
    pub node: NodeId,
    pub finish: Option<FinishReason>,
    /// Mission time at which it finished, seconds since the first plan.
    pub finished_at_s: Option<f64>,
    pub commands: u32,
    /// Its effective speed, learned from its results (`crate::speeds`).
    pub speed: SpeedEstimate,
}

/// The whole mission.
#[derive(Clone, Debug, PartialEq)]
pub struct MissionSummary {
    pub mission: String,
    pub planner: String,
    pub outcome: MissionOutcome,
    pub agents: Vec<AgentSummary>,
    /// Time from the first plan until the last agent reached its goal, seconds
    /// (`None` if no agent did).
    pub makespan_s: Option<f64>,
    /// The planner's expected makespan at the first decision, seconds (if it
    /// gave one): what the mission was expected to take.
    pub first_expected_makespan_s: Option<f64>,
    pub epochs: u32,
    pub stale_results: u32,
    pub duplicate_results: u32,
    pub belief: Belief,
}

impl fmt::Display for MissionSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "Mission `{}` with planner `{}`: {}",
            self.mission,
            self.planner,
            match &self.outcome {
                MissionOutcome::Completed => "completed".to_string(),
                MissionOutcome::Aborted => "aborted".to_string(),
                MissionOutcome::PlannerFailed(m) => format!("planner failed: {m}"),
            }
        )?;
        // Table I: planner | graph distance per agent | wait time per agent | makespan.
        write!(f, "| Planner |")?;
        for a in &self.agents {
            write!(f, " Graph distance traveled, {} (m) |", a.name)?;
        }
        for a in &self.agents {
            write!(f, " {} Wait Time, planned / measured (s) |", a.name)?;
        }
        writeln!(f, " Makespan (s) |")?;
        write!(f, "|---|")?;
        for _ in 0..self.agents.len() * 2 + 1 {
            write!(f, "---|")?;
        }
        writeln!(f)?;
        write!(f, "| {} |", self.planner)?;
        for a in &self.agents {
            write!(f, " {:.2} |", a.graph_distance_m)?;
        }
        for a in &self.agents {
            write!(f, " {:.1} / {:.1} |", a.planned_wait_s, a.wait_s)?;
        }
        match self.makespan_s {
            Some(m) => writeln!(f, " {m:.1} |")?,
            None => writeln!(f, " - |")?,
        }
        for a in &self.agents {
            write!(
                f,
                "  {} (agent {}): {}, node {}, driven {:.1} m, {} commands",
                a.name,
                a.id,
                a.finish
                    .map(|r| r.to_string())
                    .unwrap_or_else(|| "unfinished".into()),
                a.node,
                a.driven_m,
                a.commands
            )?;
            if let Some(t) = a.finished_at_s {
                write!(f, ", finished at {t:.1} s")?;
            }
            if a.speed.samples() > 0 {
                write!(
                    f,
                    ", effective speed {:.3} m/s ({:.0}% of {:.3}, from {} results)",
                    a.speed.speed_mps(),
                    a.speed.factor() * 100.0,
                    a.speed.nominal_mps(),
                    a.speed.samples()
                )?;
            }
            writeln!(f)?;
        }
        if let Some(e) = self.first_expected_makespan_s {
            writeln!(f, "  expected makespan at the first decision: {e:.1} s")?;
        }
        writeln!(
            f,
            "  {} epochs, {} unknown edges left, {} stale and {} duplicate results ignored",
            self.epochs,
            self.belief.unknown_count(),
            self.stale_results,
            self.duplicate_results
        )
    }
}
