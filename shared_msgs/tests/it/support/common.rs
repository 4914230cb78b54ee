//! Shared test kit for `shared_msgs` integration tests and benches: proptest
//! strategies for every message, a typical sample of each, and frame helpers.
//!
//! The test modules of `tests/it/` use it as `crate::support::common`; a bench
//! includes it with `#[path = "../tests/it/support/common.rs"] mod common;`.

use heapless::Vec as HVec;
use proptest::prelude::*;
use shared_msgs::frame::{self, Acks, AeadKey, Header, WIRE_VERSION, Widths};
use shared_msgs::limits::{MAX_OBSERVATIONS, MAX_PATH_NODES, MAX_SENSE_PER_NODE, MAX_WIRE_FRAME};
use shared_msgs::*;

pub fn test_key_bytes() -> [u8; 32] {
    let mut k = [0u8; 32];
    for (i, b) in k.iter_mut().enumerate() {
        *b = (i as u8).wrapping_mul(37).wrapping_add(11);
    }
    k
}

/// A fixed data-frame cipher for tests.
pub fn test_key() -> AeadKey {
    AeadKey::new(&test_key_bytes())
}

/// A header for `msg` with the message's own class, every counter in full
/// (so that `frame::decode`, expanding around zero, gives it back).
pub fn header_for(msg: &Message, session: u32, seq: u32) -> Header {
    Header {
        version: WIRE_VERSION,
        src: AgentId::BASE,
        dst: AgentId(1),
        class: msg.class(),
        tag: msg.tag(),
        session,
        seq,
        rseq: Some(seq / 2),
        ack: Some(Acks {
            ack: seq.wrapping_sub(3),
            bits: 0x8000_0000_0000_0005,
        }),
        widths: Widths::FULL,
    }
}

/// Encodes `msg`; the returned bytes include the trailing 0x00.
pub fn encode_vec(key: &AeadKey, header: &Header, msg: &Message) -> Vec<u8> {
    let mut out = [0u8; MAX_WIRE_FRAME];
    let n = frame::encode(key, header, msg, &mut out).expect("sample encodes");
    out[..n].to_vec()
}

/// `encode_vec` without the delimiter: what `decode` takes.
pub fn encode_body(key: &AeadKey, header: &Header, msg: &Message) -> Vec<u8> {
    let mut v = encode_vec(key, header, msg);
    assert_eq!(v.pop(), Some(0));
    v
}

// ---------------------------------------------------------------- samples

pub fn geo(i: i32) -> GeoPoint {
    GeoPoint {
        lat_e7: 423_601_000 + i * 1_337,
        lon_e7: -710_942_000 - i * 2_113,
    }
}

/// The benchmark's typical macro-action: a 6-node path with 2 sense targets.
pub fn typical_macro_action() -> MacroAction {
    let mut path = HVec::new();
    for i in 0..6u16 {
        let mut sense = HVec::new();
        if i == 5 {
            for e in 0..2u16 {
                sense
                    .push(SenseTarget {
                        edge: EdgeId(140 + e),
                        toward: geo(20 + i32::from(e)),
                    })
                    .unwrap();
            }
        }
        path.push(PathNode {
            node: NodeId(30 + i * 7),
            via: (i > 0).then_some(EdgeId(200 + i)),
            pos: geo(i32::from(i)),
            sense,
        })
        .unwrap();
    }
    MacroAction {
        command: CommandId(1_000_017),
        epoch: Epoch(42),
        kind: MacroKind::Sense,
        path,
        sense_target: Some(EdgeId(140)),
        wait_ms: 0,
    }
}

pub fn typical_telemetry() -> Telemetry {
    Telemetry {
        pos: Enu::new(-123.25, 845.5),
        heading: 1.25,
        speed_mps: 1.8,
        primitive: PrimitiveKind::Navigate,
        command: Some(CommandId(1_000_017)),
        path_index: 3,
        health: EstimatorHealth::Ok,
    }
}

