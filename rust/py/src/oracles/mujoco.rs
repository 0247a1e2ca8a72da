//! Bindings of the mujoco reward oracle.

use pyo3::prelude::*;

/// Adds this oracle's classes and functions to the module.
pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
