//! Bindings of `rad_core::cht`: RAD-CHT's Poisson level weights.

use crate::args::PyIndex;
use crate::error::guarded;
use pyo3::prelude::*;
use rad_core::cht;

/// The weights over levels `0..k−1` of a level-`k` player (Poisson(`k − 1`), truncated, renormalised).
#[pyfunction]
fn poisson_level_weights(k: PyIndex) -> PyResult<Vec<f64>> {
    crate::error::guard_py(|| {
        // Any int: one past i64 is refused by the core's own range check on `k`, as `k > MAX_LEVELS`.
        guarded(|| cht::poisson_level_weights(k.get::<i64>("k")?))
    })
}

/// Adds this module's functions and constants to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(poisson_level_weights, m)?)?;
    m.add("MAX_LEVELS", cht::MAX_LEVELS)?;
    Ok(())
}
