//! The omniscient lower bound: every agent drives its shortest path in the
//! true weather. No policy that has to discover the weather can beat it on
//! any trial; evaluation builds one per trial from that trial's weather (and,
//! when agents do not drive at their planned speeds, from their true pace:
//! the bound then takes each agent's fastest route in true time).

use super::route::weather_cost;
use crate::paths::dijkstra;
use crate::plan::{Plan, PlanError, PlanRequest, PlannedAction, TeamPlanner};
use crate::sim::{TruePace, Weather};

/// The `clairvoyant` planner for one weather.
#[derive(Clone, Debug)]
pub struct Clairvoyant {
    weather: Weather,
    pace: Option<TruePace>,
}

impl Clairvoyant {
    pub fn new(weather: Weather) -> Self {
        Clairvoyant {
            weather,
            pace: None,
        }
    }

    /// The bound when agents drive at `pace` × their planned speeds.
    pub fn with_pace(weather: Weather, pace: TruePace) -> Self {
        Clairvoyant {
            weather,
            pace: Some(pace),
        }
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
            .enumerate()
            .map(|(i, a)| {
                if a.finished {
                    return PlannedAction::Idle {
                        goal_unreachable: false,
                    };
                }
                // Edge costs in metres at the agent's planned speed: the
                // length divided by its true pace on that edge.
                let open = weather_cost(req.graph, &self.weather.blocked);
                let pace = self.pace.as_ref();
                let tree = dijkstra(req.graph, a.spec.goal, |e| {
                    let len = open(e)?;
                    Some(pace.map_or(len, |p| len / p.factor(i, e.0 as usize)))
                });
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
