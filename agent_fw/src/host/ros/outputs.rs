//! What every ROS transport sends, decided sans-IO: when a `cmd_vel` goes out
//! (at its period while driving, a zero at once), when the operator views
//! (path, goal, diagnostics; the occupancy grid) are due, and what they hold,
//! in transport-neutral shapes that the ROS 1 and ROS 2 transports each map
//! onto their own message types. It exists so that both transports schedule
//! and build the same outputs from one piece of code.

use super::RosConfig;
use super::convert::{self, Diagnostic};
use crate::host::robot::{AgentView, ViewWants};
use crate::types::MotorCommand;

/// A `geometry_msgs/Pose`: position (x, y, z) and orientation (x, y, z, w).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PoseOut {
    pub position: [f64; 3],
    pub orientation: [f64; 4],
}

/// The pose at (`x`, `y`) in the plane, heading `yaw`.
pub fn pose_at(x: f32, y: f32, yaw: f32) -> PoseOut {
    PoseOut {
        position: [f64::from(x), f64::from(y), 0.0],
        orientation: convert::yaw_quaternion(yaw),
    }
}

/// The state views: the path, the goal (none when not navigating) and the
/// diagnostics, all stamped now (path and goal in the world frame).
#[derive(Clone, Debug, PartialEq)]
pub struct StateOut {
    pub path: Vec<PoseOut>,
    pub goal: Option<PoseOut>,
    pub status: Vec<Diagnostic>,
    /// Every status's `hardware_id`.
    pub hardware_id: String,
}

/// The occupancy grid view (`nav_msgs/OccupancyGrid`'s info and data).
#[derive(Clone, Debug, PartialEq)]
pub struct GridOut {
    pub resolution: f32,
    pub width: u32,
    pub height: u32,
    pub origin: PoseOut,
    pub cells: Vec<i8>,
}

/// The output schedule of one ROS robot (see the module doc).
#[derive(Clone, Debug)]
pub struct Outputs {
    agent: u8,
    cmd_period_ms: u64,
    state_period_ms: u64,
    map_period_ms: u64,
    last_sent: Option<(u64, MotorCommand)>,
    next_state_ms: u64,
    next_map_ms: u64,
}

impl Outputs {
    pub fn new(cfg: &RosConfig, agent: u8) -> Outputs {
        Outputs {
            agent,
            cmd_period_ms: u64::from(cfg.cmd_period_ms),
            state_period_ms: u64::from(cfg.state_period_ms),
            map_period_ms: u64::from(cfg.map_period_ms),
            last_sent: None,
            next_state_ms: 0,
            next_map_ms: 0,
        }
    }

    /// The twist (linear.x, angular.z) to publish now for the (already gated)
    /// `motor`, if one is due: the first, one per period, and a stop at once.
    pub fn command(&mut self, now_ms: u64, motor: MotorCommand) -> Option<(f64, f64)> {
        let due = match self.last_sent {
            None => true,
            Some((t, last)) => {
                now_ms.saturating_sub(t) >= self.cmd_period_ms
                    || (motor == MotorCommand::STOP && last != motor)
            }
        };
        if !due {
            return None;
        }
        self.last_sent = Some((now_ms, motor));
        Some(convert::twist(motor))
    }

    /// Which views are due at `now_ms`.
    pub fn wants_view(&self, now_ms: u64) -> ViewWants {
        ViewWants {
            state: now_ms >= self.next_state_ms,
            grid: now_ms >= self.next_map_ms,
        }
    }

    /// The state views, if due (`inputs`: the input gates' counts).
    pub fn state(&mut self, view: &AgentView, inputs: &[(String, String)]) -> Option<StateOut> {
        let now = view.now_ms;
        if now < self.next_state_ms {
            return None;
        }
        self.next_state_ms = now.saturating_add(self.state_period_ms);
        Some(StateOut {
            path: view.path.iter().map(|&(x, y)| pose_at(x, y, 0.0)).collect(),
            goal: view.goal.map(|(x, y)| pose_at(x, y, 0.0)),
            status: convert::diagnostics(self.agent, view, inputs),
            hardware_id: format!("outrider agent {}", self.agent),
        })
    }

