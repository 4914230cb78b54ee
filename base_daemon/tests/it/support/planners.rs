//! Scripted team planners for tests: a queue of fixed plans (falling back to the
//! optimistic baseline), with every request recorded for assertions.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use base_core::belief::Belief;
use base_core::plan::{Plan, PlanError, PlanRequest, PlannedAction, TeamPlanner};
use base_core::planner::baseline::Baseline;
use shared_msgs::NodeId;

/// What a planner was asked.
#[derive(Clone, Debug, PartialEq)]
pub struct Asked {
    pub at: Vec<NodeId>,
    pub finished: Vec<bool>,
    pub belief: Belief,
}

/// Plans from a script, then from the baseline; records every request.
pub struct Scripted {
    pub script: VecDeque<Vec<PlannedAction>>,
    pub asked: Arc<Mutex<Vec<Asked>>>,
    /// When set, every plan fails with this message.
    pub fail: Option<String>,
    /// The expected makespan the scripted plans give (s).
    pub makespan_s: Option<f64>,
}

impl Scripted {
    pub fn new(script: Vec<Vec<PlannedAction>>) -> (Self, Arc<Mutex<Vec<Asked>>>) {
        let asked = Arc::new(Mutex::new(Vec::new()));
        (
            Scripted {
                script: script.into(),
                asked: asked.clone(),
                fail: None,
                makespan_s: Some(100.0),
            },
            asked,
        )
    }
}

impl TeamPlanner for Scripted {
    fn name(&self) -> &'static str {
        "scripted"
    }
    fn plan(&mut self, req: &PlanRequest<'_>) -> Result<Plan, PlanError> {
        self.asked.lock().unwrap().push(Asked {
            at: req.agents.iter().map(|a| a.at).collect(),
            finished: req.agents.iter().map(|a| a.finished).collect(),
            belief: req.belief.clone(),
        });
        if let Some(why) = &self.fail {
            return Err(PlanError::Unsupported {
                planner: "scripted",
                why: why.clone(),
            });
        }
        match self.script.pop_front() {
            Some(actions) => Ok(Plan {
                actions,
                expected_makespan_s: self.makespan_s,
            }),
            None => Baseline.plan(req),
        }
    }
}

/// A node path from indices.
pub fn path(nodes: &[u16]) -> Vec<NodeId> {
    nodes.iter().map(|n| NodeId(*n)).collect()
}
