//! The Fig. 7 round the coordinator tests start from (the Husky senses C-D
//! from C, the Jackal does what the test says), and what they read back from
//! the station's outputs.

use base_core::plan::PlannedAction;
use base_core::station::Output;
use shared_msgs::{AgentId, EdgeId, Epoch, Message};

use super::exec::Weather;
use super::fig7_mission;
use super::harness::{Harness, sim_config};
use super::planners::{Scripted, path};

pub const JACKAL: AgentId = AgentId(1);
pub const HUSKY: AgentId = AgentId(2);

pub fn sends_to(actions: &[Output], to: AgentId) -> Vec<Message> {
    actions
        .iter()
        .filter_map(|a| match a {
            Output::Sent { agent, message } if *agent == to => Some(message.clone()),
            _ => None,
        })
        .collect()
}

pub fn replans(actions: &[Output]) -> Vec<Epoch> {
    actions
        .iter()
        .filter_map(|a| match a {
            Output::Replanned { epoch, .. } => Some(*epoch),
            _ => None,
        })
        .collect()
}

pub type Asked = std::sync::Arc<std::sync::Mutex<Vec<crate::support::planners::Asked>>>;

/// Fig. 7: the Husky senses C-D from C (A → B → C); the Jackal does `jackal_first`.
pub fn fig7_harness(jackal_first: PlannedAction) -> (Harness, Asked) {
    fig7_with(
        jackal_first,
        PlannedAction::Sense {
            path: path(&[0, 1, 2]),
            edge: EdgeId(2),
        },
    )
}

pub fn fig7_with(jackal_first: PlannedAction, husky_first: PlannedAction) -> (Harness, Asked) {
    let m = fig7_mission();
    let weather = Weather::with_blocked(&m.graph, &[2]);
    let (planner, asked) = Scripted::new(vec![vec![jackal_first, husky_first]]);
    (
        Harness::new(m, Box::new(planner), weather, sim_config()),
        asked,
    )
}
