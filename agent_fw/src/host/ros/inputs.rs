//! The input side of a ROS robot, sans-IO: every sensor message passes a gate
//! (frame id, order, age, finiteness) that counts and drops what cannot be used;
//! what passes is collected into the next [`SensorTick`]; and odometry or IMU
//! going silent turns the agent's motor command into a hold (zero twist) until
//! they come back, as a lost GPS already stops a driven macro-action.
//!
//! Times: `local_ms` is the agent's monotonic clock, `wall_ns` ROS (wall-clock)
//! time; a sample's time on the agent's clock is its arrival minus its age.
//! A header stamp of zero (unset) counts as "just now".

use crate::types::{ImuSample, MotorCommand, OdomSample};

use super::RosConfig;
use super::cloud::{self, CloudIn};
use super::convert::{self, Dropped, FixIn, Header, ImuIn, OdomIn, ScanIn};
use crate::host::robot::SensorTick;

/// The sensors a ROS robot feeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sensor {
    Odom,
    Imu,
    Fix,
    Scan,
}

impl Sensor {
    pub const ALL: [Sensor; 4] = [Sensor::Odom, Sensor::Imu, Sensor::Fix, Sensor::Scan];

    pub fn name(self) -> &'static str {
        match self {
            Sensor::Odom => "odometry",
            Sensor::Imu => "imu",
            Sensor::Fix => "fix",
            Sensor::Scan => "scan",
        }
    }
}

/// Counts of one sensor's messages.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GateStats {
    pub accepted: u64,
    pub stale: u64,
    pub out_of_order: u64,
    pub wrong_frame: u64,
    pub not_finite: u64,
    pub no_fix: u64,
}

impl GateStats {
    pub fn dropped(&self) -> u64 {
        self.stale + self.out_of_order + self.wrong_frame + self.not_finite + self.no_fix
    }

    fn count(&mut self, d: Dropped) {
        let c = match d {
            Dropped::Stale => &mut self.stale,
            Dropped::OutOfOrder => &mut self.out_of_order,
            Dropped::WrongFrame => &mut self.wrong_frame,
            Dropped::NotFinite => &mut self.not_finite,
            Dropped::NoFix => &mut self.no_fix,
        };
        *c = c.saturating_add(1);
    }
}

/// One sensor's gate.
#[derive(Clone, Debug)]
struct Gate {
    sensor: Sensor,
    frame: String,
    last_stamp_ns: Option<i64>,
    last_accepted_ms: Option<u64>,
    stats: GateStats,
}

impl Gate {
    fn new(sensor: Sensor, frame: &str) -> Gate {
        Gate {
            sensor,
            frame: frame.to_string(),
            last_stamp_ns: None,
            last_accepted_ms: None,
            stats: GateStats::default(),
        }
    }

    /// The sample's time on the agent's clock, or why it is dropped.
    fn admit(
        &self,
        local_ms: u64,
        wall_ns: i64,
        h: &Header<'_>,
        stale_ms: u32,
    ) -> Result<u64, Dropped> {
        if !self.frame.is_empty() && h.frame_id != self.frame {
            return Err(Dropped::WrongFrame);
        }
        if h.stamp_ns == 0 {
            return Ok(local_ms);
        }
        if self.last_stamp_ns.is_some_and(|last| h.stamp_ns < last) {
            return Err(Dropped::OutOfOrder);
        }
        let age_ms = wall_ns.saturating_sub(h.stamp_ns) / 1_000_000;
        if age_ms.unsigned_abs() > u64::from(stale_ms) {
            return Err(Dropped::Stale);
        }
        Ok(local_ms.saturating_sub(u64::try_from(age_ms).unwrap_or(0)))
    }

