//! Conversions between the ROS message shapes and the agent's types, shared by
//! every ROS transport: the transport copies the fields it received into the
//! plain structs here (no ROS types), and turns what these return back into its
//! own messages. Nothing here can fail on input: a value that cannot be used is
//! `None` or a [`Dropped`] reason, never a panic.

use crate::perception::gps::{FixMode, FixQuality, GpsFix};
use crate::types::{LidarScan, MAX_BEAMS, MotorCommand};
use shared_msgs::{EstimatorHealth, PrimitiveKind, session::LinkState};

use super::super::robot::{AgentView, GridView};
use crate::perception::map::{CellState, GRID_RESOLUTION_M, OccupancyGrid};

/// Why a sensor message was dropped (counted per sensor, see [`super::inputs`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dropped {
    /// Its stamp is further from now than `stale_ms`.
    Stale,
    /// Its stamp is older than the last accepted one.
    OutOfOrder,
    /// Its header names another frame than the configured one.
    WrongFrame,
    /// A value it needs is NaN or infinite (or a scan's geometry is unusable).
    NotFinite,
    /// A fix message without a fix (`status` −1).
    NoFix,
}

impl Dropped {
    pub fn name(self) -> &'static str {
        match self {
            Dropped::Stale => "stale",
            Dropped::OutOfOrder => "out of order",
            Dropped::WrongFrame => "wrong frame id",
            Dropped::NotFinite => "not finite",
            Dropped::NoFix => "no fix",
        }
    }
}

/// A message header: stamp (ns of ROS time, 0 when unset) and frame id.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Header<'a> {
    pub stamp_ns: i64,
    pub frame_id: &'a str,
}

/// `sensor_msgs/Imu`: what the estimator uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuIn {
    pub gyro_z: f64,
    pub accel_x: f64,
    pub accel_y: f64,
}

/// `nav_msgs/Odometry`: the body-frame twist.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdomIn {
    pub v: f64,
    pub omega: f64,
}

/// `sensor_msgs/NavSatFix`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixIn {
    /// `NavSatStatus.status`: −1 no fix, 0 fix, 1 SBAS, 2 GBAS.
    pub status: i8,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    /// ENU position covariance, m², row-major.
    pub covariance: [f64; 9],
    /// 0 unknown, 1 approximated, 2 diagonal known, 3 known.
    pub covariance_type: u8,
}

/// `sensor_msgs/LaserScan`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScanIn<'a> {
    pub angle_min: f32,
    pub angle_increment: f32,
    pub range_min: f32,
    pub range_max: f32,
    pub ranges: &'a [f32],
}

/// The HDOP given to a fix whose covariance is unknown (`NavSatFix` carries no
/// dilution): a good autonomous fix.
pub const ASSUMED_HDOP: f32 = 1.0;

/// A `NavSatFix` as the estimator's [`GpsFix`]: the horizontal σ of a known
/// covariance becomes an HDOP through the estimator's UERE (`σ = HDOP × UERE`);
/// no satellite count is sent, so a fix counts as [`GpsFix::MIN_SATS`].
pub fn gps_fix(t_ms: u64, m: &FixIn, uere_m: f32) -> Result<GpsFix, Dropped> {
    if m.status < 0 {
        return Err(Dropped::NoFix);
    }
    if !(m.latitude.is_finite() && m.longitude.is_finite()) {
        return Err(Dropped::NotFinite);
    }
    let [cxx, _, _, _, cyy, ..] = m.covariance;
    let hdop = if m.covariance_type == 0 {
        ASSUMED_HDOP
    } else {
        let sigma = ((cxx + cyy) * 0.5).sqrt() as f32;
        if !(sigma.is_finite() && uere_m > 0.0) {
            return Err(Dropped::NotFinite);
        }
        // A zero covariance claims a perfect fix: weight it as the best HDOP.
        (sigma / uere_m).max(0.5)
    };
    let quality = match m.status {
        0 => FixQuality::Gps,
        _ => FixQuality::Dgps,
    };
    let alt = m.altitude.is_finite().then_some(m.altitude as f32);
    Ok(GpsFix {
        t_ms,
        utc_ms: None,
        lat_deg: m.latitude,
        lon_deg: m.longitude,
        alt_m: alt,
        quality,
        mode: if alt.is_some() {
            FixMode::Fix3D
        } else {
            FixMode::Fix2D
        },
        hdop: Some(hdop),
        sats: GpsFix::MIN_SATS,
        speed_mps: None,
        course_rad: None,
    })
}

