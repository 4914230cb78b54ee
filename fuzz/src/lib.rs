//! Fuzz harnesses for Outrider's untrusted-input surfaces: the radio frame
//! codec and link session, the GPS NMEA front end, the simulator sensor
//! protocol, the graph/mission/config loaders, firmware images, the journal
//! and operator command lines.
//!
//! Each target is one `pub fn NAME(data: &[u8])` here (the link session,
//! which plays the handshake by hand, has its own module, [`session`]). The
//! libFuzzer entry points in `fuzz_targets/` only call these functions, and
//! the corpus replay test (`tests/replay.rs`) calls the very same functions
//! through [`TARGETS`], so CI needs neither cargo-fuzz nor a nightly compiler.
//!
//! Beyond "never panics", each harness checks a few cheap invariants:
//! encoder/decoder round trips where an encoder exists, and that loaders
//! never accept something they could not accept again once written back.
//!
//! Checks that currently fail because of a known, reported bug go through
//! [`known_bug`]: fuzzing skips them (so a run is not stopped at the same
//! crash over and over) and the replay test turns them on ([`set_strict`])
//! to confirm that the reproducers in `regressions/` still reproduce.

pub mod input;
pub mod session;

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

use shared_msgs::frame::{
    self, Acks, AeadKey, Expect, FrameAccumulator, FrameAuth, Header, LinkAccumulator, LinkKey,
    MacKey, Width, Widths,
};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::{AgentId, MessageTag, TrafficClass};

use input::Input;

/// A harness: one fuzz input in, panics on a violated invariant.
pub type Target = fn(&[u8]);

/// Every target by name, for the replay test and the seed generator.
pub const TARGETS: &[(&str, Target)] = &[
    ("frame_decode", frame_decode),
    ("session", session),
    ("nmea", nmea),
    ("simproto", simproto),
    ("geojson", geojson),
    ("ctp", ctp),
    ("mission", mission),
    ("agent_config", agent_config),
    ("fwimage", fwimage),
    ("journal", journal),
    ("operator", operator),
];

/// The link key of the `session` target (its handshake MAC key and session
/// keys are derived from it).
pub const FUZZ_KEY: LinkKey = LinkKey::new([0x42; 32]);

/// The data-frame (AEAD) key `frame_decode` seals and opens frames with.
pub fn data_key() -> &'static AeadKey {
    static KEY: OnceLock<AeadKey> = OnceLock::new();
    KEY.get_or_init(|| AeadKey::new(&[0x42; 32]))
}

/// The handshake-frame (MAC) key of [`FUZZ_KEY`].
pub fn mac_key() -> &'static MacKey {
    static KEY: OnceLock<MacKey> = OnceLock::new();
    KEY.get_or_init(|| FUZZ_KEY.handshake_key())
}

/// The key a frame with `tag` is sealed with: the MAC for handshake messages,
/// the AEAD for everything else.
pub fn auth_for(tag: MessageTag) -> FrameAuth<'static> {
    if tag.is_handshake() {
        FrameAuth::Mac(mac_key())
    } else {
        FrameAuth::Aead(data_key())
    }
}

/// Seed of the Ed25519 key the `fwimage` harness signs and verifies with.
pub const FWIMAGE_KEY_SEED: [u8; 32] = [7; 32];

static STRICT: AtomicBool = AtomicBool::new(false);

/// Turns the checks of known bugs on (the replay of `regressions/`) or off.
pub fn set_strict(on: bool) {
    STRICT.store(on, Ordering::SeqCst);
}

fn strict() -> bool {
    static FROM_ENV: OnceLock<bool> = OnceLock::new();
    STRICT.load(Ordering::SeqCst)
        || *FROM_ENV
            .get_or_init(|| std::env::var_os("OUTRIDER_FUZZ_STRICT").is_some_and(|v| v == "1"))
}

/// A check that fails today because of the reported bug `name`: panics only in
/// strict mode (replay, or `OUTRIDER_FUZZ_STRICT=1`).
pub fn known_bug(name: &str, violated: bool, detail: impl FnOnce() -> String) {
    if violated && strict() {
        panic!("known bug `{name}`: {}", detail());
    }
}

// ---------------------------------------------------------------- frame_decode

/// `shared_msgs::frame`: byte 0 picks a mode.
/// - 0: the rest is a received byte stream: `decode` on it whole, and on every
///   frame the link accumulator (and a tiny one) split out of it.
/// - 1: a header and a body chosen by the input are sealed with `encode_raw`;
///   the frame must decode back to the same header (or fail only on the body),
///   re-encode identically, and no single bit flip of it may decode.
/// - 2: `decode_payload` of a body for a chosen tag; the re-encoding must be a
///   fixed point and seal into a frame that decodes.
pub fn frame_decode(data: &[u8]) {
    let mut inp = Input::new(data);
    match inp.u8() % 3 {
        0 => frame_stream(inp.rest()),
        1 => frame_sealed(&mut inp),
        _ => {
            let tag = tag_of(inp.u8());
            payload_round_trip(tag, inp.rest());
        }
    }
}

fn tag_of(b: u8) -> MessageTag {
    MessageTag::ALL[usize::from(b) % MessageTag::ALL.len()]
}

fn frame_stream(bytes: &[u8]) {
    let _ = frame::decode(data_key(), bytes);
    let _ = frame::decode(mac_key(), bytes);
    let mut link = LinkAccumulator::new();
    let mut frames = 0usize;
    link.feed(bytes, |f| {
        assert!(!f.is_empty() && f.len() <= MAX_WIRE_FRAME && !f.contains(&0));
        frames += 1;
        if let Ok(sealed) = frame::parse(f) {
            let _ = sealed.open(auth_for(sealed.wire().tag));
        }
    });
    assert!(link.pending() <= MAX_WIRE_FRAME);
    assert!(frames <= bytes.iter().filter(|&&b| b == 0).count());
    let mut tiny = FrameAccumulator::<8>::new();
    tiny.feed(bytes, |f| {
        assert!(!f.is_empty() && f.len() <= 8 && !f.contains(&0))
    });
    assert!(tiny.pending() <= 8);
}