    /// Counts the outcome (an accepted message's stamp orders the next ones);
    /// logs the first drop.
    fn settle<T>(&mut self, local_ms: u64, stamp_ns: i64, r: Result<T, Dropped>) -> Option<T> {
        match r {
            Ok(v) => {
                if stamp_ns != 0 {
                    self.last_stamp_ns = Some(stamp_ns);
                }
                self.stats.accepted = self.stats.accepted.saturating_add(1);
                self.last_accepted_ms = Some(local_ms);
                Some(v)
            }
            Err(d) => {
                self.stats.count(d);
                if self.stats.dropped() == 1 {
                    tracing::warn!(
                        sensor = self.sensor.name(),
                        expected_frame = self.frame.as_str(),
                        "dropping a {} message: {} (every drop is counted in the diagnostics)",
                        self.sensor.name(),
                        d.name()
                    );
                }
                None
            }
        }
    }
}

/// The input side of one ROS robot (see the module doc).
pub struct RosInputs {
    cfg: RosConfig,
    uere_m: f32,
    gates: [Gate; 4],
    tick: SensorTick,
    /// Since when the robot side has been up (the silence clock starts here).
    start_ms: u64,
    holding: Option<Sensor>,
    holds: u64,
}

impl RosInputs {
    /// `uere_m`: the estimator's range error, to turn a fix's covariance into an HDOP.
    pub fn new(cfg: &RosConfig, uere_m: f32, start_ms: u64) -> RosInputs {
        let f = &cfg.frames;
        RosInputs {
            cfg: cfg.clone(),
            uere_m,
            gates: [
                Gate::new(Sensor::Odom, &f.odom),
                Gate::new(Sensor::Imu, &f.imu),
                Gate::new(Sensor::Fix, &f.gps),
                Gate::new(Sensor::Scan, &f.scan),
            ],
            tick: SensorTick::default(),
            start_ms,
            holding: None,
            holds: 0,
        }
    }

    fn gate(&mut self, s: Sensor) -> &mut Gate {
        // The array is indexed in Sensor::ALL order.
        let i = Sensor::ALL.iter().position(|x| *x == s).unwrap_or(0);
        &mut self.gates[i]
    }

    fn admit(
        &mut self,
        s: Sensor,
        local_ms: u64,
        wall_ns: i64,
        h: &Header<'_>,
    ) -> Result<u64, Dropped> {
        let stale = self.cfg.stale_ms;
        self.gate(s).admit(local_ms, wall_ns, h, stale)
    }

    fn settle<T>(
        &mut self,
        s: Sensor,
        local_ms: u64,
        h: &Header<'_>,
        r: Result<T, Dropped>,
    ) -> Option<T> {
        self.gate(s).settle(local_ms, h.stamp_ns, r)
    }

    pub fn handle_odom(&mut self, local_ms: u64, wall_ns: i64, h: &Header<'_>, m: &OdomIn) {
        let r = self
            .admit(Sensor::Odom, local_ms, wall_ns, h)
            .and_then(|t_ms| {
                let (v, omega) = (m.v as f32, m.omega as f32);
                if v.is_finite() && omega.is_finite() {
                    Ok(OdomSample { t_ms, v, omega })
                } else {
                    Err(Dropped::NotFinite)
                }
            });
        if let Some(s) = self.settle(Sensor::Odom, local_ms, h, r) {
            self.tick.overwritten += u32::from(self.tick.odom.replace(s).is_some());
        }
    }

    pub fn handle_imu(&mut self, local_ms: u64, wall_ns: i64, h: &Header<'_>, m: &ImuIn) {
        let r = self
            .admit(Sensor::Imu, local_ms, wall_ns, h)
            .and_then(|t_ms| {
                let s = ImuSample {
                    t_ms,
                    gyro_z: m.gyro_z as f32,
                    accel_x: m.accel_x as f32,
                    accel_y: m.accel_y as f32,
                };
                if s.gyro_z.is_finite() && s.accel_x.is_finite() && s.accel_y.is_finite() {
                    Ok(s)
                } else {
                    Err(Dropped::NotFinite)
                }
            });
        if let Some(s) = self.settle(Sensor::Imu, local_ms, h, r) {
            self.tick.overwritten += u32::from(self.tick.imu.replace(s).is_some());
        }
    }

