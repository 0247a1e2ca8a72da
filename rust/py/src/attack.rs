//! `_core.AttackKernel` (projection and signed steps) and `_core.round_toward`.

use crate::args::{f64_array, ObsArray, PyIndex};
use crate::error::{guarded, lock, to_py};
use crate::with_obs;
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use rad_core::attack::{self, AttackStepper};
use rad_core::{Ball, CoreError, Norm};
use std::sync::Mutex;

/// The noun of this kernel's poisoned-lock error.
const KERNEL: &str = "attack kernel";

/// The threat set of one attack and its noise streams, behind a lock.
#[pyclass(module = "rad_wrappers._core", name = "AttackKernel")]
pub struct AttackKernel {
    inner: Mutex<AttackStepper>,
}

#[pymethods]
impl AttackKernel {
    /// See `_core.pyi`.
    #[new]
    #[pyo3(signature = (eps, low, high, norm, unit, seed))]
    fn new(eps: Vec<f64>, low: Vec<f64>, high: Vec<f64>, norm: &str, unit: f64, seed: PyIndex) -> PyResult<Self> {
        crate::error::guard_py(|| {
            guarded(|| {
                let norm: Norm = norm.parse()?;
                let ball = Ball::new(norm, eps)?;
                let s = AttackStepper::new(ball, low, high, unit, seed.get("seed")?)?;
                Ok::<_, CoreError>(AttackKernel { inner: Mutex::new(s) })
            })
        })
    }

    /// `point` projected onto the ball around `centre` and the bounds (float64 `[N, D]`, any layout).
    fn project<'py>(&self, py: Python<'py>, centre: &Bound<'py, PyAny>, point: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        crate::error::guard_py(|| {
            let out = guarded(|| {
                let (c, p) = (f64_array::<ndarray::Ix2>(centre, "centre")?, f64_array::<ndarray::Ix2>(point, "point")?);
                lock(&self.inner, KERNEL)?.project(c.as_array(), p.as_array())
            })?;
            Ok(out.into_pyarray(py))
        })
    }

    /// One signed step along `grad` (plus `noise` times Gaussian noise), then projection.
    #[pyo3(signature = (centre, point, grad, step_size, noise=0.0))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        centre: &Bound<'py, PyAny>,
        point: &Bound<'py, PyAny>,
        grad: &Bound<'py, PyAny>,
        step_size: Vec<f64>,
        noise: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        crate::error::guard_py(|| {
            let out = guarded(|| {
                let c = f64_array::<ndarray::Ix2>(centre, "centre")?;
                let p = f64_array::<ndarray::Ix2>(point, "point")?;
                let g = f64_array::<ndarray::Ix2>(grad, "grad")?;
                lock(&self.inner, KERNEL)?.step(c.as_array(), p.as_array(), g.as_array(), &step_size, noise)
            })?;
            Ok(out.into_pyarray(py))
        })
    }

    /// Restarts every noise stream from `seed`.
    fn reseed(&self, seed: PyIndex) -> PyResult<()> {
        crate::error::guard_py(|| {
            guarded(|| {
                let seed: u64 = seed.get("seed")?;
                lock(&self.inner, KERNEL)?.reseed(seed);
                Ok::<_, CoreError>(())
            })
        })
    }
}

/// `point` clipped to the bounds and rounded into `centre`'s dtype toward `centre`.
#[pyfunction]
pub fn round_toward<'py>(
    py: Python<'py>,
    centre: &Bound<'py, PyAny>,
    point: &Bound<'py, PyAny>,
    low: Vec<f64>,
    high: Vec<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    crate::error::guard_py(|| {
        let (centre, point) = guarded(|| Ok::<_, CoreError>((ObsArray::read(centre, "centre")?, f64_array::<ndarray::Ix2>(point, "point")?)))?;
        with_obs!(centre, c => {
            let view = c.as_array();
            let shape = format!("{:?}", view.shape());
            let view = view
                .into_dimensionality::<ndarray::Ix2>()
                .map_err(|_| to_py(CoreError::shape("centre", "a 2-D array [N, D] (flattened observations)", shape)))?;
            let out = guarded(|| attack::round_toward(view, point.as_array(), &low, &high))?;
            Ok(out.into_pyarray(py).into_any())
        })
    })
}

/// Adds this module's classes and functions to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<AttackKernel>()?;
    m.add_function(wrap_pyfunction!(round_toward, m)?)?;
    Ok(())
}
