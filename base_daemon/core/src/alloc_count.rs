//! Allocation counts of the planners' inner loop (a test that counts work, not
//! time): the unit-test binary's global allocator counts the allocations of
//! the thread that asked it to, so tests running beside stay uncounted.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use crate::planner::baseline::{RolloutScratch, risk_joint, run_policy_with};
use crate::sim::random::random_mission;
use crate::sim::{GoodSampler, SimLimits, TeamSim, rng};

struct Counting;

thread_local! {
    /// `Some(n)`: this thread counts, `n` allocations so far.
    static COUNT: Cell<Option<u64>> = const { Cell::new(None) };
}

fn bump() {
    // `try_with`: the slot may be gone while the thread exits.
    let _ = COUNT.try_with(|c| {
        if let Some(n) = c.get() {
            c.set(Some(n + 1));
        }
    });
}

// SAFETY: every call is forwarded to `System` unchanged; the counter is a
// const-initialised thread-local `Cell` without destructor, which neither
// allocates nor re-enters the allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: the caller's contract is `System`'s.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The allocations (and reallocations) `f` makes on this thread.
fn allocations<R>(f: impl FnOnce() -> R) -> (u64, R) {
    COUNT.with(|c| c.set(Some(0)));
    let r = f();
    let n = COUNT.with(|c| c.replace(None)).unwrap_or(0);
    (n, r)
}

#[test]
fn the_counter_counts() {
    let (n, v) = allocations(|| vec![1u8; 100]);
    assert_eq!(n, 1);
    drop(v);
    let (n, _) = allocations(|| 1 + 1);
    assert_eq!(n, 0);
}

/// The rollout loop before `RolloutScratch`: full goal trees and fresh
/// vectors every step.
fn reference_policy(sim: &mut TeamSim<'_>) -> Result<(), crate::sim::SimError> {
    while !sim.all_done() {
        let actions = risk_joint(
            sim.graph(),
            &sim.belief,
            sim.agents.iter().map(|a| (a.at, a.spec.goal, a.done())),
            0.0,
        );
        sim.step(&actions)?;
    }
    Ok(())
}

/// A rollout of the optimistic team policy (`collab`'s rollout policy) on
/// warm buffers allocates nothing, on every weather of a sample, and decides
/// exactly as the allocating loop it replaced did.
#[test]
fn a_warm_rollout_allocates_nothing() {
    for seed in [11, 12, 13] {
        let m = random_mission(50, 4, 0.5, seed);
        let limits = SimLimits::for_problem(&m.graph, &m.agents);
        let open = crate::sim::Weather::all_open(&m.graph);
        let start = TeamSim::new(&m.graph, &open, &m.agents, limits);
        let views = start.views();
        let pairs: Vec<_> = m.agents.iter().map(|a| (a.start, a.goal)).collect();
        let mut sampler = GoodSampler::new(&m.graph, &start.belief, &pairs);
        let mut r = rng(seed);
        let weathers: Vec<_> = (0..16)
            .map(|_| sampler.sample(&m.graph, &mut r, 64))
            .collect();
        let mut scratch = RolloutScratch::default();
        let mut counted = 0;
        for w in &weathers {
            let fresh = || TeamSim::resume(&m.graph, w, start.belief.clone(), &views, 0.0, limits);
            let mut reference = fresh();
            let expected = reference_policy(&mut reference);
            // Warm the buffers on this weather's rollout, then count a second one.
            let mut cold = fresh();
            let _ = run_policy_with(&mut cold, 0.0, &mut scratch);
            let mut sim = fresh();
            let (n, got) = allocations(|| run_policy_with(&mut sim, 0.0, &mut scratch));
            assert_eq!(n, 0, "seed {seed}: a warm rollout allocated {n} times");
            assert_eq!(got, expected);
            assert_eq!(sim.makespan_s().to_bits(), reference.makespan_s().to_bits());
            assert_eq!(sim.decisions, reference.decisions);
            assert_eq!(sim.belief, reference.belief);
            counted += 1;
        }
        assert_eq!(counted, weathers.len());
    }
}