    /// The occupancy grid, if the view has one and it is due.
    pub fn grid(&mut self, view: &AgentView) -> Option<GridOut> {
        let g = view.grid.as_ref()?;
        if view.now_ms < self.next_map_ms {
            return None;
        }
        self.next_map_ms = view.now_ms.saturating_add(self.map_period_ms);
        Some(GridOut {
            resolution: g.resolution_m,
            width: g.width,
            height: g.height,
            origin: pose_at(g.origin.0, g.origin.1, 0.0),
            cells: g.cells.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::host::robot::GridView;
    use crate::types::Pose;
    use shared_msgs::{EstimatorHealth, PrimitiveKind, session::LinkState};

    fn drive(v: f32) -> MotorCommand {
        MotorCommand { v, omega: 0.1 }
    }

    fn view(now_ms: u64, grid: bool) -> AgentView {
        AgentView {
            now_ms,
            pose: Pose {
                x: 1.0,
                y: 2.0,
                yaw: 0.0,
            },
            path: vec![(0.0, 0.0), (3.0, 4.0)],
            goal: Some((3.0, 4.0)),
            primitive: PrimitiveKind::Navigate,
            estimator: EstimatorHealth::Ok,
            link: LinkState::Ok,
            motor: MotorCommand::STOP,
            grid: grid.then(|| GridView {
                origin: (-5.0, -5.0),
                resolution_m: 0.5,
                width: 2,
                height: 1,
                cells: vec![-1, 100],
            }),
        }
    }

    #[test]
    fn commands_go_out_once_a_period_and_a_stop_at_once() {
        let mut o = Outputs::new(&RosConfig::default(), 1);
        assert_eq!(o.command(0, drive(0.5)), Some((0.5, f64::from(0.1f32))));
        assert_eq!(o.command(10, drive(0.6)), None);
        assert_eq!(o.command(49, drive(0.6)), None);
        assert_eq!(
            o.command(50, drive(0.6)).map(|t| t.0),
            Some(f64::from(0.6f32))
        );
        assert_eq!(o.command(60, MotorCommand::STOP), Some((0.0, 0.0)));
        // A held stop repeats at the period only.
        assert_eq!(o.command(70, MotorCommand::STOP), None);
        assert_eq!(o.command(110, MotorCommand::STOP), Some((0.0, 0.0)));
        let nan = MotorCommand {
            v: f32::NAN,
            omega: 0.0,
        };
        assert_eq!(o.command(200, nan), Some((0.0, 0.0)));
    }

    #[test]
    fn views_come_at_their_rates_with_the_path_goal_and_grid() {
        let mut o = Outputs::new(&RosConfig::default(), 7);
        assert_eq!(
            o.wants_view(0),
            ViewWants {
                state: true,
                grid: true
            }
        );
        let s = o.state(&view(0, true), &[]).expect("the first state view");
        assert_eq!(s.path.len(), 2);
        assert_eq!(s.path[1].position, [3.0, 4.0, 0.0]);
        assert_eq!(s.goal.map(|g| g.orientation), Some([0.0, 0.0, 0.0, 1.0]));
        assert_eq!(s.hardware_id, "outrider agent 7");
        assert!(
            s.status
                .iter()
                .all(|d| d.name.starts_with("outrider/agent7/"))
        );
        let g = o.grid(&view(0, true)).expect("the first grid");
        assert_eq!((g.width, g.height, g.cells.clone()), (2, 1, vec![-1, 100]));
        assert_eq!(g.origin.position, [-5.0, -5.0, 0.0]);
        assert!(!o.wants_view(499).state);
        assert!(o.state(&view(499, false), &[]).is_none());
        assert!(o.wants_view(500).state);
        assert!(o.state(&view(500, false), &[]).is_some());
        assert!(o.grid(&view(1999, true)).is_none());
        assert!(o.grid(&view(2000, false)).is_none(), "no grid in the view");
        assert!(o.wants_view(2000).grid);
        assert!(o.grid(&view(2000, true)).is_some());
    }
}
