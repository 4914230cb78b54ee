//! Base station ⇄ agent over a simulated faulty 57600-baud radio.
//!
//! Runs the real link sessions (authenticated frames, selective repeat,
//! heartbeats) through the seeded fault injector on a simulated clock and a
//! scripted but realistic exchange: Hello/Welcome, a series of macro-actions and
//! their results, an interrupt from the base, 5 Hz telemetry from the agent
//! and the link's own heartbeats, a radio outage and optionally an agent reboot.
//! Prints a summary of what each side sent, received, suppressed and rejected.
//!
//! `cargo run -p shared_msgs --example link_demo -- [--loss 0.2] [--seed N]
//!   [--outage START_S:DURATION_S | --outage none] [--reboot-at S] [--seconds S]`

use std::process::ExitCode;

use shared_msgs::fault::{FaultConfig, FaultyChannel};
use shared_msgs::frame::{LinkKey, RejectReason};
use shared_msgs::linksim::{LinkSim, Side, SimApp, bulk_transfer};
use shared_msgs::nvstore::{RamStore, next_session};
use shared_msgs::schema::{SCHEMA_HASH, check_hello, check_welcome};
use shared_msgs::session::{
    Event, LINK_WINDOW, LinkState, Session, SessionConfig, SessionStats, entropy,
};
use shared_msgs::{
    AgentId, AgentState, CommandId, EdgeId, Enu, Epoch, EstimatorHealth, GeoPoint, Hello,
    Interrupt, MacroAction, MacroKind, MacroResult, Message, MessageTag, NodeId, Observation,
    Outcome, PROTOCOL_VERSION, PathNode, PrimitiveKind, SenseTarget, Telemetry, VehicleClass,
    Welcome,
};

/// The deployed window.
const WINDOW: usize = LINK_WINDOW;
const AGENT: AgentId = AgentId(1);
/// Macro-actions the base hands out.
const COMMANDS: u32 = 6;
/// Simulated execution time of one macro-action on the agent.
const EXECUTE_MS: u64 = 7_000;
/// The base interrupts the command that is running at this instant.
const INTERRUPT_AT_MS: u64 = 17_000;
const TELEMETRY_PERIOD_MS: u64 = 200;

struct Options {
    loss: f32,
    seed: u64,
    outage: Option<(u64, u64)>,
    reboot_at: Option<u64>,
    seconds: u64,
}

const USAGE: &str = "usage: link_demo [--loss P] [--seed N] [--outage START_S:DURATION_S|none] [--reboot-at S] [--seconds S]";

/// The options, or `None` for `--help`.
fn parse_args() -> Result<Option<Options>, String> {
    let mut o = Options {
        loss: 0.1,
        seed: 1,
        outage: Some((30_000, 12_000)),
        reboot_at: None,
        seconds: 60,
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || args.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--loss" => {
                let v = value()?;
                o.loss = v
                    .parse::<f32>()
                    .ok()
                    .filter(|l| (0.0..=1.0).contains(l))
                    .ok_or_else(|| format!("--loss {v}: expected a probability in [0, 1]"))?;
            }
            "--seed" => {
                let v = value()?;
                o.seed = v
                    .parse()
                    .map_err(|_| format!("--seed {v}: expected an unsigned integer"))?;
            }
            "--outage" => {
                let v = value()?;
                o.outage = if v == "none" {
                    None
                } else {
                    let (s, d) = v.split_once(':').ok_or_else(|| {
                        format!("--outage {v}: expected START_S:DURATION_S or none")
                    })?;
                    let secs = |x: &str| {
                        x.parse::<f64>()
                            .ok()
                            .filter(|x| *x >= 0.0)
                            .map(|x| (x * 1000.0) as u64)
                            .ok_or_else(|| {
                                format!("--outage {v}: '{x}' is not a number of seconds")
                            })
                    };
                    Some((secs(s)?, secs(d)?))
                };
            }
            "--reboot-at" => {
                let v = value()?;
                let s: f64 = v
                    .parse()
                    .map_err(|_| format!("--reboot-at {v}: expected seconds"))?;
                o.reboot_at = Some((s * 1000.0) as u64);
            }
            "--seconds" => {
                let v = value()?;
                o.seconds = v
                    .parse()
                    .map_err(|_| format!("--seconds {v}: expected whole seconds"))?;
            }
            "-h" | "--help" => return Ok(None),
            other => return Err(format!("unknown argument {other} (try --help)")),
        }
    }
    Ok(Some(o))
}

