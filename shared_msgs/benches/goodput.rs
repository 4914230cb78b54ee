//! Goodput of the reliable class over the simulated 57600-baud radio at 0, 10
//! and 30 % frame loss (both directions), as a fraction of the loss-free
//! figure, of the limit `(1 − p) × loss-free` (each message needs `1/(1 − p)`
//! transmissions on average) and of the raw line rate, with the work it took
//! (retransmissions, of which spurious: already received); criterion times
//! the simulation itself. The transfer starts once the session is
//! established (the handshake retries on its own 1 s timer; a second table
//! for the deployed window includes it, as the figures of #16 did). Also
//! prints the RAM of one session, and the same table for the window deployed
//! before (8: the "before" of BENCHMARKS.md, same run) and for 32.
//!
//! `cargo bench -p shared_msgs --bench goodput -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion};
use shared_msgs::fault::{BITS_PER_BYTE, FaultConfig};
use shared_msgs::frame::LinkKey;
use shared_msgs::linksim::{GoodputReport, LinkSim, bulk_transfer, establish};
use shared_msgs::session::{LINK_WINDOW, Session, SessionConfig, entropy};
use shared_msgs::{
    AgentId, CommandId, EdgeId, Epoch, GeoPoint, MacroAction, MacroKind, Message, NodeId, PathNode,
    SenseTarget,
};

/// The deployed window.
const WINDOW: usize = LINK_WINDOW;
/// The window deployed before the goodput row of #16 (for the comparison).
const PREVIOUS_WINDOW: usize = 8;
const BAUD: u32 = 57_600;
const MESSAGES: u32 = 300;
const SEEDS: u64 = 5;
const LOSSES: [f32; 3] = [0.0, 0.1, 0.3];

/// A typical macro-action: 6 nodes, one sense target.
fn action() -> Message {
    let mut path = heapless::Vec::new();
    for i in 0..6u16 {
        let mut sense = heapless::Vec::new();
        if i == 3 {
            let _ = sense.push(SenseTarget {
                edge: EdgeId(77),
                toward: GeoPoint::from_degrees(42.3615, -71.0921),
            });
        }
        let _ = path.push(PathNode {
            node: NodeId(i),
            via: i.checked_sub(1).map(EdgeId),
            pos: GeoPoint::from_degrees(42.36 + f64::from(i) * 2e-4, -71.09),
            sense,
        });
    }
    Message::MacroAction(MacroAction {
        command: CommandId(1),
        epoch: Epoch(1),
        kind: MacroKind::Sense,
        path,
        sense_target: Some(EdgeId(77)),
        wait_ms: 0,
    })
}

fn run<const W: usize>(loss: f32, seed: u64, established: bool) -> GoodputReport {
    let a = Session::<W>::new(
        SessionConfig::new(AgentId::BASE, AgentId(1)),
        LinkKey::new([9; 32]),
        entropy::simulated(seed, 0, 1),
        0,
    );
    let b = Session::<W>::new(
        SessionConfig::new(AgentId(1), AgentId::BASE),
        LinkKey::new([9; 32]),
        entropy::simulated(seed, 1, 1),
        0,
    );
    let faults = |s| FaultConfig {
        loss,
        ..FaultConfig::radio_57600(s)
    };
    let mut sim: LinkSim<W, 64> = LinkSim::new(0, a, b, faults(seed), faults(seed + 1000));
    // Measure the reliable stream from an established session (the handshake
    // retries on its own 1 s timer and is not what this bench is about).
    if established {
        assert!(establish(&mut sim, 600_000), "no session");
    }
    bulk_transfer(&mut sim, &action(), MESSAGES, 3_600_000)
}

/// Mean report over the seeds; panics if a transfer did not finish (a bug).
fn mean<const W: usize>(loss: f32, established: bool) -> (f64, f64, f64, f64) {
    let reports: Vec<GoodputReport> = (0..SEEDS).map(|s| run::<W>(loss, s, established)).collect();
    assert!(
        reports.iter().all(|r| r.finished),
        "a transfer did not finish"
    );
    let n = reports.len() as f64;
    let avg = |f: &dyn Fn(&GoodputReport) -> f64| reports.iter().map(f).sum::<f64>() / n;
    (
        avg(&|r| r.payload_bytes_per_s()),
        avg(&|r| f64::from(r.retransmits)),
        avg(&|r| r.wire_bytes as f64),
        avg(&|r| f64::from(r.spurious)),
    )
}

fn table<const W: usize>(established: bool) {
    let line_rate = f64::from(BAUD / BITS_PER_BYTE);
    println!(
        "window {W} (size_of::<Session<{W}>>() = {} bytes), {}",
        core::mem::size_of::<Session<W>>(),
        if established {
            "from an established session"
        } else {
            "from t = 0, the handshake included"
        }
    );
    println!(
        "loss  payload B/s  vs loss-free  vs limit  vs line rate  retransmits  spurious  wire bytes"
    );
    let mut loss_free = None;
    for loss in LOSSES {
        let (goodput, retx, wire, spurious) = mean::<W>(loss, established);
        let base = *loss_free.get_or_insert(goodput);
        println!(
            "{:>3.0}%  {goodput:>11.0}  {:>12.3}  {:>8.3}  {:>12.3}  {retx:>11.1}  {spurious:>8.1}  {wire:>10.0}",
            loss * 100.0,
            goodput / base,
            goodput / (base * (1.0 - f64::from(loss))),
            goodput / line_rate
        );
    }
}

fn print_figures() {
    println!(
        "goodput of the reliable class: {MESSAGES} macro-actions A→B ({} B payload each), \
         {BAUD} baud both ways (line {} B/s), 20 ms latency, loss both ways, mean of {SEEDS} seeds",
        shared_msgs::frame::encode_payload(&action(), &mut [0u8; 256]).unwrap_or(0),
        BAUD / BITS_PER_BYTE
    );
    table::<WINDOW>(true);
    table::<WINDOW>(false);
    table::<PREVIOUS_WINDOW>(true);
    table::<PREVIOUS_WINDOW>(false);
    table::<32>(true);
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulate_300_macro_actions_57600_baud");
    group.sample_size(10);
    for loss in LOSSES {
        group.bench_with_input(BenchmarkId::from_parameter(loss), &loss, |b, &loss| {
            b.iter(|| black_box(run::<WINDOW>(loss, 1, true)))
        });
    }
    group.finish();
}

fn main() {
    print_figures();
    let mut c = Criterion::default().configure_from_args();
    bench(&mut c);
    c.final_summary();
}