pub fn sample_result() -> MacroResult {
    MacroResult {
        command: CommandId(77),
        epoch: Epoch(3),
        outcome: Outcome::Failed,
        final_node: NodeId(12),
        observations: HVec::from_slice(&[
            Observation {
                edge: EdgeId(5),
                traversable: true,
            },
            Observation {
                edge: EdgeId(300),
                traversable: false,
            },
        ])
        .unwrap(),
        elapsed_ms: 91_234,
        waited_ms: 5_000,
        distance_dm: 4_321,
        failure: Some(Failure {
            reason: FailureReason::NavigationFailed,
            edge: Some(EdgeId(300)),
        }),
    }
}

/// One sample of every message type, in tag order.
pub fn sample_messages() -> Vec<Message> {
    vec![
        Message::Hello(Hello {
            protocol_version: PROTOCOL_VERSION,
            schema_hash: schema::SCHEMA_HASH,
            agent: AgentId(2),
            vehicle: VehicleClass::Heavy,
            boot: 9,
            state: Some(AgentState {
                node: NodeId(4),
                last_command: Some(CommandId(76)),
                pending_result: Some(sample_result()),
            }),
        }),
        Message::Welcome(Welcome {
            protocol_version: PROTOCOL_VERSION,
            schema_hash: schema::SCHEMA_HASH,
            epoch: Epoch(3),
            result_accepted: Some(CommandId(77)),
        }),
        Message::Ack(Ack),
        Message::Heartbeat(Heartbeat {
            uptime_ms: 123_456,
            stats: LinkStats {
                frames_sent: 10,
                frames_received: 9,
                frames_rejected: 1,
                retransmits: 2,
                srtt_ms: 180,
                loss_permille: 55,
            },
            rx_seq: 4_321,
        }),
        Message::Telemetry(typical_telemetry()),
        Message::MacroAction(typical_macro_action()),
        Message::Interrupt(Interrupt {
            epoch: Epoch(3),
            command: CommandId(76),
        }),
        Message::MacroResult(sample_result()),
        Message::Control(Control {
            kind: ControlKind::Abort,
        }),
    ]
}

// ---------------------------------------------------------------- strategies

pub fn arb_geo() -> impl Strategy<Value = GeoPoint> {
    (any::<i32>(), any::<i32>()).prop_map(|(lat_e7, lon_e7)| GeoPoint { lat_e7, lon_e7 })
}

/// Finite ENU points (NaN would not compare equal after a round trip).
pub fn arb_enu() -> impl Strategy<Value = Enu> {
    (-1.0e6f32..1.0e6, -1.0e6f32..1.0e6).prop_map(|(e, n)| Enu::new(e, n))
}

pub fn arb_vehicle() -> impl Strategy<Value = VehicleClass> {
    prop_oneof![
        Just(VehicleClass::Scout),
        Just(VehicleClass::Heavy),
        Just(VehicleClass::Other)
    ]
}

pub fn arb_kind() -> impl Strategy<Value = MacroKind> {
    prop_oneof![
        Just(MacroKind::GoToGoal),
        Just(MacroKind::Sense),
        Just(MacroKind::Wait)
    ]
}

pub fn arb_outcome() -> impl Strategy<Value = Outcome> {
    prop_oneof![
        Just(Outcome::Succeeded),
        Just(Outcome::Failed),
        Just(Outcome::Interrupted)
    ]
}

pub fn arb_failure_reason() -> impl Strategy<Value = FailureReason> {
    prop_oneof![
        Just(FailureReason::NavigationFailed),
        Just(FailureReason::Stalled),
        Just(FailureReason::GoalUnreachable),
        Just(FailureReason::EstimatorUnhealthy),
        Just(FailureReason::InvalidCommand),
        Just(FailureReason::Aborted),
    ]
}

