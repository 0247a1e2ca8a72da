//! Bindings of `rad_core::cht`: RAD-CHT's Poisson level weights.

use crate::error::guarded;
use pyo3::prelude::*;
use rad_core::cht;

/// The weights over levels `0..k−1` of a level-`k` player (Poisson(`k − 1`), truncated, renormalised).
#[pyfunction]
fn poisson_level_weights(k: i64) -> PyResult<Vec<f64>> {
    guarded(|| cht::poisson_level_weights(k))
}

/// Adds this module's functions and constants to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(poisson_level_weights, m)?)?;
    m.add("MAX_LEVELS", cht::MAX_LEVELS)?;
    Ok(())
}
