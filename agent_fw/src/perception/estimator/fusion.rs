//! The estimator the executor and simulator drive: sensor samples in (IMU,
//! wheel odometry, GPS fixes), pose and health out. It owns initialisation
//! (position from the first usable fix, heading from motion or GPS course),
//! GPS glitch gating with relocation, and the counters for everything it ignores.

use nalgebra::{SMatrix, SVector};
use shared_msgs::geo::LocalFrame;
use shared_msgs::msg::EstimatorHealth;

use super::config::EstimatorConfig;
use super::ekf::{Cov, Ekf, IBG, IV, IX, IY, IYAW, Motion, N, ProcessNoise, State, Update};
use super::health::{HealthInputs, assess};
use super::wrap_angle;
use crate::perception::gps::GpsFix;
use crate::types::{ImuSample, OdomSample, Pose};

/// The estimator's initialisation phase.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EstimatorPhase {
    /// No position yet.
    Uninitialised,
    /// Position from GPS; heading still unknown, waiting for motion.
    AwaitingHeading,
    /// Full pose tracked.
    Tracking,
}

/// Counters of what the estimator used and ignored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EstimatorStats {
    pub imu: u32,
    pub odom: u32,
    pub odom_rejected: u32,
    pub gps_accepted: u32,
    /// Usable fixes outside the innovation gate (glitches).
    pub gps_rejected: u32,
    /// Fixes not usable (quality, HDOP, satellites).
    pub gps_unusable: u32,
    /// Fixes too old relative to the filter time.
    pub gps_stale: u32,
    /// Times consistent rejected fixes made the filter relocate to GPS.
    pub gps_relocations: u32,
    pub course_accepted: u32,
    pub course_rejected: u32,
    /// Samples with a non-finite field, ignored.
    pub invalid_inputs: u32,
    /// Samples older than the filter time, ignored.
    pub non_monotonic: u32,
    /// Prediction steps longer than `max_dt_s`.
    pub imu_gaps: u32,
    /// Steps discarded because the arithmetic went non-finite / singular.
    pub numeric_faults: u32,
}

/// Where the yaw rate of a prediction step comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Rate {
    /// Gyro reading (bias included).
    Gyro(f32),
    /// Wheel odometry (no IMU).
    Odometry(f32),
    /// Nothing measures it (GPS only): constant heading, large heading noise.
    None,
}

/// Relocation tracker: consecutive rejected fixes and the last innovation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Relocation {
    count: u8,
    last_innovation: (f32, f32),
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Anchor {
    x: f32,
    y: f32,
    yaw: f32,
    t_ms: u64,
    /// Fixes averaged into the start point.
    count: u16,
}

/// Fixes averaged into the heading-from-motion start point while standing.
const ANCHOR_MAX_AVERAGE: u16 = 50;

/// IMU + odometry + GPS pose estimator.
#[derive(Clone, Debug)]
pub struct Estimator {
    cfg: EstimatorConfig,
    frame: LocalFrame,
    ekf: Ekf,
    phase: EstimatorPhase,
    anchor: Option<Anchor>,
    t_ms: Option<u64>,
    last_imu: Option<ImuSample>,
    last_odom: Option<OdomSample>,
    odom_rejected_run: u8,
    last_confirmed_ms: Option<u64>,
    relocation: Relocation,
    stats: EstimatorStats,
}

fn sq(x: f32) -> f32 {
    x * x
}

impl Estimator {
    pub fn new(cfg: EstimatorConfig, frame: LocalFrame) -> Self {
        let mut p = Cov::zeros();
        p[(IX, IX)] = 1e6;
        p[(IY, IY)] = 1e6;
        p[(IYAW, IYAW)] = sq(core::f32::consts::PI);
        p[(IV, IV)] = sq(cfg.init_speed_sigma);
        p[(IBG, IBG)] = sq(cfg.init_bias_sigma);
        Estimator {
            cfg,
            frame,
            ekf: Ekf::new(State::zeros(), p),
            phase: EstimatorPhase::Uninitialised,
            anchor: None,
            t_ms: None,
            last_imu: None,
            last_odom: None,
            odom_rejected_run: 0,
            last_confirmed_ms: None,
            relocation: Relocation::default(),
            stats: EstimatorStats::default(),
        }
    }

    pub fn config(&self) -> &EstimatorConfig {
        &self.cfg
    }
    pub fn frame(&self) -> &LocalFrame {
        &self.frame
    }
    pub fn phase(&self) -> EstimatorPhase {
        self.phase
    }
    pub fn stats(&self) -> &EstimatorStats {
        &self.stats
    }

