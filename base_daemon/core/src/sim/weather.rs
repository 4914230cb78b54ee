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
        Flood::default().connects(graph, &self.blocked, pairs)
    }
}

/// Connectivity over open edges with reusable buffers: floods only the
/// components that hold a pair's first node, and stops at the first pair
/// left apart.
#[derive(Clone, Debug, Default)]
struct Flood {
    /// Per node: the flood that reached it (0: none yet).
    label: Vec<u32>,
    stack: Vec<u16>,
}

impl Flood {
    fn connects(
        &mut self,
        graph: &Graph,
        blocked: &[bool],
        pairs: impl IntoIterator<Item = (NodeId, NodeId)>,
    ) -> bool {
        let n = graph.nodes.len();
        self.label.clear();
        self.label.resize(n, 0);
        let mut floods = 0u32;
        for (a, b) in pairs {
            let (ai, bi) = (a.0 as usize, b.0 as usize);
            if ai >= n || bi >= n {
                return false;
            }
            if self.label[ai] == 0 {
                floods += 1;
                self.label[ai] = floods;
                self.stack.clear();
                self.stack.push(a.0);
                while let Some(u) = self.stack.pop() {
                    for &e in graph.incident(NodeId(u)) {
                        if blocked.get(e.0 as usize).copied().unwrap_or(true) {
                            continue;
                        }
                        let v = graph.edge(e).other(NodeId(u)).0;
                        if let Some(l) = self.label.get_mut(v as usize)
                            && *l == 0
                        {
                            *l = floods;
                            self.stack.push(v);
                        }
                    }
                }
            }
            if self.label[bi] != self.label[ai] {
                return false;
            }
        }
        true
    }
}

/// Draws weathers consistent with one belief, conditioned on good weather,
/// as [`sample_good_given`] does and with the same random stream, but set up
/// once per belief: the known edges are copied, only the unknown edges with
/// `p_blocked > 0` are drawn (each by one integer compare, exactly
/// `uniform(rng) < p_blocked`), and the connectivity check reuses its buffers.
#[derive(Clone, Debug)]
pub struct GoodSampler {
    /// The known part of every draw (unknown edges: false).
    known: Vec<bool>,
    /// Unknown edges with `p_blocked > 0`, in index order, and their
    /// threshold: blocked iff the top 53 bits of the draw are below it.
    draws: Vec<(usize, u64)>,
    pairs: Vec<(NodeId, NodeId)>,
    flood: Flood,
}

impl GoodSampler {
    pub fn new(graph: &Graph, belief: &Belief, pairs: &[(NodeId, NodeId)]) -> Self {
        let mut known = Vec::with_capacity(graph.edges.len());
        let mut draws = Vec::new();
        for (i, e) in graph.edges.iter().enumerate() {
            let state = belief.edges.get(i).copied().unwrap_or(EdgeState::Unknown);
            known.push(state == EdgeState::Blocked);
            if state == EdgeState::Unknown && e.p_blocked > 0.0 {
                draws.push((i, bernoulli_threshold(e.p_blocked)));
            }
        }
        GoodSampler {
            known,
            draws,
            pairs: pairs.to_vec(),
            flood: Flood::default(),
        }
    }

    /// One draw consistent with the belief, without the good-weather condition.
    fn draw_into(&self, blocked: &mut Vec<bool>, rng: &mut impl Rng) {
        blocked.clear();
        blocked.extend_from_slice(&self.known);
        for &(i, t) in &self.draws {
            blocked[i] = (rng.next_u64() >> 11) < t;
        }
    }

    /// [`sample_good_given`]: the first draw that connects every pair, or the
    /// last of `max_tries` draws.
    pub fn sample(&mut self, graph: &Graph, rng: &mut impl Rng, max_tries: usize) -> Weather {
        let mut blocked = Vec::with_capacity(self.known.len());
        self.draw_into(&mut blocked, rng);
        for _ in 1..max_tries.max(1) {
            if self
                .flood
                .connects(graph, &blocked, self.pairs.iter().copied())
            {
                break;
            }
            self.draw_into(&mut blocked, rng);
        }
        Weather { blocked }
    }
}

/// The integer form of `uniform(rng) < p`: `uniform` is `k · 2⁻⁵³` for the top
/// 53 bits `k` of a draw, and `k · 2⁻⁵³ < p` iff `k < ⌈p · 2⁵³⌉` (the product
/// is exact: a power-of-two scaling).
fn bernoulli_threshold(p: f64) -> u64 {
    let scaled = (p * (1u64 << 53) as f64).ceil();
    if scaled >= (1u64 << 53) as f64 {
        1u64 << 53
    } else if scaled > 0.0 {
        scaled as u64
    } else {
        0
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
    GoodSampler::new(graph, belief, pairs).sample(graph, rng, max_tries)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::random::random_mission;

    /// The sampling loop before `GoodSampler`: whole-belief draws through
    /// `uniform`, connectivity from every component label.
    fn reference(
        graph: &Graph,
        belief: &Belief,
        pairs: &[(NodeId, NodeId)],
        rng: &mut SimRng,
        max_tries: usize,
    ) -> Weather {
        let connects = |w: &Weather| {
            let label = w.components(graph);
            pairs
                .iter()
                .all(|&(a, b)| label[a.0 as usize] == label[b.0 as usize])
        };
        let mut w = Weather::sample_given(graph, belief, rng);
        for _ in 1..max_tries.max(1) {
            if connects(&w) {
                break;
            }
            w = Weather::sample_given(graph, belief, rng);
        }
        w
    }

    #[test]
    fn good_sampler_draws_the_reference_weathers_from_the_same_stream() {
        for seed in 0..10 {
            let m = random_mission(30, 3, 0.9, seed);
            let mut belief = Belief::prior(&m.graph);
            // Some known edges, both ways.
            for e in 0..m.graph.edges.len() {
                if e % 5 == 0 {
                    belief.observe(EdgeId(e as u16), e % 10 == 0);
                }
            }
            let pairs: Vec<_> = m.agents.iter().map(|a| (a.start, a.goal)).collect();
            let mut sampler = GoodSampler::new(&m.graph, &belief, &pairs);
            let (mut r1, mut r2) = (rng(seed), rng(seed));
            for tries in [1, 2, 64, 64, 4096] {
                let got = sampler.sample(&m.graph, &mut r1, tries);
                let want = reference(&m.graph, &belief, &pairs, &mut r2, tries);
                assert_eq!(got, want, "seed {seed}");
                assert_eq!(
                    got.connects(&m.graph, pairs.iter().copied()),
                    want.connects(&m.graph, pairs.iter().copied())
                );
            }
            assert_eq!(r1.next_u64(), r2.next_u64());
        }
    }

    #[test]
    fn the_integer_threshold_is_the_float_compare() {
        for p in [1e-300, 1e-17, 0.1, 0.25, 0.3, 0.5, 0.999_999, 1.0, 1.5] {
            let t = bernoulli_threshold(p);
            for k in [0u64, 1, t.saturating_sub(1), t, t + 1, (1 << 53) - 1] {
                let k = k.min((1 << 53) - 1);
                let float = (k as f64) * (1.0 / (1u64 << 53) as f64) < p;
                assert_eq!(k < t, float, "p {p} k {k}");
            }
        }
    }
}
