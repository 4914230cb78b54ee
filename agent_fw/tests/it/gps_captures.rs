//! The GPS receiver against real captures from gpsd's regression suite
//! (`/work/shared/data/nmea`, see its README): every fix gpsd decoded from a
//! capture must come out of `GpsReceiver` with the same position (1e-6°), fix
//! mode and speed, whatever the chunking of the bytes.

use std::collections::BTreeMap;
use std::path::PathBuf;

use agent_fw::perception::gps::{
    EPOCH_HOLD_MS, FixMode, FixQuality, GpsFix, GpsReceiver, GpsStats,
};

fn data_dir() -> PathBuf {
    std::env::var_os("OUTRIDER_NMEA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(default_nmea_dir()))
}

/// One gpsd TPV report.
#[derive(Debug, Clone)]
struct Tpv {
    utc_ms: Option<u32>,
    lat: f64,
    lon: f64,
    mode: u8,
    speed: Option<f64>,
}

/// Value text of `"key":` in a flat JSON object line (gpsd writes no nested TPV fields).
fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    let pat = format!("\"{key}\":");
    let start = line.find(&pat)? + pat.len();
    let rest = &line[start..];
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    Some(rest[..end].trim_matches('"'))
}

/// "2034-11-01T17:19:26.000Z" → ms since midnight.
fn time_of_day_ms(t: &str) -> Option<u32> {
    let hms = t.split('T').nth(1)?.trim_end_matches('Z');
    let mut parts = hms.split(':');
    let h: u32 = parts.next()?.parse().ok()?;
    let m: u32 = parts.next()?.parse().ok()?;
    let s: f64 = parts.next()?.parse().ok()?;
    Some((h * 3600 + m * 60) * 1000 + (s * 1000.0).round() as u32)
}

