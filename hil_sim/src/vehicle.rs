//! Skid-steer vehicle dynamics: the motors' stand-in.
//!
//! Commands arrive as body velocities (`agent_fw::types::MotorCommand`), are
//! delayed by the actuation latency, converted to left/right track speeds with
//! deadband and saturation, rate-limited by the acceleration limits, slowed by
//! terrain, and integrated. The vehicle cannot enter impassable terrain: it
//! stops against it (a stall the firmware has to detect).

use std::collections::VecDeque;

use agent_fw::types::MotorCommand;

use crate::world::World;

/// Physical limits of one vehicle class.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleParams {
    /// Track speed limit, m/s (forward speed saturates here).
    pub max_track_speed: f64,
    /// Track acceleration limit, m/s².
    pub max_track_accel: f64,
    /// Distance between the tracks, m.
    pub track_width: f64,
    /// Track speeds below this magnitude do not move the vehicle, m/s.
    pub deadband: f64,
    /// Delay between a command and the motors acting on it, ms.
    pub latency_ms: u64,
    /// Footprint radius used for collisions, m.
    pub radius: f64,
}

impl VehicleParams {
    /// The scout (Jackal-like): fast and light.
    pub fn scout() -> Self {
        VehicleParams {
            max_track_speed: 2.0,
            max_track_accel: 2.0,
            track_width: 0.43,
            deadband: 0.02,
            latency_ms: 30,
            radius: 0.35,
        }
    }
    /// The heavy vehicle (Husky-like): 8× slower than the scout.
    pub fn heavy() -> Self {
        VehicleParams {
            max_track_speed: 0.25,
            max_track_accel: 0.5,
            track_width: 0.67,
            deadband: 0.01,
            latency_ms: 60,
            radius: 0.5,
        }
    }
}

/// True kinematic state.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct VehicleState {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub left: f64,
    pub right: f64,
}

impl VehicleState {
    pub fn v(&self, p: &VehicleParams) -> f64 {
        let _ = p;
        0.5 * (self.left + self.right)
    }
    pub fn omega(&self, p: &VehicleParams) -> f64 {
        (self.right - self.left) / p.track_width
    }
}

/// One simulated vehicle.
#[derive(Clone, Debug)]
pub struct Vehicle {
    pub params: VehicleParams,
    pub state: VehicleState,
    pending: VecDeque<(u64, MotorCommand)>,
    active: MotorCommand,
    /// Motors stalled by a fault (commands ignored).
    pub stalled: bool,
    /// Total distance driven, m.
    pub odometer: f64,
    /// Whether the last step was stopped by terrain.
    pub bumped: bool,
}

impl Vehicle {
    pub fn new(params: VehicleParams, x: f64, y: f64, yaw: f64) -> Self {
        Vehicle {
            params,
            state: VehicleState {
                x,
                y,
                yaw,
                left: 0.0,
                right: 0.0,
            },
            pending: VecDeque::new(),
            active: MotorCommand::STOP,
            stalled: false,
            odometer: 0.0,
            bumped: false,
        }
    }

    /// Queues a command; it takes effect after the actuation latency.
    pub fn command(&mut self, now_ms: u64, cmd: MotorCommand) {
        let cmd = if cmd.v.is_finite() && cmd.omega.is_finite() {
            cmd
        } else {
            MotorCommand::STOP
        };
        self.pending
            .push_back((now_ms + self.params.latency_ms, cmd));
        while self.pending.len() > 256 {
            self.pending.pop_front();
        }
    }

