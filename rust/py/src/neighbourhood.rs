//! `_core.NeighbourhoodKernel`: the batched neighbourhood sampler.

use crate::args::{describe, rows_of, DtypeName, ObsArray, PyIndex};
use crate::error::{guarded, lock};
use crate::with_obs;
use numpy::{IntoPyArray, PyArrayDescrMethods, PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use rad_core::{Ball, CoreError, Mode, NeighbourhoodSampler, Norm, ObsScalar};
use std::sync::Mutex;

/// Output elements from which a call releases the GIL.
const DETACH_THRESHOLD: usize = 1 << 14;

/// The noun of this kernel's poisoned-lock error.
const SAMPLER: &str = "sampler";

/// Holds the sampler state (one random stream per row) behind a lock.
#[pyclass(module = "rad_wrappers._core", name = "NeighbourhoodKernel")]
pub struct NeighbourhoodKernel {
    pub(crate) inner: Mutex<NeighbourhoodSampler>,
    pub(crate) k: usize,
    /// The shape of one observation and its dtype, for `sample_shaped`.
    layout: Option<(Vec<usize>, String)>,
}

impl NeighbourhoodKernel {
    /// Samples `[N, D]` observations (any layout) into `buf` (`[N, K, D]`, C order), the GIL
    /// released for large batches (releasing it costs more than a small batch takes).
    fn sample_into<T: ObsScalar>(&self, py: Python<'_>, obs: ndarray::ArrayView2<'_, T>, buf: &mut [T]) -> PyResult<()> {
        let big = buf.len() >= DETACH_THRESHOLD;
        let mut work = || guarded(|| lock(&self.inner, SAMPLER)?.sample_into(obs, buf));
        if big {
            py.detach(work)
        } else {
            work()
        }
    }

    /// The number of sample values of `n` observations, checked against the size limit.
    fn sample_len<T: ObsScalar>(&self, n: usize) -> Result<usize, CoreError> {
        lock(&self.inner, SAMPLER)?.sample_len::<T>(n)
    }
}

/// `[N, K, D]` samples reshaped to `[K, *shape]` (one observation) or `[N, K, *shape]`,
/// written into `out` when given (it must have that shape and dtype; any memory layout).
/// `None` when `obs` has neither shape.
fn shaped<'py, T: ObsScalar + numpy::Element + DtypeName>(
    py: Python<'py>,
    kernel: &NeighbourhoodKernel,
    obs: PyReadonlyArrayDyn<'py, T>,
    shape: &[usize],
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    let view = obs.as_array();
    let dims = view.shape();
    let (n, single) = if dims == shape {
        (1, true)
    } else if dims.len() == shape.len() + 1 && &dims[1..] == shape {
        (dims[0], false)
    } else {
        return Ok(None);
    };
    let mut full = Vec::with_capacity(shape.len() + 2);
    if !single {
        full.push(n);
    }
    full.push(kernel.k);
    full.extend_from_slice(shape);
    let rows = guarded(|| rows_of(view, n, shape.iter().product()))?;
    if let Some(target) = out {
        let expected = || format!("a writable {} array of shape {full:?}", T::NAME);
        let untyped = guarded(|| target.cast::<PyUntypedArray>().map_err(|_| CoreError::dtype("out", expected(), describe(target))))?;
        if !untyped.dtype().is_equiv_to(&numpy::dtype::<T>(py)) {
            return Err(crate::error::to_py(CoreError::dtype("out", expected(), describe(target))));
        }
        if untyped.shape() != full.as_slice() {
            return Err(crate::error::to_py(CoreError::shape("out", expected(), describe(target))));
        }
        let mut arr = guarded(|| {
            target
                .extract::<numpy::PyReadwriteArrayDyn<'py, T>>()
                .map_err(|e| CoreError::invalid("out", format!("cannot write into it ({e}): pass a writable array that is not `obs` itself")))
        })?;
        let mut dest = arr.as_array_mut();
        match dest.as_slice_mut() {
            // C order: sample straight into it.
            Some(buf) => kernel.sample_into(py, rows.view(), buf)?,
            // Any other layout: sample into C order, then write through its strides.
            None => {
                let mut buf = vec![T::ZERO; guarded(|| kernel.sample_len::<T>(n))?];
                kernel.sample_into(py, rows.view(), &mut buf)?;
                let src = guarded(|| {
                    ndarray::ArrayViewD::from_shape(ndarray::IxDyn(&full), &buf).map_err(|e| CoreError::internal(format!("shaping the samples: {e}")))
                })?;
                dest.assign(&src);
            }
        }
        return Ok(Some(target.clone()));
    }
    let mut buf = vec![T::ZERO; guarded(|| kernel.sample_len::<T>(n))?];
    kernel.sample_into(py, rows.view(), &mut buf)?;
    let arr = guarded(|| {
        ndarray::ArrayD::from_shape_vec(ndarray::IxDyn(&full), buf).map_err(|e| CoreError::internal(format!("shaping the samples: {e}")))
    })?;
    Ok(Some(arr.into_pyarray(py).into_any()))
}