fn width_of(b: u8) -> Width {
    match b % 3 {
        0 => Width::U8,
        1 => Width::U16,
        _ => Width::U32,
    }
}

/// A header from the input: any counters, optional fields and widths (a
/// reliable frame always has its rseq; an absent field's width is U32, as
/// decoding gives it back; a handshake frame has no session).
fn header_from(inp: &mut Input<'_>) -> Header {
    let version = inp.u8();
    let class_byte = inp.u8();
    let src = AgentId(inp.u8());
    let dst = AgentId(inp.u8());
    let tag = tag_of(inp.u8());
    let session = inp.u32();
    let seq = inp.u32();
    let ack = inp.u32();
    let ack_bits = inp.u64();
    let rseq = inp.u32();
    let widths = inp.u8();
    let class = if class_byte & 1 == 0 {
        TrafficClass::Reliable
    } else {
        TrafficClass::Telemetry
    };
    let rseq = (class == TrafficClass::Reliable || class_byte & 2 != 0).then_some(rseq);
    let ack = (class_byte & 4 != 0).then_some(Acks {
        ack,
        bits: ack_bits,
    });
    Header {
        version,
        src,
        dst,
        class,
        tag,
        session: if tag.is_handshake() { 0 } else { session },
        seq,
        rseq,
        ack,
        widths: Widths {
            seq: width_of(widths),
            rseq: if rseq.is_some() {
                width_of(widths / 3)
            } else {
                Width::U32
            },
            ack: if ack.is_some() {
                width_of(widths / 9)
            } else {
                Width::U32
            },
        },
    }
}

/// What a receiver that knows the stream exactly expects of `h`: expanding
/// around a counter's own value always gives it back.
fn expect_of(h: &Header) -> Expect {
    Expect {
        session: h.session,
        seq: h.seq,
        rseq: h.rseq.unwrap_or(0),
        ack: h.ack.map_or(0, |a| a.ack),
    }
}

/// `parse` then `open_with` around `expect`.
fn decode_with<'k>(
    auth: impl Into<FrameAuth<'k>>,
    cobs: &[u8],
    expect: &Expect,
) -> Result<(Header, shared_msgs::Message), frame::DecodeError> {
    frame::parse(cobs)?.open_with(auth.into(), expect)
}

fn frame_sealed(inp: &mut Input<'_>) {
    let header = header_from(inp);
    let expect = expect_of(&header);
    let flip = inp.u16();
    let body = inp.rest();
    let body = &body[..body.len().min(frame::MAX_PAYLOAD)];
    let mut wire = [0u8; MAX_WIRE_FRAME];
    // Handshake messages are MAC'd, everything else sealed by the AEAD; a
    // frame never opens under the other kind of key.
    let auth = auth_for(header.tag);
    let other = match auth {
        FrameAuth::Mac(_) => FrameAuth::Aead(data_key()),
        FrameAuth::Aead(_) => FrameAuth::Mac(mac_key()),
    };
    let n = frame::encode_raw(auth, &header, body, &mut wire)
        .expect("a body of at most MAX_PAYLOAD bytes always fits one frame");
    assert!((frame::MIN_FRAME_OVERHEAD..=MAX_WIRE_FRAME).contains(&n));
    assert_eq!(wire[n - 1], 0);
    let cobs = &wire[..n - 1];
    assert!(!cobs.contains(&0));

    // The stream splitter finds the frame behind arbitrary garbage.
    let mut acc = LinkAccumulator::new();
    let mut found = Vec::new();
    acc.feed(b"\x13\x37garbage\x00", |_| {});
    acc.feed(&wire[..n], |f| found.push(f.to_vec()));
    assert_eq!(found, vec![cobs.to_vec()]);

    if header.version == frame::WIRE_VERSION {
        let sealed = frame::parse(cobs).expect("a sealed frame parses");
        assert_eq!(sealed.wire().expand(&expect), header);
        assert_eq!(
            sealed.open_with(other, &expect).err(),
            Some(frame::DecodeError::Auth),
            "a frame opened under the other kind of key"
        );
    }
    match decode_with(auth, cobs, &expect) {
        Ok((h, msg)) => {
            assert_eq!(h, header, "the header must survive a round trip");
            assert_eq!(msg.tag(), header.tag);
            let canonical = encode_body(&msg);
            // Re-encoding the decoded message gives the same frame whenever
            // the body was in canonical form (postcard accepts overlong varints).
            let mut again = [0u8; MAX_WIRE_FRAME];
            let m = frame::encode(auth, &h, &msg, &mut again).expect("re-encode");
            if canonical == body {
                assert_eq!(&again[..m], &wire[..n], "encode(decode(frame)) != frame");
            }
            payload_round_trip(header.tag, &canonical);
        }
        Err(e) => {
            if header.version == frame::WIRE_VERSION {
                assert_eq!(
                    e,
                    frame::DecodeError::Payload,
                    "a well-formed sealed frame may only fail on its body"
                );
            } else {
                assert!(matches!(e, frame::DecodeError::Version { .. }), "{e:?}");
            }
        }
    }

    // No single bit flip of a sealed frame decodes.
    if flip != u16::MAX {
        let bit = usize::from(flip) % (cobs.len() * 8);
        let mut bad = cobs.to_vec();
        bad[bit / 8] ^= 1 << (bit % 8);
        assert!(
            decode_with(auth, &bad, &expect).is_err(),
            "a frame with bit {bit} flipped decoded"
        );
    }
}