fn read_tpvs(name: &str) -> Vec<Tpv> {
    let path = data_dir().join(format!("{name}.chk"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    text.lines()
        .filter(|l| l.contains("\"class\":\"TPV\""))
        .filter_map(|l| {
            Some(Tpv {
                utc_ms: field(l, "time").and_then(time_of_day_ms),
                lat: field(l, "lat")?.parse().ok()?,
                lon: field(l, "lon")?.parse().ok()?,
                mode: field(l, "mode")?.parse().ok()?,
                speed: field(l, "speed").and_then(|s| s.parse().ok()),
            })
        })
        .collect()
}

/// Parses a capture in chunks of `chunk` bytes, 1 ms of local time per chunk.
fn parse_log(name: &str, chunk: usize) -> (Vec<GpsFix>, GpsStats) {
    let path = data_dir().join(name);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let mut rx = GpsReceiver::new();
    let mut fixes = Vec::new();
    let mut now = 0;
    for c in bytes.chunks(chunk) {
        now += 1;
        rx.push_bytes_each(now, c, |f| fixes.push(*f));
    }
    // End of input: a GGA still waiting for its RMC/VTG comes out.
    fixes.extend(rx.poll(now + EPOCH_HOLD_MS + 1));
    (fixes, *rx.stats())
}

struct Comparison {
    ours: usize,
    gpsd_epochs: usize,
    matched: usize,
    gpsd_untimed: usize,
    ours_unmatched: Vec<u32>,
}

/// Compares our fixes with gpsd's final TPV of each epoch (gpsd refines an epoch's
/// TPV as its sentences arrive; the last one is the complete fix).
fn compare(name: &str) -> (Comparison, GpsStats) {
    let tpvs = read_tpvs(name);
    let (fixes, stats) = parse_log(name, 7);
    let mut epochs: BTreeMap<u32, Tpv> = BTreeMap::new();
    for t in tpvs.iter().filter(|t| t.utc_ms.is_some()) {
        epochs.insert(t.utc_ms.unwrap_or_default(), t.clone());
    }
    let by_time: BTreeMap<u32, &GpsFix> = fixes
        .iter()
        .filter_map(|f| f.utc_ms.map(|u| (u, f)))
        .collect();
    assert_eq!(by_time.len(), fixes.len(), "{name}: duplicate epoch times");
    let mut matched = 0;
    for (utc, tpv) in &epochs {
        let ours = by_time
            .get(utc)
            .unwrap_or_else(|| panic!("{name}: gpsd epoch {utc} ms has no fix from us"));
        assert!((ours.lat_deg - tpv.lat).abs() < 1e-6, "{name} {utc}: lat");
        assert!((ours.lon_deg - tpv.lon).abs() < 1e-6, "{name} {utc}: lon");
        assert_eq!(ours.mode.gpsd_mode(), tpv.mode, "{name} {utc}: mode");
        if let Some(s) = tpv.speed {
            let ours_s = ours.speed_mps.unwrap_or(f32::NAN) as f64;
            assert!(
                (ours_s - s).abs() < 2e-3,
                "{name} {utc}: speed {ours_s} vs {s}"
            );
        }
        matched += 1;
    }
    let ours_unmatched = by_time
        .keys()
        .filter(|u| !epochs.contains_key(u))
        .copied()
        .collect();
    (
        Comparison {
            ours: fixes.len(),
            gpsd_epochs: epochs.len(),
            matched,
            gpsd_untimed: tpvs.iter().filter(|t| t.utc_ms.is_none()).count(),
            ours_unmatched,
        },
        stats,
    )
}

fn all_usable(name: &str) {
    let (fixes, _) = parse_log(name, 64);
    assert!(!fixes.is_empty());
    for f in &fixes {
        assert_eq!(f.quality, FixQuality::Gps, "{name}: {f:?}");
        assert!(f.usable(5.0), "{name}: {f:?}");
        assert!(!f.usable(0.1), "{name}: HDOP limit ignored: {f:?}");
    }
}

#[test]
fn gps_neo_m8n_matches_gpsd_fix_by_fix() {
    let (c, stats) = compare("neo-m8n.log");
    // gpsd: 22 timed epochs (17:19:26–47) plus one untimed TPV built from the GLL
    // that precedes any RMC/GGA; we emit on GGA only, so that one has no match.
    assert_eq!(c.gpsd_epochs, 22);
    assert_eq!(c.matched, 22);
    assert_eq!(c.gpsd_untimed, 1);
    // The capture ends with a complete 17:19:48 epoch that gpsd never reported
    // (gpsd closes an epoch when the next one starts).
    assert_eq!(c.ours, 23);
    assert_eq!(c.ours_unmatched, vec![(17 * 3600 + 19 * 60 + 48) * 1000]);
    assert_eq!(stats.bad_checksum + stats.parse_errors, 0, "{stats:?}");
    all_usable("neo-m8n.log");
}

#[test]
fn gps_ublox_8_with_ubx_binary_resyncs_and_matches_gpsd() {
    let (c, stats) = compare("ublox-8.log");
    assert_eq!(c.gpsd_epochs, 72);
    assert_eq!(c.matched, 72);
    assert_eq!(c.ours, 72);
    assert!(c.ours_unmatched.is_empty());
    // The capture's binary noise (116 non-text bytes, all in a preamble before the
    // first sentence) is skipped and counted; the last RMC is cut off before its
    // checksum (malformed). No sentence is broken by binary in this capture, which
    // `gps_ubx_frames_spliced_into_a_capture_cost_only_the_sentences_they_hit` covers.
    assert!(stats.skipped >= 116, "{stats:?}");
    assert_eq!(stats.malformed, 1, "{stats:?}");
    assert_eq!(stats.bad_checksum + stats.parse_errors, 0, "{stats:?}");
    all_usable("ublox-8.log");
}

#[test]
fn gps_zed_f9p_matches_gpsd() {
    let (c, stats) = compare("ublox-zed-f9p-nmea.log");
    assert_eq!(c.gpsd_epochs, 29);
    assert_eq!(c.matched, 29);
    assert_eq!(c.ours, 29);
    assert!(c.ours_unmatched.is_empty());
    assert_eq!(stats.bad_checksum, 0, "{stats:?}");
    all_usable("ublox-zed-f9p-nmea.log");
}

#[test]
fn gps_chunking_does_not_change_the_fixes() {
    for name in ["neo-m8n.log", "ublox-8.log", "ublox-zed-f9p-nmea.log"] {
        let strip = |v: Vec<GpsFix>| -> Vec<GpsFix> {
            v.into_iter().map(|f| GpsFix { t_ms: 0, ..f }).collect()
        };
        let (one, s1) = parse_log(name, 1);
        let (big, s2) = parse_log(name, 4096);
        assert_eq!(strip(one), strip(big), "{name}");
        assert_eq!(s1.rejected(), s2.rejected(), "{name}");
    }
}

#[test]
fn gps_fix_converts_to_enu_at_the_datum() {
    use shared_msgs::geo::{GeoPoint, LocalFrame};
    let (fixes, _) = parse_log("neo-m8n.log", 64);
    let first = fixes[0];
    let frame = LocalFrame::new(GeoPoint::from_degrees(first.lat_deg, first.lon_deg));
    let (e0, n0) = first.enu(&frame);
    assert!(e0.abs() < 0.02 && n0.abs() < 0.02, "{e0} {n0}");
    // The receiver sat still: the whole capture stays within a few tens of metres.
    for f in &fixes {
        let (e, n) = f.enu(&frame);
        assert!(e.hypot(n) < 50.0, "{e} {n}");
        assert_eq!(f.mode, FixMode::Fix3D);
    }
}

#[test]
fn gps_sentence_order_within_an_epoch_does_not_matter() {
    // Rewrite the capture so every GGA comes before its epoch's RMC and VTG (the
    // order some receivers and the simulator use): the fixes must not change.
    let path = data_dir().join("neo-m8n.log");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let mut out = String::new();
    let mut motion: Vec<&str> = Vec::new();
    for line in text.lines() {
        if line.starts_with("$GNRMC") || line.starts_with("$GNVTG") {
            motion.push(line);
            continue;
        }
        out.push_str(line);
        out.push_str("\r\n");
        if line.starts_with("$GNGGA") {
            for m in motion.drain(..) {
                out.push_str(m);
                out.push_str("\r\n");
            }
        }
    }
    let reordered = std::env::temp_dir().join(format!("gga-first-{}.log", std::process::id()));
    std::fs::write(&reordered, &out).unwrap_or_else(|e| panic!("{reordered:?}: {e}"));
    let (theirs, _) = parse_log("neo-m8n.log", 7);
    let (ours, _) = parse_log(reordered.to_str().unwrap_or_default(), 7);
    let _ = std::fs::remove_file(&reordered);
    let strip = |v: Vec<GpsFix>| -> Vec<GpsFix> {
        v.into_iter().map(|f| GpsFix { t_ms: 0, ..f }).collect()
    };
    let (theirs, ours) = (strip(theirs), strip(ours));
    assert_eq!(ours.len(), 23);
    assert!(ours.iter().all(|f| f.speed_mps.is_some()));
    assert_eq!(ours, theirs);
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