    pub fn handle_fix(&mut self, local_ms: u64, wall_ns: i64, h: &Header<'_>, m: &FixIn) {
        let uere = self.uere_m;
        let r = self
            .admit(Sensor::Fix, local_ms, wall_ns, h)
            .and_then(|t_ms| convert::gps_fix(t_ms, m, uere));
        if let Some(f) = self.settle(Sensor::Fix, local_ms, h, r) {
            self.tick.overwritten += u32::from(self.tick.gps_fix.replace(f).is_some());
        }
    }

    pub fn handle_scan(&mut self, local_ms: u64, wall_ns: i64, h: &Header<'_>, m: &ScanIn<'_>) {
        let r = self
            .admit(Sensor::Scan, local_ms, wall_ns, h)
            .and_then(|t_ms| convert::lidar_scan(t_ms, m));
        if let Some(s) = self.settle(Sensor::Scan, local_ms, h, r) {
            self.tick.overwritten += u32::from(self.tick.scan.replace(s).is_some());
        }
    }

    /// A cloud is the scan sensor's too: same gate, same frame (`frames.scan`).
    pub fn handle_cloud(&mut self, local_ms: u64, wall_ns: i64, h: &Header<'_>, m: &CloudIn<'_>) {
        let flatten = self.cfg.cloud;
        let r = self
            .admit(Sensor::Scan, local_ms, wall_ns, h)
            .and_then(|t_ms| cloud::flatten(t_ms, m, &flatten));
        if let Some(s) = self.settle(Sensor::Scan, local_ms, h, r) {
            self.tick.overwritten += u32::from(self.tick.scan.replace(s).is_some());
        }
    }

    /// Everything accepted since the previous tick.
    pub fn take_tick(&mut self, local_ms: u64) -> SensorTick {
        let mut t = std::mem::take(&mut self.tick);
        t.now_ms = local_ms;
        t
    }

    /// The first of odometry and IMU that has been silent for longer than
    /// `sensor_timeout_ms` (since its last accepted message, or since start).
    pub fn silent(&self, local_ms: u64) -> Option<Sensor> {
        let timeout = u64::from(self.cfg.sensor_timeout_ms);
        self.gates
            .iter()
            .filter(|g| matches!(g.sensor, Sensor::Odom | Sensor::Imu))
            .find(|g| {
                local_ms.saturating_sub(g.last_accepted_ms.unwrap_or(self.start_ms)) > timeout
            })
            .map(|g| g.sensor)
    }

    /// The command to send: the agent's, or zero while a sensor is silent
    /// (logged when the hold starts and ends).
    pub fn gate_motor(&mut self, local_ms: u64, motor: MotorCommand) -> MotorCommand {
        let silent = self.silent(local_ms);
        if silent != self.holding {
            match silent {
                Some(s) => {
                    self.holds = self.holds.saturating_add(1);
                    let heard = self.stats(s).accepted > 0;
                    if heard {
                        tracing::warn!(
                            "{} silent for more than {} ms: holding (zero cmd_vel) until it is back",
                            s.name(),
                            self.cfg.sensor_timeout_ms
                        );
                    } else {
                        tracing::warn!(
                            "no {} received yet: holding (zero cmd_vel) until it comes",
                            s.name()
                        );
                    }
                }
                None => tracing::info!("robot sensors back: the agent drives again"),
            }
            self.holding = silent;
        }
        if silent.is_some() {
            MotorCommand::STOP
        } else {
            motor
        }
    }

    /// Holds started because a sensor went silent.
    pub fn holds(&self) -> u64 {
        self.holds
    }

    pub fn stats(&self, s: Sensor) -> GateStats {
        let i = Sensor::ALL.iter().position(|x| *x == s).unwrap_or(0);
        self.gates[i].stats
    }

