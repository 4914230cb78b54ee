//! The journal: round trip, torn tails dropped at every byte offset, corruption
//! in the middle reported with its offset, and a coordinator resumed from a
//! recovered file.

use std::fs;
use std::io::Write;

use base_core::coordinator::{Action, Coordinator, OperatorCommand, Record};
use base_core::journal::{
    CorruptPolicy, Journal, JournalError, MAGIC, MAGIC_V1, MAX_RECORD_LEN, RECORD_HEADER_LEN,
    RECORD_TRAILER_LEN, Tail, encode_record,
};
use base_core::planner::baseline::Baseline;

use crate::support::exec::Weather;
use crate::support::fig7_mission;
use crate::support::harness::{Harness, sim_config};

/// The records of a whole fig7 mission (plans, commands, results, observations).
fn mission_records() -> Vec<Record> {
    let m = fig7_mission();
    let w = Weather::with_blocked(&m.graph, &[2]);
    let mut h = Harness::new(m, Box::new(Baseline), w, sim_config());
    assert!(h.run(1000));
    assert!(h.journal.len() > 6);
    h.journal
}

fn write_all(path: &std::path::Path, records: &[Record]) {
    let (mut j, old) = Journal::open(path).unwrap();
    assert!(old.is_empty());
    assert!(j.is_empty(), "a new journal holds no records");
    for r in records {
        j.append(r).unwrap();
    }
    assert_eq!(j.len(), records.len() as u64);
    assert_eq!(j.is_empty(), records.is_empty());
}

#[test]
fn records_round_trip_and_appends_continue_after_reopen() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.journal");
    let records = mission_records();
    let (first, rest) = records.split_at(3);
    write_all(&path, first);
    let (mut j, got) = Journal::open(&path).unwrap();
    assert_eq!(got, first);
    assert!(!j.is_empty(), "reopened with {} records", j.len());
    assert_eq!(j.len(), 3);
    for r in rest {
        j.append(r).unwrap();
    }
    drop(j);
    let (_, got) = Journal::open(&path).unwrap();
    assert_eq!(got, records);
    let bytes = fs::read(&path).unwrap();
    assert_eq!(&bytes[..MAGIC.len()], MAGIC);
}

#[test]
fn a_torn_last_record_is_dropped_at_every_byte_offset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.journal");
    let records = mission_records();
    write_all(&path, &records);
    let full = fs::read(&path).unwrap();
    let last = encode_record(&path, records.last().unwrap()).unwrap();
    let last_start = full.len() - last.len();
    for cut in last_start..full.len() {
        let p = dir.path().join(format!("torn-{cut}.journal"));
        fs::write(&p, &full[..cut]).unwrap();
        let (rec, got) = Journal::open_recovered(&p).unwrap();
        assert_eq!(got.records, records[..records.len() - 1], "cut at {cut}");
        assert_eq!(got.dropped_bytes(), (cut - last_start) as u64);
        if cut > last_start {
            assert!(
                matches!(got.tail, Tail::Torn { offset, .. } if offset == last_start as u64),
                "cut at {cut}: {:?}",
                got.tail
            );
        } else {
            assert_eq!(got.tail, Tail::Clean);
        }
        drop(rec);
        assert_eq!(
            fs::metadata(&p).unwrap().len(),
            last_start as u64,
            "truncated"
        );
        // And the journal accepts appends again after recovery.
        let (mut j, _) = Journal::open(&p).unwrap();
        j.append(records.last().unwrap()).unwrap();
        drop(j);
        let (_, again) = Journal::open(&p).unwrap();
        assert_eq!(again, records);
    }
    // A torn header (a prefix of the magic) is a fresh journal.
    for cut in 0..MAGIC.len() {
        let p = dir.path().join(format!("hdr-{cut}.journal"));
        fs::write(&p, &full[..cut]).unwrap();
        let (_, got) = Journal::open(&p).unwrap();
        assert!(got.is_empty());
        assert_eq!(fs::read(&p).unwrap(), MAGIC);
    }
}