    /// Starts tracking from a known pose (e.g. the node the agent stands on after
    /// a reboot) with the given 1-σ uncertainties; GPS then corrects it.
    pub fn init_pose(&mut self, t_ms: u64, pose: Pose, sigma_xy_m: f32, sigma_yaw_rad: f32) {
        if ![pose.x, pose.y, pose.yaw, sigma_xy_m, sigma_yaw_rad]
            .iter()
            .all(|v| v.is_finite())
        {
            self.stats.invalid_inputs += 1;
            return;
        }
        self.ekf.set_position(pose.x, pose.y, sq(sigma_xy_m));
        self.ekf.set_yaw(pose.yaw, sq(sigma_yaw_rad));
        self.phase = EstimatorPhase::Tracking;
        self.anchor = None;
        self.t_ms = Some(self.t_ms.map_or(t_ms, |t| t.max(t_ms)));
        self.last_confirmed_ms = Some(t_ms);
    }

    /// Current pose (the default pose before initialisation; see [`Self::health`]).
    pub fn pose(&self) -> Pose {
        Pose {
            x: self.ekf.x[IX],
            y: self.ekf.x[IY],
            yaw: wrap_angle(self.ekf.x[IYAW]),
        }
    }

    /// Forward speed, m/s.
    pub fn speed(&self) -> f32 {
        self.ekf.x[IV]
    }

    /// Estimated gyro bias, rad/s.
    pub fn gyro_bias(&self) -> f32 {
        self.ekf.x[IBG]
    }

    /// Filter time (ms of the latest sample used).
    pub fn time_ms(&self) -> Option<u64> {
        self.t_ms
    }

    /// Position covariance [[xx, xy], [yx, yy]], m².
    pub fn covariance_xy(&self) -> [[f32; 2]; 2] {
        let p = &self.ekf.p;
        [[p[(IX, IX)], p[(IX, IY)]], [p[(IY, IX)], p[(IY, IY)]]]
    }

    /// Position σ along the major axis of the covariance ellipse, m.
    pub fn position_sigma_m(&self) -> f32 {
        let [[a, b], [_, d]] = self.covariance_xy();
        let half_tr = 0.5 * (a + d);
        let disc = libm::sqrtf(sq(0.5 * (a - d)) + sq(b));
        libm::sqrtf((half_tr + disc).max(0.0))
    }

    /// Heading σ, rad.
    pub fn yaw_sigma_rad(&self) -> f32 {
        libm::sqrtf(self.ekf.p[(IYAW, IYAW)].max(0.0))
    }

    /// Full state covariance (for logs and tests).
    pub fn covariance(&self) -> Cov {
        self.ekf.p
    }

    /// Health at local time `now_ms` (same clock as the samples).
    pub fn health(&self, now_ms: u64) -> EstimatorHealth {
        let since = self
            .last_confirmed_ms
            .map_or(u64::MAX, |t| now_ms.saturating_sub(t));
        assess(
            &self.cfg,
            &HealthInputs {
                has_position: self.phase != EstimatorPhase::Uninitialised,
                has_heading: self.phase == EstimatorPhase::Tracking,
                since_fix_ms: since,
                sigma_xy_m: self.position_sigma_m(),
                sigma_yaw_rad: self.yaw_sigma_rad(),
            },
        )
    }

    fn noise(&self, rate: Rate) -> ProcessNoise {
        ProcessNoise {
            position: self.cfg.position_noise_density,
            yaw: match rate {
                Rate::Gyro(_) => self.cfg.gyro_noise_density,
                Rate::Odometry(_) => self.cfg.odom_yaw_noise_density,
                Rate::None => self.cfg.unmodelled_yaw_density,
            },
            speed: self.cfg.accel_noise_density,
            bias: self.cfg.gyro_bias_density,
        }
    }

    /// Advances the filter to `t_ms` with the given rates. Returns false if the
    /// sample is older than the filter time.
    fn advance(&mut self, t_ms: u64, rate: Rate, accel: Option<f32>) -> bool {
        let Some(t0) = self.t_ms else {
            self.t_ms = Some(t_ms);
            return true;
        };
        if t_ms < t0 {
            self.stats.non_monotonic += 1;
            return false;
        }
        if t_ms == t0 {
            // Same instant as the last step (e.g. a GPS fix advanced the filter): nothing to integrate.
            return true;
        }
        self.t_ms = Some(t_ms);
        let dt = (t_ms - t0) as f32 / 1000.0;
        let q = self.noise(rate);
        if dt > self.cfg.max_dt_s {
            self.stats.imu_gaps += 1;
            self.ekf.inflate(&q, dt.min(self.cfg.max_gap_s));
            return true;
        }
        let (omega, biased) = match rate {
            Rate::Gyro(w) => (w, true),
            Rate::Odometry(w) => (w, false),
            Rate::None => (0.0, false),
        };
        let m = Motion {
            dt,
            omega,
            biased,
            accel: accel.filter(|_| self.cfg.use_accel),
            move_position: self.phase == EstimatorPhase::Tracking,
        };
        if !self.ekf.predict(&m, &q) {
            self.stats.numeric_faults += 1;
        }
        true
    }

