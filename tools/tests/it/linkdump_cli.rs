//! Runs the `linkdump` binary on captures built with the real encoder: a
//! handshake, then valid frames of its session, garbage, a corrupted frame, a
//! frame under another key; and its errors for missing, short or invalid keys
//! and unreadable captures.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};

use shared_msgs::frame::{self, Acks, AeadKey, FrameAuth, Header, LinkKey, WIRE_VERSION, Widths};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::*;

const KEY_HEX: &str = "0f1e2d3c4b5a69788796a5b4c3d2e1f000112233445566778899aabbccddeeff";

fn key() -> LinkKey {
    LinkKey::from_hex(KEY_HEX).unwrap()
}

const NI: [u8; 16] = [0x11; 16];
const NR: [u8; 16] = [0x22; 16];

/// The session keys the handshake of [`capture`] derives.
fn session() -> frame::SessionSecrets {
    key().session_keys(AgentId(3), AgentId::BASE, &NI, &NR)
}

fn handshake_frame(src: AgentId, dst: AgentId, msg: &Message) -> Vec<u8> {
    let header = Header {
        version: WIRE_VERSION,
        src,
        dst,
        class: msg.class(),
        tag: msg.tag(),
        session: 0,
        seq: 0,
        rseq: None,
        ack: None,
        widths: Widths::COMPACT,
    };
    let mut out = [0u8; MAX_WIRE_FRAME];
    let n = frame::encode(&key().handshake_key(), &header, msg, &mut out).unwrap();
    out[..n].to_vec()
}

/// A data frame as a session sends it: 1-byte seq and rseq, a 1-byte ack
/// (linkdump expands them around the stream it has followed).
fn framed<'k>(key: impl Into<FrameAuth<'k>>, seq: u32, msg: &Message) -> Vec<u8> {
    let header = Header {
        version: WIRE_VERSION,
        src: AgentId(3),
        dst: AgentId::BASE,
        class: msg.class(),
        tag: msg.tag(),
        session: session().id,
        seq,
        rseq: Some(seq + 100),
        ack: Some(Acks {
            ack: 4,
            bits: 0b101,
        }),
        widths: Widths {
            seq: frame::Width::U8,
            rseq: if seq == 1 {
                frame::Width::U32
            } else {
                frame::Width::U8
            },
            ack: frame::Width::U8,
        },
    };
    let mut out = [0u8; MAX_WIRE_FRAME];
    let n = frame::encode(key, &header, msg, &mut out).unwrap();
    out[..n].to_vec()
}

fn telemetry(i: u8) -> Message {
    Message::Telemetry(Telemetry {
        pos: Enu::new(f32::from(i), 2.5),
        heading: 0.5,
        speed_mps: 1.0,
        primitive: PrimitiveKind::Navigate,
        command: Some(CommandId(11)),
        path_index: i,
        health: EstimatorHealth::Ok,
    })
}

/// A handshake, 3 good frames, garbage, 1 corrupted frame, 1 frame under another key.
fn capture() -> Vec<u8> {
    let s = session();
    let k = &s.initiator_to_responder;
    let mut c = handshake_frame(
        AgentId(3),
        AgentId::BASE,
        &Message::HandshakeInit(HandshakeInit { nonce: NI, boot: 1 }),
    );
    c.extend(handshake_frame(
        AgentId::BASE,
        AgentId(3),
        &Message::HandshakeResponse(HandshakeResponse {
            init_nonce: NI,
            nonce: NR,
        }),
    ));
    c.extend(framed(k, 1, &telemetry(1)));
    c.extend([0x13, 0x37, 0xca, 0xfe, 0x00]);
    c.extend(framed(
        k,
        2,
        &Message::Interrupt(Interrupt {
            epoch: Epoch(5),
            command: CommandId(11),
        }),
    ));
    let mut bad = framed(k, 3, &telemetry(3));
    bad[10] ^= 0x04;
    c.extend(bad);
    c.extend(framed(&AeadKey::new(&[9; 32]), 4, &telemetry(4)));
    c.extend(framed(k, 5, &telemetry(5)));
    c
}

fn linkdump(args: &[&str], stdin: Option<&[u8]>) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_linkdump"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut pipe = child.stdin.take().unwrap();
    pipe.write_all(stdin.unwrap_or_default()).unwrap();
    drop(pipe);
    child.wait_with_output().unwrap()
}

/// Writes a file readable by its owner only (as key files must be).
fn write(dir: &Path, name: &str, bytes: &[u8]) -> String {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
    p.to_str().unwrap().to_string()
}

/// A key file as it must be kept: readable by its owner only.
fn write_key(dir: &Path, name: &str, bytes: &[u8]) -> String {
    let p = write(dir, name, bytes);
    chmod(&p, 0o600);
    p
}

fn chmod(path: &str, mode: u32) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode)).unwrap();
}

fn check_dump(out: &Output) {
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}"); // shown with --nocapture
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ok_lines: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains(" ok ") && !l.contains("Handshake"))
        .collect();
    assert_eq!(ok_lines.len(), 3, "{stdout}");
    let handshakes = stdout
        .lines()
        .filter(|l| l.contains(" ok ") && l.contains("Handshake"));
    assert_eq!(handshakes.count(), 2, "{stdout}");
    assert!(
        ok_lines[0].contains(&format!(
            "3->0 session={} seq=1 rseq=101 ack=4",
            session().id
        )) && ok_lines[0].contains("Telemetry"),
        "{stdout}"
    );
    assert!(
        ok_lines[1].contains("seq=2")
            && ok_lines[1].contains("Interrupt(Interrupt { epoch: Epoch(5)")
    );
    assert!(ok_lines[2].contains("seq=5"));
    assert!(stdout.contains("accepted: 5"), "{stdout}");
    // garbage → cobs; corrupted byte and other key → auth (no CRC: the tag
    // catches corruption).
    let rejected = stdout.lines().find(|l| l.starts_with("rejected:")).unwrap();
    assert_eq!(rejected, "rejected: 3 cobs=1 auth=2");
}

