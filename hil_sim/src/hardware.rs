//! One robot's simulated hardware — vehicle, GPS, IMU + odometry, LIDAR — and the
//! tick both runners share: move the vehicle, then measure it.

use agent_fw::types::{ImuSample, LidarScan, OdomSample};
use shared_msgs::geo::LocalFrame;

use crate::sensors::gps::{GpsFault, GpsParams, GpsSim, GpsTruth};
use crate::sensors::imu::{ImuParams, ImuSim};
use crate::sensors::lidar::{LidarParams, LidarSim};
use crate::vehicle::{Vehicle, VehicleParams};
use crate::world::World;

/// The simulated hardware of one robot.
pub struct Hardware {
    pub vehicle: Vehicle,
    pub gps: GpsSim,
    pub imu: ImuSim,
    pub lidar: LidarSim,
}

/// What the sensors produced in one tick.
#[derive(Clone, Debug, Default)]
pub struct Measured {
    /// NMEA bytes (empty when no epoch was due or GPS dropped out).
    pub gps: Vec<u8>,
    pub imu: Option<ImuSample>,
    pub odom: Option<OdomSample>,
    pub scan: Option<LidarScan>,
}

impl Hardware {
    /// A robot at `(x, y, yaw)`; sensor noise streams `stream + 1..=3` of `seed`.
    pub fn new(
        params: VehicleParams,
        pose: (f64, f64, f64),
        frame: LocalFrame,
        seed: u64,
        stream: u64,
    ) -> Self {
        Hardware {
            vehicle: Vehicle::new(params, pose.0, pose.1, pose.2),
            gps: GpsSim::new(GpsParams::default(), frame, seed, stream + 1),
            imu: ImuSim::new(ImuParams::default(), seed, stream + 2),
            lidar: LidarSim::new(LidarParams::default(), seed, stream + 3),
        }
    }

    /// Moves the vehicle by `dt_s` to `now` and measures it into `out` (cleared first).
    pub fn step(
        &mut self,
        now: u64,
        dt_s: f64,
        world: &World,
        gps_fault: Option<GpsFault>,
        out: &mut Measured,
    ) {
        self.vehicle.step(now, dt_s, world);
        let p = &self.vehicle.params;
        let (v, w) = (self.vehicle.state.v(p), self.vehicle.state.omega(p));
        let st = self.vehicle.state;
        out.gps.clear();
        self.gps.poll(
            now,
            &GpsTruth {
                e: st.x,
                n: st.y,
                speed_mps: v,
                course: st.yaw,
            },
            gps_fault,
            &mut out.gps,
        );
        (out.imu, out.odom) = match self.imu.poll(now, v, w) {
            Some((i, o)) => (Some(i), Some(o)),
            None => (None, None),
        };
        out.scan = self.lidar.poll(now, world, st.x, st.y, st.yaw);
    }
}
