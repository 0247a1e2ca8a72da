//! `rad-core`: the numeric core of rad-wrappers.
//!
//! Pure Rust (ndarray, rand, thiserror), no Python. It owns the arithmetic of
//! Belaire et al., *Regret-based Defense in Adversarial Reinforcement Learning*
//! (AAMAS 2024): L∞/L2 balls and projections, neighbourhood sampling
//! `N(z) = {s : ‖s − z‖_p ≤ ε} ∩ bounds`, the per-step CCER regret reduction,
//! the analytic reward oracles used to score neighbours, and RAD-CHT's level weights.

pub mod attack;
pub mod ball;
pub mod cht;
pub mod critical;
pub mod error;
pub mod neighbourhood;
pub mod oracles;
pub mod regret;
pub mod rng;
pub mod schedule;

pub use ball::{Ball, Mode, Norm};
pub use error::{checked_size, CoreError, CoreResult, MAX_ELEMENTS};
pub use neighbourhood::{NeighbourhoodSampler, ObsScalar};