/// The canonical body of a decoded message; `None` when it exceeds one frame
/// (possible only for bodies longer than `MAX_PAYLOAD` to begin with).
fn try_encode_body(msg: &shared_msgs::Message) -> Option<Vec<u8>> {
    let mut buf = [0u8; MAX_WIRE_FRAME];
    match frame::encode_payload(msg, &mut buf) {
        Ok(n) => Some(buf[..n].to_vec()),
        Err(frame::EncodeError::TooLarge { .. }) => None,
        Err(e) => panic!("a decoded message does not re-encode: {e}"),
    }
}

fn encode_body(msg: &shared_msgs::Message) -> Vec<u8> {
    try_encode_body(msg).expect("a message decoded from one frame fits one frame")
}

/// `decode_payload` → `encode_payload` is a fixed point after one step, and the
/// result seals into a frame that decodes to the same bytes.
fn payload_round_trip(tag: MessageTag, body: &[u8]) {
    let Ok(msg) = frame::decode_payload(tag, body) else {
        return;
    };
    assert_eq!(msg.tag(), tag);
    let Some(canonical) = try_encode_body(&msg) else {
        assert!(body.len() > frame::MAX_PAYLOAD);
        return;
    };
    assert!(
        canonical.len() <= body.len(),
        "canonical form is never longer"
    );
    let again = frame::decode_payload(tag, &canonical).expect("canonical body decodes");
    assert_eq!(
        encode_body(&again),
        canonical,
        "encode∘decode is not a fixed point"
    );
    let header = Header {
        version: frame::WIRE_VERSION,
        src: AgentId(1),
        dst: AgentId::BASE,
        class: tag.class(),
        tag,
        session: if tag.is_handshake() { 0 } else { 7 },
        seq: 9,
        rseq: Some(3),
        ack: None,
        widths: Widths {
            ack: Width::U32,
            ..Widths::COMPACT
        },
    };
    let mut wire = [0u8; MAX_WIRE_FRAME];
    let n = frame::encode(auth_for(tag), &header, &msg, &mut wire).expect("fits one frame");
    let (h, m) = frame::decode(auth_for(tag), &wire[..n - 1]).expect("own frame decodes");
    assert_eq!(h, header);
    assert_eq!(encode_body(&m), canonical);
}

// --------------------------------------------------------------------- session

/// `shared_msgs::session::Session`; see [`session::run`].
pub fn session(data: &[u8]) {
    session::run(data)
}

// ------------------------------------------------------------------------ nmea

/// `agent_fw::perception::gps`: byte 0 picks a chunk size, the rest is receiver UART bytes.
/// The receiver must give the same fixes (with sane values) however the bytes
/// are chunked; the framer only yields printable `$` lines within capacity.
pub fn nmea(data: &[u8]) {
    use agent_fw::perception::gps::framer::{FrameEvent, verify_checksum};
    use agent_fw::perception::gps::{GpsFix, GpsReceiver, LINE_CAPACITY, NmeaFramer};

    let mut inp = Input::new(data);
    let chunk = 1 + usize::from(inp.u8() % 64);
    let bytes = inp.rest();

    let mut framer = NmeaFramer::new();
    for &b in bytes {
        if let FrameEvent::Line(n) = framer.push(b) {
            let line = framer.line();
            assert_eq!(line.len(), n);
            assert!((1..=LINE_CAPACITY).contains(&n) && line[0] == b'$');
            assert!(line.iter().all(|c| (0x20..=0x7E).contains(c)));
            if let Ok(ok) = verify_checksum(line) {
                assert_eq!(ok, line);
            }
        }
    }

    let check = |fix: &GpsFix| {
        assert!(
            fix.lat_deg.is_finite() && fix.lat_deg.abs() <= 90.0,
            "{fix:?}"
        );
        assert!(
            fix.lon_deg.is_finite() && fix.lon_deg.abs() <= 180.0,
            "{fix:?}"
        );
        for v in [fix.alt_m, fix.hdop, fix.speed_mps, fix.course_rad]
            .into_iter()
            .flatten()
        {
            assert!(v.is_finite(), "{fix:?}");
        }
        if let Some(h) = fix.heading_enu() {
            assert!(h.is_finite());
        }
    };
    let now = 1_000;
    let mut whole = Vec::new();
    let mut rx = GpsReceiver::new();
    rx.push_bytes_each(now, bytes, |f| whole.push(format!("{f:?}")));
    let mut chunked = Vec::new();
    let mut rx2 = GpsReceiver::new();
    for c in bytes.chunks(chunk) {
        rx2.push_bytes_each(now, c, |f| {
            check(f);
            chunked.push(format!("{f:?}"));
        });
    }
    assert_eq!(whole, chunked, "fixes depend on how the bytes were chunked");
    assert_eq!(rx.stats(), rx2.stats());
    let s = *rx.stats();
    assert_eq!(s.bytes, bytes.len() as u64);
    assert!(s.skipped <= s.bytes);
    assert_eq!(s.fixes as usize, whole.len());
    // A held GGA is released once the epoch hold has passed, and only once.
    if let Some(f) = rx.poll(now + agent_fw::perception::gps::EPOCH_HOLD_MS + 1) {
        check(&f);
    }
    assert!(
        rx.poll(now + 10 * agent_fw::perception::gps::EPOCH_HOLD_MS)
            .is_none()
    );
}

// -------------------------------------------------------------------- simproto

