//! The omniscient lower bound: every agent drives its shortest path in the
//! true weather. No policy that has to discover the weather can beat it on
//! any trial; evaluation builds one per trial from that trial's weather.

use super::route::weather_cost;
use crate::paths::dijkstra;
use crate::plan::{Plan, PlanError, PlanRequest, PlannedAction, TeamPlanner};
use crate::sim::Weather;

/// The `clairvoyant` planner for one weather.
#[derive(Clone, Debug)]
pub struct Clairvoyant {
    weather: Weather,
}

impl Clairvoyant {
    pub fn new(weather: Weather) -> Self {
        Clairvoyant { weather }
    }
}

impl TeamPlanner for Clairvoyant {
    fn name(&self) -> &'static str {
        "clairvoyant"
    }
    fn plan(&mut self, req: &PlanRequest<'_>) -> Result<Plan, PlanError> {
        let mut makespan: f64 = 0.0;
        let actions = req
            .agents
            .iter()
            .map(|a| {
                if a.finished {
                    return PlannedAction::Idle {
                        goal_unreachable: false,
                    };
                }
                let tree = dijkstra(
                    req.graph,
                    a.spec.goal,
                    weather_cost(req.graph, &self.weather.blocked),
                );
                makespan = makespan.max(tree.dist(a.at) / a.spec.speed_mps);
                match tree.path_from(a.at) {
                    Some(path) if path.len() > 1 => PlannedAction::GoToGoal { path },
                    Some(_) => PlannedAction::Idle {
                        goal_unreachable: false,
                    },
                    None => PlannedAction::Idle {
                        goal_unreachable: true,
                    },
                }
            })
            .collect();
        Ok(Plan {
            actions,
            expected_makespan_s: Some(makespan),
        })
    }
}