#[test]
fn a_zero_filled_tail_is_torn_not_misread() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.journal");
    let records = mission_records();
    write_all(&path, &records);
    let clean = fs::read(&path).unwrap();
    let mut f = fs::OpenOptions::new().append(true).open(&path).unwrap();
    f.write_all(&[0u8; 40]).unwrap();
    drop(f);
    let (_, got) = Journal::open_recovered(&path).unwrap();
    assert_eq!(got.records, records);
    assert_eq!(got.dropped_bytes(), 40);
    assert_eq!(fs::read(&path).unwrap(), clean);
}

#[test]
fn corruption_in_the_middle_is_an_error_naming_the_offset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.journal");
    let records = mission_records();
    write_all(&path, &records);
    let full = fs::read(&path).unwrap();
    // Offsets of each record.
    let mut offsets = Vec::new();
    let mut at = MAGIC.len();
    for r in &records {
        offsets.push(at);
        at += encode_record(&path, r).unwrap().len();
    }
    // Every record, the last one included: a complete record (its length fits
    // the file) whose checksum fails was damaged after it was written, not torn.
    for (i, &off) in offsets.iter().enumerate() {
        for flip in [off + 1, off + 5, off + RECORD_HEADER_LEN + 1] {
            let mut bad = full.clone();
            bad[flip] ^= 0x40;
            let p = dir.path().join(format!("bad-{i}-{flip}.journal"));
            fs::write(&p, &bad).unwrap();
            let e = Journal::open(&p).unwrap_err();
            match &e {
                JournalError::Corrupt { offset, .. } => {
                    assert_eq!(*offset, off as u64, "record {i}")
                }
                other => panic!("record {i}: expected Corrupt, got {other}"),
            }
            assert!(e.to_string().contains(&format!("offset {off}")), "{e}");
            // Nothing was truncated: the evidence is kept.
            assert_eq!(fs::read(&p).unwrap(), bad);
        }
    }
}

#[test]
fn bad_magic_and_unreadable_paths_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("notes.txt");
    fs::write(&p, b"hello world, not a journal").unwrap();
    let e = Journal::open(&p).unwrap_err();
    assert!(matches!(e, JournalError::NotAJournal { .. }));
    assert!(e.to_string().contains("notes.txt"), "{e}");
    let e = Journal::open(&dir.path().join("no/such/dir/j")).unwrap_err();
    assert!(matches!(e, JournalError::Io { .. }));
    assert!(e.to_string().contains("no/such/dir/j"), "{e}");
}

#[test]
fn a_coordinator_resumes_from_a_journal_file_with_a_torn_tail() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.journal");
    let m = fig7_mission();
    let w = Weather::with_blocked(&m.graph, &[2]);
    let mut h = Harness::new(m.clone(), Box::new(Baseline), w, sim_config());
    h.step();
    h.step();
    h.operator(OperatorCommand::Stop);
    write_all(&path, &h.journal);
    let mut f = fs::OpenOptions::new().append(true).open(&path).unwrap();
    f.write_all(&[7, 0, 0, 0, 1, 2]).unwrap();
    drop(f);
    let (_, records) = Journal::open(&path).unwrap();
    assert_eq!(records, h.journal);
    let mut c = Coordinator::open(m, "baseline", sim_config(), &records, h.now).unwrap();
    assert_eq!(c.belief(), h.coord().belief());
    assert_eq!(c.status(h.now), h.coord().status(h.now));
    // Resumed while stopped: the stop is re-sent, nothing is re-journaled.
    let mut stop_sent = false;
    while let Some(a) = c.poll_action() {
        assert!(!matches!(a, Action::Journal(_)), "{a:?}");
        stop_sent |= matches!(
            a,
            Action::Send {
                message: shared_msgs::Message::Control(_),
                ..
            }
        );
    }
    assert!(stop_sent);
}

/// The header of a record claiming a `len`-byte payload, as the current
/// format writes it (length and the length's CRC-32C; no payload).
fn header_claiming(len: u32) -> Vec<u8> {
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);
    let mut h = len.to_le_bytes().to_vec();
    h.extend(crc.checksum(&len.to_le_bytes()).to_le_bytes());
    h
}

