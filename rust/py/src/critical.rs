//! Bindings of `rad_core::critical`: forced action sequences and the critical choice.

use crate::error::guarded;
use numpy::{IntoPyArray, PyArray2, PyArray3};
use pyo3::prelude::*;
use rad_core::critical;

/// `[S, n]` int64 forced sequences over `n_actions` actions (all, or `max_sequences` sampled).
#[pyfunction]
fn forced_sequences<'py>(
    py: Python<'py>,
    n_actions: usize,
    n: usize,
    max_sequences: usize,
    seed: u64,
    draw: u64,
) -> PyResult<Bound<'py, PyArray2<i64>>> {
    Ok(guarded(|| critical::discrete_sequences(n_actions, n, max_sequences, seed, draw))?.into_pyarray(py))
}

/// `[count, n, D]` float64 forced sequences uniform in the box `[low, high]`.
#[pyfunction]
fn forced_box_sequences<'py>(
    py: Python<'py>,
    low: Vec<f64>,
    high: Vec<f64>,
    n: usize,
    count: usize,
    seed: u64,
    draw: u64,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    Ok(guarded(|| critical::box_sequences(&low, &high, n, count, seed, draw))?.into_pyarray(py))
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
    Ok(())
}