    /// IMU sample: drives the prediction.
    pub fn on_imu(&mut self, s: &ImuSample) {
        if !(s.gyro_z.is_finite() && s.accel_x.is_finite() && s.accel_y.is_finite()) {
            self.stats.invalid_inputs += 1;
            return;
        }
        if self.advance(s.t_ms, Rate::Gyro(s.gyro_z), Some(s.accel_x)) {
            self.stats.imu += 1;
            self.last_imu = Some(*s);
        } else if self.last_imu.is_none_or(|l| s.t_ms > l.t_ms) {
            // Older than the filter time (a fix moved it ahead), but still the newest
            // rates: keep them for the next steps and for the odometry comparison.
            self.last_imu = Some(*s);
        }
    }

    /// The wheels say the vehicle is driving backwards (recent odometry, v < 0).
    fn reversing(&self, t_ms: u64) -> bool {
        self.last_odom
            .is_some_and(|o| t_ms.abs_diff(o.t_ms) <= self.cfg.imu_timeout_ms && o.v < 0.0)
    }

    /// Recent odometry says the vehicle is (nearly) standing: GPS drift is not motion.
    fn wheels_still(&self, t_ms: u64) -> bool {
        self.last_odom.is_some_and(|o| {
            t_ms.abs_diff(o.t_ms) <= self.cfg.imu_timeout_ms
                && libm::fabsf(o.v) < self.cfg.init_min_speed_mps
        })
    }

    fn imu_fresh(&self, t_ms: u64) -> Option<ImuSample> {
        self.last_imu
            .filter(|i| t_ms.abs_diff(i.t_ms) <= self.cfg.imu_timeout_ms)
    }

    /// Wheel odometry: a measurement of speed and (with a fresh IMU sample) of the
    /// gyro bias through the yaw rate; without IMU it drives the prediction itself.
    pub fn on_odom(&mut self, s: &OdomSample) {
        if !(s.v.is_finite() && s.omega.is_finite()) {
            self.stats.invalid_inputs += 1;
            return;
        }
        let imu = self.imu_fresh(s.t_ms);
        if imu.is_none() && !self.advance(s.t_ms, Rate::Odometry(s.omega), None) {
            return;
        }
        self.stats.odom += 1;
        self.last_odom = Some(*s);
        let outcome = match imu {
            Some(imu) => {
                let y = SVector::<f32, 2>::new(
                    s.v - self.ekf.x[IV],
                    s.omega - (imu.gyro_z - self.ekf.x[IBG]),
                );
                let mut h = SMatrix::<f32, 2, N>::zeros();
                h[(0, IV)] = 1.0;
                h[(1, IBG)] = -1.0;
                let r = SMatrix::<f32, 2, 2>::from_diagonal(&SVector::<f32, 2>::new(
                    sq(self.cfg.odom_speed_sigma),
                    sq(self.cfg.odom_yaw_rate_sigma) + sq(self.cfg.gyro_rate_sigma),
                ));
                // A long run of rejections means the filter, not the wheels, is wrong.
                let gate = (self.odom_rejected_run < self.cfg.odom_force_after)
                    .then_some(self.cfg.odom_gate_chi2);
                self.ekf.update(&y, &h, &r, gate)
            }
            None => self.update_scalar(
                IV,
                s.v - self.ekf.x[IV],
                sq(self.cfg.odom_speed_sigma),
                None,
            ),
        };
        match outcome {
            Update::Accepted { .. } => self.odom_rejected_run = 0,
            Update::Rejected { .. } => {
                self.stats.odom_rejected += 1;
                self.odom_rejected_run = self.odom_rejected_run.saturating_add(1);
            }
            Update::Numeric => self.stats.numeric_faults += 1,
        }
    }

