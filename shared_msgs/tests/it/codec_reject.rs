//! Every damaged or hostile frame is rejected (never mis-decoded), with the
//! reason named: bit flips, truncations, splices, wrong key, downgraded
//! version, tampered header under re-done framing, arbitrary bytes. There is
//! no CRC: the AEAD tag covers every byte of the frame.

use std::collections::HashSet;
use std::sync::OnceLock;

use crate::support::common::*;
use proptest::prelude::*;
use shared_msgs::frame::{
    self, Acks, AeadKey, DATA_TAG_LEN, DecodeError, Expect, Field, Header, MAX_ENCODED,
    RejectCounts, RejectReason, Widths, WireHeader,
};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::*;

/// Every sample message plus one frame of exactly 240 bytes, framed (built once).
fn sample_frames() -> &'static [(Header, Message, Vec<u8>)] {
    static FRAMES: OnceLock<Vec<(Header, Message, Vec<u8>)>> = OnceLock::new();
    FRAMES.get_or_init(|| {
        let key = test_key();
        let largest =
            macro_action_of_payload(frame::MAX_PAYLOAD).expect("a frame of exactly 240 bytes");
        assert_eq!(frame::MAX_PAYLOAD + frame::MAX_FRAME_OVERHEAD, 240);
        sample_messages()
            .into_iter()
            .chain([Message::MacroAction(largest)])
            .enumerate()
            .map(|(i, m)| {
                let h = header_for(&m, 7, 100 + i as u32);
                let body = encode_body(&key, &h, &m);
                (h, m, body)
            })
            .collect()
    })
}

/// Unstuffs a frame body (test-side COBS decode via the cobs crate).
fn unstuff(body: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8; body.len()];
    let r = cobs::decode(body, &mut out).expect("valid cobs");
    out.truncate(r.frame_size());
    out
}

/// Bytes of the header of an unstuffed frame.
fn header_len(raw: &[u8]) -> usize {
    WireHeader::parse(raw).expect("valid header").len
}

/// Re-frames unstuffed bytes (valid COBS again), so only the header checks or
/// the AEAD can catch the change.
fn restuff(raw: Vec<u8>) -> Vec<u8> {
    let mut out = vec![0u8; cobs::max_encoding_length(raw.len())];
    let len = cobs::encode(&raw, &mut out);
    out.truncate(len);
    out
}

#[test]
fn samples_decode_intact() {
    let key = test_key();
    for (h, m, body) in sample_frames() {
        assert_eq!(frame::decode(&key, body), Ok((*h, m.clone())));
    }
}

#[test]
fn every_single_bit_flip_is_rejected() {
    let key = test_key();
    let mut counts = RejectCounts::new();
    let mut flips = 0u32;
    for (_, _, body) in sample_frames() {
        for i in 0..body.len() {
            for bit in 0..8 {
                let mut bad = body.clone();
                bad[i] ^= 1 << bit;
                match frame::decode(&key, &bad) {
                    Ok(got) => panic!("flip of byte {i} bit {bit} decoded as {got:?}"),
                    Err(e) => counts.record(e.reason()),
                }
                flips += 1;
            }
        }
    }
    assert_eq!(counts.total(), flips);
    // No CRC: noise that survives the framing and the header checks is
    // caught by the tag (one AEAD verify per noisy frame).
    assert!(counts.get(RejectReason::Auth) > 0, "{counts:?}");
    assert!(counts.get(RejectReason::Cobs) > 0, "{counts:?}");
}

/// The counter summary (what linkdump prints) lists exactly the reasons
/// recorded, in index order, with their counts.
#[test]
fn reject_counts_list_only_the_reasons_recorded() {
    let mut counts = RejectCounts::new();
    for r in [RejectReason::Auth, RejectReason::Cobs, RejectReason::Auth] {
        counts.record(r);
    }
    assert_eq!(
        counts.nonzero().collect::<Vec<_>>(),
        [(RejectReason::Cobs, 1), (RejectReason::Auth, 2)]
    );
    assert_eq!((counts.total(), counts.get(RejectReason::Replay)), (3, 0));
}

