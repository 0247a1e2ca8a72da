//! A Rust twin of highway-env (Farama-Foundation/HighwayEnv 1.12): the same roads, vehicles,
//! observations and rewards, step for step, and numpy's `Generator(PCG64(SeedSequence(seed)))`
//! draws bit for bit, so `reset(seed)` builds the scene highway-env builds.
//!
//! Layout: [`geom`] (numpy float semantics), [`lane`], [`network`], [`vehicle`], [`road`]
//! (act/step, IDM/MOBIL, collisions), [`observation`] (Kinematics), [`env`] (the `AbstractEnv`
//! loop), [`scenario`] (one module per env class), [`scene`] (the scene an observation describes), [`state`] (export/import), [`rng`].

pub mod env;
pub mod error;
pub mod geom;
pub mod lane;
pub mod network;
pub mod observation;
pub mod rng;
pub mod road;
pub mod scenario;
pub mod scene;
pub mod spawn;
pub mod state;
pub mod value;
pub mod vehicle;

pub use env::{Env, Info, StepOut};
pub use error::{HighwayError, Result};
pub use value::{Dict, Value};
