//! A Rust twin of highway-env (Farama-Foundation/HighwayEnv 1.12): the same roads, vehicles,
//! observations and rewards, step for step, and numpy's `Generator(PCG64(SeedSequence(seed)))`
//! draws bit for bit, so `reset(seed)` builds the scene highway-env builds.

pub mod rng;
