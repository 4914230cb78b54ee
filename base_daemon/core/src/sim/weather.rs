//! Weathers: one joint sample of every edge's state for a trial, drawn from the
//! priors (or from a belief) with a seeded RNG. Trial `i` of an evaluation uses
//! a seed derived from `(seed, i)`, so every planner meets the same weathers
//! (common random numbers).

use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use shared_msgs::{EdgeId, NodeId};

use crate::belief::{Belief, EdgeState};
use crate::graph::Graph;

/// The RNG every random choice in the simulator and planners uses.
pub type SimRng = Xoshiro256PlusPlus;

/// A seeded [`SimRng`].
pub fn rng(seed: u64) -> SimRng {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// A seed for item `index` of a stream seeded with `seed` (SplitMix64 of both),
/// so nearby seeds and indices give unrelated streams.
pub fn derive_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform draw in [0, 1).
pub fn uniform(rng: &mut impl Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The true state of every edge in one trial.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Weather {
    /// Per edge: true = impassable.
    pub blocked: Vec<bool>,
}

impl Weather {
    /// Every edge open.
    pub fn all_open(graph: &Graph) -> Self {
        Weather {
            blocked: vec![false; graph.edges.len()],
        }
    }

    /// Each edge blocked independently with its `p_blocked`.
    pub fn sample(graph: &Graph, rng: &mut impl Rng) -> Self {
        Weather {
            blocked: graph
                .edges
                .iter()
                .map(|e| e.p_blocked > 0.0 && uniform(rng) < e.p_blocked)
                .collect(),
        }
    }

    /// Known edges as the belief says, unknown ones drawn from their priors.
    pub fn sample_given(graph: &Graph, belief: &Belief, rng: &mut impl Rng) -> Self {
        Weather {
            blocked: graph
                .edges
                .iter()
                .enumerate()
                .map(
                    |(i, e)| match belief.edges.get(i).copied().unwrap_or(EdgeState::Unknown) {
                        EdgeState::Open => false,
                        EdgeState::Blocked => true,
                        EdgeState::Unknown => e.p_blocked > 0.0 && uniform(rng) < e.p_blocked,
                    },
                )
                .collect(),
        }
    }

    pub fn is_blocked(&self, e: EdgeId) -> bool {
        self.blocked.get(e.0 as usize).copied().unwrap_or(true)
    }

    /// The blocked edges, in index order.
    pub fn blocked_edges(&self) -> impl Iterator<Item = EdgeId> + '_ {
        self.blocked
            .iter()
            .enumerate()
            .filter(|(_, b)| **b)
            .map(|(i, _)| EdgeId(i as u16))
    }

    /// Connected-component label per node over the open edges.
    pub fn components(&self, graph: &Graph) -> Vec<usize> {
        let n = graph.nodes.len();
        let mut label = vec![usize::MAX; n];
        let mut stack = Vec::new();
        for s in 0..n {
            if label[s] != usize::MAX {
                continue;
            }
            label[s] = s;
            stack.push(s);
            while let Some(u) = stack.pop() {
                for &e in graph.incident(NodeId(u as u16)) {
                    if self.is_blocked(e) {
                        continue;
                    }
                    let v = graph.edge(e).other(NodeId(u as u16)).0 as usize;
                    if v < n && label[v] == usize::MAX {
                        label[v] = s;
                        stack.push(v);
                    }
                }
            }
        }
        label
    }

    /// Good weather: every `(from, to)` pair connected over open edges.
    pub fn connects(
        &self,
        graph: &Graph,
        pairs: impl IntoIterator<Item = (NodeId, NodeId)>,
    ) -> bool {
        let label = self.components(graph);
        pairs.into_iter().all(|(a, b)| {
            matches!((label.get(a.0 as usize), label.get(b.0 as usize)), (Some(x), Some(y)) if x == y)
        })
    }
}

/// A good weather and how many bad ones were drawn (and rejected) before it.
#[derive(Clone, Debug, PartialEq)]
pub struct GoodWeather {
    pub weather: Weather,
    pub rejected: usize,
}

/// Draws weathers from the priors until one connects every pair; `None` after
/// `max_tries` bad draws.
pub fn sample_good(
    graph: &Graph,
    pairs: &[(NodeId, NodeId)],
    rng: &mut impl Rng,
    max_tries: usize,
) -> Option<GoodWeather> {
    for rejected in 0..max_tries {
        let w = Weather::sample(graph, rng);
        if w.connects(graph, pairs.iter().copied()) {
            return Some(GoodWeather {
                weather: w,
                rejected,
            });
        }
    }
    None
}

/// Draws a weather consistent with `belief` that connects every pair; after
/// `max_tries` bad draws returns the last draw anyway (the caller's belief then
/// makes good weather very unlikely, and any consistent sample is informative).
pub fn sample_good_given(
    graph: &Graph,
    belief: &Belief,
    pairs: &[(NodeId, NodeId)],
    rng: &mut impl Rng,
    max_tries: usize,
) -> Weather {
    let mut w = Weather::sample_given(graph, belief, rng);
    for _ in 1..max_tries.max(1) {
        if w.connects(graph, pairs.iter().copied()) {
            break;
        }
        w = Weather::sample_given(graph, belief, rng);
    }
    w
}