    fn update_scalar(
        &mut self,
        index: usize,
        innovation: f32,
        var: f32,
        gate: Option<f32>,
    ) -> Update {
        let mut h = SMatrix::<f32, 1, N>::zeros();
        h[(0, index)] = 1.0;
        self.ekf.update(
            &SVector::<f32, 1>::new(innovation),
            &h,
            &SMatrix::<f32, 1, 1>::new(var),
            gate,
        )
    }

    fn gps_variance(&self, fix: &GpsFix) -> f32 {
        let hdop = fix.hdop.unwrap_or(self.cfg.max_hdop);
        sq((hdop * self.cfg.gps_uere_m).max(self.cfg.gps_min_sigma_m))
    }

    /// GPS fix: initialises the filter, then corrects position (gated), heading and speed.
    pub fn on_gps(&mut self, fix: &GpsFix) {
        if !fix.usable(self.cfg.max_hdop) {
            self.stats.gps_unusable += 1;
            return;
        }
        let (e, n) = fix.enu(&self.frame);
        if !(e.is_finite() && n.is_finite()) {
            self.stats.invalid_inputs += 1;
            return;
        }
        if let Some(t) = self.t_ms {
            if fix.t_ms.saturating_add(self.cfg.gps_max_latency_ms) < t {
                self.stats.gps_stale += 1;
                return;
            }
            // Bring the filter up to the fix time with the latest IMU rates (without
            // an IMU: constant speed and heading).
            if fix.t_ms > t {
                match self.imu_fresh(fix.t_ms) {
                    Some(imu) => self.advance(fix.t_ms, Rate::Gyro(imu.gyro_z), Some(imu.accel_x)),
                    None => self.advance(fix.t_ms, Rate::None, None),
                };
            }
        }
        let var = self.gps_variance(fix);
        match self.phase {
            EstimatorPhase::Uninitialised | EstimatorPhase::AwaitingHeading => {
                self.initialise(fix, e, n, var)
            }
            EstimatorPhase::Tracking => self.correct(fix, e, n, var),
        }
    }

    fn confirm(&mut self, fix: &GpsFix) {
        self.stats.gps_accepted += 1;
        self.relocation = Relocation::default();
        self.last_confirmed_ms = Some(fix.t_ms.max(self.last_confirmed_ms.unwrap_or(0)));
        if self.t_ms.is_none() {
            self.t_ms = Some(fix.t_ms);
        }
    }

    fn initialise(&mut self, fix: &GpsFix, e: f32, n: f32, var: f32) {
        // GPS course, if moving (by GPS speed, and not contradicted by the wheels);
        // reversing turns it around.
        let course = fix
            .heading_enu()
            .filter(|_| {
                fix.speed_mps
                    .is_some_and(|s| s >= self.cfg.course_min_speed_mps)
                    && !self.wheels_still(fix.t_ms)
            })
            .map(|c| {
                if self.reversing(fix.t_ms) {
                    wrap_angle(c + core::f32::consts::PI)
                } else {
                    c
                }
            });
        let yaw_now = self.ekf.x[IYAW];
        let anchor = match self.anchor {
            Some(a) if fix.t_ms.saturating_sub(a.t_ms) <= self.cfg.init_max_anchor_age_ms => {
                if self.wheels_still(fix.t_ms) {
                    // Standing: average the start point (and keep its heading and clock current).
                    let count = a.count.saturating_add(1).min(ANCHOR_MAX_AVERAGE);
                    let k = 1.0 / count as f32;
                    Anchor {
                        x: a.x + (e - a.x) * k,
                        y: a.y + (n - a.y) * k,
                        yaw: yaw_now,
                        t_ms: fix.t_ms,
                        count,
                    }
                } else {
                    a
                }
            }
            _ => Anchor {
                x: e,
                y: n,
                yaw: yaw_now,
                t_ms: fix.t_ms,
                count: 1,
            },
        };
        self.anchor = Some(anchor);
        let (dx, dy) = (e - anchor.x, n - anchor.y);
        let travel = libm::hypotf(dx, dy);
        let elapsed_s = fix.t_ms.saturating_sub(anchor.t_ms) as f32 / 1000.0;
        self.ekf.set_position(e, n, var);
        self.confirm(fix);
        if self.phase == EstimatorPhase::Uninitialised {
            self.phase = EstimatorPhase::AwaitingHeading;
        }
        let heading = if let Some(c) = course {
            let sigma = self.course_sigma(fix.speed_mps.unwrap_or(0.0));
            Some((c, sq(sigma)))
        } else if travel >= self.cfg.init_min_travel_m
            && travel >= self.cfg.init_min_speed_mps * elapsed_s
            && !self.wheels_still(fix.t_ms)
        {
            // The chord points along the mid-arc heading; the gyro says how far we
            // turned since the anchor, half of which is still ahead of the chord.
            let reversing = self.reversing(fix.t_ms);
            let chord = libm::atan2f(dy, dx)
                + if reversing {
                    core::f32::consts::PI
                } else {
                    0.0
                };
            let turned = wrap_angle(yaw_now - anchor.yaw);
            if elapsed_s > 0.0 && self.stats.odom == 0 {
                self.ekf.x[IV] = travel / elapsed_s;
            }
            // Both ends are noisy (the start averaged over `count` fixes); doubled for safety.
            let chord_var = 2.0 * var * (1.0 + 1.0 / anchor.count as f32) / sq(travel);
            Some((chord + 0.5 * turned, chord_var + sq(0.5 * turned)))
        } else {
            None
        };
        if let Some((yaw, yaw_var)) = heading {
            self.ekf.set_yaw(yaw, yaw_var);
            self.phase = EstimatorPhase::Tracking;
            self.anchor = None;
        }
    }

