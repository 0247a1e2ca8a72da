//! Bindings of `rad_core::critical`: forced action sequences and the critical choice.

use crate::args::PyIndex;
use crate::error::guarded;
use numpy::{IntoPyArray, PyArray2, PyArray3};
use pyo3::prelude::*;
use rad_core::critical;

/// `[S, n]` int64 forced sequences over `n_actions` actions (all, or `max_sequences` sampled).
#[pyfunction]
fn forced_sequences<'py>(
    py: Python<'py>,
    n_actions: PyIndex,
    n: PyIndex,
    max_sequences: PyIndex,
    seed: PyIndex,
    draw: PyIndex,
) -> PyResult<Bound<'py, PyArray2<i64>>> {
    crate::error::guard_py(|| {
        let out = guarded(|| {
            critical::discrete_sequences(n_actions.get("n_actions")?, n.get("n")?, max_sequences.get("max_sequences")?, seed.get("seed")?, draw.get("draw")?)
        })?;
        Ok(out.into_pyarray(py))
    })
}

/// `[count, n, D]` float64 forced sequences uniform in the box `[low, high]`.
#[pyfunction]
fn forced_box_sequences<'py>(
    py: Python<'py>,
    low: Vec<f64>,
    high: Vec<f64>,
    n: PyIndex,
    count: PyIndex,
    seed: PyIndex,
    draw: PyIndex,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    crate::error::guard_py(|| {
        let out = guarded(|| critical::box_sequences(&low, &high, n.get("n")?, count.get("max_sequences")?, seed.get("seed")?, draw.get("draw")?))?;
        Ok(out.into_pyarray(py))
    })
}

/// The index of the first largest damage if it exceeds `delta`, else `None`.
#[pyfunction]
fn critical_choice(damages: Vec<f64>, delta: f64) -> PyResult<Option<usize>> {
    guarded(|| critical::critical_choice(&damages, delta))
}

/// Adds this module's classes and functions to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(forced_sequences, m)?)?;
    m.add_function(wrap_pyfunction!(forced_box_sequences, m)?)?;
    m.add_function(wrap_pyfunction!(critical_choice, m)?)?;
    m.add("MAX_SEQUENCES", critical::MAX_SEQUENCES)?;
    Ok(())
}
