//! Analytic reward oracles `R(s, a)`: rewards of states the env is not in,
//! computed from observation and action alone.

pub mod highway;
pub mod mujoco;