/// `[N, K, D]` samples of `[N, D]` observations (any layout).
fn sample_typed<'py, T: ObsScalar + numpy::Element>(
    py: Python<'py>,
    kernel: &NeighbourhoodKernel,
    obs: PyReadonlyArrayDyn<'py, T>,
) -> PyResult<Bound<'py, PyAny>> {
    let view = obs.as_array();
    if view.ndim() != 2 {
        return Err(crate::error::to_py(CoreError::shape("obs", "a 2-D array [N, D] (flattened observations)", format!("{:?}", view.shape()))));
    }
    let n = view.shape()[0];
    let d = view.shape()[1];
    let rows = guarded(|| rows_of(view, n, d))?;
    let mut buf = vec![T::ZERO; guarded(|| kernel.sample_len::<T>(n))?];
    kernel.sample_into(py, rows.view(), &mut buf)?;
    let arr = guarded(|| {
        ndarray::Array3::from_shape_vec((n, kernel.k, d), buf).map_err(|e| CoreError::internal(format!("shaping the samples: {e}")))
    })?;
    Ok(arr.into_pyarray(py).into_any())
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
        k: PyIndex,
        norm: &str,
        mode: &str,
        include_centre: bool,
        seed: PyIndex,
        obs_shape: Option<Vec<PyIndex>>,
        dtype: Option<String>,
    ) -> PyResult<Self> {
        crate::error::guard_py(|| {
            guarded(|| {
                let k: usize = k.get("k")?;
                let seed: u64 = seed.get("seed")?;
                let obs_shape = obs_shape.map(|s| s.iter().map(|v| v.get::<usize>("obs_shape")).collect::<Result<Vec<_>, _>>()).transpose()?;
                let norm: Norm = norm.parse()?;
                let mode: Mode = mode.parse()?;
                let ball = Ball::new(norm, eps)?;
                let s = NeighbourhoodSampler::new(ball, k, mode, include_centre, low, high, seed)?;
                Ok::<_, CoreError>(NeighbourhoodKernel { inner: Mutex::new(s), k, layout: obs_shape.zip(dtype) })
            })
        })
    }

    /// `[N, K, D]` samples for `[N, D]` observations (float32, float64 or uint8; any layout).
    fn sample<'py>(&self, py: Python<'py>, obs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        crate::error::guard_py(|| {
            let arr = guarded(|| ObsArray::read(obs, "obs"))?;
            with_obs!(arr, a => sample_typed(py, self, a))
        })
    }

    /// Samples of one observation `obs_shape` or a batch `[N, *obs_shape]` of the kernel's dtype,
    /// shaped `[K, *obs_shape]` / `[N, K, *obs_shape]`; `None` for anything else (the caller's
    /// general path converts and checks it).
    #[pyo3(signature = (obs, out=None))]
    fn sample_shaped<'py>(&self, py: Python<'py>, obs: &Bound<'py, PyAny>, out: Option<&Bound<'py, PyAny>>) -> PyResult<Option<Bound<'py, PyAny>>> {
        crate::error::guard_py(|| {
            let Some((shape, dtype)) = &self.layout else { return Ok(None) };
            let Ok(arr) = ObsArray::read(obs, "obs") else { return Ok(None) };
            if arr.dtype_name() != dtype {
                return Ok(None);
            }
            with_obs!(arr, a => shaped(py, self, a, shape, out))
        })
    }

    /// Restarts every row's stream from `seed`.
    fn reseed(&self, seed: PyIndex) -> PyResult<()> {
        crate::error::guard_py(|| {
            guarded(|| {
                let seed: u64 = seed.get("seed")?;
                lock(&self.inner, SAMPLER)?.reseed(seed);
                Ok::<_, CoreError>(())
            })
        })
    }

    /// Gives row `rows[j]` the stream a fresh kernel of seed `seeds[j]` gives its row 0 (one seed
    /// per vector-env member); the other rows keep theirs. See `_core.pyi`.
    fn reseed_rows(&self, rows: Vec<PyIndex>, seeds: Vec<PyIndex>) -> PyResult<()> {
        crate::error::guard_py(|| {
            guarded(|| {
                let rows = rows.iter().map(|r| r.get::<usize>("rows")).collect::<Result<Vec<_>, _>>()?;
                let seeds = seeds.iter().map(|s| s.get::<u64>("seeds")).collect::<Result<Vec<_>, _>>()?;
                lock(&self.inner, SAMPLER)?.reseed_rows(&rows, &seeds)
            })
        })
    }

    /// Samples per observation.
    #[getter]
    fn k(&self) -> PyResult<usize> {
        crate::error::guard_py(|| Ok(self.k))
    }
}