fn faults(o: &Options, seed: u64) -> FaultConfig {
    let mut f = FaultConfig {
        loss: o.loss,
        duplicate: 0.02,
        reorder: 0.02,
        corrupt: 0.02,
        ..FaultConfig::radio_57600(seed)
    };
    if let Some((start, dur)) = o.outage {
        f.add_outage(start, dur);
    }
    f
}

fn macro_action(cmd: u32, epoch: u32, start: u16) -> Message {
    let mut path = heapless::Vec::new();
    for i in 0..5u16 {
        let node = start + i;
        let mut sense = heapless::Vec::new();
        if i == 4 && cmd.is_multiple_of(2) {
            let _ = sense.push(SenseTarget {
                edge: EdgeId(100 + node),
                toward: GeoPoint::from_degrees(42.3612, -71.0925),
            });
        }
        let _ = path.push(PathNode {
            node: NodeId(node),
            via: i.checked_sub(1).map(|_| EdgeId(node)),
            pos: GeoPoint::from_degrees(42.36 + f64::from(node) * 1.5e-4, -71.09),
            sense,
        });
    }
    let sense = cmd.is_multiple_of(2);
    Message::MacroAction(MacroAction {
        command: CommandId(cmd),
        epoch: Epoch(epoch),
        kind: if sense {
            MacroKind::Sense
        } else {
            MacroKind::GoToGoal
        },
        path,
        sense_target: sense.then_some(EdgeId(100 + start + 4)),
        wait_ms: 0,
    })
}

fn hello(boot: u32, state: Option<AgentState>) -> Message {
    Message::Hello(Hello {
        protocol_version: PROTOCOL_VERSION,
        schema_hash: SCHEMA_HASH,
        agent: AGENT,
        vehicle: VehicleClass::Scout,
        boot,
        state,
    })
}

/// Per-side application bookkeeping.
#[derive(Default)]
struct Log {
    sent: [u32; 16],
    delivered: [u32; 16],
    /// Postcard payload bytes of the reliable messages delivered.
    delivered_bytes: u64,
    telemetry_delivered: u32,
    transitions: Vec<(u64, LinkState)>,
    restarts: Vec<(u64, u32)>,
    commands_seen: Vec<u32>,
    /// (command, outcome) of each result the base received.
    results: Vec<(u32, Outcome)>,
    send_refused: u32,
}

fn tag_index(tag: MessageTag) -> usize {
    MessageTag::ALL.iter().position(|t| *t == tag).unwrap_or(0)
}

struct Mission {
    log: [Log; 2],
    /// Reliable messages waiting for window space, per side (never dropped).
    backlog: [Vec<Message>; 2],
    // Base.
    next_command: u32,
    epoch: u32,
    interrupt_sent: bool,
    // Agent.
    boot: u32,
    running: Option<(u32, u64)>,
    interrupt_for: Option<u32>,
    last_command: Option<u32>,
    node: u16,
    next_telemetry: u64,
    stop_at: u64,
}

impl Mission {
    fn queue(&mut self, side: Side, msg: Message) {
        self.backlog[side as usize].push(msg);
    }

    fn flush(&mut self, side: Side, now: u64, s: &mut Session<WINDOW>) {
        let i = side as usize;
        while !self.backlog[i].is_empty() && s.can_send() {
            let msg = self.backlog[i].remove(0);
            let tag = msg.tag();
            match s.send(now, msg) {
                Ok(()) => self.log[i].sent[tag_index(tag)] += 1,
                Err(e) => {
                    eprintln!("t={now} ms: {side:?} cannot send {tag:?}: {e}");
                    self.log[i].send_refused += 1;
                }
            }
        }
    }

