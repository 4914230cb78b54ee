//! Encode+seal and open+decode time per frame for a typical MacroAction
//! (6-node path, 2 sense targets) and a Telemetry; prints the on-wire sizes,
//! the per-frame overhead, and `size_of` of the codec's key structs once.

// The integration tests' kit, of which this bench uses the samples and frame helpers only.
#[allow(dead_code)]
#[path = "../tests/it/support/common.rs"]
mod common;

use std::hint::black_box;

use common::*;
use criterion::{Criterion, criterion_group, criterion_main};
use shared_msgs::frame::{
    self, FRAME_OVERHEAD, HEADER_LEN, Header, LinkAccumulator, LinkKey, ReplayWindow,
};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::*;

fn report_sizes(cases: &[(&str, Message)]) {
    let key = test_key();
    eprintln!("--- shared_msgs codec: wire sizes ---");
    for (name, msg) in cases {
        let wire = encode_vec(&key, &header_for(msg, 1, 1), msg).len();
        eprintln!(
            "{name}: payload {} B, on wire {wire} B (overhead {} B)",
            payload_len(msg),
            wire - payload_len(msg)
        );
    }
    eprintln!(
        "per-frame overhead {FRAME_OVERHEAD} B = header {HEADER_LEN} + Poly1305 tag {} + CRC-32C {} + COBS 1 + delimiter 1 \
         (MAVLink v2: 12 B unsigned, 25 B signed)",
        frame::TAG_LEN,
        frame::CRC_LEN
    );
    eprintln!(
        "size_of: Header {}, Message {}, MacroAction {}, Telemetry {}, LinkKey {}, ReplayWindow {}, LinkAccumulator {}",
        size_of::<Header>(),
        size_of::<Message>(),
        size_of::<MacroAction>(),
        size_of::<Telemetry>(),
        size_of::<LinkKey>(),
        size_of::<ReplayWindow>(),
        size_of::<LinkAccumulator>()
    );
}

fn bench_codec(c: &mut Criterion) {
    let cases = [
        ("macro_action", Message::MacroAction(typical_macro_action())),
        ("telemetry", Message::Telemetry(typical_telemetry())),
    ];
    report_sizes(&cases);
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
    }
}

/// Where the time goes: the CRC and COBS alone on a frame-sized buffer.
fn bench_parts(c: &mut Criterion) {
    let buf: Vec<u8> = (0..frame::MAX_UNSTUFFED as u32)
        .map(|i| (i * 7 + 1) as u8)
        .collect();
    c.bench_function("parts/crc32c_238B", |b| {
        b.iter(|| frame::crc32c(black_box(&buf)))
    });
    let mut out = [0u8; MAX_WIRE_FRAME];
    c.bench_function("parts/cobs_encode_238B", |b| {
        b.iter(|| cobs::try_encode(black_box(&buf), &mut out))
    });
}

criterion_group!(benches, bench_codec, bench_parts);
criterion_main!(benches);