    /// Per-sensor counts as diagnostic key/values.
    pub fn stats_values(&self) -> Vec<(String, String)> {
        let mut v = Vec::new();
        for g in &self.gates {
            let s = &g.stats;
            v.push((
                format!("{}_accepted", g.sensor.name()),
                s.accepted.to_string(),
            ));
            v.push((
                format!("{}_dropped", g.sensor.name()),
                s.dropped().to_string(),
            ));
        }
        v.push(("silent_sensor_holds".into(), self.holds.to_string()));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    fn inputs() -> RosInputs {
        RosInputs::new(&RosConfig::default(), 3.0, 0)
    }

    fn h(stamp_ns: i64, frame: &str) -> Header<'_> {
        Header {
            stamp_ns,
            frame_id: frame,
        }
    }

    const ODOM: OdomIn = OdomIn { v: 1.0, omega: 0.1 };

    #[test]
    fn a_fresh_sample_is_timed_by_its_age_on_the_agent_clock() {
        let mut r = inputs();
        // Stamped 40 ms before it arrived at local 1000 ms.
        r.handle_odom(1000, 100 * S, &h(100 * S - 40_000_000, "odom"), &ODOM);
        let t = r.take_tick(1005);
        assert_eq!(t.now_ms, 1005);
        assert_eq!(t.odom.map(|o| o.t_ms), Some(960));
        assert_eq!(
            r.take_tick(1010).odom,
            None,
            "a tick hands a sample over once"
        );
        assert_eq!(r.stats(Sensor::Odom).accepted, 1);
    }

    #[test]
    fn stale_out_of_order_wrong_frame_and_nan_messages_are_counted_and_dropped() {
        let mut r = inputs();
        let now = 100 * S;
        r.handle_odom(10, now, &h(now - S, "odom"), &ODOM); // 1 s old
        r.handle_odom(10, now, &h(now + S, "odom"), &ODOM); // 1 s in the future
        r.handle_odom(10, now, &h(now, "base_link"), &ODOM);
        r.handle_odom(
            10,
            now,
            &h(now, "odom"),
            &OdomIn {
                v: f64::NAN,
                omega: 0.0,
            },
        );
        r.handle_odom(10, now, &h(now - 10_000_000, "odom"), &ODOM); // accepted
        r.handle_odom(10, now, &h(now - 20_000_000, "odom"), &ODOM); // older than the last
        let s = r.stats(Sensor::Odom);
        assert_eq!(
            (
                s.accepted,
                s.stale,
                s.wrong_frame,
                s.not_finite,
                s.out_of_order
            ),
            (1, 2, 1, 1, 1)
        );
        assert_eq!(r.take_tick(11).odom.map(|o| o.v), Some(1.0));
    }

    #[test]
    fn the_stale_limit_is_inclusive() {
        let mut r = inputs();
        let now = 100 * S;
        r.handle_imu(
            0,
            now,
            &h(now - 500_000_000, "imu_0_link"),
            &ImuIn {
                gyro_z: 0.0,
                accel_x: 0.0,
                accel_y: 0.0,
            },
        );
        r.handle_imu(
            0,
            now + 1_000_000_000,
            &h(now + 499_000_000, "imu_0_link"),
            &ImuIn {
                gyro_z: 0.0,
                accel_x: 0.0,
                accel_y: 0.0,
            },
        );
        let s = r.stats(Sensor::Imu);
        assert_eq!((s.accepted, s.stale), (1, 1));
    }

    #[test]
    fn an_unset_stamp_counts_as_now_and_an_empty_expected_frame_accepts_any() {
        let mut cfg = RosConfig::default();
        cfg.frames.odom.clear();
        let mut r = RosInputs::new(&cfg, 3.0, 0);
        r.handle_odom(77, 100 * S, &h(0, "whatever"), &ODOM);
        assert_eq!(r.take_tick(78).odom.map(|o| o.t_ms), Some(77));
    }

