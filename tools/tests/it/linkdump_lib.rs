//! `tools::linkdump` as a library: hex auto-detection, overflow and trailing
//! bytes in the summary.

use shared_msgs::frame::{LinkKey, RejectReason};
use tools::linkdump::{LinkdumpError, dump, hex_text, read_capture_capped};

#[test]
fn hex_text_is_detected_only_when_unambiguous() {
    assert_eq!(hex_text(b"00 ff\n1a"), Some(vec![0x00, 0xff, 0x1a]));
    assert_eq!(hex_text(b"abc"), None, "odd digit count is raw");
    assert_eq!(hex_text(b"\x00\x01"), None, "binary is raw");
    assert_eq!(hex_text(b"  \n"), None, "no digits is raw");
}

#[test]
fn overlong_garbage_is_counted_as_overflow_and_unfinished_tail_reported() {
    let mut stream = vec![0x41u8; 600];
    stream.push(0);
    stream.extend_from_slice(&[1, 2, 3]);
    let mut out = Vec::new();
    let summary = dump(&LinkKey::new([1; 32]), &stream, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    assert_eq!(summary.accepted, 0);
    assert_eq!(summary.rejected.get(RejectReason::Overflow), 1, "{text}");
    assert_eq!(summary.rejected.total(), 1, "{text}");
    assert_eq!(summary.trailing, 3);
    assert!(text.contains("rejected: 1 overflow=1"), "{text}");
    assert!(text.contains("trailing: 3 bytes"), "{text}");
}

#[test]
fn a_capture_over_the_cap_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cap.bin");
    std::fs::write(&p, [0u8; 65]).unwrap();
    assert_eq!(read_capture_capped(Some(&p), 65).unwrap().len(), 65);
    let err = read_capture_capped(Some(&p), 64).unwrap_err();
    assert!(matches!(err, LinkdumpError::CaptureRead(_)), "{err}");
    let text = err.to_string();
    assert!(text.contains("cap.bin") && text.contains("limit"), "{text}");
}
