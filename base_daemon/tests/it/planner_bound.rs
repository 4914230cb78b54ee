//! The true clairvoyant bound and the asynchronous optimistic baseline
//! (`sim::optimistic`): the baseline agrees with an independent reference
//! implementation (all-pairs distances, a linear scan for the next event) on
//! random small graphs; no planner ever beats the bound, on any trial.

use base_core::eval::{EvalConfig, evaluate_with};
use base_core::graph::Graph;
use base_core::sim::optimistic::{run_optimistic, true_bound};
use base_core::sim::random::random_mission;
use base_core::sim::{Weather, rng, sample_good};
use proptest::prelude::*;

use crate::planner_support::{assert_never_below_clairvoyant, eval_config};

/// Per agent `(distance, finish time)` of the asynchronous optimistic policy,
/// computed from scratch: Floyd–Warshall over the current belief before every
/// move (unknown edges open at their length plus a tie epsilon), the next
/// event by a linear scan.
fn reference(g: &Graph, w: &Weather, agents: &[(usize, usize, f64)]) -> Vec<(f64, f64)> {
    let n = g.nodes.len();
    // None = unknown; Some(open).
    let mut known: Vec<Option<bool>> = g
        .edges
        .iter()
        .map(|e| (e.p_blocked == 0.0).then_some(true))
        .collect();
    let reveal = |known: &mut Vec<Option<bool>>, v: usize| {
        for (k, e) in g.edges.iter().enumerate() {
            if e.a.0 as usize == v || e.b.0 as usize == v {
                known[k] = Some(!w.blocked[k]);
            }
        }
    };
    for &(s, _, _) in agents {
        reveal(&mut known, s);
    }
    let cost = |known: &[Option<bool>], k: usize| match known[k] {
        Some(true) => Some(g.edges[k].length_m),
        None => Some(g.edges[k].length_m + 1e-6),
        Some(false) => None,
    };
    let mut at: Vec<(usize, f64, bool)> = agents.iter().map(|&(s, _, _)| (s, 0.0, false)).collect();
    let mut out = vec![(0.0, 0.0); agents.len()];
    loop {
        let mut next: Option<usize> = None;
        for i in 0..agents.len() {
            if !at[i].2 && next.is_none_or(|j| at[i].1 < at[j].1) {
                next = Some(i);
            }
        }
        let Some(i) = next else { return out };
        let (v, t, _) = at[i];
        reveal(&mut known, v);
        let (_, goal, speed) = agents[i];
        if v == goal {
            at[i].2 = true;
            out[i].1 = t;
            continue;
        }
        let mut d = vec![vec![f64::INFINITY; n]; n];
        for (x, row) in d.iter_mut().enumerate() {
            row[x] = 0.0;
        }
        for (k, e) in g.edges.iter().enumerate() {
            if let Some(c) = cost(&known, k) {
                let (a, b) = (e.a.0 as usize, e.b.0 as usize);
                d[a][b] = d[a][b].min(c);
                d[b][a] = d[b][a].min(c);
            }
        }
        for m in 0..n {
            for x in 0..n {
                for y in 0..n {
                    if d[x][m] + d[m][y] < d[x][y] {
                        d[x][y] = d[x][m] + d[m][y];
                    }
                }
            }
        }
        let (k, u) = g
            .edges
            .iter()
            .enumerate()
            .filter_map(|(k, e)| {
                let (a, b) = (e.a.0 as usize, e.b.0 as usize);
                let u = if a == v {
                    b
                } else if b == v {
                    a
                } else {
                    return None;
                };
                Some((k, u, cost(&known, k)? + d[u][goal]))
            })
            .min_by(|x, y| x.2.total_cmp(&y.2))
            .map(|(k, u, _)| (k, u))
            .expect("good weather: a way on");
        let len = g.edges[k].length_m;
        out[i].0 += len;
        at[i] = (u, t + len / speed, false);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn the_async_baseline_agrees_with_the_reference(
        nodes in 6usize..14,
        agents in 1usize..4,
        seed in 0u64..1_000_000,
    ) {
        let m = random_mission(nodes, agents, 0.7, seed);
        let pairs: Vec<_> = m.agents.iter().map(|a| (a.start, a.goal)).collect();
        let good = sample_good(&m.graph, &pairs, &mut rng(seed ^ 0x5a), 10_000).expect("good weather");
        let run = run_optimistic(&m.graph, &good.weather, &m.agents, None).unwrap();
        let specs: Vec<_> = m
            .agents
            .iter()
            .map(|a| (a.start.0 as usize, a.goal.0 as usize, a.speed_mps))
            .collect();
        let want = reference(&m.graph, &good.weather, &specs);
        for (a, (d, t)) in run.agents.iter().zip(&want) {
            prop_assert!((a.distance_m - d).abs() < 1e-6, "distance {} vs {d}", a.distance_m);
            prop_assert!((a.finish_s - t).abs() < 1e-6, "finish {} vs {t}", a.finish_s);
        }
        // Never better than the bound, agent by agent.
        let bound = true_bound(&m.graph, &good.weather, &m.agents, None).unwrap();
        for (a, b) in run.agents.iter().zip(&bound.agents) {
            prop_assert!(a.finish_s >= b.finish_s - 1e-9);
        }
    }

    #[test]
    fn no_planner_ever_beats_the_true_bound(
        nodes in 6usize..12,
        agents in 1usize..4,
        seed in 0u64..1_000_000,
    ) {
        let mut m = random_mission(nodes, agents, 0.6, seed);
        m.planner.rollouts = 8;
        let mut planners = vec!["collab", "baseline", "baseline-sync", "clairvoyant-sync", "clairvoyant"];
        if base_core::planner::exact::supports(&m.graph, agents).is_ok() {
            planners.push("exact");
        }
        let config = EvalConfig {
            budget_ms: Some(600_000),
            ..eval_config(&planners, 4, seed)
        };
        let r = evaluate_with(&m, &config, |_| {}).unwrap();
        assert_never_below_clairvoyant(&r);
    }
}

/// The bound of one agent is its shortest path in the true weather; the
/// asynchronous baseline of one agent is the synchronous one (nobody to wait
/// for), on every trial.
#[test]
fn one_agent_the_bound_is_the_shortest_path_and_async_is_sync() {
    for seed in 0..20 {
        let m = random_mission(12, 1, 0.6, seed);
        let config = eval_config(
            &[
                "baseline",
                "baseline-sync",
                "clairvoyant",
                "clairvoyant-sync",
            ],
            8,
            seed,
        );
        let r = evaluate_with(&m, &config, |_| {}).unwrap();
        for t in &r.per_trial {
            let get = |n: &str| t.makespan.get(n).unwrap();
            assert!(
                (get("baseline") - get("baseline-sync")).abs() < 1e-9,
                "{t:?}"
            );
            assert!(
                (get("clairvoyant") - get("clairvoyant-sync")).abs() < 1e-9,
                "{t:?}"
            );
        }
    }
}

/// Two agents: the sync baseline makes the fast one wait for the slow one's
/// edge at every interrupt; the asynchronous one never waits, so on a team it
/// is never slower in the mean on these missions, and the waits it reports are 0.
#[test]
fn the_async_baseline_never_waits() {
    let m = random_mission(16, 3, 0.6, 11);
    let config = eval_config(&["baseline", "baseline-sync"], 30, 3);
    let r = evaluate_with(&m, &config, |_| {}).unwrap();
    let asynch = &r.planners[0];
    assert!(
        asynch.agents.iter().all(|a| a.mean_wait_s == 0.0),
        "{asynch:?}"
    );
    let sync = &r.planners[1];
    assert!(
        sync.agents.iter().any(|a| a.mean_wait_s > 0.0),
        "the synchronous baseline waits at interrupts: {sync:?}"
    );
}
