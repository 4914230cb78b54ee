//! The ROS input side never panics on what a robot sends and loses no count:
//! arbitrary headers, values, scans and point clouds (proptest) go through
//! `host::ros::inputs::RosInputs`, and every message ends up accepted or
//! counted as dropped, once.

use agent_fw::host::ros::RosConfig;
use agent_fw::host::ros::cloud::{CloudIn, FLOAT32, FLOAT64, FieldIn};
use agent_fw::host::ros::convert::{FixIn, Header, ImuIn, OdomIn, ScanIn};
use agent_fw::host::ros::inputs::{RosInputs, Sensor};
use agent_fw::types::MAX_BEAMS;
use proptest::prelude::*;

/// A float that is often ordinary and sometimes NaN, infinite or huge.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -50.0f64..50.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => any::<f64>(),
    ]
}

fn frame() -> impl Strategy<Value = &'static str> {
    prop::sample::select(vec![
        "odom",
        "imu_0_link",
        "gps_0_link",
        "lidar2d_0_laser",
        "",
        "x",
    ])
}

#[derive(Clone, Debug)]
enum Msg {
    Odom(f64, f64),
    Imu(f64, f64, f64),
    Fix(i8, f64, f64, f64, u8),
    Scan(f32, f32, f32, f32, Vec<f32>),
    Cloud(u32, u32, u32, u32, bool, u8, Vec<u8>),
}

fn msg() -> impl Strategy<Value = Msg> {
    let f32w = || wild().prop_map(|v| v as f32);
    prop_oneof![
        (wild(), wild()).prop_map(|(v, w)| Msg::Odom(v, w)),
        (wild(), wild(), wild()).prop_map(|(a, b, c)| Msg::Imu(a, b, c)),
        (any::<i8>(), wild(), wild(), wild(), 0u8..5)
            .prop_map(|(s, a, b, c, t)| Msg::Fix(s, a, b, c, t)),
        (
            f32w(),
            f32w(),
            f32w(),
            f32w(),
            prop::collection::vec(f32w(), 0..800)
        )
            .prop_map(|(a, i, lo, hi, r)| Msg::Scan(a, i, lo, hi, r)),
        (
            0u32..40,
            0u32..4,
            0u32..40,
            0u32..2000,
            any::<bool>(),
            prop::sample::select(vec![FLOAT32, FLOAT64, 3]),
            prop::collection::vec(any::<u8>(), 0..1500)
        )
            .prop_map(|(step, h, w, row, big, dt, d)| Msg::Cloud(step, h, w, row, big, dt, d)),
    ]
}

fn sensor_of(m: &Msg) -> Sensor {
    match m {
        Msg::Odom(..) => Sensor::Odom,
        Msg::Imu(..) => Sensor::Imu,
        Msg::Fix(..) => Sensor::Fix,
        Msg::Scan(..) | Msg::Cloud(..) => Sensor::Scan,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn every_message_is_accepted_or_counted_as_dropped_and_nothing_panics(
        msgs in prop::collection::vec((msg(), frame(), -2_000i64..2_000, 0u64..50), 1..40),
    ) {
        let mut r = RosInputs::new(&RosConfig::default(), 2.0, 0);
        let wall = 1_000_000_000_000i64;
        let mut local = 0u64;
        let mut sent = [0u64; 4];
        for (m, frame, stamp_ms, dt) in &msgs {
            local += dt;
            // Stamps around now, sometimes unset (0).
            let stamp_ns = if *stamp_ms == 0 { 0 } else { wall + stamp_ms * 1_000_000 };
            let h = Header { stamp_ns, frame_id: frame };
            let i = Sensor::ALL.iter().position(|s| *s == sensor_of(m)).unwrap_or(0);
            sent[i] += 1;
            match m {
                Msg::Odom(v, omega) => r.handle_odom(local, wall, &h, &OdomIn { v: *v, omega: *omega }),
                Msg::Imu(g, ax, ay) => r.handle_imu(local, wall, &h, &ImuIn { gyro_z: *g, accel_x: *ax, accel_y: *ay }),
                Msg::Fix(status, lat, lon, var, t) => r.handle_fix(local, wall, &h, &FixIn {
                    status: *status,
                    latitude: *lat,
                    longitude: *lon,
                    altitude: 0.0,
                    covariance: [*var; 9],
                    covariance_type: *t,
                }),
                Msg::Scan(amin, inc, lo, hi, ranges) => r.handle_scan(local, wall, &h, &ScanIn {
                    angle_min: *amin,
                    angle_increment: *inc,
                    range_min: *lo,
                    range_max: *hi,
                    ranges,
                }),
                Msg::Cloud(step, height, width, row, big, dt, data) => {
                    let fields = [
                        FieldIn { name: "x", offset: 0, datatype: *dt },
                        FieldIn { name: "y", offset: 4, datatype: FLOAT32 },
                        FieldIn { name: "z", offset: 8, datatype: FLOAT32 },
                    ];
                    r.handle_cloud(local, wall, &h, &CloudIn {
                        fields: &fields,
                        is_bigendian: *big,
                        point_step: *step,
                        width: *width,
                        height: *height,
                        row_step: *row,
                        data,
                    });
                }
            }
            let t = r.take_tick(local);
            if let Some(s) = &t.scan {
                prop_assert!(s.ranges.len() <= MAX_BEAMS);
            }
            if let Some(o) = &t.odom {
                prop_assert!(o.v.is_finite() && o.omega.is_finite() && o.t_ms <= local);
            }
        }
        for (i, s) in Sensor::ALL.iter().enumerate() {
            let g = r.stats(*s);
            prop_assert_eq!(g.accepted + g.dropped(), sent[i], "{:?}", s);
        }
    }
}