pub fn arb_primitive() -> impl Strategy<Value = PrimitiveKind> {
    prop_oneof![
        Just(PrimitiveKind::Idle),
        Just(PrimitiveKind::Navigate),
        Just(PrimitiveKind::Sense),
        Just(PrimitiveKind::Wait),
        Just(PrimitiveKind::Hold),
    ]
}

pub fn arb_health() -> impl Strategy<Value = EstimatorHealth> {
    prop_oneof![
        Just(EstimatorHealth::Ok),
        Just(EstimatorHealth::Degraded),
        Just(EstimatorHealth::Lost)
    ]
}

pub fn arb_control_kind() -> impl Strategy<Value = ControlKind> {
    prop_oneof![
        Just(ControlKind::Stop),
        Just(ControlKind::Resume),
        Just(ControlKind::Abort)
    ]
}

fn hvec<T: Clone + core::fmt::Debug, const N: usize>(
    s: impl Strategy<Value = T>,
) -> impl Strategy<Value = HVec<T, N>> {
    proptest::collection::vec(s, 0..=N).prop_map(|v| HVec::from_slice(&v).unwrap())
}

pub fn arb_sense_target() -> impl Strategy<Value = SenseTarget> {
    (any::<u16>(), arb_geo()).prop_map(|(e, toward)| SenseTarget {
        edge: EdgeId(e),
        toward,
    })
}

pub fn arb_path_node() -> impl Strategy<Value = PathNode> {
    (
        any::<u16>(),
        proptest::option::of(any::<u16>().prop_map(EdgeId)),
        arb_geo(),
        hvec::<_, MAX_SENSE_PER_NODE>(arb_sense_target()),
    )
        .prop_map(|(n, via, pos, sense)| PathNode {
            node: NodeId(n),
            via,
            pos,
            sense,
        })
}

/// Any macro-action the types allow, including ones too large for one frame.
pub fn arb_macro_action() -> impl Strategy<Value = MacroAction> {
    (
        any::<u32>(),
        any::<u32>(),
        arb_kind(),
        hvec::<_, MAX_PATH_NODES>(arb_path_node()),
        proptest::option::of(any::<u16>().prop_map(EdgeId)),
        any::<u32>(),
    )
        .prop_map(|(c, e, kind, path, sense_target, wait_ms)| MacroAction {
            command: CommandId(c),
            epoch: Epoch(e),
            kind,
            path,
            sense_target,
            wait_ms,
        })
}

pub fn arb_observation() -> impl Strategy<Value = Observation> {
    (any::<u16>(), any::<bool>()).prop_map(|(e, traversable)| Observation {
        edge: EdgeId(e),
        traversable,
    })
}

pub fn arb_failure() -> impl Strategy<Value = Failure> {
    (
        arb_failure_reason(),
        proptest::option::of(any::<u16>().prop_map(EdgeId)),
    )
        .prop_map(|(reason, edge)| Failure { reason, edge })
}

pub fn arb_macro_result() -> impl Strategy<Value = MacroResult> {
    (
        (any::<u32>(), any::<u32>(), arb_outcome(), any::<u16>()),
        hvec::<_, MAX_OBSERVATIONS>(arb_observation()),
        (any::<u32>(), any::<u32>(), any::<u32>()),
        proptest::option::of(arb_failure()),
    )
        .prop_map(
            |(
                (c, e, outcome, node),
                observations,
                (elapsed_ms, waited_ms, distance_dm),
                failure,
            )| {
                MacroResult {
                    command: CommandId(c),
                    epoch: Epoch(e),
                    outcome,
                    final_node: NodeId(node),
                    observations,
                    elapsed_ms,
                    waited_ms,
                    distance_dm,
                    failure,
                }
            },
        )
}

