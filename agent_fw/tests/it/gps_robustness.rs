//! The GPS receiver never panics or gets stuck on hostile input, and loses only
//! the sentences that the damage actually hit: random bytes, binary UBX frames
//! spliced into sentences, truncated sentences and bad checksums, all counted.

use agent_fw::perception::gps::{EPOCH_HOLD_MS, GpsFix, GpsReceiver, GpsStats, LINE_CAPACITY};
use proptest::prelude::*;

fn capture() -> Vec<u8> {
    let dir = std::env::var("OUTRIDER_NMEA_DIR").unwrap_or_else(|_| default_nmea_dir());
    let path = format!("{dir}/neo-m8n.log");
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn run(bytes: &[u8], chunk: usize) -> (Vec<GpsFix>, GpsStats) {
    let mut rx = GpsReceiver::new();
    let mut out = Vec::new();
    let mut now = 0;
    for c in bytes.chunks(chunk.max(1)) {
        now += 1;
        rx.push_bytes_each(now, c, |f| out.push(*f));
    }
    // End of input: a GGA still waiting for its RMC/VTG comes out.
    out.extend(rx.poll(now + EPOCH_HOLD_MS + 1));
    (out, *rx.stats())
}

/// The position part of a fix (what damage to RMC/VTG/GSA cannot change).
fn key(f: &GpsFix) -> (Option<u32>, u64, u64) {
    (f.utc_ms, f.lat_deg.to_bits(), f.lon_deg.to_bits())
}

/// Byte ranges `[start, end)` of each `$…` line in the capture (end at CR/LF).
fn line_spans(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while let Some(off) = bytes[i..].iter().position(|&b| b == b'$') {
        let start = i + off;
        let end = bytes[start..]
            .iter()
            .position(|&b| b == b'\r' || b == b'\n')
            .map_or(bytes.len(), |e| start + e);
        spans.push((start, end));
        i = end;
    }
    spans
}

fn is_gga(bytes: &[u8], span: (usize, usize)) -> bool {
    bytes[span.0..span.1].get(3..6) == Some(b"GGA")
}

/// A syntactically valid UBX frame (sync B5 62, class, id, length, payload, Fletcher checksum).
fn ubx_frame(class: u8, id: u8, payload: &[u8]) -> Vec<u8> {
    let mut f = vec![0xB5, 0x62, class, id];
    f.extend_from_slice(&(payload.len() as u16).to_le_bytes());
    f.extend_from_slice(payload);
    let (mut a, mut b) = (0u8, 0u8);
    for &x in &f[2..] {
        a = a.wrapping_add(x);
        b = b.wrapping_add(a);
    }
    f.push(a);
    f.push(b);
    f
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 64,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x0A7E_5EED),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn gps_random_bytes_never_panic_and_are_all_accounted(
        bytes in proptest::collection::vec(any::<u8>(), 0..4096),
        chunk in 1usize..300,
    ) {
        let (fixes, stats) = run(&bytes, chunk);
        prop_assert_eq!(stats.bytes, bytes.len() as u64);
        prop_assert_eq!(stats.fixes as usize, fixes.len());
        // Random bytes essentially never form a checksummed GGA.
        prop_assert!(fixes.len() <= 1);
    }

    #[test]
    fn gps_random_text_sentences_never_panic(
        body in "[A-Z]{2}(GGA|RMC|VTG|GSA),[0-9A-Z.,\\-]{0,90}",
        chunk in 1usize..64,
    ) {
        // Give it a correct checksum so the nmea crate's field parsers see it.
        let ck = body.bytes().fold(0u8, |c, b| c ^ b);
        let line = format!("${body}*{ck:02X}\r\n");
        let (_, stats) = run(line.as_bytes(), chunk);
        prop_assert_eq!(stats.sentences, 1);
        prop_assert_eq!(stats.decoded + stats.parse_errors + stats.ignored, 1);
    }

    #[test]
    fn gps_ubx_frames_spliced_into_a_capture_cost_only_the_sentences_they_hit(
        inserts in proptest::collection::vec(
            (any::<prop::sample::Index>(), proptest::collection::vec(any::<u8>(), 0..80)),
            1..12,
        ),
    ) {
        let clean = capture();
        let (clean_fixes, _) = run(&clean, 64);
        let spans = line_spans(&clean);
        let mut positions: Vec<(usize, Vec<u8>)> = inserts
            .iter()
            .map(|(ix, payload)| (ix.index(clean.len()), ubx_frame(0x01, 0x07, payload)))
            .collect();
        positions.sort_by_key(|p| p.0);
        // A frame inserted strictly inside a line (after its `$`, up to and including
        // its terminator position) breaks that line.
        let hit_gga: std::collections::BTreeSet<usize> = positions
            .iter()
            .filter_map(|(pos, _)| spans.iter().position(|&(s, e)| *pos > s && *pos <= e))
            .filter(|&li| is_gga(&clean, spans[li]))
            .collect();
        let mut damaged = Vec::with_capacity(clean.len() + 1024);
        let mut last = 0;
        for (pos, frame) in &positions {
            damaged.extend_from_slice(&clean[last..*pos]);
            damaged.extend_from_slice(frame);
            last = *pos;
        }
        damaged.extend_from_slice(&clean[last..]);

        let (fixes, stats) = run(&damaged, 61);
        prop_assert_eq!(fixes.len(), clean_fixes.len() - hit_gga.len(), "{:?}", stats);
        let clean_keys: Vec<_> = clean_fixes.iter().map(key).collect();
        for f in &fixes {
            prop_assert!(clean_keys.contains(&key(f)), "invented fix {:?}", f);
        }
    }

    #[test]
    fn gps_single_byte_corruptions_never_invent_a_position(
        flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..40),
    ) {
        let clean = capture();
        let (clean_fixes, _) = run(&clean, 64);
        // One flip per line: two flips in one line can cancel in NMEA's XOR checksum
        // (a real weakness of the protocol, not of the parser).
        let spans = line_spans(&clean);
        let mut seen_lines = std::collections::BTreeSet::new();
        let mut damaged = clean.clone();
        for (ix, b) in &flips {
            let i = ix.index(damaged.len());
            let line = spans.iter().position(|&(s, e)| i >= s && i <= e + 1);
            if line.is_none_or(|l| seen_lines.insert(l)) {
                damaged[i] = *b;
            }
        }
        let (fixes, _) = run(&damaged, 64);
        prop_assert!(fixes.len() <= clean_fixes.len());
        let clean_keys: Vec<_> = clean_fixes.iter().map(key).collect();
        for f in &fixes {
            prop_assert!(clean_keys.contains(&key(f)), "invented fix {:?}", f);
        }
    }

    #[test]
    fn gps_truncated_sentences_do_not_swallow_the_next(
        cuts in proptest::collection::vec((any::<prop::sample::Index>(), any::<prop::sample::Index>()), 1..10),
    ) {
        let clean = capture();
        let spans = line_spans(&clean);
        let (clean_fixes, _) = run(&clean, 64);
        // Cut lines short: drop the bytes from a point inside the line up to its end.
        let mut cut_lines: Vec<(usize, usize)> = cuts
            .iter()
            .map(|(l, c)| {
                let li = l.index(spans.len());
                let (s, e) = spans[li];
                (li, s + 1 + c.index(e - s - 1))
            })
            .collect();
        cut_lines.sort();
        cut_lines.dedup_by_key(|c| c.0);
        let mut damaged = Vec::new();
        let mut last = 0;
        for &(li, at) in &cut_lines {
            damaged.extend_from_slice(&clean[last..at]);
            last = spans[li].1;
        }
        damaged.extend_from_slice(&clean[last..]);
        let gga_cut = cut_lines.iter().filter(|(li, _)| is_gga(&clean, spans[*li])).count();
        let (fixes, stats) = run(&damaged, 13);
        prop_assert_eq!(fixes.len(), clean_fixes.len() - gga_cut);
        prop_assert!(stats.rejected() as usize >= cut_lines.len());
    }
}

#[test]
fn gps_bad_checksums_are_counted_and_drop_only_their_sentence() {
    let clean = capture();
    let (clean_fixes, _) = run(&clean, 64);
    let spans = line_spans(&clean);
    let mut damaged = clean.clone();
    let mut broken = 0;
    for &(s, e) in spans.iter().filter(|&&sp| is_gga(&clean, sp)).step_by(3) {
        // Last checksum digit: change it to a different hex digit.
        let d = &mut damaged[e - 1];
        *d = if *d == b'0' { b'1' } else { b'0' };
        assert!(s < e);
        broken += 1;
    }
    let (fixes, stats) = run(&damaged, 64);
    assert_eq!(stats.bad_checksum, broken);
    assert_eq!(fixes.len(), clean_fixes.len() - broken as usize);
}

#[test]
fn gps_endless_text_without_terminator_is_dropped_and_input_recovers() {
    let mut bytes = b"$GPGGA,".to_vec();
    bytes.extend(std::iter::repeat_n(b'7', 50 * LINE_CAPACITY));
    bytes.extend_from_slice(&capture());
    let (fixes, stats) = run(&bytes, 100);
    assert_eq!(stats.overflow, 1);
    assert_eq!(fixes.len(), run(&capture(), 100).0.len());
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
