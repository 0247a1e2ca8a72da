//! Bindings of `rad_core::schedule`: `every_mask`, `bernoulli_mask`, `TopFractionKernel`.

use crate::args::{u64_list, PyIndex};
use crate::error::{guarded, lock};
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use rad_core::schedule::{self, TopFraction};
use rad_core::CoreError;
use std::sync::Mutex;

/// Which `(step, episode)` pairs `Every(t_adv, offset)` attacks, as a bool array.
#[pyfunction]
#[pyo3(signature = (steps, episodes, t_adv, offset = PyIndex::of(0)), text_signature = "(steps, episodes, t_adv, offset=0)")]
fn every_mask<'py>(
    py: Python<'py>,
    steps: &Bound<'py, PyAny>,
    episodes: &Bound<'py, PyAny>,
    t_adv: PyIndex,
    offset: PyIndex,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    crate::error::guard_py(|| {
        let out = guarded(|| {
            let (t_adv, offset) = (t_adv.get("t_adv")?, offset.get("offset")?);
            schedule::every_mask(&u64_list(steps, "steps")?, &u64_list(episodes, "episodes")?, t_adv, offset)
        })?;
        Ok(out.into_pyarray(py))
    })
}

/// Which `(step, episode)` pairs `Bernoulli(p, seed)` attacks, as a bool array.
#[pyfunction]
fn bernoulli_mask<'py>(py: Python<'py>, steps: &Bound<'py, PyAny>, episodes: &Bound<'py, PyAny>, p: f64, seed: PyIndex) -> PyResult<Bound<'py, PyArray1<bool>>> {
    crate::error::guard_py(|| {
        let out = guarded(|| {
            let seed = seed.get("seed")?;
            schedule::bernoulli_mask(&u64_list(steps, "steps")?, &u64_list(episodes, "episodes")?, p, seed)
        })?;
        Ok(out.into_pyarray(py))
    })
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
    fn new(fraction: f64, window: PyIndex, seed: PyIndex) -> PyResult<Self> {
        guarded(|| Ok::<_, CoreError>(TopFractionKernel { inner: Mutex::new(TopFraction::new(fraction, window.get("window")?, seed.get("seed")?)?) }))
    }

    /// Admits each score in turn; `True` where it is in the top fraction.
    fn admit<'py>(&self, py: Python<'py>, scores: Vec<f64>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        crate::error::guard_py(|| {
            let out = guarded(|| lock(&self.inner, KERNEL)?.admit_all(&scores))?;
            Ok(out.into_pyarray(py))
        })
    }

    /// Forgets every score.
    fn clear(&self) -> PyResult<()> {
        crate::error::guard_py(|| {
            guarded(|| {
                lock(&self.inner, KERNEL)?.clear();
                Ok::<_, CoreError>(())
            })
        })
    }

    /// Forgets every score and restarts the tie-breaking stream from `seed`.
    fn reseed(&self, seed: PyIndex) -> PyResult<()> {
        crate::error::guard_py(|| {
            guarded(|| {
                let seed = seed.get("seed")?;
                lock(&self.inner, KERNEL)?.reseed(seed);
                Ok::<_, CoreError>(())
            })
        })
    }

    /// Scores currently in the window.
    #[getter]
    fn seen(&self) -> PyResult<usize> {
        guarded(|| Ok::<_, CoreError>(lock(&self.inner, KERNEL)?.seen()))
    }

    /// The admitted fraction.
    #[getter]
    fn fraction(&self) -> PyResult<f64> {
        guarded(|| Ok::<_, CoreError>(lock(&self.inner, KERNEL)?.fraction()))
    }

    /// The window length.
    #[getter]
    fn window(&self) -> PyResult<usize> {
        guarded(|| Ok::<_, CoreError>(lock(&self.inner, KERNEL)?.window()))
    }
}

/// Adds this module's classes and functions to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(every_mask, m)?)?;
    m.add_function(wrap_pyfunction!(bernoulli_mask, m)?)?;
    m.add_class::<TopFractionKernel>()?;
    Ok(())
}
