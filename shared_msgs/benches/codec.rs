//! Encode+seal and open+decode time per frame for a typical MacroAction
//! (6-node path, 2 sense targets) and a Telemetry, and what a corrupted frame
//! costs to reject (one AEAD verify: there is no CRC) next to the CRC-32C of
//! protocol version 2; prints the wire size of every message, the per-frame
//! overhead, and `size_of` of the codec's key structs once.

// The integration tests' kit, of which this bench uses the samples and frame helpers only.
#[allow(dead_code)]
#[path = "../tests/it/support/common.rs"]
mod common;

use std::hint::black_box;

use common::*;
use criterion::{Criterion, criterion_group, criterion_main};
use shared_msgs::frame::{
    self, Acks, DATA_TAG_LEN, Header, LinkAccumulator, LinkKey, ReplayWindow, Widths,
};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::msg::{HandshakeInit, HandshakeRequest, HandshakeResponse};
use shared_msgs::*;

/// A data frame's header as a session in steady state sends it: 1-byte seq
/// and rseq; `acks` = a cumulative ack and a one-byte bitmap riding along.
fn steady_header(msg: &Message, acks: bool) -> Header {
    let reliable = msg.class() == TrafficClass::Reliable;
    Header {
        version: frame::WIRE_VERSION,
        src: AgentId::BASE,
        dst: AgentId(1),
        class: msg.class(),
        tag: msg.tag(),
        session: 0x5eed,
        seq: 1_000,
        rseq: reliable.then_some(77),
        ack: acks.then_some(Acks {
            ack: 40,
            bits: 0b101,
        }),
        widths: Widths::COMPACT,
    }
}

fn every_message() -> Vec<Message> {
    let mut all = sample_messages();
    all.push(Message::HandshakeInit(HandshakeInit {
        nonce: [7; 16],
        boot: 12,
    }));
    all.push(Message::HandshakeResponse(HandshakeResponse {
        init_nonce: [7; 16],
        nonce: [9; 16],
    }));
    all.push(Message::HandshakeRequest(HandshakeRequest {
        session: 0x5e,
        seq: 0x1234,
    }));
    all
}

fn report_sizes() {
    let key = test_key();
    let mac = LinkKey::new(test_key_bytes()).handshake_key();
    eprintln!("--- shared_msgs codec: wire sizes (steady state: 1-byte seq and rseq) ---");
    eprintln!("message            payload  wire  overhead  wire+acks  overhead+acks");
    for msg in every_message() {
        let mut out = [0u8; MAX_WIRE_FRAME];
        let size = |acks: bool, out: &mut [u8]| {
            let h = steady_header(&msg, acks && !msg.tag().is_handshake());
            if msg.tag().is_handshake() {
                frame::encode(&mac, &h, &msg, out)
            } else {
                frame::encode(&key, &h, &msg, out)
            }
            .expect("sample encodes")
        };
        let (plain, with_acks) = (size(false, &mut out), size(true, &mut out));
        let p = payload_len(&msg);
        eprintln!(
            "{:<18} {p:>7}  {plain:>4}  {:>8}  {with_acks:>9}  {:>13}",
            format!("{:?}", msg.tag()),
            plain - p,
            with_acks - p
        );
    }
    eprintln!(
        "per data frame: header {}..={} B + AES-256-CCM tag {DATA_TAG_LEN} + COBS 1 + delimiter 1 \
         = {}..={} B (MAVLink v2: 12 B unsigned, 25 B signed with a 48-bit signature)",
        frame::MIN_FRAME_OVERHEAD - frame::FRAME_TRAILER,
        frame::MAX_HEADER_LEN,
        frame::MIN_FRAME_OVERHEAD,
        frame::MAX_FRAME_OVERHEAD
    );
    eprintln!(
        "size_of: Header {}, Message {}, MacroAction {}, Telemetry {}, LinkKey {}, AeadKey {}, ReplayWindow {}, LinkAccumulator {}",
        size_of::<Header>(),
        size_of::<Message>(),
        size_of::<MacroAction>(),
        size_of::<Telemetry>(),
        size_of::<LinkKey>(),
        size_of::<frame::AeadKey>(),
        size_of::<ReplayWindow>(),
        size_of::<LinkAccumulator>()
    );
}

fn bench_codec(c: &mut Criterion) {
    let cases = [
        ("macro_action", Message::MacroAction(typical_macro_action())),
        ("telemetry", Message::Telemetry(typical_telemetry())),
    ];
    report_sizes();
    let key = test_key();
    for (name, msg) in &cases {
        let header = header_for(msg, 1, 1);
        let mut out = [0u8; MAX_WIRE_FRAME];
        c.bench_function(&format!("encode_seal/{name}"), |b| {
            b.iter(|| frame::encode(&key, black_box(&header), black_box(msg), &mut out))
        });
        let body = encode_body(&key, &header, msg);
        c.bench_function(&format!("open_decode/{name}"), |b| {
            b.iter(|| frame::decode(&key, black_box(&body)))
        });
        // Line noise in the ciphertext: framing and header pass, the tag does not.
        let mut noisy = body.clone();
        let last = noisy.len() - 3;
        noisy[last] ^= 0x10;
        assert_eq!(
            frame::decode(&key, &noisy),
            Err(frame::DecodeError::Auth),
            "a corrupted frame is rejected by the tag"
        );
        c.bench_function(&format!("reject_corrupted/{name}"), |b| {
            b.iter(|| frame::decode(&key, black_box(&noisy)))
        });
    }
}

/// Where the time goes: the CRC-32C of protocol version 2 and COBS alone on a
/// frame-sized buffer.
fn bench_parts(c: &mut Criterion) {
    let buf: Vec<u8> = (0..frame::MAX_UNSTUFFED as u32)
        .map(|i| (i * 7 + 1) as u8)
        .collect();
    let crc32c = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);
    c.bench_function("parts/crc32c_238B", |b| {
        b.iter(|| crc32c.checksum(black_box(&buf)))
    });
    let mut out = [0u8; MAX_WIRE_FRAME];
    c.bench_function("parts/cobs_encode_238B", |b| {
        b.iter(|| cobs::try_encode(black_box(&buf), &mut out))
    });
}

criterion_group!(benches, bench_codec, bench_parts);
criterion_main!(benches);