pub fn arb_agent_state() -> impl Strategy<Value = AgentState> {
    (
        any::<u16>(),
        proptest::option::of(any::<u32>().prop_map(CommandId)),
        proptest::option::of(arb_macro_result()),
    )
        .prop_map(|(n, last_command, pending_result)| AgentState {
            node: NodeId(n),
            last_command,
            pending_result,
        })
}

pub fn arb_hello() -> impl Strategy<Value = Hello> {
    (
        any::<u16>(),
        any::<u32>(),
        any::<u8>(),
        arb_vehicle(),
        any::<u32>(),
        proptest::option::of(arb_agent_state()),
    )
        .prop_map(
            |(protocol_version, schema_hash, a, vehicle, boot, state)| Hello {
                protocol_version,
                schema_hash,
                agent: AgentId(a),
                vehicle,
                boot,
                state,
            },
        )
}

pub fn arb_welcome() -> impl Strategy<Value = Welcome> {
    (
        any::<u16>(),
        any::<u32>(),
        any::<u32>(),
        proptest::option::of(any::<u32>().prop_map(CommandId)),
    )
        .prop_map(
            |(protocol_version, schema_hash, e, result_accepted)| Welcome {
                protocol_version,
                schema_hash,
                epoch: Epoch(e),
                result_accepted,
            },
        )
}

pub fn arb_link_stats() -> impl Strategy<Value = LinkStats> {
    (
        any::<u32>(),
        any::<u32>(),
        any::<u32>(),
        any::<u32>(),
        any::<u32>(),
        any::<u16>(),
    )
        .prop_map(
            |(
                frames_sent,
                frames_received,
                frames_rejected,
                retransmits,
                srtt_ms,
                loss_permille,
            )| LinkStats {
                frames_sent,
                frames_received,
                frames_rejected,
                retransmits,
                srtt_ms,
                loss_permille,
            },
        )
}

pub fn arb_heartbeat() -> impl Strategy<Value = Heartbeat> {
    (any::<u32>(), arb_link_stats(), any::<u32>()).prop_map(|(uptime_ms, stats, rx_seq)| {
        Heartbeat {
            uptime_ms,
            stats,
            rx_seq,
        }
    })
}

pub fn arb_telemetry() -> impl Strategy<Value = Telemetry> {
    (
        arb_enu(),
        -10.0f32..10.0,
        0.0f32..30.0,
        arb_primitive(),
        proptest::option::of(any::<u32>().prop_map(CommandId)),
        any::<u8>(),
        arb_health(),
    )
        .prop_map(
            |(pos, heading, speed_mps, primitive, command, path_index, health)| Telemetry {
                pos,
                heading,
                speed_mps,
                primitive,
                command,
                path_index,
                health,
            },
        )
}

pub fn arb_interrupt() -> impl Strategy<Value = Interrupt> {
    (any::<u32>(), any::<u32>()).prop_map(|(e, c)| Interrupt {
        epoch: Epoch(e),
        command: CommandId(c),
    })
}

pub fn arb_control() -> impl Strategy<Value = Control> {
    arb_control_kind().prop_map(|kind| Control { kind })
}

/// Any message (some too large for one frame: a full MacroAction, a Hello
/// carrying a full result).
pub fn arb_message() -> impl Strategy<Value = Message> {
    prop_oneof![
        arb_hello().prop_map(Message::Hello),
        arb_welcome().prop_map(Message::Welcome),
        Just(Message::Ack(Ack)),
        arb_heartbeat().prop_map(Message::Heartbeat),
        (any::<[u8; 16]>(), any::<u32>())
            .prop_map(|(nonce, boot)| Message::HandshakeInit(HandshakeInit { nonce, boot })),
        (any::<[u8; 16]>(), any::<[u8; 16]>()).prop_map(|(init_nonce, nonce)| {
            Message::HandshakeResponse(HandshakeResponse { init_nonce, nonce })
        }),
        (any::<u32>(), any::<u32>()).prop_map(|(session, seq)| Message::HandshakeRequest(
            HandshakeRequest { session, seq }
        )),
        arb_telemetry().prop_map(Message::Telemetry),
        arb_macro_action().prop_map(Message::MacroAction),
        arb_interrupt().prop_map(Message::Interrupt),
        arb_macro_result().prop_map(Message::MacroResult),
        arb_control().prop_map(Message::Control),
    ]
}