/// `agent_fw::host::simproto`: byte 0 picks a chunk size, the rest is the TCP
/// stream. Decoding must not depend on chunking, and every decoded message
/// re-encodes into a frame that decodes to the same encoding.
pub fn simproto(data: &[u8]) {
    use agent_fw::host::simproto::{AgentToSim, SimToAgent};

    let mut inp = Input::new(data);
    let chunk = 1 + usize::from(inp.u8());
    let bytes = inp.rest();
    let whole = simproto_decode_all::<SimToAgent>(&[bytes]);
    let parts: Vec<&[u8]> = bytes.chunks(chunk).collect();
    assert_eq!(
        whole,
        simproto_decode_all::<SimToAgent>(&parts),
        "decoding depends on chunking"
    );
    let _ = simproto_decode_all::<AgentToSim>(&[bytes]);
}

/// The encodings of the messages decoded from `chunks`, then `Err` if it failed.
fn simproto_decode_all<T>(chunks: &[&[u8]]) -> (Vec<Vec<u8>>, bool)
where
    T: serde::de::DeserializeOwned + serde::Serialize + SimScanCheck,
{
    use agent_fw::host::simproto::{FrameDecoder, encode};
    let mut dec = FrameDecoder::new();
    let mut out = Vec::new();
    for c in chunks {
        dec.push(c);
        loop {
            match dec.next_message::<T>() {
                Ok(Some(msg)) => {
                    msg.check_scan();
                    let framed = encode(&msg).expect("a decoded message re-encodes");
                    let mut again = FrameDecoder::new();
                    again.push(&framed);
                    let back = again
                        .next_message::<T>()
                        .expect("own frame decodes")
                        .expect("own frame is whole");
                    assert_eq!(again.pending(), 0);
                    assert_eq!(encode(&back).expect("re-encode"), framed);
                    out.push(framed);
                }
                Ok(None) => break,
                Err(_) => return (out, true),
            }
        }
    }
    (out, false)
}

/// `SimScan::to_scan` accepts exactly the scans within the firmware's capacity.
trait SimScanCheck {
    fn check_scan(&self) {}
}
impl SimScanCheck for agent_fw::host::simproto::AgentToSim {}
impl SimScanCheck for agent_fw::host::simproto::SimToAgent {
    fn check_scan(&self) {
        if let agent_fw::host::simproto::SimToAgent::Scan(s) = self {
            let max = agent_fw::types::MAX_BEAMS;
            match s.to_scan() {
                Ok(scan) => assert!(s.ranges.len() <= max && scan.ranges.len() == s.ranges.len()),
                Err(beams) => assert!(beams > max && beams == s.ranges.len()),
            }
        }
    }
}

// --------------------------------------------------------------------- loaders

/// What every loaded graph must satisfy (the loaders' documented contract).
fn check_graph(g: &base_core::graph::Graph) {
    use base_core::load::{MAX_EDGES, MAX_NODES};
    assert!(!g.nodes.is_empty() && g.nodes.len() <= MAX_NODES);
    assert!(g.edges.len() <= MAX_EDGES);
    assert_eq!(g.adjacency.len(), g.nodes.len());
    let mut names = HashSet::new();
    for n in &g.nodes {
        assert!(names.insert(n.name.as_str()), "duplicate node {}", n.name);
        assert!(n.enu.0.is_finite() && n.enu.1.is_finite(), "node {n:?}");
        assert!(n.geo.lat_deg().abs() <= 90.0 && n.geo.lon_deg().abs() <= 180.0);
    }
    for e in &g.edges {
        assert!(usize::from(e.a.0) < g.nodes.len() && usize::from(e.b.0) < g.nodes.len());
        assert_ne!(e.a, e.b);
        assert!(e.length_m.is_finite() && e.length_m > 0.0, "edge {e:?}");
        assert!(e.p_blocked >= 0.0, "edge {e:?}");
        // Was known bug `ctp-p-blocked-one` (regressions/ctp/p-open-underflow.graph).
        assert!(
            e.p_blocked < 1.0,
            "edge {}-{} has p_blocked {} (must be < 1)",
            e.a.0,
            e.b.0,
            e.p_blocked
        );
        assert!(e.polyline.len() >= 2);
        assert!(
            e.polyline
                .iter()
                .all(|p| p.0.is_finite() && p.1.is_finite())
        );
    }
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

/// Same nodes (names, positions) and edges (ends, length, p_blocked).
fn assert_same_graph(a: &base_core::graph::Graph, b: &base_core::graph::Graph) {
    assert_eq!(a.nodes.len(), b.nodes.len());
    assert_eq!(a.edges.len(), b.edges.len());
    assert_eq!(a.datum, b.datum);
    for (x, y) in a.nodes.iter().zip(&b.nodes) {
        assert_eq!(x.name, y.name);
        assert_eq!(x.geo, y.geo);
    }
    for (x, y) in a.edges.iter().zip(&b.edges) {
        assert_eq!((x.a, x.b), (y.a, y.b));
        assert!(
            close(x.length_m, y.length_m),
            "{} vs {}",
            x.length_m,
            y.length_m
        );
        assert!(
            close(x.p_blocked, y.p_blocked),
            "{} vs {}",
            x.p_blocked,
            y.p_blocked
        );
    }
}

/// Writes a loaded graph back as GeoJSON (explicit datum, string ids,
/// straight edges with explicit `length_m`).
pub fn graph_to_geojson(g: &base_core::graph::Graph) -> String {
    use serde_json::json;
    let pos = |n: &base_core::graph::Node| json!([n.geo.lon_deg(), n.geo.lat_deg()]);
    let mut features: Vec<serde_json::Value> = g
        .nodes
        .iter()
        .map(|n| {
            json!({"type": "Feature", "properties": {"node": n.name},
                   "geometry": {"type": "Point", "coordinates": pos(n)}})
        })
        .collect();
    for e in &g.edges {
        let (a, b) = (g.node(e.a), g.node(e.b));
        features.push(json!({"type": "Feature",
            "properties": {"from": a.name, "to": b.name, "p_blocked": e.p_blocked, "length_m": e.length_m},
            "geometry": {"type": "LineString", "coordinates": [pos(a), pos(b)]}}));
    }
    json!({"type": "FeatureCollection", "datum": [g.datum.lon_deg(), g.datum.lat_deg()],
           "features": features})
    .to_string()
}

/// `base_core::load::parse_geojson` on the input as text: an accepted graph
/// satisfies the graph contract and, written back, loads to the same graph.
pub fn geojson(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(g) = base_core::load::parse_geojson(text, "fuzz.geojson") else {
        return;
    };
    check_graph(&g);
    let written = graph_to_geojson(&g);
    let back = base_core::load::parse_geojson(&written, "again.geojson")
        .unwrap_or_else(|e| panic!("accepted graph does not load again: {e}\n{written}"));
    assert_same_graph(&g, &back);
}

/// Writes a CTP mission's graph back in the CTP format.
pub fn graph_to_ctp(g: &base_core::graph::Graph) -> String {
    let mut s = format!("p {} {}\n", g.nodes.len(), g.edges.len());
    for e in &g.edges {
        s.push_str(&format!(
            "e {} {} {} {}\n",
            e.a.0 + 1,
            e.b.0 + 1,
            1.0 - e.p_blocked,
            e.length_m
        ));
    }
    s
}

/// `base_core::load::parse_ctp`: an accepted benchmark satisfies the graph
/// contract (one agent from node 1 to node N) and, written back, loads again.
pub fn ctp(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(m) = base_core::load::parse_ctp(text, "fuzz.graph") else {
        return;
    };
    check_graph(&m.graph);
    assert_eq!(m.agents.len(), 1);
    assert_eq!(m.agents[0].start.0, 0);
    assert_eq!(usize::from(m.agents[0].goal.0), m.graph.nodes.len() - 1);
    let written = graph_to_ctp(&m.graph);
    match base_core::load::parse_ctp(&written, "again.graph") {
        Ok(back) => assert_same_graph(&m.graph, &back.graph),
        Err(e) => panic!("accepted benchmark does not load again: {e}\n{written}"),
    }
}

/// Graph files a fuzzed mission may name, written once into a private directory
/// (a mission names its graph by path: the harness never lets it read others).
const MISSION_GRAPHS: &[(&str, &str)] = &[
    (
        "fig1.geojson",
        include_str!("../../examples/fig1/fig1.geojson"),
    ),
    (
        "tiny.graph",
        "c a small CTP instance\np 4 4\ne 1 2 0.5 3\ne 2 4 1.0 2\ne 1 3 1.0 4\ne 3 4 0.9 1.5\n",
    ),
    (
        "bad.geojson",
        "{\"type\": \"FeatureCollection\", \"features\": []}",
    ),
];

fn mission_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("outrider-fuzz-graphs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create the mission graph directory");
        for (name, text) in MISSION_GRAPHS {
            std::fs::write(dir.join(name), text).expect("write a mission graph");
        }
        dir
    })
}