    /// Advances the dynamics by `dt_s` ending at `now_ms`.
    pub fn step(&mut self, now_ms: u64, dt_s: f64, world: &World) {
        while let Some(&(t, c)) = self.pending.front() {
            if t > now_ms {
                break;
            }
            self.active = c;
            self.pending.pop_front();
        }
        let p = &self.params;
        let (mut l_tgt, mut r_tgt) = if self.stalled {
            (0.0, 0.0)
        } else {
            let (l, r) = self.active.to_sides(p.track_width as f32);
            (l as f64, r as f64)
        };
        for t in [&mut l_tgt, &mut r_tgt] {
            *t = t.clamp(-p.max_track_speed, p.max_track_speed);
            if t.abs() < p.deadband {
                *t = 0.0;
            }
        }
        let dv = p.max_track_accel * dt_s;
        let s = &mut self.state;
        s.left += (l_tgt - s.left).clamp(-dv, dv);
        s.right += (r_tgt - s.right).clamp(-dv, dv);
        let factor = world.speed_factor(s.x, s.y);
        let v = 0.5 * (s.left + s.right) * factor;
        let omega = (s.right - s.left) / p.track_width * factor;
        let yaw_mid = s.yaw + 0.5 * omega * dt_s;
        let nx = s.x + v * yaw_mid.cos() * dt_s;
        let ny = s.y + v * yaw_mid.sin() * dt_s;
        s.yaw = wrap_angle(s.yaw + omega * dt_s);
        let lead = p.radius * v.signum();
        let probe = (nx + lead * s.yaw.cos(), ny + lead * s.yaw.sin());
        if v.abs() > 0.0 && (world.is_blocked(probe.0, probe.1) || world.is_blocked(nx, ny)) {
            s.left = 0.0;
            s.right = 0.0;
            self.bumped = true;
        } else {
            self.odometer += (nx - s.x).hypot(ny - s.y);
            s.x = nx;
            s.y = ny;
            self.bumped = false;
        }
    }
}

/// Wraps an angle to (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    } else if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{Obstacle, WorldConfig};

    fn open_world() -> World {
        let g = crate::testkit::line_graph(&[("A", 0.0), ("B", 100.0)], 0.0);
        World::build(
            &g,
            &[false],
            &WorldConfig::default(),
            &[Obstacle::Disc {
                x: 50.0,
                y: 0.0,
                r: 1.0,
            }],
            &[],
        )
    }

    #[test]
    fn saturates_at_the_track_speed_after_the_latency() {
        let w = open_world();
        let mut v = Vehicle::new(VehicleParams::heavy(), 0.0, 0.0, 0.0);
        v.command(0, MotorCommand { v: 5.0, omega: 0.0 });
        v.step(10, 0.01, &w);
        assert_eq!(v.state.x, 0.0, "latency: nothing happens yet");
        for i in 0..1000 {
            v.step(100 + i * 10, 0.01, &w);
        }
        assert!((v.state.v(&v.params) - 0.25).abs() < 1e-9);
    }

    #[test]
    fn stops_against_an_obstacle() {
        let w = open_world();
        let mut v = Vehicle::new(VehicleParams::scout(), 40.0, 0.0, 0.0);
        v.command(0, MotorCommand { v: 2.0, omega: 0.0 });
        for i in 0..2000 {
            v.step(i * 10, 0.01, &w);
        }
        assert!(v.state.x < 49.0 && v.state.x > 47.0, "{}", v.state.x);
        assert!(v.bumped);
    }

    #[test]
    fn deadband_swallows_tiny_commands() {
        let w = open_world();
        let mut v = Vehicle::new(VehicleParams::scout(), 0.0, 0.0, 0.0);
        v.command(
            0,
            MotorCommand {
                v: 0.01,
                omega: 0.0,
            },
        );
        for i in 0..100 {
            v.step(100 + i * 10, 0.01, &w);
        }
        assert_eq!(v.state.x, 0.0);
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        for a in [-10.0, -3.2, 0.0, 3.2, 10.0, 100.0] {
            let w = wrap_angle(a);
            assert!(w > -std::f64::consts::PI - 1e-12 && w <= std::f64::consts::PI + 1e-12);
            assert!(
                ((w - a) / std::f64::consts::TAU).fract().abs() < 1e-9
                    || ((w - a) / std::f64::consts::TAU).fract().abs() > 1.0 - 1e-9
            );
        }
    }
}
