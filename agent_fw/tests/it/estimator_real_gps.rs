//! The whole GPS path on real data: a capture replayed in UART-sized reads,
//! framed and parsed by `GpsReceiver`, fused by the `Estimator`. The
//! receiver stood still, so the estimator must take its position but must not
//! invent a heading from the receiver's wander or drift.

use agent_fw::perception::estimator::{
    Estimator, EstimatorConfig, EstimatorHealth, EstimatorPhase,
};
use agent_fw::perception::gps::GpsReceiver;
use agent_fw::types::OdomSample;
use shared_msgs::geo::{GeoPoint, LocalFrame};

/// Bytes per read and ms per read: a 9600-baud UART read every 10 ms gives ~10 bytes.
const READ_CHUNK: usize = 10;
const READ_PERIOD_MS: u64 = 10;

#[test]
fn estimator_on_a_real_standing_receiver_holds_position_without_inventing_heading() {
    // neo-m8n wanders ~3 m in 22 s, with no odometry. ublox-8 drifts steadily NW at
    // ~0.7 m/s for its first 30 s (13 m in all), which from GPS alone is
    // indistinguishable from driving: there the wheels report standstill.
    for (name, expected_fixes, wheels) in [("neo-m8n.log", 23, false), ("ublox-8.log", 72, true)] {
        replay(name, expected_fixes, wheels);
    }
}

fn replay(name: &str, expected_fixes: u32, wheels: bool) {
    let dir = std::env::var("OUTRIDER_NMEA_DIR").unwrap_or_else(|_| default_nmea_dir());
    let bytes = std::fs::read(format!("{dir}/{name}")).expect("capture");
    // Datum about 100 m south-west of the receiver.
    let frame = LocalFrame::new(GeoPoint::from_degrees(44.0682, -121.3154));
    let mut est = Estimator::new(EstimatorConfig::default(), frame);
    let mut rx = GpsReceiver::new();
    let mut now = 0u64;
    let mut fixes = Vec::new();
    for read in bytes.chunks(READ_CHUNK) {
        now += READ_PERIOD_MS;
        if wheels && now.is_multiple_of(20) {
            est.on_odom(&OdomSample {
                t_ms: now,
                v: 0.0,
                omega: 0.0,
            });
        }
        if let Some(fix) = rx.push_bytes(now, read) {
            est.on_gps(&fix);
            fixes.push(fix);
        }
    }
    assert_eq!(fixes.len() as u32, expected_fixes, "{name}");
    assert_eq!(est.stats().gps_accepted, expected_fixes, "{name}");
    assert_eq!(est.phase(), EstimatorPhase::AwaitingHeading, "{name}");
    assert_eq!(est.health(now), EstimatorHealth::Degraded, "{name}");
    let last = fixes.last().map(|f| f.enu(&frame)).unwrap_or_default();
    let p = est.pose();
    assert!(
        (p.x - last.0).hypot(p.y - last.1) < 0.01,
        "{name}: {p:?} vs {last:?}"
    );
    assert!(
        p.x > 80.0 && p.y > 80.0,
        "{name}: datum offset not applied: {p:?}"
    );
}

/// The receiver captures: `shared/` beside the repository checkout, else `/work/shared`.
fn default_nmea_dir() -> String {
    let beside = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data/nmea");
    if std::path::Path::new(beside).is_dir() {
        beside.to_string()
    } else {
        "/work/shared/data/nmea".to_string()
    }
}