#[test]
fn a_length_running_past_the_end_costs_linear_work_and_is_a_torn_tail() {
    let path = std::path::Path::new("mem.journal");
    let records = mission_records();
    let mut bytes = MAGIC.to_vec();
    for r in &records[..3] {
        bytes.extend(encode_record(path, r).unwrap());
    }
    let valid = bytes.len();
    bytes.extend(header_claiming(MAX_RECORD_LEN));
    // 64 KiB of a body in which every fourth offset reads as a 16 KiB length
    // that fits the file: a scan for a later record would checksum each.
    for _ in 0..(64 << 10) / 4 {
        bytes.extend([0x00, 0x40, 0x00, 0x00]);
    }
    let rec = base_core::journal::recover(path, &bytes).unwrap();
    assert_eq!(rec.records, records[..3]);
    assert_eq!(rec.valid_len, valid as u64);
    assert!(
        rec.crc_bytes <= bytes.len() as u64,
        "{} bytes checksummed to recover a {}-byte journal",
        rec.crc_bytes,
        bytes.len()
    );
}

#[test]
fn recovering_a_clean_journal_checksums_each_byte_at_most_once() {
    let path = std::path::Path::new("mem.journal");
    let records = mission_records();
    let mut bytes = MAGIC.to_vec();
    for r in &records {
        bytes.extend(encode_record(path, r).unwrap());
    }
    let rec = base_core::journal::recover(path, &bytes).unwrap();
    assert_eq!(rec.records, records);
    assert!(rec.crc_bytes > 0);
    assert!(rec.crc_bytes <= bytes.len() as u64, "{}", rec.crc_bytes);
}

#[test]
fn a_length_claiming_more_than_the_limit_is_corrupt_not_torn() {
    let path = std::path::Path::new("mem.journal");
    let mut bytes = MAGIC.to_vec();
    bytes.extend(header_claiming(MAX_RECORD_LEN + 1));
    bytes.extend([1u8; 64]);
    match base_core::journal::recover(path, &bytes) {
        Err(JournalError::Corrupt { offset, why, .. }) => {
            assert_eq!(offset, MAGIC.len() as u64);
            assert!(why.contains("exceeds"), "{why}");
        }
        other => panic!("expected Corrupt, got {other:?}"),
    }
}

#[test]
fn a_last_record_whose_data_never_reached_the_disk_is_torn() {
    // Header written, payload and its checksum still zeros (a file system that
    // extended the file before writing the data).
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.journal");
    let records = mission_records();
    write_all(&path, &records[..4]);
    let clean = fs::read(&path).unwrap();
    let whole = encode_record(&path, &records[4]).unwrap();
    let mut bytes = clean.clone();
    bytes.extend(&whole[..RECORD_HEADER_LEN]);
    bytes.extend(vec![0u8; whole.len() - RECORD_HEADER_LEN]);
    fs::write(&path, &bytes).unwrap();
    let (_, got) = Journal::open_recovered(&path).unwrap();
    assert_eq!(got.records, records[..4]);
    assert!(matches!(got.tail, Tail::Torn { .. }), "{:?}", got.tail);
    assert_eq!(fs::read(&path).unwrap(), clean);
}

