//! The estimator on a simulated vehicle: a known meandering trajectory, with
//! noisy IMU (100 Hz, gyro bias), wheel odometry (50 Hz) and GPS (5 Hz) from a
//! seeded RNG, GPS going through the real WGS84 → ENU path. Each scenario
//! checks one promise: convergence from a wrong pose, glitch rejection,
//! dropout → Degraded → Ok, bias estimation, Lost before initialisation.

use agent_fw::perception::estimator::{
    Estimator, EstimatorConfig, EstimatorHealth, EstimatorPhase, wrap_angle,
};
use agent_fw::perception::gps::{FixMode, FixQuality, GpsFix};
use agent_fw::types::{ImuSample, OdomSample, Pose};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use shared_msgs::geo::{GeoPoint, LocalFrame};

const IMU_PERIOD_MS: u64 = 10;
const ODOM_PERIOD_MS: u64 = 20;
const GPS_PERIOD_MS: u64 = 200;
const GPS_SIGMA_M: f32 = 1.0;
const GPS_HDOP: f32 = 0.9;

fn datum() -> LocalFrame {
    LocalFrame::new(GeoPoint::from_degrees(44.0690, -121.3142))
}

/// Standard normal from the seeded RNG (Box–Muller).
fn gauss(rng: &mut Xoshiro256PlusPlus) -> f32 {
    let u1 = ((rng.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
    let u2 = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// Truth: unicycle with speed ramping to 2 m/s and a slowly varying turn rate.
#[derive(Clone, Copy, Debug, Default)]
struct Truth {
    x: f32,
    y: f32,
    yaw: f32,
    v: f32,
    omega: f32,
    accel: f32,
}

struct Sim {
    rng: Xoshiro256PlusPlus,
    frame: LocalFrame,
    t_ms: u64,
    truth: Truth,
    gyro_bias: f32,
    /// GPS is silent while `t_ms` is in this range.
    dropout: Option<(u64, u64)>,
    /// Offset added to the GPS fix at exactly this time.
    glitch: Option<(u64, f32, f32)>,
    /// The receiver reports speed and course (else position only).
    gps_course: bool,
    /// Speed after the 2 s standstill (negative: reversing).
    cruise_mps: f32,
    /// Which of IMU and odometry exist.
    imu: bool,
    odom: bool,
}

impl Sim {
    fn new(seed: u64, gyro_bias: f32) -> Self {
        Sim {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            frame: datum(),
            t_ms: 0,
            truth: Truth {
                x: 10.0,
                y: -5.0,
                yaw: 0.3,
                ..Truth::default()
            },
            gyro_bias,
            dropout: None,
            glitch: None,
            gps_course: true,
            cruise_mps: 2.0,
            imu: true,
            odom: true,
        }
    }

    fn step_truth(&mut self) {
        let t = self.t_ms as f32 / 1000.0;
        let dt = IMU_PERIOD_MS as f32 / 1000.0;
        let v_target = if t < 2.0 { 0.0 } else { self.cruise_mps };
        self.truth.accel = ((v_target - self.truth.v) * 0.8).clamp(-1.0, 1.0);
        self.truth.omega = if t < 2.0 {
            0.0
        } else {
            0.25 * (0.15 * t).sin()
        };
        self.truth.v += self.truth.accel * dt;
        self.truth.yaw = wrap_angle(self.truth.yaw + self.truth.omega * dt);
        self.truth.x += self.truth.v * self.truth.yaw.cos() * dt;
        self.truth.y += self.truth.v * self.truth.yaw.sin() * dt;
        self.t_ms += IMU_PERIOD_MS;
    }

    fn gps_fix(&mut self) -> Option<GpsFix> {
        if self
            .dropout
            .is_some_and(|(a, b)| (a..b).contains(&self.t_ms))
        {
            return None;
        }
        let mut e = self.truth.x + GPS_SIGMA_M * 0.7 * gauss(&mut self.rng);
        let mut n = self.truth.y + GPS_SIGMA_M * 0.7 * gauss(&mut self.rng);
        if let Some((t, de, dn)) = self.glitch
            && t == self.t_ms
        {
            e += de;
            n += dn;
        }
        let (lat, lon) = self.frame.to_geo_deg(e as f64, n as f64);
        let speed = (self.truth.v + 0.1 * gauss(&mut self.rng)).abs();
        // Course over ground: the direction of travel (backwards when reversing).
        let travel_dir = if self.truth.v < 0.0 {
            self.truth.yaw + std::f32::consts::PI
        } else {
            self.truth.yaw
        };
        let course = std::f32::consts::FRAC_PI_2 - travel_dir + 0.05 * gauss(&mut self.rng);
        Some(GpsFix {
            t_ms: self.t_ms,
            utc_ms: Some(self.t_ms as u32),
            lat_deg: lat,
            lon_deg: lon,
            alt_m: Some(100.0),
            quality: FixQuality::Gps,
            mode: FixMode::Fix3D,
            hdop: Some(GPS_HDOP),
            sats: 10,
            speed_mps: Some(speed).filter(|_| self.gps_course),
            course_rad: Some(course.rem_euclid(std::f32::consts::TAU)).filter(|_| self.gps_course),
        })
    }

    /// Advances one IMU period, feeding every sensor due at this time.
    fn tick(&mut self, est: &mut Estimator) {
        self.step_truth();
        let imu = ImuSample {
            t_ms: self.t_ms,
            gyro_z: self.truth.omega + self.gyro_bias + 0.005 * gauss(&mut self.rng),
            accel_x: self.truth.accel + 0.05 * gauss(&mut self.rng),
            accel_y: self.truth.v * self.truth.omega,
        };
        if self.imu {
            est.on_imu(&imu);
        }
        if self.odom && self.t_ms.is_multiple_of(ODOM_PERIOD_MS) {
            let odom = OdomSample {
                t_ms: self.t_ms,
                // 2 % wheel-radius error plus noise.
                v: self.truth.v * (1.02 + 0.02 * gauss(&mut self.rng)),
                omega: self.truth.omega + 0.03 * gauss(&mut self.rng),
            };
            est.on_odom(&odom);
        }
        if self.t_ms.is_multiple_of(GPS_PERIOD_MS)
            && let Some(fix) = self.gps_fix()
        {
            est.on_gps(&fix);
        }
    }

    fn run_until(&mut self, est: &mut Estimator, t_ms: u64) {
        while self.t_ms < t_ms {
            self.tick(est);
        }
    }

    fn position_error(&self, est: &Estimator) -> f32 {
        let p = est.pose();
        (p.x - self.truth.x).hypot(p.y - self.truth.y)
    }

    fn heading_error(&self, est: &Estimator) -> f32 {
        wrap_angle(est.pose().yaw - self.truth.yaw).abs()
    }
}

fn estimator() -> Estimator {
    Estimator::new(EstimatorConfig::default(), datum())
}

#[test]
fn estimator_converges_from_a_wrong_initial_pose() {
    // With GPS course (seeds 1–3) and from GPS positions alone (seeds 4–6).
    for seed in [1, 2, 3, 4, 5, 6] {
        let mut sim = Sim::new(seed, 0.01);
        sim.gps_course = seed <= 3;
        let mut est = estimator();
        // 12 m and 50° off, with honest initial uncertainty.
        est.init_pose(
            0,
            Pose {
                x: sim.truth.x - 9.0,
                y: sim.truth.y + 8.0,
                yaw: sim.truth.yaw + 0.87,
            },
            15.0,
            1.0,
        );
        sim.run_until(&mut est, 30_000);
        let (pe, he) = (sim.position_error(&est), sim.heading_error(&est));
        assert!(pe < 1.0, "seed {seed}: position error {pe} m");
        assert!(
            he < 5f32.to_radians(),
            "seed {seed}: heading error {he} rad"
        );
        assert_eq!(est.health(sim.t_ms), EstimatorHealth::Ok, "seed {seed}");
        assert!(est.stats().gps_accepted > 100);
    }
}

#[test]
fn estimator_initialises_from_gps_and_motion() {
    // Heading from the GPS course, then (receiver without course) from the track.
    for gps_course in [true, false] {
        let mut sim = Sim::new(7, 0.0);
        sim.gps_course = gps_course;
        let mut est = estimator();
        sim.run_until(&mut est, 1_000);
        // Standing still: position known, heading not.
        assert_eq!(est.phase(), EstimatorPhase::AwaitingHeading);
        assert_eq!(est.health(sim.t_ms), EstimatorHealth::Degraded);
        let mut tracking_at = None;
        while sim.t_ms < 25_000 {
            sim.tick(&mut est);
            if tracking_at.is_none() && est.phase() == EstimatorPhase::Tracking {
                tracking_at = Some(sim.t_ms);
                // The first heading (course, or chord + half the turn, from 3 m of noisy
                // fixes) is within 3σ of what the filter claims, and not wild.
                let (he, sigma) = (sim.heading_error(&est), est.yaw_sigma_rad());
                assert!(
                    he < 3.0 * sigma,
                    "course {gps_course}: first heading {he}, σ {sigma}"
                );
                assert!(
                    he < 45f32.to_radians(),
                    "course {gps_course}: first heading {he}"
                );
            }
        }
        // Moving starts at 2 s; 3 m of travel takes about 2.7 s more.
        let t = tracking_at.unwrap_or(u64::MAX);
        assert!(
            (2_000..6_000).contains(&t),
            "course {gps_course}: tracking at {t} ms"
        );
        let (pe, he) = (sim.position_error(&est), sim.heading_error(&est));
        assert!(pe < 1.0, "course {gps_course}: {pe} m");
        assert!(he < 5f32.to_radians(), "course {gps_course}: {he} rad");
        assert_eq!(est.health(sim.t_ms), EstimatorHealth::Ok);
    }
}

#[test]
fn estimator_rejects_a_50_m_gps_jump() {
    let mut sim = Sim::new(11, 0.005);
    let mut est = estimator();
    sim.run_until(&mut est, 20_000);
    let before = *est.stats();
    assert!(sim.position_error(&est) < 1.0);
    sim.glitch = Some((20_200, 50.0, 0.0));
    sim.run_until(&mut est, 20_200);
    let after = *est.stats();
    assert_eq!(after.gps_rejected, before.gps_rejected + 1);
    assert_eq!(after.gps_relocations, 0);
    // The pose stayed on the truth through the glitch and after it.
    assert!(
        sim.position_error(&est) < 1.0,
        "{}",
        sim.position_error(&est)
    );
    sim.run_until(&mut est, 25_000);
    assert!(sim.position_error(&est) < 1.0);
    assert_eq!(est.stats().gps_rejected, after.gps_rejected);
    assert_eq!(est.health(sim.t_ms), EstimatorHealth::Ok);
}

#[test]
fn estimator_relocates_when_gps_consistently_disagrees() {
    let mut sim = Sim::new(13, 0.0);
    let mut est = estimator();
    sim.run_until(&mut est, 20_000);
    // The filter is told it is 40 m away (e.g. a wrong pose after reboot) and very sure.
    let p = est.pose();
    est.init_pose(sim.t_ms, Pose { x: p.x + 40.0, ..p }, 0.5, 0.05);
    sim.run_until(&mut est, 24_000);
    let s = est.stats();
    assert_eq!(s.gps_relocations, 1, "{s:?}");
    assert_eq!(
        s.gps_rejected,
        EstimatorConfig::default().relocate_after as u32
    );
    assert!(
        sim.position_error(&est) < 1.5,
        "{}",
        sim.position_error(&est)
    );
}

#[test]
fn estimator_gps_dropout_degrades_and_recovers_with_bounded_drift() {
    let mut sim = Sim::new(17, 0.01);
    let mut est = estimator();
    sim.run_until(&mut est, 30_000);
    assert_eq!(est.health(sim.t_ms), EstimatorHealth::Ok);
    sim.dropout = Some((30_001, 40_001));
    sim.run_until(&mut est, 31_000);
    assert_eq!(est.health(sim.t_ms), EstimatorHealth::Ok, "1 s without GPS");
    sim.run_until(&mut est, 33_000);
    assert_eq!(est.health(sim.t_ms), EstimatorHealth::Degraded);
    let mut worst = 0f32;
    while sim.t_ms < 40_000 {
        sim.tick(&mut est);
        worst = worst.max(sim.position_error(&est));
        assert_ne!(est.health(sim.t_ms), EstimatorHealth::Lost);
    }
    assert!(worst < 3.0, "dead-reckoning drift {worst} m over 10 s");
    assert_eq!(est.health(sim.t_ms), EstimatorHealth::Degraded);
    sim.run_until(&mut est, 42_000);
    assert_eq!(est.health(sim.t_ms), EstimatorHealth::Ok);
    assert!(sim.position_error(&est) < 1.0);
}

/// A dropout longer than `lost_after_ms` drives the health to Lost (the
/// agent's safe hold), and the first fixes after it bring it back.
#[test]
fn a_long_gps_dropout_ends_in_lost_and_recovers() {
    let cfg = EstimatorConfig::default();
    let mut sim = Sim::new(19, 0.01);
    let mut est = estimator();
    sim.run_until(&mut est, 30_000);
    assert_eq!(est.health(sim.t_ms), EstimatorHealth::Ok);
    let start = sim.t_ms;
    let end = start + cfg.lost_after_ms + 5_000;
    sim.dropout = Some((start + 1, end));
    sim.run_until(&mut est, start + cfg.lost_after_ms - 500);
    assert_ne!(est.health(sim.t_ms), EstimatorHealth::Lost, "not yet");
    sim.run_until(&mut est, start + cfg.lost_after_ms + 1_000);
    assert_eq!(est.health(sim.t_ms), EstimatorHealth::Lost);
    sim.run_until(&mut est, end + 3_000);
    assert_eq!(est.health(sim.t_ms), EstimatorHealth::Ok, "GPS back");
}

#[test]
fn estimator_learns_a_constant_gyro_bias() {
    for bias in [0.02f32, -0.015] {
        let mut sim = Sim::new(23, bias);
        let mut est = estimator();
        sim.run_until(&mut est, 60_000);
        let err = (est.gyro_bias() - bias).abs();
        assert!(err < 0.003, "bias {bias}: estimated {}", est.gyro_bias());
    }
}

#[test]
fn estimator_is_lost_before_any_fix() {
    let mut est = estimator();
    assert_eq!(est.health(0), EstimatorHealth::Lost);
    for i in 1..=100u64 {
        est.on_imu(&ImuSample {
            t_ms: i * 10,
            gyro_z: 0.1,
            ..ImuSample::default()
        });
    }
    assert_eq!(est.health(1_000), EstimatorHealth::Lost);
    assert_eq!(est.phase(), EstimatorPhase::Uninitialised);
    // An unusable fix (no satellites' worth of quality) does not initialise it.
    let bad = GpsFix {
        t_ms: 1_000,
        quality: FixQuality::None,
        ..GpsFix::default()
    };
    est.on_gps(&bad);
    assert_eq!(est.health(1_000), EstimatorHealth::Lost);
    assert_eq!(est.stats().gps_unusable, 1);
}

#[test]
fn estimator_ignores_nan_and_out_of_order_samples() {
    let mut sim = Sim::new(29, 0.0);
    let mut est = estimator();
    sim.run_until(&mut est, 15_000);
    let pose = est.pose();
    let cov = est.covariance();
    est.on_imu(&ImuSample {
        t_ms: sim.t_ms + 10,
        gyro_z: f32::NAN,
        ..ImuSample::default()
    });
    est.on_odom(&OdomSample {
        t_ms: sim.t_ms + 10,
        v: f32::INFINITY,
        omega: 0.0,
    });
    est.on_imu(&ImuSample {
        t_ms: sim.t_ms - 500,
        ..ImuSample::default()
    });
    let nan_fix = GpsFix {
        lat_deg: f64::NAN,
        ..sim.gps_fix().unwrap_or_default()
    };
    est.on_gps(&nan_fix);
    assert_eq!(est.pose(), pose);
    assert_eq!(est.covariance(), cov);
    let s = est.stats();
    assert_eq!(s.invalid_inputs, 2);
    assert_eq!(s.non_monotonic, 1);
    assert_eq!(s.gps_unusable, 1);
}

#[test]
fn estimator_survives_an_imu_gap() {
    let mut sim = Sim::new(31, 0.0);
    let mut est = estimator();
    sim.run_until(&mut est, 15_000);
    let sigma = est.position_sigma_m();
    // 5 s without any sensor, then the stream resumes.
    sim.t_ms += 5_000;
    sim.tick(&mut est);
    assert_eq!(est.stats().imu_gaps, 1);
    assert!(est.position_sigma_m() > sigma);
    assert!(est.pose().x.is_finite());
    sim.run_until(&mut est, 30_000);
    assert!(sim.position_error(&est) < 1.0);
}

#[test]
fn estimator_tracks_without_imu_from_odometry_or_gps_alone() {
    for (odom, tol) in [(true, 1.0), (false, 2.0)] {
        let mut sim = Sim::new(37, 0.0);
        sim.imu = false;
        sim.odom = odom;
        let mut est = estimator();
        sim.run_until(&mut est, 40_000);
        let s = est.stats();
        assert_eq!(est.phase(), EstimatorPhase::Tracking, "odom {odom}");
        assert!(
            sim.position_error(&est) < tol,
            "odom {odom}: {} m",
            sim.position_error(&est)
        );
        assert_eq!(s.gps_relocations, 0, "odom {odom}: {s:?}");
        assert!(s.gps_rejected <= 2, "odom {odom}: {s:?}");
        assert_eq!(est.health(sim.t_ms), EstimatorHealth::Ok, "odom {odom}");
    }
}

#[test]
fn estimator_accepts_odometry_after_booting_at_speed() {
    // The filter starts believing v = 0 while the wheels say 6 m/s: far outside the
    // odometry gate at first, it must still converge instead of rejecting forever.
    let mut est = estimator();
    for i in 1..=200u64 {
        est.on_imu(&ImuSample {
            t_ms: i * 10,
            ..ImuSample::default()
        });
        if i % 2 == 0 {
            est.on_odom(&OdomSample {
                t_ms: i * 10,
                v: 6.0,
                omega: 0.0,
            });
        }
    }
    assert!((est.speed() - 6.0).abs() < 0.2, "{}", est.speed());
    assert!(est.stats().odom_rejected > 0);
}

#[test]
fn estimator_tracks_a_reversing_vehicle() {
    // GPS course points backwards while reversing; the wheels give the direction.
    for gps_course in [true, false] {
        let mut sim = Sim::new(41, 0.005);
        sim.cruise_mps = -1.5;
        sim.gps_course = gps_course;
        let mut est = estimator();
        sim.run_until(&mut est, 30_000);
        assert_eq!(est.phase(), EstimatorPhase::Tracking);
        let (pe, he) = (sim.position_error(&est), sim.heading_error(&est));
        assert!(pe < 1.0, "course {gps_course}: {pe} m");
        assert!(he < 5f32.to_radians(), "course {gps_course}: {he} rad");
        assert!(est.speed() < -1.0, "{}", est.speed());
        assert_eq!(est.stats().gps_relocations, 0);
    }
}
