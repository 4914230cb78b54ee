//! The real daemon process starting over a damaged journal: a torn last
//! record is truncated and logged with its offset and size; a corrupt record
//! (in the middle, or a complete last record) stops the start with an error
//! naming the file and the offset and leaves the file byte for byte as it
//! was; `--journal-truncate-corrupt` drops the bad record and what follows.

use std::time::Duration;

use base_core::coordinator::Record;
use base_core::journal::{Journal, MAGIC, RECORD_HEADER_LEN, encode_record};
use base_core::planner::baseline::Baseline;

use crate::support::daemon::*;
use crate::support::files::{pty_mission, pty_weather};
use crate::support::harness::{Harness, sim_config};

/// The first records of the pty mission (plans, commands, results).
fn pty_records() -> Vec<Record> {
    let m = pty_mission();
    let mut h = Harness::new(m.clone(), Box::new(Baseline), pty_weather(&m), sim_config());
    for _ in 0..3 {
        h.step();
    }
    assert!(h.journal.len() >= 4, "{:?}", h.journal);
    h.journal
}

/// Writes `records` as the fixture's journal; returns each record's offset.
fn write_journal(f: &Fixture, records: &[Record]) -> Vec<usize> {
    let (mut j, old) = Journal::open(&f.journal).unwrap();
    assert!(old.is_empty());
    let mut offsets = Vec::new();
    let mut at = MAGIC.len();
    for r in records {
        j.append(r).unwrap();
        offsets.push(at);
        at += encode_record(&f.journal, r).unwrap().len();
    }
    offsets
}

fn wait_log(f: &Fixture, needle: &str) {
    let log_path = f.log_path(f.runs);
    wait_for(needle, Duration::from_secs(30), || {
        std::fs::read_to_string(&log_path)
            .unwrap_or_default()
            .contains(needle)
    });
}

/// Starts the daemon (no agents) and expects it to refuse with exit status 1.
fn expect_refusal(f: &mut Fixture, args: &[String]) -> String {
    let mut d = f.daemon_with(args);
    let status = wait_exit(&mut d, Duration::from_secs(30));
    let log = f.log();
    assert_eq!(status.and_then(|s| s.code()), Some(1), "{log}");
    assert!(!log.contains("panicked"), "{log}");
    log
}

#[test]
fn a_torn_last_record_is_truncated_and_logged_with_offset_and_size() {
    let mut f = fixture();
    let records = pty_records();
    let (kept, last) = records.split_at(records.len() - 1);
    write_journal(&f, kept);
    let clean = std::fs::read(&f.journal).unwrap();
    let whole = encode_record(&f.journal, &last[0]).unwrap();
    // Cut inside the payload: the header is whole, the body is not.
    let torn = &whole[..RECORD_HEADER_LEN + (whole.len() - RECORD_HEADER_LEN) / 2];
    let mut bytes = clean.clone();
    bytes.extend_from_slice(torn);
    std::fs::write(&f.journal, &bytes).unwrap();

    let mut d = f.daemon();
    wait_log(&f, "resuming from the journal");
    d.kill().unwrap();
    let _ = d.wait();
    let log = f.log();
    assert!(log.contains("torn"), "{log}");
    assert!(log.contains(&format!("offset={}", clean.len())), "{log}");
    assert!(log.contains(&format!("bytes={}", torn.len())), "{log}");
    let after = std::fs::read(&f.journal).unwrap();
    assert_eq!(
        &after[..clean.len()],
        &clean[..],
        "the whole records are kept"
    );
    let (_, got) = Journal::open(&f.journal).unwrap();
    assert_eq!(&got[..kept.len()], kept);
}

#[test]
fn a_corrupt_record_in_the_middle_stops_the_start_and_keeps_the_file() {
    let mut f = fixture();
    let records = pty_records();
    let offsets = write_journal(&f, &records);
    let mut bytes = std::fs::read(&f.journal).unwrap();
    let off = offsets[1];
    bytes[off + RECORD_HEADER_LEN + 1] ^= 0x10;
    std::fs::write(&f.journal, &bytes).unwrap();

    let args = f.args();
    let log = expect_refusal(&mut f, &args);
    assert!(log.contains(&f.journal.display().to_string()), "{log}");
    assert!(log.contains(&format!("offset {off}")), "{log}");
    assert!(log.contains("--journal-truncate-corrupt"), "{log}");
    assert_eq!(std::fs::read(&f.journal).unwrap(), bytes, "file untouched");
}

#[test]
fn a_corrupt_complete_last_record_stops_the_start_and_keeps_the_file() {
    let mut f = fixture();
    let records = pty_records();
    let offsets = write_journal(&f, &records);
    let mut bytes = std::fs::read(&f.journal).unwrap();
    // Fully written (its length fits the file), then one bit flipped.
    let off = *offsets.last().unwrap();
    bytes[off + RECORD_HEADER_LEN + 1] ^= 0x01;
    std::fs::write(&f.journal, &bytes).unwrap();

    let args = f.args();
    let log = expect_refusal(&mut f, &args);
    assert!(log.contains(&f.journal.display().to_string()), "{log}");
    assert!(log.contains(&format!("offset {off}")), "{log}");
    assert_eq!(std::fs::read(&f.journal).unwrap(), bytes, "file untouched");
}

#[test]
fn journal_truncate_corrupt_drops_the_bad_record_and_what_follows() {
    let mut f = fixture();
    let records = pty_records();
    let offsets = write_journal(&f, &records);
    let mut bytes = std::fs::read(&f.journal).unwrap();
    let off = offsets[2];
    bytes[off + RECORD_HEADER_LEN + 1] ^= 0x10;
    std::fs::write(&f.journal, &bytes).unwrap();

    let mut args = f.args();
    args.push("--journal-truncate-corrupt".into());
    let mut d = f.daemon_with(&args);
    wait_log(&f, "resuming from the journal");
    d.kill().unwrap();
    let _ = d.wait();
    let log = f.log();
    assert!(log.contains(&format!("offset={off}")), "{log}");
    assert!(
        log.contains(&format!("bytes={}", bytes.len() - off)),
        "{log}"
    );
    assert!(log.contains("records=2"), "{log}");
    let after = std::fs::read(&f.journal).unwrap();
    assert_eq!(
        &after[..off],
        &bytes[..off],
        "the records before it are kept"
    );
    let (_, got) = Journal::open(&f.journal).unwrap();
    assert_eq!(&got[..2], &records[..2]);
}