#[test]
fn truncate_corrupt_keeps_the_records_before_the_bad_one() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.journal");
    let records = mission_records();
    write_all(&path, &records);
    let mut bytes = fs::read(&path).unwrap();
    let mut at = MAGIC.len();
    for r in &records[..3] {
        at += encode_record(&path, r).unwrap().len();
    }
    bytes[at + RECORD_HEADER_LEN + 2] ^= 0x08;
    fs::write(&path, &bytes).unwrap();
    // Refused by default, untouched.
    assert!(matches!(
        Journal::open(&path),
        Err(JournalError::Corrupt { offset, .. }) if offset == at as u64
    ));
    assert_eq!(fs::read(&path).unwrap(), bytes);
    // Truncated on request, and appends continue after the kept records.
    let (mut j, got) = Journal::open_with(&path, CorruptPolicy::Truncate).unwrap();
    assert_eq!(got.records, records[..3]);
    match &got.tail {
        Tail::CorruptDropped {
            offset,
            bytes: n,
            why,
        } => {
            assert_eq!(*offset, at as u64);
            assert_eq!(*n, (bytes.len() - at) as u64);
            assert!(why.contains("checksum"), "{why}");
        }
        other => panic!("expected CorruptDropped, got {other:?}"),
    }
    assert_eq!(fs::read(&path).unwrap(), &bytes[..at]);
    j.append(&records[3]).unwrap();
    drop(j);
    let (_, again) = Journal::open(&path).unwrap();
    assert_eq!(again, records[..4]);
}

#[test]
fn a_format_1_journal_is_refused_and_left_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("old.journal");
    let mut old = MAGIC_V1.to_vec();
    old.extend([7, 0, 0, 0, 1, 2, 3, 4, 9, 9, 9, 9, 9, 9, 9]);
    fs::write(&path, &old).unwrap();
    for policy in [CorruptPolicy::Refuse, CorruptPolicy::Truncate] {
        let e = Journal::open_with(&path, policy).unwrap_err();
        assert!(matches!(e, JournalError::OldFormat { .. }), "{e}");
        assert!(e.to_string().contains("format 1"), "{e}");
        assert!(e.to_string().contains("old.journal"), "{e}");
        assert_eq!(fs::read(&path).unwrap(), old);
    }
}

#[test]
fn a_journal_over_the_size_cap_is_refused_and_left_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.journal");
    let f = fs::File::create(&path).unwrap();
    f.set_len(base_core::journal::MAX_FILE_LEN + 1).unwrap(); // sparse
    drop(f);
    let e = Journal::open(&path).unwrap_err();
    assert!(matches!(e, JournalError::TooLarge { .. }), "{e}");
    assert!(e.to_string().contains("huge.journal"), "{e}");
    assert_eq!(
        fs::metadata(&path).unwrap().len(),
        base_core::journal::MAX_FILE_LEN + 1
    );
}

#[test]
fn every_record_carries_a_header_and_a_trailer() {
    let path = std::path::Path::new("mem.journal");
    let r = &mission_records()[0];
    let bytes = encode_record(path, r).unwrap();
    let payload = postcard::to_stdvec(r).unwrap();
    assert_eq!(
        bytes.len(),
        RECORD_HEADER_LEN + payload.len() + RECORD_TRAILER_LEN
    );
    assert_eq!(
        &bytes[RECORD_HEADER_LEN..RECORD_HEADER_LEN + payload.len()],
        &payload[..]
    );
}

proptest::proptest! {
    #![proptest_config(proptest::test_runner::Config::with_cases(256))]
    /// Any damage (a flipped byte anywhere, then a cut anywhere) yields either a
    /// prefix of the records written or an error: never a record that was not written.
    #[test]
    fn damage_never_yields_a_record_that_was_not_written(
        flip_at in 0usize..1_000_000,
        flip in 1u8..=255,
        cut_at in 0usize..1_000_000,
    ) {
        let records = mission_records();
        let path = std::path::Path::new("mem.journal");
        let mut bytes = MAGIC.to_vec();
        for r in &records {
            bytes.extend(encode_record(path, r).unwrap());
        }
        let i = flip_at % bytes.len();
        bytes[i] ^= flip;
        bytes.truncate(cut_at % (bytes.len() + 1));
        if let Ok(rec) = base_core::journal::recover(path, &bytes) {
            proptest::prop_assert!(rec.records.len() <= records.len());
            proptest::prop_assert_eq!(&rec.records[..], &records[..rec.records.len()]);
            proptest::prop_assert_eq!(rec.valid_len + rec.dropped_bytes(), bytes.len() as u64);
            proptest::prop_assert!(rec.crc_bytes <= bytes.len() as u64);
        }
    }
}
