//! Costs of the coordinator's durability path: one fsync'd journal append,
//! recovering a mission's journal, and a whole virtual mission through the
//! coordinator (planner included) with scripted agents.

#[path = "../tests/it/support/mod.rs"]
#[allow(unused_imports)]
mod support;

use std::hint::black_box;

use base_core::coordinator::Coordinator;
use base_core::journal::{Journal, recover};
use base_core::planner::baseline::Baseline;
use criterion::{Criterion, criterion_group, criterion_main};

use support::exec::Weather;
use support::harness::{Harness, sim_config};

fn fig7_run() -> Harness {
    let m = support::fig7_mission();
    let w = Weather::with_blocked(&m.graph, &[2]);
    let mut h = Harness::new(m, Box::new(Baseline), w, sim_config());
    assert!(h.run(1000));
    h
}

fn benches(c: &mut Criterion) {
    let h = fig7_run();
    let records = h.journal.clone();
    let result = records
        .iter()
        .find(|r| matches!(r, base_core::coordinator::Record::Result { .. }))
        .cloned()
        .expect("a result record");

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bench.journal");
    let (mut j, _) = Journal::open(&path).unwrap();
    c.bench_function("journal_append_fsync_result", |b| {
        b.iter(|| j.append(black_box(&result)).unwrap())
    });

    let path2 = dir.path().join("mission.journal");
    let (mut j2, _) = Journal::open(&path2).unwrap();
    for _ in 0..100 {
        for r in &records {
            j2.append(r).unwrap();
        }
    }
    let bytes = std::fs::read(&path2).unwrap();
    let n = records.len() * 100;
    c.bench_function(&format!("journal_recover_{n}_records"), |b| {
        b.iter(|| recover(&path2, black_box(&bytes)).unwrap())
    });

    let m = support::fig7_mission();
    c.bench_function("coordinator_replay_fig7_journal", |b| {
        b.iter(|| {
            Coordinator::open(m.clone(), "baseline", sim_config(), black_box(&records), 0).unwrap()
        })
    });
    c.bench_function("coordinator_fig7_mission_baseline", |b| b.iter(fig7_run));
}

criterion_group!(coordinator, benches);
criterion_main!(coordinator);