/// Writes a loaded mission back as mission TOML (node names, explicit planner).
pub fn mission_to_toml(m: &base_core::load::LoadedMission, graph_file: &str) -> String {
    use toml::Value;
    let mut t = toml::Table::new();
    t.insert("name".into(), Value::String(m.mission.name.clone()));
    t.insert("graph".into(), Value::String(graph_file.into()));
    let p = &m.mission.planner;
    let mut planner = toml::Table::new();
    planner.insert("kind".into(), Value::String(p.kind.clone()));
    planner.insert("rollouts".into(), Value::Integer(p.rollouts.into()));
    // TOML integers are i64: larger values cannot be written back, leave them out.
    if let Ok(b) = i64::try_from(p.budget_ms) {
        planner.insert("budget_ms".into(), Value::Integer(b));
    }
    if let Ok(s) = i64::try_from(p.seed) {
        planner.insert("seed".into(), Value::Integer(s));
    }
    t.insert("planner".into(), Value::Table(planner));
    let g = &m.mission.graph;
    let agents = m
        .mission
        .agents
        .iter()
        .zip(&m.vehicles)
        .map(|(a, v)| {
            let mut at = toml::Table::new();
            at.insert("id".into(), Value::String(a.id.clone()));
            at.insert("speed_mps".into(), Value::Float(a.speed_mps));
            at.insert("start".into(), Value::String(g.node(a.start).name.clone()));
            at.insert("goal".into(), Value::String(g.node(a.goal).name.clone()));
            at.insert("vehicle".into(), Value::String(v.name().into()));
            Value::Table(at)
        })
        .collect();
    t.insert("agent".into(), Value::Array(agents));
    toml::to_string(&t).expect("a TOML table serialises")
}

