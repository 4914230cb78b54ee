//! Small value types shared by every onboard module: pose, motor command,
//! navigation status. Units: metres, radians (CCW from East), seconds, ms clocks.

/// Vehicle pose in the local ENU frame of the mission datum.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Pose {
    /// East, metres.
    pub x: f32,
    /// North, metres.
    pub y: f32,
    /// Heading, radians counter-clockwise from East, in (-π, π].
    pub yaw: f32,
}

/// A body-frame velocity command for a skid-steer / unicycle vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct MotorCommand {
    /// Forward speed, m/s.
    pub v: f32,
    /// Yaw rate, rad/s (CCW positive).
    pub omega: f32,
}

impl MotorCommand {
    pub const STOP: MotorCommand = MotorCommand { v: 0.0, omega: 0.0 };

    /// Left/right track speeds (m/s) for a skid-steer vehicle of `track_width` m.
    pub fn to_sides(self, track_width: f32) -> (f32, f32) {
        let half = 0.5 * self.omega * track_width;
        (self.v - half, self.v + half)
    }
}

/// Why a navigation primitive failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NavFailure {
    /// The grid planner found no path to the goal region.
    NoPath,
    /// Near-zero progress for too long while the goal is far.
    Stalled,
    /// The attempt exceeded its time limit.
    Timeout,
}

/// Status of a navigation primitive after one control tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NavStatus {
    /// Still driving: apply this command.
    Driving(MotorCommand),
    /// The pose is inside the goal region.
    Reached,
    Failed(NavFailure),
}

/// Beams in one LIDAR scan buffer.
pub const MAX_BEAMS: usize = 360;

/// One IMU sample (body frame).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ImuSample {
    /// Sample time, ms on the caller's monotonic clock.
    pub t_ms: u64,
    /// Yaw rate, rad/s (CCW positive), bias included.
    pub gyro_z: f32,
    /// Forward acceleration, m/s².
    pub accel_x: f32,
    /// Lateral acceleration, m/s² (left positive).
    pub accel_y: f32,
}

/// Wheel odometry: speeds measured at the wheels (slip included).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct OdomSample {
    pub t_ms: u64,
    /// Forward speed, m/s.
    pub v: f32,
    /// Yaw rate from the wheel speed difference, rad/s.
    pub omega: f32,
}

/// One 2-D LIDAR scan in the body frame: beam `i` points at
/// `angle_min + i * angle_increment` (radians, CCW from the vehicle's forward axis).
#[derive(Clone, Debug, PartialEq)]
pub struct LidarScan {
    pub t_ms: u64,
    pub angle_min: f32,
    pub angle_increment: f32,
    /// Beyond this range a beam saw nothing (free space up to `range_max`).
    pub range_max: f32,
    /// Valid beams (`len` ≤ MAX_BEAMS); non-finite or ≥ range_max means no return.
    pub ranges: heapless::Vec<f32, MAX_BEAMS>,
}