    fn base_on_message(&mut self, now: u64, msg: Message) {
        match msg {
            Message::Hello(h) => {
                if let Err(e) = check_hello(&h) {
                    eprintln!("t={now} ms: base refuses Hello: {e}");
                    return;
                }
                let pending = h.state.as_ref().and_then(|s| s.pending_result.as_ref());
                self.queue(
                    Side::A,
                    Message::Welcome(Welcome {
                        protocol_version: PROTOCOL_VERSION,
                        schema_hash: SCHEMA_HASH,
                        epoch: Epoch(self.epoch),
                        result_accepted: pending.map(|r| r.command),
                    }),
                );
                // A (re)booted agent holds position at a node: plan and issue a new command.
                self.issue();
            }
            Message::MacroResult(r) => {
                self.log[0].results.push((r.command.0, r.outcome));
                if r.command.0 + 1 == self.next_command {
                    self.issue();
                }
            }
            _ => {}
        }
    }

    fn issue(&mut self) {
        if self.next_command > COMMANDS {
            return;
        }
        let cmd = self.next_command;
        self.next_command += 1;
        let start = (cmd as u16 - 1) * 4;
        self.queue(Side::A, macro_action(cmd, self.epoch, start));
    }

    fn agent_on_message(&mut self, now: u64, msg: Message) {
        match msg {
            Message::Welcome(w) => {
                if let Err(e) = check_welcome(&w) {
                    eprintln!("t={now} ms: agent refuses Welcome: {e}");
                }
            }
            Message::MacroAction(m) => {
                // Exactly-once across reboots is by command id.
                if self.last_command.is_some_and(|c| m.command.0 <= c) {
                    return;
                }
                self.log[1].commands_seen.push(m.command.0);
                self.last_command = Some(m.command.0);
                self.running = Some((m.command.0, now + EXECUTE_MS));
            }
            Message::Interrupt(i) => {
                if let Some((cmd, _)) = self.running.filter(|(c, _)| *c == i.command.0) {
                    // Finish the current primitive (1 s), then report.
                    self.running = Some((cmd, now + 1_000));
                    self.interrupt_for = Some(cmd);
                }
            }
            _ => {}
        }
    }

    fn result(&self, cmd: u32, interrupted: bool) -> Message {
        let mut observations = heapless::Vec::new();
        if cmd.is_multiple_of(2) {
            let _ = observations.push(Observation {
                edge: EdgeId(100 + self.node),
                traversable: cmd.is_multiple_of(4),
            });
        }
        Message::MacroResult(MacroResult {
            command: CommandId(cmd),
            epoch: Epoch(self.epoch),
            outcome: if interrupted {
                Outcome::Interrupted
            } else {
                Outcome::Succeeded
            },
            final_node: NodeId(self.node),
            observations,
            elapsed_ms: EXECUTE_MS as u32,
            waited_ms: 0,
            distance_dm: 520,
            failure: None,
        })
    }
}

impl SimApp<WINDOW> for Mission {
    fn on_event(&mut self, side: Side, now: u64, event: Event, _s: &mut Session<WINDOW>) {
        let i = side as usize;
        match event {
            Event::Message(m) => {
                self.log[i].delivered[tag_index(m.tag())] += 1;
                let mut body = [0u8; shared_msgs::frame::MAX_PAYLOAD];
                self.log[i].delivered_bytes +=
                    shared_msgs::frame::encode_payload(&m, &mut body).unwrap_or(0) as u64;
                match side {
                    Side::A => self.base_on_message(now, m),
                    Side::B => self.agent_on_message(now, m),
                }
            }
            Event::Telemetry(_) => self.log[i].telemetry_delivered += 1,
            Event::LinkState(s) => self.log[i].transitions.push((now, s)),
            Event::PeerRestarted { session } => self.log[i].restarts.push((now, session)),
            Event::PeerHeartbeat(_) => {}
        }
    }