#[test]
fn dumps_a_raw_capture_file() {
    let dir = tempfile::tempdir().unwrap();
    let key = write_key(dir.path(), "link.key", format!("{KEY_HEX}\n").as_bytes());
    let cap = write(dir.path(), "cap.bin", &capture());
    check_dump(&linkdump(&["--key", &key, &cap], None));
}

#[test]
fn dumps_hex_on_stdin_with_a_raw_key_file() {
    let dir = tempfile::tempdir().unwrap();
    let key = write_key(dir.path(), "link.key", key().expose_secret());
    let hex_text: String = capture()
        .chunks(16)
        .map(|c| hex::encode(c) + "\n")
        .collect();
    check_dump(&linkdump(&["--key", &key], Some(hex_text.as_bytes())));
    check_dump(&linkdump(&["--key", &key, "-"], Some(&capture())));
}

#[test]
/// Under another key the handshake fails authentication, so no session key
/// is known and every data frame is refused as of an unknown session.
fn wrong_key_rejects_the_handshake_by_auth_and_so_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let key = write_key(dir.path(), "other.key", &[0x55; 32]);
    let cap = write(dir.path(), "cap.bin", &capture());
    let out = linkdump(&["--key", &key, &cap], None);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(stdout.contains("accepted: 0"), "{stdout}");
    let rejected = stdout.lines().find(|l| l.starts_with("rejected:")).unwrap();
    // The corrupted frame too: without a CRC it is only known to be bad once
    // a key opens it, and no key is known.
    assert_eq!(rejected, "rejected: 8 cobs=1 auth=2 stale_session=5");
}

fn assert_fails(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "should fail: {stderr}");
    assert!(stderr.contains(needle), "expected {needle:?} in {stderr}");
}

#[test]
fn clear_errors_for_bad_keys_and_captures() {
    let dir = tempfile::tempdir().unwrap();
    let cap = write(dir.path(), "cap.bin", &capture());
    let missing = dir.path().join("nope.key");
    assert_fails(
        &linkdump(&["--key", missing.to_str().unwrap(), &cap], None),
        "link key file",
    );
    assert_fails(
        &linkdump(&["--key", missing.to_str().unwrap(), &cap], None),
        "nope.key",
    );
    let short = write_key(dir.path(), "short.key", &KEY_HEX.as_bytes()[..40]);
    assert_fails(&linkdump(&["--key", &short, &cap], None), "64 hex digits");
    // 31 hex digits + newline is 32 bytes: must not be mistaken for a raw key.
    let sneaky = write_key(
        dir.path(),
        "sneaky.key",
        format!("{}\n", &KEY_HEX[..31]).as_bytes(),
    );
    assert_fails(&linkdump(&["--key", &sneaky, &cap], None), "64 hex digits");
    let bad = write_key(dir.path(), "bad.key", KEY_HEX.replace('f', "z").as_bytes());
    let out = linkdump(&["--key", &bad, &cap], None);
    assert_fails(&out, "position 1 is not a hex digit");
    // The error shows positions and lengths only, never the file's content.
    let stderr = String::from_utf8_lossy(&out.stderr);
    for w in KEY_HEX.replace('f', "z").as_bytes().windows(4) {
        let w = std::str::from_utf8(w).unwrap();
        assert!(!stderr.contains(w), "`{w}` of the key in {stderr}");
    }
    let raw_short = write_key(dir.path(), "raw.key", &[0xee; 20]);
    assert_fails(
        &linkdump(&["--key", &raw_short, &cap], None),
        "32 raw bytes",
    );
    let good = write_key(dir.path(), "good.key", KEY_HEX.as_bytes());
    let no_cap = dir.path().join("missing.bin");
    assert_fails(
        &linkdump(&["--key", &good, no_cap.to_str().unwrap()], None),
        "cannot read capture",
    );
    assert_fails(&linkdump(&[&cap], None), "--key");
}

#[test]
fn a_key_file_others_may_read_is_refused_without_quoting_it() {
    let dir = tempfile::tempdir().unwrap();
    let cap = write(dir.path(), "cap.bin", &capture());
    let key = write_key(dir.path(), "link.key", KEY_HEX.as_bytes());
    chmod(&key, 0o644);
    let out = linkdump(&["--key", &key, &cap], None);
    assert_fails(&out, "0644");
    assert_fails(&out, "link.key");
    let zs = write_key(
        dir.path(),
        "zs.key",
        format!("{}zzzz", &KEY_HEX[..60]).as_bytes(),
    );
    let out = linkdump(&["--key", &zs, &cap], None);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains(&KEY_HEX[..8]), "{stderr}");
}

#[test]
fn an_oversized_key_file_is_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let cap = write(dir.path(), "cap.bin", &capture());
    let padded = format!("{}{KEY_HEX}", " ".repeat(5000));
    let key = write_key(dir.path(), "padded.key", padded.as_bytes());
    assert_fails(&linkdump(&["--key", &key, &cap], None), "padded.key");
}
