//! Offline simulation of a team on the abstract graph: weather sampling
//! ([`weather`]) and the event-driven team simulator with the interrupt rule
//! ([`team`]), and the true speeds `eval` may give agents ([`pace`]). The
//! evaluation engine and the rollout-based planners both run on it.

pub mod optimistic;
pub mod pace;
pub mod random;
pub mod team;
pub mod weather;

pub use pace::{PaceModel, TruePace};
pub use team::{ProgramBuffers, SimAgent, SimError, SimLimits, TeamSim};
pub use weather::{
    GoodSampler, GoodWeather, SimRng, Weather, derive_seed, rng, sample_good, sample_good_given,
    uniform,
};