    fn poll(&mut self, side: Side, now: u64, s: &mut Session<WINDOW>) {
        match side {
            Side::A => {
                if !self.interrupt_sent && now >= INTERRUPT_AT_MS && self.next_command > 1 {
                    // Another agent finished: interrupt this one (DESIGN.md "Interrupts").
                    self.interrupt_sent = true;
                    self.queue(
                        Side::A,
                        Message::Interrupt(Interrupt {
                            epoch: Epoch(self.epoch),
                            command: CommandId(self.next_command - 1),
                        }),
                    );
                }
            }
            Side::B => {
                if let Some((cmd, done_at)) = self.running
                    && now >= done_at
                {
                    self.running = None;
                    self.node += 4;
                    let interrupted = self.interrupt_for == Some(cmd);
                    let r = self.result(cmd, interrupted);
                    self.queue(Side::B, r);
                }
                if now >= self.next_telemetry {
                    self.next_telemetry = now + TELEMETRY_PERIOD_MS;
                    let t = Telemetry {
                        pos: Enu::new(now as f32 / 1000.0, f32::from(self.node)),
                        heading: 0.3,
                        speed_mps: if self.running.is_some() { 1.5 } else { 0.0 },
                        primitive: if self.running.is_some() {
                            PrimitiveKind::Navigate
                        } else {
                            PrimitiveKind::Idle
                        },
                        command: self.running.map(|(c, _)| CommandId(c)),
                        path_index: 0,
                        health: EstimatorHealth::Ok,
                    };
                    if s.send(now, Message::Telemetry(t)).is_ok() {
                        self.log[1].sent[tag_index(MessageTag::Telemetry)] += 1;
                    }
                }
            }
        }
        self.flush(side, now, s);
    }

    fn next_wakeup(&self) -> Option<u64> {
        let mut t = self.next_telemetry;
        if let Some((_, done)) = self.running {
            t = t.min(done);
        }
        if !self.interrupt_sent {
            t = t.min(INTERRUPT_AT_MS);
        }
        Some(t.min(self.stop_at))
    }
}

/// The demo's link key (a fixed demo value; real keys come from key files).
fn key() -> LinkKey {
    LinkKey::new([0x5a; 32])
}

fn sessions(seed: u64) -> Result<(Session<WINDOW>, Session<WINDOW>, RamStore), String> {
    let mut base_store = RamStore::with_boot_counter(41);
    let mut agent_store = RamStore::with_boot_counter(6);
    let base_id = next_session(&mut base_store).map_err(|e| format!("base boot counter: {e}"))?;
    let agent_id =
        next_session(&mut agent_store).map_err(|e| format!("agent boot counter: {e}"))?;
    Ok((
        Session::new(
            SessionConfig {
                boot_hint: base_id,
                ..SessionConfig::new(AgentId::BASE, AGENT)
            },
            key(),
            entropy::simulated(seed, 0, base_id),
            0,
        ),
        Session::new(
            SessionConfig {
                boot_hint: agent_id,
                ..SessionConfig::new(AGENT, AgentId::BASE)
            },
            key(),
            entropy::simulated(seed, 1, agent_id),
            0,
        ),
        agent_store,
    ))
}

fn row(name: &str, a: impl std::fmt::Display, b: impl std::fmt::Display) {
    println!("  {name:<38} {a:>12} {b:>12}");
}

