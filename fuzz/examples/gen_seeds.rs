//! Writes the generated part of the seed corpora: frames and payloads from the
//! real encoders, session scripts, simulator protocol streams, journals and
//! firmware images. The file-based seeds (NMEA captures, examples, CTP
//! instances) are copied by `fuzz/seeds.sh`, which also runs this.
//!
//! `cargo run --manifest-path fuzz/Cargo.toml --example gen_seeds` (from the
//! repository root); files are named `gen-*` and rewritten on every run.

use std::path::Path;

use heapless::Vec as HVec;
use outrider_fuzz::input::Seed;
use outrider_fuzz::session::{hs_flag, key_sel, op};
use outrider_fuzz::{FWIMAGE_KEY_SEED, auth_for, journal_record};
use shared_msgs::frame::{self, Header, WIRE_VERSION, Width, Widths};
use shared_msgs::limits::MAX_WIRE_FRAME;
use shared_msgs::msg::*;
use shared_msgs::{AgentId, CommandId, EdgeId, Enu, Epoch, GeoPoint, NodeId};

fn messages() -> Vec<Message> {
    let pos = GeoPoint::from_degrees(42.3601, -71.0942);
    let mut path = HVec::new();
    for i in 0..3u16 {
        let mut sense = HVec::new();
        let _ = sense.push(SenseTarget {
            edge: EdgeId(i + 7),
            toward: pos,
        });
        let _ = path.push(PathNode {
            node: NodeId(i),
            via: (i > 0).then_some(EdgeId(i)),
            pos,
            sense,
        });
    }
    let mut observations = HVec::new();
    let _ = observations.push(Observation {
        edge: EdgeId(3),
        traversable: false,
    });
    let result = MacroResult {
        command: CommandId(11),
        epoch: Epoch(2),
        outcome: Outcome::Failed,
        final_node: NodeId(4),
        observations,
        elapsed_ms: 61_000,
        waited_ms: 0,
        distance_dm: 1234,
        failure: Some(Failure {
            reason: FailureReason::Stalled,
            edge: Some(EdgeId(3)),
        }),
    };
    vec![
        Message::Hello(Hello {
            protocol_version: shared_msgs::PROTOCOL_VERSION,
            schema_hash: shared_msgs::schema::SCHEMA_HASH,
            agent: AgentId(1),
            vehicle: VehicleClass::Scout,
            boot: 3,
            state: Some(AgentState {
                node: NodeId(2),
                last_command: Some(CommandId(10)),
                pending_result: Some(result.clone()),
            }),
        }),
        Message::Welcome(Welcome {
            protocol_version: shared_msgs::PROTOCOL_VERSION,
            schema_hash: shared_msgs::schema::SCHEMA_HASH,
            epoch: Epoch(1),
            result_accepted: Some(CommandId(10)),
        }),
        Message::Ack(Ack),
        Message::Heartbeat(Heartbeat {
            uptime_ms: 5000,
            stats: LinkStats {
                frames_sent: 40,
                frames_received: 38,
                ..LinkStats::default()
            },
            rx_seq: 37,
        }),
        Message::Telemetry(Telemetry {
            pos: Enu::new(12.5, -3.25),
            heading: 0.7,
            speed_mps: 1.5,
            primitive: PrimitiveKind::Navigate,
            command: Some(CommandId(11)),
            path_index: 1,
            health: EstimatorHealth::Ok,
        }),
        Message::MacroAction(MacroAction {
            command: CommandId(11),
            epoch: Epoch(2),
            kind: MacroKind::Sense,
            path,
            sense_target: Some(EdgeId(7)),
            wait_ms: 0,
        }),
        Message::Interrupt(Interrupt {
            epoch: Epoch(2),
            command: CommandId(11),
        }),
        Message::MacroResult(result),
        Message::Control(Control {
            kind: ControlKind::Stop,
        }),
        Message::HandshakeInit(HandshakeInit {
            nonce: [0x11; 16],
            boot: 3,
        }),
        Message::HandshakeResponse(HandshakeResponse {
            init_nonce: [0x11; 16],
            nonce: [0x22; 16],
        }),
        Message::HandshakeRequest(HandshakeRequest {
            session: 0xA5A5_0001,
            seq: 17,
        }),
    ]
}

fn body(m: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_WIRE_FRAME];
    let n = frame::encode_payload(m, &mut buf).expect("sample message encodes");
    buf[..n].to_vec()
}

fn tag_index(t: MessageTag) -> u8 {
    MessageTag::ALL.iter().position(|x| *x == t).unwrap() as u8
}

/// The session id of the sample data frames (handshake frames carry 0).
const SEED_SESSION: u32 = 0x5E55_0001;