/// A `LaserScan` as a [`LidarScan`] of at most [`MAX_BEAMS`] beams: a denser
/// scan keeps every k-th beam (the increment grows by k). Beams below
/// `range_min` become no-returns.
pub fn lidar_scan(t_ms: u64, m: &ScanIn<'_>) -> Result<LidarScan, Dropped> {
    let usable = m.angle_min.is_finite()
        && m.angle_increment.is_finite()
        && m.angle_increment != 0.0
        && m.range_max.is_finite()
        && m.range_max > 0.0;
    if !usable || m.ranges.is_empty() {
        return Err(Dropped::NotFinite);
    }
    let step = m.ranges.len().div_ceil(MAX_BEAMS);
    let mut ranges = heapless::Vec::new();
    for r in m.ranges.iter().step_by(step) {
        let r = if r.is_finite() && *r >= m.range_min {
            *r
        } else {
            f32::INFINITY
        };
        // Cannot overflow: step_by(step) yields at most MAX_BEAMS beams.
        let _ = ranges.push(r);
    }
    Ok(LidarScan {
        t_ms,
        angle_min: m.angle_min,
        angle_increment: m.angle_increment * step as f32,
        range_max: m.range_max,
        ranges,
    })
}

/// `cmd_vel`'s (linear.x, angular.z) for a motor command; non-finite → zero.
pub fn twist(cmd: MotorCommand) -> (f64, f64) {
    if cmd.v.is_finite() && cmd.omega.is_finite() {
        (f64::from(cmd.v), f64::from(cmd.omega))
    } else {
        (0.0, 0.0)
    }
}

/// The quaternion (x, y, z, w) of a rotation by `yaw` about z.
pub fn yaw_quaternion(yaw: f32) -> [f64; 4] {
    let h = f64::from(yaw) * 0.5;
    [0.0, 0.0, h.sin(), h.cos()]
}

/// The agent's occupancy window as ROS cells (see [`GridView`]).
pub fn grid_view<const W: usize, const H: usize>(grid: &OccupancyGrid<W, H>) -> GridView {
    let cells = grid
        .rows()
        .iter()
        .flat_map(|row| row.iter())
        .map(|&lo| match CellState::of(lo) {
            CellState::Free => 0,
            CellState::Unknown => -1,
            CellState::Occupied => 100,
        })
        .collect();
    GridView {
        origin: grid.origin_world(),
        resolution_m: GRID_RESOLUTION_M,
        width: W as u32,
        height: H as u32,
        cells,
    }
}

/// `diagnostic_msgs/DiagnosticStatus` levels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(i8)]
pub enum Level {
    Ok = 0,
    Warn = 1,
    Error = 2,
    Stale = 3,
}

impl From<Level> for i8 {
    /// ROS 1's `int8` level.
    fn from(l: Level) -> i8 {
        l as i8
    }
}

impl From<Level> for u8 {
    /// ROS 2's `byte` level.
    fn from(l: Level) -> u8 {
        l as u8
    }
}

/// One `DiagnosticStatus`.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    pub level: Level,
    pub name: String,
    pub message: String,
    pub values: Vec<(String, String)>,
}