/// `base_core::load::parse_mission_full` on the input as mission TOML whose
/// `graph` is one of [`MISSION_GRAPHS`]: an accepted mission names existing
/// nodes, unique agents with usable speeds, a known planner, and written back
/// loads to the same mission.
pub fn mission(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // Only let the mission name one of our fixture graphs.
    let Ok(table) = text.parse::<toml::Table>() else {
        return;
    };
    let Some(graph) = table.get("graph").and_then(|v| v.as_str()) else {
        return;
    };
    if !MISSION_GRAPHS.iter().any(|(name, _)| *name == graph) {
        return;
    }
    let dir = mission_dir();
    let Ok(m) = base_core::load::parse_mission_full(text, "fuzz.toml", dir) else {
        return;
    };
    check_graph(&m.mission.graph);
    assert_eq!(m.vehicles.len(), m.mission.agents.len());
    assert!(
        !m.mission.agents.is_empty()
            && m.mission.agents.len() <= base_core::load::mission::MAX_AGENTS
    );
    let mut ids = HashSet::new();
    for a in &m.mission.agents {
        assert!(!a.id.trim().is_empty() && ids.insert(a.id.as_str()));
        assert!(a.speed_mps.is_finite() && a.speed_mps > 0.0);
        assert!(usize::from(a.start.0) < m.mission.graph.nodes.len());
        assert!(usize::from(a.goal.0) < m.mission.graph.nodes.len());
    }
    let p = &m.mission.planner;
    assert!(p.rollouts >= 1);
    assert!(
        base_core::planner::KNOWN
            .split(',')
            .any(|k| k.trim() == p.kind)
    );

    let written = mission_to_toml(&m, graph);
    let back = base_core::load::parse_mission_full(&written, "again.toml", dir)
        .unwrap_or_else(|e| panic!("accepted mission does not load again: {e}\n{written}"));
    assert_eq!(back.mission.name, m.mission.name);
    assert_eq!(back.mission.agents, m.mission.agents);
    assert_eq!(back.vehicles, m.vehicles);
    assert_eq!(back.mission.planner.kind, p.kind);
    assert_eq!(back.mission.planner.rollouts, p.rollouts);
    assert_same_graph(&back.mission.graph, &m.mission.graph);
}

// ---------------------------------------------------------------- agent_config

/// `agent_fw::host::config::parse` on the input as TOML: an accepted config
/// passes `AgentConfig::validate`, has a real agent address and datum, sane
/// link timing and no non-finite number anywhere.
pub fn agent_config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(c) = agent_fw::host::config::parse(text, Path::new("fuzz.toml"), Path::new("/fuzz"))
    else {
        return;
    };
    let a = &c.agent;
    assert_eq!(a.validate(), Ok(()));
    assert_ne!(a.agent, AgentId::BASE);
    assert!(a.datum.lat_deg().abs() <= 90.0 && a.datum.lon_deg().abs() <= 180.0);
    assert!(a.session.heartbeat_interval_ms >= 1);
    assert!(a.session.lost_after_ms >= a.session.degraded_after_ms);
    assert!(c.key_file.starts_with("/fuzz") || c.key_file.is_absolute());
    let dump = format!("{a:?}");
    // Was known bug `agent-config-non-finite` (regressions/agent_config/nan-mppi-noise.toml).
    assert!(
        !dump
            .split(|c: char| !c.is_alphanumeric())
            .any(|w| w == "NaN" || w == "inf"),
        "accepted config holds a non-finite number: {dump}"
    );
}

// --------------------------------------------------------------------- fwimage

fn fwimage_keys() -> (ed25519_dalek::SigningKey, ed25519_dalek::VerifyingKey) {
    let sk = ed25519_dalek::SigningKey::from_bytes(&FWIMAGE_KEY_SEED);
    let pk = sk.verifying_key();
    (sk, pk)
}

/// `tools::fwimage`: byte 0 picks a mode.
/// - 0: the rest is an image: `Image::parse` and `verify`; a parsed image
///   accounts for every byte and re-serialises into an image that parses to it.
/// - 1: a build request (version, target, build id, config, counter, payload)
///   chosen by the input: whatever `build` signs, `verify` accepts with the
///   same header and payload, and the policy checks bite exactly at the edges.
pub fn fwimage(data: &[u8]) {
    use tools::fwimage::format::check_config;
    use tools::fwimage::format::{SIGNATURE_LEN, signed_bytes};
    use tools::fwimage::{BuildInfo, Image, ImageError, Policy, build, verify};

    let (sk, pk) = fwimage_keys();
    let mut inp = Input::new(data);
    if inp.u8() & 1 == 0 {
        let bytes = inp.rest();
        if let Ok(img) = Image::parse(bytes) {
            assert_eq!(img.signed_len + SIGNATURE_LEN, bytes.len());
            assert_eq!(img.payload.len() as u64, img.header.payload_len);
            assert_eq!(&bytes[img.signed_len..], &img.signature[..]);
            let mut again = signed_bytes(&img.header, &img.payload);
            again.extend_from_slice(&img.signature);
            let back = Image::parse(&again).expect("a re-serialised image parses");
            assert_eq!(
                (back.header, back.payload),
                (img.header.clone(), img.payload.clone())
            );
            let _ = tools::fwimage::describe(&img.header);
        }
        if let Ok(img) = verify(bytes, &pk, &Policy::default()) {
            check_config(&img.header.config).expect("a verified image has a clean config");
        }
        return;
    }
    let info = BuildInfo {
        firmware_version: inp.str8(),
        security_counter: (inp.u8() & 1 == 1).then(|| inp.u32()),
        target: inp.str8(),
        build_id: inp.str8(),
        created_unix: inp.u64(),
        config: String::from_utf8_lossy(inp.bytes16()).into_owned(),
    };
    let payload = inp.rest();
    let _ = tools::fwimage::security_counter_of(&info.firmware_version);
    let Ok(image) = build(payload, &info, &sk) else {
        return;
    };
    let v = verify(&image, &pk, &Policy::default())
        .unwrap_or_else(|e| panic!("a built image does not verify: {e}"));
    assert_eq!(v.payload, payload);
    assert_eq!(v.header.target, info.target);
    assert_eq!(v.header.config, info.config);
    assert_eq!(v.header.firmware_version, info.firmware_version);
    let counter = v.header.security_counter;
    let exact = Policy {
        target: Some(info.target.clone()),
        min_security_counter: Some(counter),
    };
    assert!(verify(&image, &pk, &exact).is_ok());
    if let Some(next) = counter.checked_add(1) {
        let newer = Policy {
            min_security_counter: Some(next),
            ..Policy::default()
        };
        assert!(matches!(
            verify(&image, &pk, &newer),
            Err(ImageError::Rollback { .. })
        ));
    }
    let mut cut = image.clone();
    cut.pop();
    assert!(verify(&cut, &pk, &Policy::default()).is_err());
}

