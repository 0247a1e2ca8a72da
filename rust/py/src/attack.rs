//! `_core.AttackKernel` (projection and signed steps) and `_core.round_toward`.

use crate::error::{guarded, lock, to_py};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use rad_core::attack::{self, AttackStepper};
use rad_core::{Ball, CoreError, Norm, ObsScalar};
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
    fn new(eps: Vec<f64>, low: Vec<f64>, high: Vec<f64>, norm: &str, unit: f64, seed: u64) -> PyResult<Self> {
        let norm: Norm = norm.parse().map_err(to_py)?;
        let ball = Ball::new(norm, eps).map_err(to_py)?;
        let s = AttackStepper::new(ball, low, high, unit, seed).map_err(to_py)?;
        Ok(AttackKernel { inner: Mutex::new(s) })
    }

    /// `point` projected onto the ball around `centre` and the bounds.
    fn project<'py>(
        &self,
        py: Python<'py>,
        centre: PyReadonlyArray2<'py, f64>,
        point: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let out = guarded(|| lock(&self.inner, "self", KERNEL)?.project(centre.as_array(), point.as_array()))?;
        Ok(out.into_pyarray(py))
    }

    /// One signed step along `grad` (plus `noise` times Gaussian noise), then projection.
    #[pyo3(signature = (centre, point, grad, step_size, noise=0.0))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        centre: PyReadonlyArray2<'py, f64>,
        point: PyReadonlyArray2<'py, f64>,
        grad: PyReadonlyArray2<'py, f64>,
        step_size: Vec<f64>,
        noise: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let out = guarded(|| {
            lock(&self.inner, "self", KERNEL)?.step(centre.as_array(), point.as_array(), grad.as_array(), &step_size, noise)
        })?;
        Ok(out.into_pyarray(py))
    }

    /// Restarts every noise stream from `seed`.
    fn reseed(&self, seed: u64) -> PyResult<()> {
        lock(&self.inner, "self", KERNEL).map_err(to_py)?.reseed(seed);
        Ok(())
    }
}

fn round_typed<'py, T: ObsScalar + numpy::Element>(
    py: Python<'py>,
    centre: PyReadonlyArray2<'py, T>,
    point: PyReadonlyArray2<'py, f64>,
    low: &[f64],
    high: &[f64],
) -> PyResult<Bound<'py, PyAny>> {
    let out = guarded(|| attack::round_toward(centre.as_array(), point.as_array(), low, high))?;
    Ok(out.into_pyarray(py).into_any())
}

/// `point` clipped to the bounds and rounded into `centre`'s dtype toward `centre`.
#[pyfunction]
pub fn round_toward<'py>(
    py: Python<'py>,
    centre: &Bound<'py, PyAny>,
    point: PyReadonlyArray2<'py, f64>,
    low: Vec<f64>,
    high: Vec<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    if let Ok(c) = centre.extract::<PyReadonlyArray2<'py, f32>>() {
        return round_typed(py, c, point, &low, &high);
    }
    if let Ok(c) = centre.extract::<PyReadonlyArray2<'py, f64>>() {
        return round_typed(py, c, point, &low, &high);
    }
    if let Ok(c) = centre.extract::<PyReadonlyArray2<'py, u8>>() {
        return round_typed(py, c, point, &low, &high);
    }
    let described = match centre.cast::<numpy::PyUntypedArray>() {
        Ok(a) => format!("an array of dtype {} and {} dimensions", a.dtype(), a.ndim()),
        Err(_) => format!("a {}", centre.get_type().name()?),
    };
    Err(to_py(CoreError::invalid("centre", format!("got {described}: pass a 2-D float32, float64 or uint8 array [N, D]"))))
}

/// Adds this module's classes and functions to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<AttackKernel>()?;
    m.add_function(wrap_pyfunction!(round_toward, m)?)?;
    Ok(())
}
