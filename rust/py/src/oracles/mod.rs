//! Bindings of the analytic reward oracles.

use pyo3::prelude::*;

pub(crate) mod dmc;
pub(crate) mod highway;
pub(crate) mod mujoco;

/// Adds the oracle classes and functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    mujoco::register(m)?;
    highway::register(m)?;
    dmc::register(m)?;
    Ok(())
}