fn header(m: &Message, seq: u32) -> Header {
    Header {
        version: WIRE_VERSION,
        src: AgentId(1),
        dst: AgentId::BASE,
        session: if m.tag().is_handshake() {
            0
        } else {
            SEED_SESSION
        },
        seq,
        class: m.class(),
        tag: m.tag(),
        // As a session sends them: 1-byte counters, the rseq (a reliable
        // message's, or the send base), no acks.
        rseq: Some(seq),
        ack: None,
        widths: Widths {
            ack: Width::U32,
            ..Widths::COMPACT
        },
    }
}

fn wire(m: &Message, seq: u32) -> Vec<u8> {
    let mut out = [0u8; MAX_WIRE_FRAME];
    let n = frame::encode(auth_for(m.tag()), &header(m, seq), m, &mut out).expect("sample frame");
    out[..n].to_vec()
}

struct Out<'a> {
    root: &'a Path,
    written: usize,
}

impl Out<'_> {
    fn put(&mut self, target: &str, name: &str, bytes: &[u8]) {
        let dir = self.root.join("corpus").join(target);
        std::fs::create_dir_all(&dir).expect("create corpus dir");
        std::fs::write(dir.join(format!("gen-{name}")), bytes).expect("write seed");
        self.written += 1;
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = Out { root, written: 0 };
    let msgs = messages();

    // frame_decode: mode 0 streams of real frames, mode 1 header + body, mode 2 bodies.
    let mut stream = vec![0u8];
    for (i, m) in msgs.iter().enumerate() {
        let name = format!("{:?}", m.tag()).to_lowercase();
        let w = wire(m, i as u32);
        out.put(
            "frame_decode",
            &format!("stream-{name}"),
            &[&[0u8][..], &w].concat(),
        );
        stream.extend_from_slice(&w);
        let h = header(m, i as u32);
        let sealed = Seed::new()
            .u8(1)
            .u8(h.version)
            // bit 0 telemetry class, bit 1 rseq present, bit 2 ack present.
            .u8(u8::from(h.class == TrafficClass::Telemetry) | 2)
            .u8(h.src.0)
            .u8(h.dst.0)
            .u8(tag_index(h.tag))
            .u32(h.session)
            .u32(h.seq)
            .u32(0)
            .u64(0)
            .u32(h.rseq.unwrap_or(0))
            // Widths: seq, rseq, ack all 1 byte (0 → U8 in each base-3 digit).
            .u8(0)
            .u16(u16::MAX)
            .raw(&body(m));
        out.put("frame_decode", &format!("sealed-{name}"), &sealed.0);
        let payload = Seed::new().u8(2).u8(tag_index(m.tag())).raw(&body(m));
        out.put("frame_decode", &format!("payload-{name}"), &payload.0);
    }
    stream.extend_from_slice(b"\x01\x02noise\x00\x00");
    out.put("frame_decode", "stream-all", &stream);

    // session: sealed-mode scripts (a Hello, telemetry, acks, rekeys, hostile
    // keys and replays), raw noise, and raw noise against a live session.
    let hello = &msgs[0];
    let recv = |s: Seed, key: u8, seq: u8, ack: u8, m: &Message, rseq: u8| {
        let s = s.u8(op::RECEIVE).u8(key);
        let s = if key == key_sel::OLDER { s.u8(0) } else { s };
        let s = if key == key_sel::UNKNOWN_ID {
            s.u32(0xDEAD_0001)
        } else {
            s
        };
        s.u8(seq)
            .u8(ack)
            .u8(0)
            .u8(tag_index(m.tag()))
            .u8(0)
            .u8(rseq)
            .bytes8(&body(m))
    };
    let handshake =
        |s: Seed, flags: u8, n: u64| s.u8(op::HANDSHAKE).u8(flags).u64(n).u64(!n).u32(1);
    let cur = key_sel::CURRENT;
    for (w, mode) in [(8, 1u8), (2, 3u8)] {
        let mut s = Seed::new().u8(mode).u8(0x5A).u64(1).u64(2);
        s = recv(s, cur, 7, 5, &msgs[3], 8); // heartbeat: syncs the stream at the peer's base
        s = recv(s, cur, 7, 5, hello, 8); // Hello at rseq = base
        s = s
            .u8(op::SEND)
            .u8(tag_index(MessageTag::Welcome))
            .bytes8(&body(&msgs[1]));
        s = s
            .u8(op::SEND)
            .u8(tag_index(MessageTag::MacroAction))
            .bytes8(&body(&msgs[5]));
        s = s.u8(op::ADVANCE).u16(20);
        s = recv(s, cur, 7, 1, &msgs[4], 8); // telemetry acking what we sent
        s = recv(s, cur, 7, 1, &msgs[7], 8); // a result
        s = s.u8(op::REPLAY).u8(3);
        s = recv(s, key_sel::UNKNOWN_ID, 7, 1, &msgs[3], 8);
        s = recv(s, key_sel::FORGED, 7, 1, &msgs[8], 8);
        s = recv(s, key_sel::MAC_FOR_DATA, 7, 1, &msgs[8], 8);
        s = s.u8(op::TIMEOUT).u8(op::TIMEOUT);
        // A rekey left pending, old frames still flowing, then confirmed.
        s = handshake(s, hs_flag::KEEP_OLD, 3);
        s = recv(s, cur, 7, 1, &msgs[3], 8);
        s = recv(s, key_sel::OLDER, 7, 1, &msgs[3], 8);
        s = s.u8(op::REPLAY).u8(0); // the first Init again
        // The agent restarts: a new handshake, confirmed at once.
        s = handshake(s, hs_flag::CONFIRM, 4);
        s = recv(s, cur, 7, 1, hello, 8);
        s = recv(s, key_sel::OLDER, 7, 1, &msgs[8], 9); // the first session: stale
        s = s.u8(op::ADVANCE).u16(5000).u8(op::ECHO).u8(0);
        out.put("session", &format!("sealed-w{w}"), &s.0);
    }
    let init = wire(&msgs[9], 0);
    for (name, mode) in [("raw", 0u8), ("raw-live", 4u8)] {
        let mut raw = Seed::new().u8(mode).u8(0x33);
        if mode & 4 == 4 {
            raw = raw.u64(7).u64(8);
        }
        for m in &msgs[..3] {
            raw = raw
                .u8(op::RAW)
                .bytes8(&[&[0x13u8, 0x37][..], &body(m), &[0]].concat());
        }
        raw = raw
            .u8(op::SEND)
            .u8(tag_index(MessageTag::Control))
            .bytes8(&body(&msgs[8]));
        // An authentic Init (the seed knows the key), a data frame under an
        // unknown session (the base asks for a handshake), a damaged Init.
        raw = raw.u8(op::RAW).bytes8(&init);
        raw = raw.u8(op::RAW).bytes8(&wire(&msgs[3], 1));
        raw = raw.u8(op::HANDSHAKE).u8(77).u64(5).u64(6).u32(0);
        raw = raw
            .u8(op::ADVANCE)
            .u16(1500)
            .u8(op::TIMEOUT)
            .u8(op::ECHO)
            .u8(1)
            .u8(op::REPLAY)
            .u8(0)
            .u8(op::ADVANCE)
            .u16(12000);
        out.put("session", name, &raw.0);
    }

    // simproto: a tick's worth of server messages, and an agent Hello + Motor.
    {
        use agent_fw::host::simproto::*;
        let server = [
            SimToAgent::Gps(
                b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n".to_vec(),
            ),
            SimToAgent::Imu(SimImu {
                t_ms: 100,
                gyro_z: 0.01,
                accel_x: 0.2,
                accel_y: 0.0,
            }),
            SimToAgent::Odom(SimOdom {
                t_ms: 100,
                v: 1.0,
                omega: 0.1,
            }),
            SimToAgent::Scan(SimScan {
                t_ms: 100,
                angle_min: -1.5,
                angle_increment: 0.1,
                range_max: 30.0,
                ranges: vec![5.0, 6.0, f32::INFINITY, 7.5],
            }),
            SimToAgent::Tick { now_ms: 100 },
            SimToAgent::Shutdown,
        ];
        let mut all = vec![17u8];
        for m in &server {
            all.extend(encode(m).expect("sim message"));
        }
        out.put("simproto", "server-tick", &all);
        let mut agent = vec![3u8];
        agent.extend(encode(&AgentToSim::Hello { agent_id: 1 }).unwrap());
        agent.extend(
            encode(&AgentToSim::Motor(SimMotor {
                now_ms: 100,
                v: 0.5,
                omega: -0.2,
            }))
            .unwrap(),
        );
        out.put("simproto", "agent", &agent);
    }

    // journal: a real journal, and the structured layout with the same payloads.
    {
        use base_core::coordinator::{OperatorCommand, Record};
        let records = [
            Record::Started {
                mission: "fig1".into(),
                fingerprint: 0xDEAD_BEEF,
                now_ms: 0,
                first_command: 1,
            },
            Record::InterruptsSent {
                epoch: Epoch(1),
                now_ms: 500,
            },
            Record::AgentAt {
                agent: AgentId(2),
                node: NodeId(4),
            },
            Record::AgentAbsent {
                agent: AgentId(1),
                now_ms: 9000,
            },
            Record::Operator {
                command: OperatorCommand::Stop,
                now_ms: 9100,
            },
            Record::Operator {
                command: OperatorCommand::Observe {
                    edge: EdgeId(1),
                    traversable: false,
                },
                now_ms: 9150,
            },
            Record::PlannerFailed {
                message: "no path".into(),
                now_ms: 9200,
            },
            Record::Completed { now_ms: 10_000 },
        ];
        let payloads: Vec<Vec<u8>> = records
            .iter()
            .map(|r| postcard::to_stdvec(r).unwrap())
            .collect();
        let mut file = vec![0u8];
        file.extend_from_slice(base_core::journal::MAGIC);
        for p in &payloads {
            file.extend(journal_record(p));
        }
        out.put("journal", "whole", &file);
        let mut torn = file.clone();
        torn.truncate(torn.len() - 3);
        out.put("journal", "torn", &torn);
        let mut s = Seed::new().u8(1).u8(payloads.len() as u8);
        for p in &payloads {
            s = s.u8(1).bytes16(p);
        }
        out.put("journal", "structured", &s.u16(40).u8(0).0);
        // A Started record whose mission name is the bytes of a whole record
        // (one whose length and CRC happen to be valid UTF-8), cut right after
        // that inner record, as a kill while writing it can leave the file.
        let inner = (0u64..)
            .map(|now_ms| postcard::to_stdvec(&Record::Completed { now_ms }).unwrap())
            .find(|p| std::str::from_utf8(&journal_record(p)).is_ok())
            .expect("some payload has a UTF-8 record");
        let inner_len = journal_record(&inner).len();
        let name_len = inner_len as u8;
        // The outer record's header, the variant and length bytes, the inner record.
        let cut = (8 + 2 + inner_len) as u16;
        let s = Seed::new()
            .u8(1)
            .u8(1)
            .u8(0)
            .bytes8(&[0x00, name_len])
            .bytes8(&inner)
            .bytes8(&[0, 0, 0])
            .u16(cut)
            .u8(0);
        out.put("journal", "nested", &s.0);
    }

    // fwimage: a signed image (mode 0) and a build request (mode 1).
    {
        use tools::fwimage::{BuildInfo, build};
        let sk = ed25519_dalek::SigningKey::from_bytes(&FWIMAGE_KEY_SEED);
        let config =
            "agent = 1\nvehicle = \"scout\"\nkey_file = \"agent1.key\"\n[limits]\nmax_v = 2.0\n";
        let info = BuildInfo {
            firmware_version: "0.3.1".into(),
            security_counter: None,
            target: "x86_64-unknown-linux-gnu".into(),
            build_id: "abc123".into(),
            created_unix: 1_700_000_000,
            config: config.into(),
        };
        let img = build(b"\x7fELF tiny payload", &info, &sk).expect("image builds");
        out.put("fwimage", "image", &[&[0u8][..], &img].concat());
        let req = Seed::new()
            .u8(1)
            .bytes8(b"1.2.3-rc1")
            .u8(0)
            .bytes8(b"aarch64-unknown-linux-gnu")
            .bytes8(b"deadbeef")
            .u64(1_700_000_000)
            .bytes16(config.as_bytes())
            .raw(b"\x7fELF payload");
        out.put("fwimage", "build", &req.0);
    }

    // nmea: line noise around a sentence in every chunking.
    out.put(
        "nmea",
        "noise",
        b"\x05\xb5\x62\x01\x07$GNRMC,123519.00,A,4807.038,N,01131.000,E,0.5,54.7,230394,,,A*5B\r\n$GNGGA,123519.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*59\r\n$GNGSA,A,3,01,02,03,04,,,,,,,,,1.8,0.9,1.5*2C\r\n",
    );

    // operator: every command word, in odd spellings.
    out.put(
        "operator",
        "words",
        b"stop\nHOLD\n  resume \ncontinue\nabort\nstatus\nhelp\n?\nstopp\n\n",
    );
    // operator: reports, good and bad, in the graph of `operator_graph`.
    out.put(
        "operator",
        "reports",
        b"report A B blocked\nREPORT b-a OPEN\nreport e3 open\nreport E1 A blocked\n\
report North-Gate-Depot blocked\nreport north-gate depot open\nreport B C open\n\
report A Q blocked\nreport A B\nreport e9 open\nreport\nreport A B C blocked\n",
    );

    // geojson: a few CTP instances, written back as GeoJSON graphs.
    let ctp_dir = root.join("corpus").join("ctp");
    let mut ctps: Vec<_> = std::fs::read_dir(&ctp_dir)
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default();
    ctps.sort();
    for path in ctps.iter().take(3) {
        let text = std::fs::read_to_string(path).expect("readable CTP seed");
        if let Ok(m) = base_core::load::parse_ctp(&text, "seed.graph") {
            let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("ctp");
            let json = outrider_fuzz::graph_to_geojson(&m.graph);
            out.put("geojson", &format!("ctp-{stem}.geojson"), json.as_bytes());
        }
    }

    println!("wrote {} generated seeds", out.written);
}