// --------------------------------------------------------------------- journal

/// A record every journal can take after recovery (the daemon appends after a crash).
fn probe_record() -> base_core::coordinator::Record {
    base_core::coordinator::Record::AgentAt {
        agent: AgentId(3),
        node: shared_msgs::NodeId(5),
    }
}

fn encode_records(rs: &[base_core::coordinator::Record]) -> Vec<Vec<u8>> {
    rs.iter()
        .map(|r| base_core::journal::encode_record(Path::new("j"), r).expect("record encodes"))
        .collect()
}

/// One journal record as stored (format 2): length, CRC-32C of the length,
/// payload, CRC-32C of the payload.
pub fn journal_record(payload: &[u8]) -> Vec<u8> {
    let len = (payload.len() as u32).to_le_bytes();
    let mut out = len.to_vec();
    let crc32c = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);
    out.extend_from_slice(&crc32c.checksum(&len).to_le_bytes());
    out.extend_from_slice(payload);
    out.extend_from_slice(&crc32c.checksum(payload).to_le_bytes());
    out
}

/// Recovery of arbitrary bytes, then what the daemon does next: truncate to the
/// valid prefix, reopen (same records, nothing torn), append, reopen.
fn journal_recover_checks(bytes: &[u8]) -> Option<usize> {
    use base_core::journal::{MAGIC, Tail, recover};
    let path = Path::new("fuzz.journal");
    let r = recover(path, bytes).ok()?;
    let valid = usize::try_from(r.valid_len).unwrap();
    assert!(valid <= bytes.len());
    assert_eq!(r.valid_len + r.dropped_bytes(), bytes.len() as u64);
    assert!(
        !matches!(r.tail, Tail::CorruptDropped { .. }),
        "the default policy refuses corruption"
    );
    assert!(
        r.crc_bytes <= bytes.len() as u64,
        "recovery checksums a byte twice"
    );
    if valid > 0 {
        assert!(valid >= MAGIC.len() && bytes.starts_with(MAGIC));
    }
    let encoded = encode_records(&r.records);

    let again = recover(path, &bytes[..valid]).expect("the valid prefix recovers");
    assert_eq!(again.tail, Tail::Clean);
    assert_eq!(again.valid_len, r.valid_len);
    assert_eq!(encode_records(&again.records), encoded);

    let mut appended = if valid == 0 {
        MAGIC.to_vec()
    } else {
        bytes[..valid].to_vec()
    };
    appended.extend(encode_records(&[probe_record()]).concat());
    let after = recover(path, &appended).expect("a journal appended to after recovery recovers");
    assert_eq!(after.records.len(), r.records.len() + 1);
    assert_eq!(after.tail, Tail::Clean);
    assert_eq!(encode_records(&after.records[..r.records.len()]), encoded);
    Some(r.records.len())
}

/// `base_core::journal::recover`: byte 0 picks a mode.
/// - 0: the rest is a journal file as found after a crash.
/// - 1: the rest describes records (payloads, some containing a whole record)
///   that the harness frames with valid checksums behind the magic; then the
///   file is cut at a chosen point and/or given a zero tail, as a kill can
///   leave it. A cut file must recover exactly the records wholly before the
///   cut; with a zero tail too, unless (as the format documents) the zeros
///   overwrote part of the torn record's header or payload checksum, which
///   recovery may refuse as corruption but not misread.
pub fn journal(data: &[u8]) {
    use base_core::journal::{JournalError, MAGIC, RECORD_HEADER_LEN, RECORD_TRAILER_LEN};
    let mut inp = Input::new(data);
    if inp.u8() & 1 == 0 {
        journal_recover_checks(inp.rest());
        return;
    }
    let count = inp.u8() % 8;
    let mut file = MAGIC.to_vec();
    let mut ends = Vec::new();
    for _ in 0..count {
        let payload = match inp.u8() % 4 {
            // A payload holding a complete record, as a string field may.
            0 => {
                let mut p = inp.bytes8().to_vec();
                p.extend(journal_record(inp.bytes8()));
                p.extend_from_slice(inp.bytes8());
                p
            }
            _ => inp.bytes16().to_vec(),
        };
        file.extend(journal_record(&payload));
        ends.push(file.len());
    }
    let cut = usize::from(inp.u16());
    let zeros = usize::from(inp.u8() % 32);
    let Some(whole) = journal_recover_checks(&file) else {
        return;
    };
    assert_eq!(
        whole,
        ends.len(),
        "every record of an intact journal recovers"
    );
    // Cut at any point: the records wholly before the cut survive (and those
    // the zero tail happens to complete, where the file had zeros too).
    let cut = MAGIC.len() + cut % (file.len() - MAGIC.len() + 1);
    let mut torn = file[..cut].to_vec();
    let same_zeros = file[cut..]
        .iter()
        .take(zeros)
        .take_while(|&&b| b == 0)
        .count();
    // The file is the original up to `diverge`; the zeros after it differ.
    let diverge = cut + same_zeros;
    let kept = ends.iter().filter(|&&e| e <= diverge).count();
    torn.extend(std::iter::repeat_n(0u8, zeros));
    let len = torn.len();
    // The record the zeros tear, if any: its start and end.
    let start = ends
        .iter()
        .copied()
        .filter(|&e| e <= diverge)
        .max()
        .unwrap_or(MAGIC.len());
    let end = ends.iter().copied().find(|&e| e > diverge);
    let may_refuse = len > diverge
        && end.is_some_and(|end| {
            let header_hit = diverge > start
                && diverge < start + RECORD_HEADER_LEN
                && len >= start + RECORD_HEADER_LEN;
            let crc_hit = diverge > end - RECORD_TRAILER_LEN && len >= end;
            header_hit || crc_hit
        });
    match journal_recover_checks(&torn) {
        Some(n) => assert_eq!(
            n, kept,
            "cut at {cut} (+{zeros} zeros) kept {n} of {kept} records"
        ),
        None => {
            let err = base_core::journal::recover(Path::new("j"), &torn).err();
            assert!(
                may_refuse && matches!(err, Some(JournalError::Corrupt { .. })),
                "a journal cut at byte {cut} (+{zeros} zeros) inside a record is refused: {err:?}"
            );
        }
    }
}