/// The agent's diagnostics: the link, the estimator, the executor and the ROS
/// inputs (`inputs`: per sensor, accepted and dropped counts), each a status
/// named `outrider/<agent>/<part>`.
pub fn diagnostics(agent: u8, view: &AgentView, inputs: &[(String, String)]) -> Vec<Diagnostic> {
    let name = |part: &str| format!("outrider/agent{agent}/{part}");
    let (link_level, link) = match view.link {
        LinkState::Ok => (Level::Ok, "ok"),
        LinkState::Degraded => (Level::Warn, "degraded"),
        LinkState::Lost => (Level::Error, "lost"),
    };
    let (est_level, est) = match view.estimator {
        EstimatorHealth::Ok => (Level::Ok, "ok"),
        EstimatorHealth::Degraded => (Level::Warn, "degraded"),
        EstimatorHealth::Lost => (Level::Error, "lost"),
    };
    let phase = match view.primitive {
        PrimitiveKind::Idle => "idle",
        PrimitiveKind::Navigate => "navigate",
        PrimitiveKind::Sense => "sense",
        PrimitiveKind::Wait => "wait",
        PrimitiveKind::Hold => "hold",
    };
    let kv = |k: &str, v: String| (k.to_string(), v);
    vec![
        Diagnostic {
            level: link_level,
            name: name("link"),
            message: link.into(),
            values: vec![],
        },
        Diagnostic {
            level: est_level,
            name: name("estimator"),
            message: est.into(),
            values: vec![
                kv("x_m", format!("{:.2}", view.pose.x)),
                kv("y_m", format!("{:.2}", view.pose.y)),
                kv("yaw_rad", format!("{:.3}", view.pose.yaw)),
            ],
        },
        Diagnostic {
            level: Level::Ok,
            name: name("executor"),
            message: phase.into(),
            values: vec![
                kv("v_mps", format!("{:.2}", view.motor.v)),
                kv("omega_radps", format!("{:.2}", view.motor.omega)),
            ],
        },
        Diagnostic {
            level: Level::Ok,
            name: name("ros_inputs"),
            message: "sensor messages accepted and dropped".into(),
            values: inputs.to_vec(),
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fix(status: i8, cov_type: u8, var: f64) -> FixIn {
        FixIn {
            status,
            latitude: 42.36,
            longitude: -71.09,
            altitude: 10.0,
            covariance: [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var * 4.0],
            covariance_type: cov_type,
        }
    }

    #[test]
    fn a_fix_becomes_a_usable_gps_fix_weighted_by_its_covariance() {
        let f = gps_fix(7, &fix(0, 2, 9.0), 3.0).expect("fix");
        assert_eq!(f.t_ms, 7);
        assert_eq!(f.quality, FixQuality::Gps);
        assert_eq!(f.hdop, Some(1.0)); // σ 3 m / UERE 3 m
        assert!(f.usable(5.0));
        let f = gps_fix(7, &fix(1, 2, 144.0), 3.0).expect("fix");
        assert_eq!((f.quality, f.hdop), (FixQuality::Dgps, Some(4.0)));
        let f = gps_fix(7, &fix(0, 0, 1e9), 3.0).expect("unknown covariance");
        assert_eq!(f.hdop, Some(ASSUMED_HDOP));
    }

    #[test]
    fn fixes_without_a_position_are_dropped_with_their_reason() {
        assert_eq!(gps_fix(0, &fix(-1, 2, 1.0), 3.0), Err(Dropped::NoFix));
        let mut m = fix(0, 2, 1.0);
        m.latitude = f64::NAN;
        assert_eq!(gps_fix(0, &m, 3.0), Err(Dropped::NotFinite));
        assert_eq!(
            gps_fix(0, &fix(0, 2, f64::NAN), 3.0),
            Err(Dropped::NotFinite)
        );
    }

    #[test]
    fn a_dense_scan_is_decimated_to_the_beam_buffer_and_bad_beams_read_as_no_return() {
        let mut ranges = vec![5.0f32; 1081];
        ranges[0] = 0.01; // below range_min
        ranges[3] = f32::NAN;
        let m = ScanIn {
            angle_min: -2.0,
            angle_increment: 0.004,
            range_min: 0.1,
            range_max: 30.0,
            ranges: &ranges,
        };
        let s = lidar_scan(3, &m).expect("scan");
        assert_eq!(s.ranges.len(), 1081usize.div_ceil(4));
        assert!((s.angle_increment - 0.016).abs() < 1e-6);
        assert!(s.ranges[0].is_infinite());
        assert_eq!(s.ranges[1], 5.0); // beam 4
        let bad = ScanIn {
            angle_increment: f32::NAN,
            ..m
        };
        assert_eq!(lidar_scan(3, &bad), Err(Dropped::NotFinite));
        let empty = ScanIn { ranges: &[], ..m };
        assert_eq!(lidar_scan(3, &empty), Err(Dropped::NotFinite));
    }

    #[test]
    fn twists_and_quaternions() {
        assert_eq!(
            twist(MotorCommand {
                v: 1.5,
                omega: -0.5
            }),
            (1.5, -0.5)
        );
        assert_eq!(
            twist(MotorCommand {
                v: f32::NAN,
                omega: 1.0
            }),
            (0.0, 0.0)
        );
        let q = yaw_quaternion(core::f32::consts::FRAC_PI_2);
        assert!((q[2] - 0.5f64.sqrt()).abs() < 1e-6 && (q[3] - 0.5f64.sqrt()).abs() < 1e-6);
    }
}