    #[test]
    fn a_later_sample_in_the_same_tick_replaces_the_earlier_and_is_counted() {
        let mut r = inputs();
        r.handle_odom(1, 0, &h(0, "odom"), &ODOM);
        r.handle_odom(2, 0, &h(0, "odom"), &OdomIn { v: 2.0, omega: 0.0 });
        let t = r.take_tick(3);
        assert_eq!((t.odom.map(|o| o.v), t.overwritten), (Some(2.0), 1));
    }

    #[test]
    fn silent_odometry_or_imu_holds_the_robot_until_both_are_back() {
        let mut r = inputs();
        let drive = MotorCommand { v: 1.0, omega: 0.0 };
        let imu = ImuIn {
            gyro_z: 0.0,
            accel_x: 0.0,
            accel_y: 0.0,
        };
        // Both arrive at 100 ms; at 1100 ms they are exactly at the timeout.
        r.handle_odom(100, 0, &h(0, "odom"), &ODOM);
        r.handle_imu(100, 0, &h(0, "imu_0_link"), &imu);
        assert_eq!(r.gate_motor(1100, drive), drive);
        assert_eq!(r.silent(1101), Some(Sensor::Odom));
        r.handle_odom(1101, 0, &h(0, "odom"), &ODOM);
        assert_eq!(
            r.gate_motor(1101, drive),
            MotorCommand::STOP,
            "the IMU is still silent"
        );
        assert_eq!(r.silent(1101), Some(Sensor::Imu));
        r.handle_imu(1102, 0, &h(0, "imu_0_link"), &imu);
        assert_eq!(r.gate_motor(1102, drive), drive);
        assert_eq!(r.holds(), 1);
        // Never heard from at all: silent once the timeout has passed since start.
        let fresh = inputs();
        assert_eq!(fresh.silent(1000), None);
        assert_eq!(fresh.silent(1001), Some(Sensor::Odom));
    }

    #[test]
    fn a_point_cloud_is_flattened_through_the_scan_gate() {
        let mut r = inputs();
        let data: Vec<u8> = [2.0f32, 0.0, 0.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let c = CloudIn {
            fields: &super::super::cloud::XYZ32,
            is_bigendian: false,
            point_step: 12,
            width: 1,
            height: 1,
            row_step: 12,
            data: &data,
        };
        r.handle_cloud(1, 0, &h(0, "lidar2d_0_laser"), &c);
        r.handle_cloud(1, 0, &h(0, "velodyne"), &c);
        let s = r.take_tick(2).scan.expect("a scan");
        assert_eq!(s.ranges.iter().filter(|x| x.is_finite()).count(), 1);
        let g = r.stats(Sensor::Scan);
        assert_eq!((g.accepted, g.wrong_frame), (1, 1));
    }

    #[test]
    fn a_fix_and_a_scan_pass_their_gates_into_the_tick() {
        let mut r = inputs();
        let fix = FixIn {
            status: 0,
            latitude: 42.0,
            longitude: -71.0,
            altitude: 5.0,
            covariance: [4.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 9.0],
            covariance_type: 2,
        };
        r.handle_fix(5, 0, &h(0, "gps_0_link"), &fix);
        r.handle_fix(5, 0, &h(0, "gps_0_link"), &FixIn { status: -1, ..fix });
        let ranges = [3.0f32; 10];
        let scan = ScanIn {
            angle_min: -1.0,
            angle_increment: 0.2,
            range_min: 0.1,
            range_max: 20.0,
            ranges: &ranges,
        };
        r.handle_scan(5, 0, &h(0, "lidar2d_0_laser"), &scan);
        let t = r.take_tick(6);
        assert_eq!(t.gps_fix.map(|f| f.lat_deg), Some(42.0));
        assert_eq!(t.scan.map(|s| s.ranges.len()), Some(10));
        assert_eq!(r.stats(Sensor::Fix).no_fix, 1);
    }
}