#[test]
fn flips_under_valid_framing_are_caught_by_the_header_checks_or_the_aead() {
    let key = test_key();
    for (_, _, body) in sample_frames() {
        let raw = unstuff(body);
        let header_len = header_len(&raw);
        for i in 0..raw.len() {
            for bit in 0..8 {
                let mut bad = raw.clone();
                bad[i] ^= 1 << bit;
                let err =
                    frame::decode(&key, &restuff(bad)).expect_err("tampered frame must not decode");
                if i >= header_len {
                    assert_eq!(err, DecodeError::Auth, "byte {i} bit {bit}");
                } else {
                    assert!(
                        matches!(
                            err,
                            DecodeError::Auth
                                | DecodeError::Version { .. }
                                | DecodeError::Flags { .. }
                                | DecodeError::UnknownTag(_)
                                | DecodeError::Varint { .. }
                                | DecodeError::Short { .. }
                        ),
                        "header byte {i} bit {bit}: {err:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn every_truncation_is_rejected() {
    let key = test_key();
    for (_, _, body) in sample_frames() {
        for cut in 0..body.len() {
            assert!(
                frame::decode(&key, &body[..cut]).is_err(),
                "prefix of {cut} bytes"
            );
            assert!(
                frame::decode(&key, &body[cut + 1..]).is_err(),
                "suffix from {}",
                cut + 1
            );
        }
    }
}

#[test]
fn every_splice_of_two_frames_is_rejected() {
    let key = test_key();
    let frames = sample_frames();
    for (_, _, a) in frames {
        for (_, _, b) in frames {
            if a == b {
                continue;
            }
            for cut in 1..a.len() {
                for cut_b in [1, cut, b.len() - 1] {
                    if cut_b >= b.len() {
                        continue;
                    }
                    let spliced = [&a[..cut], &b[cut_b..]].concat();
                    if spliced == *a || spliced == *b {
                        continue; // e.g. both frames start with the same COBS code byte
                    }
                    assert!(
                        frame::decode(&key, &spliced).is_err(),
                        "a[..{cut}] + b[{cut_b}..]"
                    );
                }
            }
        }
    }
}

#[test]
fn splice_of_unstuffed_parts_with_repaired_crc_fails_authentication() {
    // An attacker who knows the format takes frame A's header and frame B's
    // sealed payload: the header is the AEAD's associated data, so it fails.
    let key = test_key();
    let m = Message::Telemetry(typical_telemetry());
    let a = unstuff(&encode_body(&key, &header_for(&m, 7, 1), &m));
    let b = unstuff(&encode_body(&key, &header_for(&m, 7, 2), &m));
    let h = header_len(&a);
    assert_eq!(h, header_len(&b));
    let spliced = [&a[..h], &b[h..]].concat();
    assert_eq!(
        frame::decode(&key, &restuff(spliced)),
        Err(DecodeError::Auth)
    );
}

#[test]
fn wrong_key_is_auth_failure() {
    let mut other = test_key_bytes();
    other[31] ^= 0x80;
    let other = AeadKey::new(&other);
    for (_, _, body) in sample_frames() {
        assert_eq!(frame::decode(&other, body), Err(DecodeError::Auth));
    }
}

#[test]
fn downgraded_version_is_refused() {
    let key = test_key();
    let m = Message::Ack(Ack);
    for version in [0u8, frame::WIRE_VERSION.wrapping_add(1), 0xff] {
        let mut h = header_for(&m, 1, 1);
        h.version = version;
        // Properly sealed by a peer of another version: still refused, by version.
        let body = encode_body(&key, &h, &m);
        assert_eq!(
            frame::decode(&key, &body),
            Err(DecodeError::Version { got: version })
        );
        assert_eq!(
            DecodeError::Version { got: version }.reason(),
            RejectReason::Version
        );
    }
}

#[test]
fn invalid_flags_unknown_tags_and_bad_varints_are_refused() {
    let key = test_key();
    let m = Message::Ack(Ack);
    let raw = unstuff(&encode_body(&key, &header_for(&m, 1, 1), &m));
    // seq width code 3 is undefined.
    let mut flags = raw.clone();
    flags[1] |= 0x06;
    let got = flags[1];
    assert_eq!(
        frame::decode(&key, &restuff(flags)),
        Err(DecodeError::Flags { flags: got })
    );
    // A bitmap without an ack.
    let mut flags = raw.clone();
    flags[1] &= !0x60;
    let got = flags[1];
    assert_eq!(
        frame::decode(&key, &restuff(flags)),
        Err(DecodeError::Flags { flags: got })
    );
    // A reliable frame without rseq.
    let mut flags = raw.clone();
    flags[1] &= !0x19;
    let got = flags[1];
    assert_eq!(
        frame::decode(&key, &restuff(flags)),
        Err(DecodeError::Flags { flags: got })
    );
    let mut tag = raw.clone();
    tag[4] = 0x77;
    assert_eq!(
        frame::decode(&key, &restuff(tag)),
        Err(DecodeError::UnknownTag(0x77))
    );
    // Tag 0x0003 written in two bytes: not minimal.
    let mut tag = raw[..4].to_vec();
    tag.extend([0x83, 0x00]);
    tag.extend(&raw[5..]);
    assert_eq!(
        frame::decode(&key, &restuff(tag)),
        Err(DecodeError::Varint { field: Field::Tag })
    );
    assert_eq!(
        DecodeError::Varint { field: Field::Tag }.reason(),
        RejectReason::Varint
    );
}

#[test]
fn framing_errors_are_named() {
    let key = test_key();
    assert_eq!(frame::decode(&key, &[]), Err(DecodeError::Cobs));
    assert_eq!(frame::decode(&key, &[3, 1, 0, 1]), Err(DecodeError::Cobs));
    // A delimiter inside the bytes of one frame: refused whole, even when
    // what precedes it is a valid frame.
    let (_, _, body) = &sample_frames()[0];
    let glued = [&body[..], &[0], &body[..]].concat();
    assert_eq!(frame::decode(&key, &glued), Err(DecodeError::Cobs));
    assert_eq!(
        frame::decode(&key, &[body.as_slice(), &[0]].concat()),
        Err(DecodeError::Cobs)
    );
    assert_eq!(
        frame::decode(&key, &[1u8; MAX_ENCODED + 1]),
        Err(DecodeError::TooLong {
            len: MAX_ENCODED + 1
        })
    );
    // A frame is at most MAX_WIRE_FRAME bytes with its delimiter: one more
    // byte without it is too long, whatever it holds.
    assert_eq!(
        frame::decode(&key, &[1u8; MAX_WIRE_FRAME]),
        Err(DecodeError::TooLong {
            len: MAX_WIRE_FRAME
        })
    );
    // A valid header followed by less than a tag.
    let m = Message::Ack(Ack);
    let raw = unstuff(&encode_body(&key, &header_for(&m, 1, 1), &m));
    let cut = header_len(&raw) + DATA_TAG_LEN - 1;
    assert_eq!(
        frame::decode(&key, &restuff(raw[..cut].to_vec())),
        Err(DecodeError::Short { len: cut })
    );
    assert_eq!(
        frame::decode(&key, &restuff(raw[..3].to_vec())),
        Err(DecodeError::Short { len: 3 })
    );
}

/// The associated data binds the expanded counters: a receiver that expands
/// a truncated rseq or ack to another value than the sender's gets an Auth
/// failure, never a message under wrong counters.
#[test]
fn a_counter_expanded_to_another_value_fails_authentication() {
    let key = test_key();
    let m = Message::MacroAction(typical_macro_action());
    let sent = Header {
        rseq: Some(300),
        ack: Some(Acks { ack: 700, bits: 0 }),
        widths: Widths::COMPACT,
        ..header_for(&m, 7, 5)
    };
    let sealed = frame::parse(&encode_body(&key, &sent, &m)).expect("parses");
    let right = Expect {
        session: 7,
        seq: 5,
        rseq: 300,
        ack: 700,
    };
    assert_eq!(sealed.open_with(&key, &right), Ok((sent, m)));
    for wrong in [Expect { rseq: 0, ..right }, Expect { ack: 0, ..right }] {
        assert_eq!(
            sealed.open_with(&key, &wrong),
            Err(DecodeError::Auth),
            "{wrong:?}"
        );
    }
}

/// Every decode error has its own message, naming the value it carries.
#[test]
fn decode_errors_explain_themselves() {
    let cases = [
        (DecodeError::Cobs, ""),
        (DecodeError::TooLong { len: 321 }, "321"),
        (DecodeError::Short { len: 5 }, "5"),
        (
            DecodeError::Varint {
                field: Field::AckBits,
            },
            "AckBits",
        ),
        (DecodeError::Version { got: 9 }, "9"),
        (DecodeError::Flags { flags: 0x86 }, "0x86"),
        (DecodeError::UnknownTag(0x77), "0x0077"),
        (DecodeError::Auth, ""),
        (DecodeError::Payload, ""),
        (DecodeError::UnknownSession(0xdead_beef), "0xdeadbeef"),
    ];
    let texts: HashSet<String> = cases
        .iter()
        .map(|(e, value)| {
            let text = e.to_string();
            assert!(text.len() > 10 && text.contains(value), "{e:?}: {text:?}");
            text
        })
        .collect();
    assert_eq!(texts.len(), cases.len(), "{texts:?}");
}

/// Every rejection reason has its own stable snake_case name, which `Display`
/// prints (logs and linkdump's summary show these).
#[test]
fn reject_reasons_have_distinct_stable_names() {
    let names: HashSet<&str> = RejectReason::ALL.iter().map(|r| r.as_str()).collect();
    assert_eq!(names.len(), RejectReason::COUNT, "{names:?}");
    for r in RejectReason::ALL {
        let name = r.to_string();
        assert_eq!(name, r.as_str());
        assert!(
            name.bytes().all(|b| b.is_ascii_lowercase() || b == b'_'),
            "{name}"
        );
    }
    assert_eq!(RejectReason::StaleSession.as_str(), "stale_session");
    assert_eq!(RejectReason::Auth.as_str(), "auth");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2048))]

    #[test]
    fn arbitrary_bytes_never_panic_and_never_decode(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let key = test_key();
        // Random bytes pass the header checks and a 64-bit tag with negligible probability.
        prop_assert!(frame::decode(&key, &bytes).is_err());
    }

    #[test]
    fn random_corruption_of_a_valid_frame_is_rejected(
        idx in any::<prop::sample::Index>(),
        xor in 1u8..=255,
        which in 0usize..9,
    ) {
        let key = test_key();
        let frames = sample_frames();
        let (_, _, body) = &frames[which % frames.len()];
        let mut bad = body.clone();
        let i = idx.index(bad.len());
        bad[i] ^= xor;
        prop_assert!(frame::decode(&key, &bad).is_err());
    }
}
