//! `_core.NeighbourhoodKernel`: the batched neighbourhood sampler.

use crate::error::{guarded, lock, to_py};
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
    /// The shape of one observation and its dtype, for `sample_shaped`.
    layout: Option<(Vec<usize>, String)>,
}

/// `[N, K, D]` samples reshaped to `[K, *shape]` (one observation) or `[N, K, *shape]`,
/// written into `out` when given (it must have that shape and dtype).
fn shaped<'py, T: ObsScalar + numpy::Element>(
    py: Python<'py>,
    kernel: &NeighbourhoodKernel,
    obs: numpy::PyReadonlyArrayDyn<'py, T>,
    shape: &[usize],
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    let dims = obs.shape();
    let (n, single) = if dims == shape {
        (1, true)
    } else if dims.len() == shape.len() + 1 && &dims[1..] == shape {
        (dims[0], false)
    } else {
        return Ok(None);
    };
    let d: usize = shape.iter().product();
    let Ok(flat) = obs.as_slice() else { return Ok(None) };
    let view = ndarray::ArrayView2::from_shape((n, d), flat).map_err(|e| to_py(rad_core::CoreError::invalid("obs", e.to_string())))?;
    let mut full = Vec::with_capacity(shape.len() + 2);
    if !single {
        full.push(n);
    }
    full.push(kernel.k);
    full.extend_from_slice(shape);
    let big = n * d * kernel.k >= DETACH_THRESHOLD;
    let go = |buf: &mut [T]| {
        guarded(|| {
            let mut s = lock(&kernel.inner, "self", "sampler")?;
            s.sample_into(view, buf)
        })
    };
    // Releasing the GIL costs more than a small batch takes: only large ones do.
    let run = |buf: &mut [T]| if big { py.detach(|| go(buf)) } else { go(buf) };
    if let Some(target) = out {
        let bad = || {
            to_py(rad_core::CoreError::shape("out", format!("a C-contiguous writable array {full:?} of the observations' dtype"), describe(target)))
        };
        let mut arr = target.extract::<numpy::PyReadwriteArrayDyn<'py, T>>().map_err(|_| bad())?;
        if arr.shape() != full.as_slice() {
            return Err(bad());
        }
        let buf = arr.as_slice_mut().map_err(|_| bad())?;
        run(buf)?;
        return Ok(Some(target.clone()));
    }
    let mut buf = vec![T::ZERO; n * kernel.k * d];
    run(&mut buf)?;
    let arr = ndarray::ArrayD::from_shape_vec(ndarray::IxDyn(&full), buf).map_err(|e| to_py(rad_core::CoreError::invalid("obs", e.to_string())))?;
    Ok(Some(arr.into_pyarray(py).into_any()))
}

fn sample_typed<'py, T: ObsScalar + numpy::Element>(
    py: Python<'py>,
    kernel: &NeighbourhoodKernel,
    obs: PyReadonlyArray2<'py, T>,
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let view = obs.as_array();
    let work = || {
        guarded(|| {
            let mut s = lock(&kernel.inner, "self", "sampler")?;
            s.sample(view.view())
        })
    };
    // Releasing the GIL costs more than a small batch takes: only large ones do.
    let out = if view.len() * kernel.k >= DETACH_THRESHOLD { py.detach(work)? } else { work()? };
    Ok(out.into_dyn().into_pyarray(py))
}

fn describe(x: &Bound<'_, PyAny>) -> String {
    match x.cast::<numpy::PyUntypedArray>() {
        Ok(a) => format!("an array of dtype {} and shape {:?}", a.dtype(), a.shape()),
        Err(_) => x.get_type().name().map(|n| format!("a {n}")).unwrap_or_else(|_| "an object".to_string()),
    }
}

#[pymethods]
impl NeighbourhoodKernel {
    /// See `_core.pyi`.
    #[new]
    #[pyo3(signature = (eps, low, high, k, norm, mode, include_centre, seed, obs_shape=None, dtype=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        eps: Vec<f64>,
        low: Vec<f64>,
        high: Vec<f64>,
        k: usize,
        norm: &str,
        mode: &str,
        include_centre: bool,
        seed: u64,
        obs_shape: Option<Vec<usize>>,
        dtype: Option<String>,
    ) -> PyResult<Self> {
        let norm: Norm = norm.parse().map_err(to_py)?;
        let mode: Mode = mode.parse().map_err(to_py)?;
        let ball = Ball::new(norm, eps).map_err(to_py)?;
        let s = NeighbourhoodSampler::new(ball, k, mode, include_centre, low, high, seed).map_err(to_py)?;
        Ok(NeighbourhoodKernel { inner: Mutex::new(s), k, layout: obs_shape.zip(dtype) })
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

    /// Samples of one observation `obs_shape` or a batch `[N, *obs_shape]` of the kernel's dtype,
    /// shaped `[K, *obs_shape]` / `[N, K, *obs_shape]`; `None` for anything else (the caller's
    /// general path converts and checks it).
    #[pyo3(signature = (obs, out=None))]
    fn sample_shaped<'py>(&self, py: Python<'py>, obs: &Bound<'py, PyAny>, out: Option<&Bound<'py, PyAny>>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some((shape, dtype)) = &self.layout else { return Ok(None) };
        match dtype.as_str() {
            "float32" => match obs.extract::<numpy::PyReadonlyArrayDyn<'py, f32>>() {
                Ok(a) => shaped(py, self, a, shape, out),
                Err(_) => Ok(None),
            },
            "float64" => match obs.extract::<numpy::PyReadonlyArrayDyn<'py, f64>>() {
                Ok(a) => shaped(py, self, a, shape, out),
                Err(_) => Ok(None),
            },
            "uint8" => match obs.extract::<numpy::PyReadonlyArrayDyn<'py, u8>>() {
                Ok(a) => shaped(py, self, a, shape, out),
                Err(_) => Ok(None),
            },
            _ => Ok(None),
        }
    }

    /// Restarts every row's stream from `seed`.
    fn reseed(&self, seed: u64) -> PyResult<()> {
        let mut s = lock(&self.inner, "self", "sampler").map_err(to_py)?;
        s.reseed(seed);
        Ok(())
    }

    /// Samples per observation.
    #[getter]
    fn k(&self) -> usize {
        self.k
    }
}