    fn course_sigma(&self, speed: f32) -> f32 {
        (self.cfg.gps_speed_sigma_mps / speed.max(1e-3)).max(self.cfg.course_min_sigma_rad)
    }

    fn correct(&mut self, fix: &GpsFix, e: f32, n: f32, var: f32) {
        let y = SVector::<f32, 2>::new(e - self.ekf.x[IX], n - self.ekf.x[IY]);
        let mut h = SMatrix::<f32, 2, N>::zeros();
        h[(0, IX)] = 1.0;
        h[(1, IY)] = 1.0;
        let r = SMatrix::<f32, 2, 2>::identity() * var;
        match self.ekf.update(&y, &h, &r, Some(self.cfg.gps_gate_chi2)) {
            Update::Accepted { .. } => {
                self.confirm(fix);
                self.correct_motion(fix);
            }
            Update::Rejected { .. } => {
                self.stats.gps_rejected += 1;
                self.track_relocation(fix, e, n, var, (y[0], y[1]));
            }
            Update::Numeric => self.stats.numeric_faults += 1,
        }
    }

    /// A rejected fix: if the last `relocate_after` rejected fixes agree with each
    /// other, the vehicle really is where GPS says (or the filter drifted): jump there.
    fn track_relocation(&mut self, fix: &GpsFix, e: f32, n: f32, var: f32, innovation: (f32, f32)) {
        let r = &mut self.relocation;
        let (lx, ly) = r.last_innovation;
        let agrees =
            libm::hypotf(innovation.0 - lx, innovation.1 - ly) <= self.cfg.relocate_consistency_m;
        r.count = if r.count > 0 && agrees {
            r.count.saturating_add(1)
        } else {
            1
        };
        r.last_innovation = innovation;
        if r.count >= self.cfg.relocate_after.max(1) {
            self.stats.gps_relocations += 1;
            self.ekf.set_position(e, n, var);
            self.ekf.p[(IYAW, IYAW)] += self.cfg.relocate_yaw_inflation;
            self.confirm(fix);
        }
    }

    /// GPS speed and course, when moving fast enough for the course to mean something.
    fn correct_motion(&mut self, fix: &GpsFix) {
        let Some(speed) = fix.speed_mps.filter(|s| s.is_finite()) else {
            return;
        };
        if speed < self.cfg.course_min_speed_mps {
            return;
        }
        // GPS speed is unsigned; the direction of travel comes from the wheels
        // (forward when there is no odometry: the filter's own sign is not evidence).
        let reversing = self.reversing(fix.t_ms);
        let signed_speed = if reversing { -speed } else { speed };
        let gate = Some(self.cfg.gate_chi2_1d);
        let _ = self.update_scalar(
            IV,
            signed_speed - self.ekf.x[IV],
            sq(self.cfg.gps_speed_sigma_mps),
            gate,
        );
        let Some(course) = fix.heading_enu() else {
            return;
        };
        // Reversing: the course points backwards.
        let yaw_meas = if reversing {
            wrap_angle(course + core::f32::consts::PI)
        } else {
            course
        };
        let innovation = wrap_angle(yaw_meas - self.ekf.x[IYAW]);
        match self.update_scalar(IYAW, innovation, sq(self.course_sigma(speed)), gate) {
            Update::Accepted { .. } => self.stats.course_accepted += 1,
            Update::Rejected { .. } => self.stats.course_rejected += 1,
            Update::Numeric => self.stats.numeric_faults += 1,
        }
    }
}
