//! Round trips: every message type through encode → decode, by proptest and by
//! sample; oversize messages refused at encode time with the size they need.

use crate::support::common::*;
use proptest::prelude::*;
use shared_msgs::frame::{
    self, DATA_TAG_LEN, EncodeError, Header, MAX_FRAME_OVERHEAD, MAX_PAYLOAD, MIN_FRAME_OVERHEAD,
    Widths,
};
use shared_msgs::limits::{MAX_PATH_NODES, MAX_WIRE_FRAME};
use shared_msgs::{AgentId, Message, MessageTag, TrafficClass};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Every message either round-trips exactly (header and message) or, if
    /// its payload exceeds MAX_PAYLOAD, is refused with TooLarge — never truncated.
    #[test]
    fn every_message_round_trips_or_is_refused((header, msg) in arb_framed_message()) {
        let key = test_key();
        let mut out = [0u8; 2 * MAX_WIRE_FRAME];
        let payload = payload_len(&msg);
        match frame::encode(&key, &header, &msg, &mut out) {
            Ok(n) => {
                prop_assert!(payload <= MAX_PAYLOAD);
                prop_assert!(n <= MAX_WIRE_FRAME);
                prop_assert_eq!(n, frame::frame_len(&header, payload));
                prop_assert_eq!(out[n - 1], 0);
                prop_assert!(!out[..n - 1].contains(&0));
                let (h, m) = frame::decode(&key, &out[..n - 1]).unwrap();
                prop_assert_eq!(h, header);
                prop_assert_eq!(m, msg);
            }
            Err(EncodeError::TooLarge { needed, limit }) => {
                prop_assert!(payload > MAX_PAYLOAD);
                prop_assert_eq!(limit, MAX_WIRE_FRAME);
                prop_assert!(needed > MAX_WIRE_FRAME);
            }
            Err(e) => prop_assert!(false, "unexpected {e}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// `encode_raw` of an `encode_payload` body is byte-identical to `encode`,
    /// and `decode_payload` inverts `encode_payload`.
    #[test]
    fn raw_path_equals_encode((header, msg) in arb_framed_message()) {
        let key = test_key();
        let mut body = [0u8; MAX_PAYLOAD];
        let mut direct = [0u8; MAX_WIRE_FRAME];
        let mut raw = [0u8; MAX_WIRE_FRAME];
        match frame::encode_payload(&msg, &mut body) {
            Ok(n) => {
                prop_assert_eq!(frame::decode_payload(msg.tag(), &body[..n]), Ok(msg.clone()));
                let a = frame::encode(&key, &header, &msg, &mut direct).unwrap();
                let b = frame::encode_raw(&key, &header, &body[..n], &mut raw).unwrap();
                prop_assert_eq!(&direct[..a], &raw[..b]);
            }
            Err(e) => {
                prop_assert!(matches!(e, EncodeError::TooLarge { .. }), "{e}");
                prop_assert_eq!(frame::encode(&key, &header, &msg, &mut direct), Err(e));
            }
        }
    }
}

#[test]
fn largest_payload_fills_exactly_one_packet_and_one_more_byte_is_refused() {
    let key = test_key();
    let mut out = [0u8; 2 * MAX_WIRE_FRAME];
    let fits = Message::MacroAction(macro_action_of_payload(MAX_PAYLOAD).unwrap());
    let n = frame::encode(&key, &header_for(&fits, 1, 1), &fits, &mut out).unwrap();
    assert_eq!(n, MAX_WIRE_FRAME);
    assert_eq!(frame::decode(&key, &out[..n - 1]).unwrap().1, fits);
    // A payload that fits a frame but not the caller's buffer: the buffer is
    // named as the problem, not the frame.
    assert_eq!(
        frame::encode_payload(&fits, &mut [0u8; MAX_PAYLOAD - 1]),
        Err(EncodeError::BufferTooSmall {
            needed: MAX_PAYLOAD,
            got: MAX_PAYLOAD - 1
        })
    );
    let over = Message::MacroAction(macro_action_of_payload(MAX_PAYLOAD + 1).unwrap());
    let too_large = Err(EncodeError::TooLarge {
        needed: MAX_WIRE_FRAME + 1,
        limit: MAX_WIRE_FRAME,
    });
    assert_eq!(
        frame::encode(&key, &header_for(&over, 1, 1), &over, &mut out),
        too_large
    );
    // The raw path (a queued body) draws the same line at the same size.
    let mut body = [0u8; MAX_PAYLOAD];
    let len = frame::encode_payload(&fits, &mut body).unwrap();
    let header = header_for(&fits, 1, 1);
    assert_eq!(
        frame::encode_raw(&key, &header, &body[..len], &mut out),
        Ok(MAX_WIRE_FRAME)
    );
    assert_eq!(
        frame::encode_raw(&key, &header, &[1u8; MAX_PAYLOAD + 1], &mut out),
        too_large
    );
}

#[test]
fn oversize_macro_action_is_refused_at_encode_time_never_truncated() {
    let mut m = typical_macro_action();
    while m.path.len() < MAX_PATH_NODES {
        let last = m.path[m.path.len() - 1].clone();
        m.path.push(last).unwrap();
    }
    let msg = Message::MacroAction(m);
    // Above 254 unstuffed bytes COBS needs a second code byte (the sample
    // header is a largest one: every counter in full, a 10-byte bitmap).
    assert_eq!(
        frame::frame_len(&header_for(&msg, 1, 1), 0),
        MAX_FRAME_OVERHEAD
    );
    let needed = cobs::max_encoding_length(payload_len(&msg) + MAX_FRAME_OVERHEAD - 2) + 1;
    assert!(needed > payload_len(&msg) + MAX_FRAME_OVERHEAD);
    let mut out = [0xAAu8; 4 * MAX_WIRE_FRAME];
    let err = frame::encode(&test_key(), &header_for(&msg, 1, 1), &msg, &mut out).unwrap_err();
    assert_eq!(
        err,
        EncodeError::TooLarge {
            needed,
            limit: MAX_WIRE_FRAME
        }
    );
    assert!(err.to_string().contains(&needed.to_string()));
    assert!(out.iter().all(|b| *b == 0xAA), "nothing written");
    let mut body = [0u8; 1024];
    assert_eq!(frame::encode_payload(&msg, &mut body), Err(err));
    assert!(matches!(
        frame::encode_raw(
            &test_key(),
            &header_for(&msg, 1, 1),
            &[1u8; MAX_PAYLOAD + 1],
            &mut out
        ),
        Err(EncodeError::TooLarge { .. })
    ));
}

#[test]
fn tag_mismatch_and_small_buffers_are_refused() {
    let key = test_key();
    let msg = Message::Telemetry(typical_telemetry());
    let mut header = header_for(&msg, 1, 1);
    header.tag = MessageTag::Heartbeat;
    let mut out = [0u8; MAX_WIRE_FRAME];
    assert_eq!(
        frame::encode(&key, &header, &msg, &mut out),
        Err(EncodeError::TagMismatch {
            header: MessageTag::Heartbeat,
            message: MessageTag::Telemetry
        })
    );
    let header = header_for(&msg, 1, 1);
    let needed = frame::frame_len(&header, payload_len(&msg));
    assert_eq!(
        frame::encode(&key, &header, &msg, &mut out[..needed - 1]),
        Err(EncodeError::BufferTooSmall {
            needed,
            got: needed - 1
        })
    );
    assert_eq!(
        frame::encode(&key, &header, &msg, &mut out[..needed]),
        Ok(needed)
    );
    let mut tiny = [0u8; 4];
    assert_eq!(
        frame::encode_payload(&msg, &mut tiny),
        Err(EncodeError::BufferTooSmall {
            needed: payload_len(&msg),
            got: 4
        })
    );
}

#[test]
fn every_sample_round_trips_in_both_classes() {
    let key = test_key();
    for msg in sample_messages() {
        for class in [TrafficClass::Reliable, TrafficClass::Telemetry] {
            let mut h = header_for(&msg, 3, 9);
            h.class = class;
            let body = encode_body(&key, &h, &msg);
            assert_eq!(frame::decode(&key, &body), Ok((h, msg.clone())));
        }
    }
}

/// A data frame costs between MIN_FRAME_OVERHEAD (a telemetry frame with a
/// 1-byte seq, nothing to acknowledge) and MAX_FRAME_OVERHEAD (every counter
/// in full, a 10-byte bitmap) bytes besides its payload.
#[test]
fn frame_overhead_spans_the_documented_bounds() {
    let msg = Message::Telemetry(typical_telemetry());
    let largest = header_for(&msg, 3, 9);
    let least = Header {
        rseq: None,
        ack: None,
        widths: Widths::COMPACT,
        ..largest
    };
    for (header, overhead) in [(least, MIN_FRAME_OVERHEAD), (largest, MAX_FRAME_OVERHEAD)] {
        assert_eq!(frame::frame_len(&header, 0), overhead);
        let wire = encode_vec(&test_key(), &header, &msg).len();
        assert_eq!(wire, overhead + payload_len(&msg), "{header:?}");
    }
}

/// The ciphertext of a frame (unstuffed, between its header and its tag).
fn ciphertext(header: &Header, msg: &Message) -> Vec<u8> {
    let body = encode_body(&test_key(), header, msg);
    let mut raw = vec![0u8; body.len()];
    let n = cobs::decode(&body, &mut raw)
        .expect("valid cobs")
        .frame_size();
    raw[header.len()..n - DATA_TAG_LEN].to_vec()
}

/// The nonce binds the frame's seq, source and destination: the same message
/// under the same key encrypts differently when any of them changes (a
/// repeated nonce would repeat the keystream).
#[test]
fn the_same_message_encrypts_differently_per_seq_and_direction() {
    let msg = Message::Telemetry(typical_telemetry());
    let h = header_for(&msg, 3, 9);
    let same = ciphertext(&h, &msg);
    assert_eq!(ciphertext(&h, &msg), same, "sealing is deterministic");
    let changed = [
        Header {
            seq: h.seq + 1,
            ..h
        },
        Header {
            src: AgentId(7),
            ..h
        },
        Header {
            dst: AgentId(7),
            ..h
        },
    ];
    for other in changed {
        assert_ne!(ciphertext(&other, &msg), same, "{other:?}");
    }
}

#[test]
fn typical_messages_fit_with_room() {
    let ma = Message::MacroAction(typical_macro_action());
    let te = Message::Telemetry(typical_telemetry());
    assert!(payload_len(&ma) <= MAX_PAYLOAD, "{}", payload_len(&ma));
    assert!(payload_len(&te) <= MAX_PAYLOAD);
}
