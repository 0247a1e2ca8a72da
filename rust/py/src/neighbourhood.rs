//! `_core.NeighbourhoodKernel`: the batched neighbourhood sampler.

use crate::error::{guarded, to_py};
use numpy::{IntoPyArray, PyArrayDyn, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use rad_core::{Ball, Mode, NeighbourhoodSampler, Norm, ObsScalar};
use std::sync::Mutex;

/// Output elements from which a call releases the GIL.
const DETACH_THRESHOLD: usize = 1 << 14;

/// Holds the sampler state (one random stream per row) behind a lock.
#[pyclass(module = "rad_wrappers._core", name = "NeighbourhoodKernel")]
pub struct NeighbourhoodKernel {
    pub(crate) inner: Mutex<NeighbourhoodSampler>,
    k: usize,
}

fn sample_typed<'py, T: ObsScalar + numpy::Element>(
    py: Python<'py>,
    kernel: &NeighbourhoodKernel,
    obs: PyReadonlyArray2<'py, T>,
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let view = obs.as_array();
    let work = || {
        guarded(|| {
            let mut s = kernel.inner.lock().map_err(|_| rad_core::CoreError::invalid("self", "the sampler's lock is poisoned"))?;
            s.sample(view.view())
        })
    };
    // Releasing the GIL costs more than a small batch takes: only large ones do.
    let out = if view.len() * kernel.k >= DETACH_THRESHOLD { py.detach(work)? } else { work()? };
    Ok(out.into_dyn().into_pyarray(py))
}

#[pymethods]
impl NeighbourhoodKernel {
    /// See `_core.pyi`.
    #[new]
    #[pyo3(signature = (eps, low, high, k, norm, mode, include_centre, seed))]
    #[allow(clippy::too_many_arguments)]
    fn new(eps: Vec<f64>, low: Vec<f64>, high: Vec<f64>, k: usize, norm: &str, mode: &str, include_centre: bool, seed: u64) -> PyResult<Self> {
        let norm: Norm = norm.parse().map_err(to_py)?;
        let mode: Mode = mode.parse().map_err(to_py)?;
        let ball = Ball::new(norm, eps).map_err(to_py)?;
        let s = NeighbourhoodSampler::new(ball, k, mode, include_centre, low, high, seed).map_err(to_py)?;
        Ok(NeighbourhoodKernel { inner: Mutex::new(s), k })
    }

    /// `[N, K, D]` samples for `[N, D]` observations (float32, float64 or uint8).
    fn sample<'py>(&self, py: Python<'py>, obs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        if let Ok(a) = obs.extract::<PyReadonlyArray2<'py, f32>>() {
            return Ok(sample_typed(py, self, a)?.into_any());
        }
        if let Ok(a) = obs.extract::<PyReadonlyArray2<'py, f64>>() {
            return Ok(sample_typed(py, self, a)?.into_any());
        }
        if let Ok(a) = obs.extract::<PyReadonlyArray2<'py, u8>>() {
            return Ok(sample_typed(py, self, a)?.into_any());
        }
        let described = match obs.cast::<numpy::PyUntypedArray>() {
            Ok(a) => format!("an array of dtype {} and {} dimensions", a.dtype(), a.ndim()),
            Err(_) => format!("a {}", obs.get_type().name()?),
        };
        Err(to_py(rad_core::CoreError::invalid(
            "obs",
            format!("got {described}: pass a 2-D float32, float64 or uint8 array [N, D]"),
        )))
    }

    /// Restarts every row's stream from `seed`.
    fn reseed(&self, seed: u64) -> PyResult<()> {
        let mut s = self.inner.lock().map_err(|_| to_py(rad_core::CoreError::invalid("self", "the sampler's lock is poisoned")))?;
        s.reseed(seed);
        Ok(())
    }

    /// Samples per observation.
    #[getter]
    fn k(&self) -> usize {
        self.k
    }
}