// -------------------------------------------------------------------- operator

/// The graph `report` lines of the `operator` target name edges in: a node
/// name with a `-` in it, a node named like an edge index, parallel edges.
/// Nodes: 0 A, 1 B, 2 C, 3 North-Gate, 4 Depot, 5 e1. Edges: 0 A-B, 1 and 2
/// B-C, 3 A-North-Gate, 4 North-Gate-Depot, 5 e1-A.
pub fn operator_graph() -> &'static base_core::graph::Graph {
    use base_core::graph::{Edge, Graph, Node};
    static GRAPH: OnceLock<Graph> = OnceLock::new();
    GRAPH.get_or_init(|| {
        let datum = shared_msgs::GeoPoint::from_degrees(42.0, -71.0);
        let names = ["A", "B", "C", "North-Gate", "Depot", "e1"];
        let nodes = names
            .iter()
            .enumerate()
            .map(|(i, n)| Node {
                name: (*n).to_string(),
                geo: datum,
                enu: (i as f64 * 10.0, 0.0),
            })
            .collect();
        let edges = [(0, 1), (1, 2), (1, 2), (0, 3), (3, 4), (5, 0)]
            .iter()
            .map(|&(a, b): &(u16, u16)| Edge {
                a: shared_msgs::NodeId(a),
                b: shared_msgs::NodeId(b),
                length_m: 10.0,
                p_blocked: 0.5,
                polyline: vec![(f64::from(a) * 10.0, 0.0), (f64::from(b) * 10.0, 0.0)],
            })
            .collect();
        Graph::new(datum, nodes, edges)
    })
}

/// `base_daemon::runtime::parse_operator` on every line of the input: the
/// answer ignores surrounding whitespace and ASCII case, only the documented
/// words are commands, and a `report` names an edge of the graph with the
/// state its last word says (the same report as `report e<N> STATE`).
pub fn operator(data: &[u8]) {
    use base_core::coordinator::OperatorCommand;
    use base_daemon::runtime::{OperatorInput, parse_operator};
    const WORDS: &[&str] = &[
        "stop", "hold", "resume", "continue", "abort", "status", "help", "?",
    ];
    let graph = operator_graph();
    let text = String::from_utf8_lossy(data);
    for line in text.split('\n').chain(std::iter::once(text.as_ref())) {
        let got = parse_operator(line, graph);
        let word = line.trim().to_ascii_lowercase();
        let mut words = line.split_whitespace();
        let report = words
            .next()
            .is_some_and(|w| w.eq_ignore_ascii_case("report"));
        if !report {
            assert_eq!(
                got.is_ok(),
                WORDS.contains(&word.as_str()),
                "{line:?} → {got:?}"
            );
        }
        // Errors may quote the line as typed: only the answer must not change.
        let upper = parse_operator(&line.to_ascii_uppercase(), graph);
        assert_eq!(upper.as_ref().ok(), got.as_ref().ok(), "{line:?}");
        assert_eq!(upper.is_ok(), got.is_ok(), "{line:?}");
        assert_eq!(parse_operator(&format!(" \t{line}\r\n "), graph), got);
        match got {
            Ok(OperatorInput::Command(OperatorCommand::Observe { edge, traversable })) => {
                assert!(report, "{line:?}");
                assert!(usize::from(edge.0) < graph.edges.len(), "{line:?}");
                let state = if traversable { "open" } else { "blocked" };
                assert!(
                    words.last().is_some_and(|w| w.eq_ignore_ascii_case(state)),
                    "{line:?}"
                );
                assert_eq!(
                    parse_operator(&format!("report e{edge} {state}"), graph),
                    got,
                    "{line:?}"
                );
            }
            Ok(OperatorInput::Command(_)) => {
                assert!(matches!(
                    word.as_str(),
                    "stop" | "hold" | "resume" | "continue" | "abort"
                ));
            }
            Ok(_) => assert!(!report, "{line:?}"),
            Err(e) => assert!(!report || e.starts_with("report: "), "{line:?}: {e}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Guards the journal harness: the embedded-record reproducer builds an
    /// intact journal that recovers whole, and its cut recovers nothing.
    #[test]
    fn the_embedded_record_journal_recovers_and_tears_cleanly() {
        let data = std::fs::read(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("regressions/journal/torn-tail-embedded-record-v2"),
        )
        .unwrap();
        let mut inp = Input::new(&data);
        assert_eq!((inp.u8(), inp.u8(), inp.u8()), (1, 1, 0));
        let mut payload = inp.bytes8().to_vec();
        payload.extend(journal_record(inp.bytes8()));
        payload.extend_from_slice(inp.bytes8());
        let cut = usize::from(inp.u16());
        let mut file = base_core::journal::MAGIC.to_vec();
        file.extend(journal_record(&payload));
        assert_eq!(journal_recover_checks(&file), Some(1));
        let torn = &file[..base_core::journal::MAGIC.len() + cut];
        assert_eq!(journal_recover_checks(torn), Some(0));
        journal(&data);
    }
}
