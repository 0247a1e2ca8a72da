//! Bindings of `rad_core::schedule`: `every_mask`, `bernoulli_mask`, `TopFractionKernel`.

use crate::error::{guarded, lock, to_py};
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use rad_core::schedule::{self, TopFraction};
use std::sync::Mutex;

/// Which `(step, episode)` pairs `Every(t_adv, offset)` attacks, as a bool array.
#[pyfunction]
#[pyo3(signature = (steps, episodes, t_adv, offset = 0))]
fn every_mask<'py>(py: Python<'py>, steps: Vec<u64>, episodes: Vec<u64>, t_adv: u64, offset: u64) -> PyResult<Bound<'py, PyArray1<bool>>> {
    Ok(guarded(|| schedule::every_mask(&steps, &episodes, t_adv, offset))?.into_pyarray(py))
}

/// Which `(step, episode)` pairs `Bernoulli(p, seed)` attacks, as a bool array.
#[pyfunction]
fn bernoulli_mask<'py>(py: Python<'py>, steps: Vec<u64>, episodes: Vec<u64>, p: f64, seed: u64) -> PyResult<Bound<'py, PyArray1<bool>>> {
    Ok(guarded(|| schedule::bernoulli_mask(&steps, &episodes, p, seed))?.into_pyarray(py))
}

/// The noun of this kernel's poisoned-lock error.
const KERNEL: &str = "selector";

/// The online top-fraction selector behind a lock.
#[pyclass(module = "rad_wrappers._core", name = "TopFractionKernel")]
pub struct TopFractionKernel {
    inner: Mutex<TopFraction>,
}

#[pymethods]
impl TopFractionKernel {
    /// See `_core.pyi`.
    #[new]
    #[pyo3(signature = (fraction, window, seed))]
    fn new(fraction: f64, window: usize, seed: u64) -> PyResult<Self> {
        Ok(TopFractionKernel { inner: Mutex::new(TopFraction::new(fraction, window, seed).map_err(to_py)?) })
    }

    /// Admits each score in turn; `True` where it is in the top fraction.
    fn admit<'py>(&self, py: Python<'py>, scores: Vec<f64>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let out = guarded(|| lock(&self.inner, "self", KERNEL)?.admit_all(&scores))?;
        Ok(out.into_pyarray(py))
    }

    /// Forgets every score.
    fn clear(&self) -> PyResult<()> {
        lock(&self.inner, "self", KERNEL).map_err(to_py)?.clear();
        Ok(())
    }

    /// Forgets every score and restarts the tie-breaking stream from `seed`.
    fn reseed(&self, seed: u64) -> PyResult<()> {
        lock(&self.inner, "self", KERNEL).map_err(to_py)?.reseed(seed);
        Ok(())
    }

    /// Scores currently in the window.
    #[getter]
    fn seen(&self) -> PyResult<usize> {
        Ok(lock(&self.inner, "self", KERNEL).map_err(to_py)?.seen())
    }

    /// The admitted fraction.
    #[getter]
    fn fraction(&self) -> PyResult<f64> {
        Ok(lock(&self.inner, "self", KERNEL).map_err(to_py)?.fraction())
    }

    /// The window length.
    #[getter]
    fn window(&self) -> PyResult<usize> {
        Ok(lock(&self.inner, "self", KERNEL).map_err(to_py)?.window())
    }
}

/// Adds this module's classes and functions to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(every_mask, m)?)?;
    m.add_function(wrap_pyfunction!(bernoulli_mask, m)?)?;
    m.add_class::<TopFractionKernel>()?;
    Ok(())
}
