//! `_core.ccer_regret`.

use crate::error::guarded;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

/// `(regret [N], neighbour_min [N])` from the observed reward `[N]` and the neighbours' rewards `[N, K]`.
#[pyfunction]
pub fn ccer_regret<'py>(
    py: Python<'py>,
    reward: PyReadonlyArray1<'py, f64>,
    neighbour_rewards: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
    let (r, m) = guarded(|| rad_core::regret::ccer_regret(reward.as_array(), neighbour_rewards.as_array()))?;
    Ok((r.into_pyarray(py), m.into_pyarray(py)))
}