fn print_summary(o: &Options, sim: &LinkSim<WINDOW, 64>, m: &Mission, exactly_once: bool) {
    let (a, b): (SessionStats, SessionStats) = (sim.a.stats(), sim.b.stats());
    println!(
        "\nOutrider link demo: base ⇄ agent {AGENT}, {} simulated s, seed {}, 57600 baud, loss {:.0}% + 2% dup/reorder/corrupt, outage {}{}",
        o.seconds,
        o.seed,
        o.loss * 100.0,
        o.outage.map_or("none".into(), |(s, d)| format!(
            "{} s at {} s",
            d / 1000,
            s / 1000
        )),
        o.reboot_at.map_or(String::new(), |t| format!(
            ", agent reboot at {} s",
            t / 1000
        )),
    );
    println!("\n  {:<38} {:>12} {:>12}", "", "base", "agent");
    for tag in MessageTag::ALL {
        let i = tag_index(tag);
        let sent = (m.log[0].sent[i], m.log[1].sent[i]);
        if sent != (0, 0) {
            row(&format!("{tag:?} sent by application"), sent.0, sent.1);
        }
    }
    for tag in MessageTag::ALL {
        let i = tag_index(tag);
        let got = (m.log[0].delivered[i], m.log[1].delivered[i]);
        if got != (0, 0) {
            row(&format!("{tag:?} received by application"), got.0, got.1);
        }
    }
    row(
        "telemetry delivered (latest-value)",
        m.log[0].telemetry_delivered,
        m.log[1].telemetry_delivered,
    );
    row(
        "telemetry sent / superseded",
        format!("{} / {}", a.telemetry_sent, a.telemetry_superseded),
        format!("{} / {}", b.telemetry_sent, b.telemetry_superseded),
    );
    row(
        "telemetry expired / stale dropped",
        format!("{} / {}", a.telemetry_expired, a.telemetry_stale),
        format!("{} / {}", b.telemetry_expired, b.telemetry_stale),
    );
    row("frames sent", a.link.frames_sent, b.link.frames_sent);
    row(
        "frames received (authentic, fresh)",
        a.link.frames_received,
        b.link.frames_received,
    );
    row("retransmissions", a.link.retransmits, b.link.retransmits);
    row(
        "  of which timer expiries / fast",
        format!("{} / {}", a.timeouts, a.fast_retransmits),
        format!("{} / {}", b.timeouts, b.fast_retransmits),
    );
    row(
        "duplicates suppressed (reliable)",
        a.duplicates,
        b.duplicates,
    );
    row(
        "pure acks / heartbeats sent",
        format!("{} / {}", a.acks_sent, a.heartbeats_sent),
        format!("{} / {}", b.acks_sent, b.heartbeats_sent),
    );
    row("bytes on the wire (sent)", a.bytes_sent, b.bytes_sent);
    for r in RejectReason::ALL {
        let (x, y) = (a.rejects.get(r), b.rejects.get(r));
        if x + y > 0 {
            row(&format!("rejected: {r}"), x, y);
        }
    }
    row("rejected total", a.rejects.total(), b.rejects.total());
    let ms = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
    row(
        "SRTT / RTO (ms)",
        format!("{} / {}", ms(sim.a.rtt().srtt_ms()), sim.a.rtt().rto_ms()),
        format!("{} / {}", ms(sim.b.rtt().srtt_ms()), sim.b.rtt().rto_ms()),
    );
    row(
        "receive loss estimate",
        format!("{}‰", a.link.loss_permille),
        format!("{}‰", b.link.loss_permille),
    );
    row("peer restarts seen", a.peer_restarts, b.peer_restarts);
    for (i, who) in ["base", "agent"].iter().enumerate() {
        let mut t: Vec<String> = Vec::new();
        let mut reboot = o.reboot_at.filter(|_| i == 1);
        for (at, state) in &m.log[i].transitions {
            if let Some(r) = reboot.filter(|r| at >= r) {
                t.push(format!("[reboot@{:.1}s]", r as f64 / 1000.0));
                reboot = None;
            }
            t.push(format!("{state}@{:.1}s", *at as f64 / 1000.0));
        }
        println!("  link states seen by {who:<6}: {}", t.join(" → "));
        if i == 1 && o.reboot_at.is_some() {
            println!(
                "  (agent column and its states restart at its reboot: a new session starts Lost)"
            );
        }
        for (t, s) in &m.log[i].restarts {
            println!(
                "  {who} saw the peer restart at {:.1} s (new session {s})",
                *t as f64 / 1000.0
            );
        }
    }
    let ch = |c: &FaultyChannel<64>| {
        let s = c.stats();
        format!(
            "{} pushed: {} lost, {} outage, {} corrupted, {} duplicated, {} reordered",
            s.pushed, s.lost, s.outage_dropped, s.corrupted, s.duplicated, s.reordered
        )
    };
    println!("  radio base→agent: {}", ch(&sim.a_to_b));
    println!("  radio agent→base: {}", ch(&sim.b_to_a));
    let secs = o.seconds as f64;
    println!(
        "  reliable payload delivered: base→agent {} B, agent→base {} B (a light mission load)",
        m.log[1].delivered_bytes, m.log[0].delivered_bytes
    );
    println!(
        "  radio airtime used: base {:.1}%, agent {:.1}% of 5760 B/s",
        a.bytes_sent as f64 / (5760.0 * secs) * 100.0,
        b.bytes_sent as f64 / (5760.0 * secs) * 100.0
    );
    let results: Vec<String> = m.log[0]
        .results
        .iter()
        .map(|(c, o)| format!("{c}:{o:?}"))
        .collect();
    println!("  results received by the base: {}", results.join(", "));
    println!(
        "  commands executed by the agent: {:?}; every command exactly once: {}",
        m.log[1].commands_seen,
        if exactly_once { "yes" } else { "NO" }
    );
    println!(
        "  send refusals (window full, retried later): {} base, {} agent",
        m.log[0].send_refused, m.log[1].send_refused
    );
}

