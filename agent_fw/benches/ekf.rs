//! Estimator and GPS input cost: one IMU prediction, one prediction plus a GPS
//! position/course update, and parsing a real receiver capture.

use std::hint::black_box;

use agent_fw::perception::estimator::{Estimator, EstimatorConfig};
use agent_fw::perception::gps::{FixMode, FixQuality, GpsFix, GpsReceiver};
use agent_fw::types::{ImuSample, Pose};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use shared_msgs::geo::{GeoPoint, LocalFrame};

fn tracking_estimator() -> (Estimator, LocalFrame) {
    let frame = LocalFrame::new(GeoPoint::from_degrees(44.069, -121.3142));
    let mut est = Estimator::new(EstimatorConfig::default(), frame);
    est.init_pose(0, Pose::default(), 1.0, 0.1);
    (est, frame)
}

fn bench_ekf(c: &mut Criterion) {
    let (mut est, frame) = tracking_estimator();
    let mut t = 0u64;
    c.bench_function("ekf/imu_predict", |b| {
        b.iter(|| {
            t += 10;
            est.on_imu(black_box(&ImuSample {
                t_ms: t,
                gyro_z: 0.01,
                accel_x: 0.0,
                accel_y: 0.0,
            }));
        })
    });

    let (mut est, _) = tracking_estimator();
    let (lat, lon) = frame.to_geo_deg(0.3, -0.2);
    let mut t = 0u64;
    c.bench_function("ekf/predict_plus_gps_update", |b| {
        b.iter(|| {
            t += 10;
            est.on_imu(black_box(&ImuSample {
                t_ms: t,
                gyro_z: 0.01,
                accel_x: 0.0,
                accel_y: 0.0,
            }));
            est.on_gps(black_box(&GpsFix {
                t_ms: t,
                utc_ms: None,
                lat_deg: lat,
                lon_deg: lon,
                alt_m: None,
                quality: FixQuality::Gps,
                mode: FixMode::Fix3D,
                hdop: Some(0.9),
                sats: 10,
                speed_mps: None,
                course_rad: None,
            }));
        })
    });
}

fn bench_gps(c: &mut Criterion) {
    let path = std::env::var("OUTRIDER_NMEA_DIR").unwrap_or_else(|_| default_nmea_dir());
    let Ok(bytes) = std::fs::read(format!("{path}/neo-m8n.log")) else {
        eprintln!("no capture at {path}; skipping the GPS parse bench");
        return;
    };
    let mut g = c.benchmark_group("gps");
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    g.bench_function("parse_neo_m8n_capture", |b| {
        b.iter(|| {
            let mut rx = GpsReceiver::new();
            let mut n = 0u32;
            rx.push_bytes_each(0, black_box(&bytes), |_| n += 1);
            n
        })
    });
    g.finish();
}

criterion_group!(benches, bench_ekf, bench_gps);
criterion_main!(benches);

/// The receiver captures: `shared/` beside the repository checkout, else `/work/shared`.
fn default_nmea_dir() -> String {
    let beside = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data/nmea");
    if std::path::Path::new(beside).is_dir() {
        beside.to_string()
    } else {
        "/work/shared/data/nmea".to_string()
    }
}