/// Any header (arbitrary addressing, counters, optional fields and class) for
/// a given message, counters in full (the wire carries the session key id's
/// low byte only, and a handshake frame none, so `session` is what decoding
/// around zero gives back).
pub fn arb_header_for(msg: &Message) -> impl Strategy<Value = Header> + use<> {
    let tag = msg.tag();
    (
        (any::<u8>(), any::<u8>(), any::<u8>()),
        any::<u32>(),
        proptest::option::of(any::<u32>()),
        proptest::option::of((any::<u32>(), any::<u64>())),
        any::<bool>(),
    )
        .prop_map(move |((src, dst, session), seq, rseq, ack, tele)| {
            let class = if tele {
                TrafficClass::Telemetry
            } else {
                TrafficClass::Reliable
            };
            Header {
                version: WIRE_VERSION,
                src: AgentId(src),
                dst: AgentId(dst),
                class,
                tag,
                session: if tag.is_handshake() {
                    0
                } else {
                    u32::from(session)
                },
                seq,
                rseq: match class {
                    TrafficClass::Reliable => Some(rseq.unwrap_or(seq ^ 0x5a5a)),
                    TrafficClass::Telemetry => rseq,
                },
                ack: ack.map(|(ack, bits)| Acks { ack, bits }),
                widths: Widths::FULL,
            }
        })
}

/// A message with a header that matches it.
pub fn arb_framed_message() -> impl Strategy<Value = (Header, Message)> {
    arb_message().prop_flat_map(|m| (arb_header_for(&m), Just(m)))
}

/// postcard size of the message's payload (the inner struct).
pub fn payload_len(msg: &Message) -> usize {
    use postcard::experimental::serialized_size as size;
    match msg {
        Message::Hello(m) => size(m),
        Message::Welcome(m) => size(m),
        Message::Ack(m) => size(m),
        Message::Heartbeat(m) => size(m),
        Message::HandshakeInit(m) => size(m),
        Message::HandshakeResponse(m) => size(m),
        Message::HandshakeRequest(m) => size(m),
        Message::Telemetry(m) => size(m),
        Message::MacroAction(m) => size(m),
        Message::Interrupt(m) => size(m),
        Message::MacroResult(m) => size(m),
        Message::Control(m) => size(m),
    }
    .expect("serializable")
}

/// A macro-action whose payload is exactly `target` bytes, found by search
/// over path length, sense targets and varint widths.
pub fn macro_action_of_payload(target: usize) -> Option<MacroAction> {
    let varints = [0u32, 200, 20_000, 3_000_000, u32::MAX];
    let mut m = typical_macro_action();
    for nodes in 0..=MAX_PATH_NODES {
        for sensed in 0..=nodes {
            m.path.clear();
            for i in 0..nodes {
                let mut sense = HVec::new();
                if i < sensed {
                    let toward = geo(100 + i as i32);
                    let _ = sense.push(SenseTarget {
                        edge: EdgeId(7),
                        toward,
                    });
                }
                let _ = m.path.push(PathNode {
                    node: NodeId(i as u16),
                    via: None,
                    pos: geo(i as i32),
                    sense,
                });
            }
            for &wait_ms in &varints {
                for &command in &varints {
                    for &epoch in &varints {
                        m.wait_ms = wait_ms;
                        m.command = CommandId(command);
                        m.epoch = Epoch(epoch);
                        if payload_len(&Message::MacroAction(m.clone())) == target {
                            return Some(m);
                        }
                    }
                }
            }
        }
    }
    None
}