/// Saturates the link with macro-actions at the chosen loss (no outage) and
/// compares with a loss-free run: the reliable class's goodput.
fn print_bulk_goodput(o: &Options) {
    let run = |loss: f32| {
        let mut f = FaultConfig {
            loss,
            ..FaultConfig::radio_57600(o.seed)
        };
        let (a, b) = (f.clone(), {
            f.seed ^= 0xa5a5_5a5a;
            f
        });
        let base = Session::new(
            SessionConfig::new(AgentId::BASE, AGENT),
            key(),
            entropy::simulated(o.seed, 0, 1),
            0,
        );
        let agent = Session::new(
            SessionConfig::new(AGENT, AgentId::BASE),
            key(),
            entropy::simulated(o.seed, 1, 1),
            0,
        );
        let mut sim: LinkSim<WINDOW, 64> = LinkSim::new(0, base, agent, a, b);
        bulk_transfer(&mut sim, &macro_action(2, 1, 0), 200, 3_600_000)
    };
    let clean = run(0.0);
    let lossy = run(o.loss);
    println!(
        "  bulk reliable goodput, 200 macro-actions: {:.0} B/s at {:.0}% loss = {:.2} of the loss-free {:.0} B/s ({} retransmissions){}",
        lossy.payload_bytes_per_s(),
        o.loss * 100.0,
        lossy.payload_bytes_per_s() / clean.payload_bytes_per_s().max(1.0),
        clean.payload_bytes_per_s(),
        lossy.retransmits,
        if lossy.finished {
            ""
        } else {
            " — DID NOT FINISH"
        }
    );
}

fn main() -> ExitCode {
    let o = match parse_args() {
        Ok(Some(o)) => o,
        Ok(None) => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("link_demo: {e}\n{USAGE}");
            return ExitCode::FAILURE;
        }
    };
    let (base, agent, mut agent_store) = match sessions(o.seed) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("link_demo: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut sim: LinkSim<WINDOW, 64> = LinkSim::new(
        0,
        base,
        agent,
        faults(&o, o.seed),
        faults(&o, o.seed ^ 0xa5a5_5a5a),
    );
    let stop = o.seconds * 1000;
    let mut m = Mission {
        log: [Log::default(), Log::default()],
        backlog: [Vec::new(), Vec::new()],
        next_command: 1,
        epoch: 1,
        interrupt_sent: false,
        boot: sim.b.config().boot_hint,
        running: None,
        interrupt_for: None,
        last_command: None,
        node: 0,
        next_telemetry: 0,
        stop_at: stop,
    };
    m.queue(Side::B, hello(m.boot, None));
    if let Some(t) = o.reboot_at.filter(|t| *t < stop) {
        sim.run_until(t, &mut m);
        // The agent reboots: new session id from its boot counter, application
        // state from its persisted last command, and a new Hello.
        let id = match next_session(&mut agent_store) {
            Ok(id) => id,
            Err(e) => {
                eprintln!("link_demo: agent boot counter: {e}");
                return ExitCode::FAILURE;
            }
        };
        sim.replace(
            Side::B,
            Session::new(
                SessionConfig {
                    boot_hint: id,
                    ..SessionConfig::new(AGENT, AgentId::BASE)
                },
                key(),
                entropy::simulated(o.seed, 1, id),
                t,
            ),
        );
        m.boot = id;
        m.running = None;
        m.backlog[1].clear();
        let state = AgentState {
            node: NodeId(m.node),
            last_command: m.last_command.map(CommandId),
            pending_result: None,
        };
        m.queue(Side::B, hello(id, Some(state)));
    }
    sim.run_until(stop, &mut m);
    let seen = &m.log[1].commands_seen;
    let mut sorted = seen.clone();
    sorted.dedup();
    let exactly_once = sorted.len() == seen.len();
    print_summary(&o, &sim, &m, exactly_once);
    print_bulk_goodput(&o);
    if exactly_once {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
