//! Bindings of `rad_highway::rng`: `NumpyGenerator`, a test-facing twin of
//! `np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))` whose methods return
//! `n` draws at once, so the Rust draws can be compared with numpy's.

use crate::error::{guarded, lock};
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyInt};
use rad_core::CoreError;
use rad_highway::rng::{Generator, Pcg64State};
use std::sync::Mutex;

/// The noun of this generator's poisoned-lock error.
const GENERATOR: &str = "generator";

/// `obj` as a Python int (anything with `__index__`), or an `InvalidValue` error on `arg`.
fn as_int<'py>(obj: &Bound<'py, PyAny>, arg: &'static str) -> Result<Bound<'py, PyInt>, CoreError> {
    let py = obj.py();
    let not_int =
        || CoreError::invalid(arg, format!("expected an integer, got {}", type_name(obj)));
    let index = py
        .import("operator")
        .and_then(|m| m.getattr("index"))
        .map_err(|_| not_int())?;
    let value = index.call1((obj,)).map_err(|_| not_int())?;
    value.cast_into::<PyInt>().map_err(|_| not_int())
}

/// The Python type name of `obj`, for messages.
fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "an object".to_string())
}

/// `obj` as an integer of type `T` (`what` describes the range for the message).
fn int_in<'py, T: for<'a> FromPyObject<'a, 'py>>(
    obj: &Bound<'py, PyAny>,
    arg: &'static str,
    what: &str,
) -> Result<T, CoreError> {
    let v = as_int(obj, arg)?;
    v.extract::<T>()
        .map_err(|_| CoreError::invalid(arg, format!("expected an integer in {what}, got {v}")))
}

/// A population size: a non-negative int (it sizes no allocation by itself).
fn population(obj: &Bound<'_, PyAny>, arg: &'static str) -> Result<usize, CoreError> {
    int_in::<usize>(obj, arg, "[0, 2**64)")
}

/// A draw count: a non-negative int, at most `rad_core::MAX_ELEMENTS` (it sizes an allocation:
/// the draws, or the list shuffled).
fn count(obj: &Bound<'_, PyAny>, arg: &'static str) -> Result<usize, CoreError> {
    rad_core::checked_size(arg, arg, &[population(obj, arg)?], 8)
}

/// The little-endian 32-bit words of a non-negative Python int (numpy's `_int_to_uint32_array`).
fn seed_words(seed: &Bound<'_, PyAny>) -> Result<Vec<u32>, CoreError> {
    let mut n = as_int(seed, "seed")?.into_any();
    let bad = |e: PyErr| CoreError::invalid("seed", format!("cannot read the seed: {e}"));
    if n.lt(0).map_err(bad)? {
        return Err(CoreError::invalid(
            "seed",
            "expected a non-negative integer",
        ));
    }
    let mut words = Vec::new();
    loop {
        words.push(
            n.bitand(0xffff_ffffu32)
                .and_then(|w| w.extract::<u32>())
                .map_err(bad)?,
        );
        n = n.rshift(32).map_err(bad)?;
        if !n.is_truthy().map_err(bad)? {
            return Ok(words);
        }
    }
}

/// The item `key` of the dict `d`, or an `InvalidValue` error on `state` naming the key.
fn item<'py>(d: &Bound<'py, PyAny>, key: &str, path: &str) -> Result<Bound<'py, PyAny>, CoreError> {
    let d = d.cast::<PyDict>().map_err(|_| {
        CoreError::invalid(
            "state",
            format!("expected a dict at {path}, got {}", type_name(d)),
        )
    })?;
    d.get_item(key)
        .ok()
        .flatten()
        .ok_or_else(|| CoreError::invalid("state", format!("missing key {path}['{key}']")))
}

/// A `Pcg64State` from numpy's `bit_generator.state` dict.
fn parse_state(state: &Bound<'_, PyAny>) -> Result<Pcg64State, CoreError> {
    let name = item(state, "bit_generator", "state")?;
    if name.extract::<String>().ok().as_deref() != Some("PCG64") {
        return Err(CoreError::invalid(
            "state",
            format!("state must be for a PCG64 bit generator, got bit_generator={name}"),
        ));
    }
    let inner = item(state, "state", "state")?;
    let u128_at = |key: &str| -> Result<u128, CoreError> {
        let v = item(&inner, key, "state['state']")?;
        int_in::<u128>(&v, "state", "[0, 2**128)").map_err(|_| {
            CoreError::invalid(
                "state",
                format!("state['state']['{key}'] must be an integer in [0, 2**128), got {v}"),
            )
        })
    };
    let (lcg, inc) = (u128_at("state")?, u128_at("inc")?);
    let has = item(state, "has_uint32", "state")?;
    let has_uint32 = int_in::<i64>(&has, "state", "int64 range")? != 0;
    let word = item(state, "uinteger", "state")?;
    let uinteger = int_in::<u32>(&word, "state", "[0, 2**32)").map_err(|_| {
        CoreError::invalid(
            "state",
            format!("state['uinteger'] must be an integer in [0, 2**32), got {word}"),
        )
    })?;
    Ok(Pcg64State {
        state: lcg,
        inc,
        has_uint32,
        uinteger,
    })
}

/// `np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))` in Rust; see `_core.pyi`.
#[pyclass(module = "rad_wrappers._core", name = "NumpyGenerator")]
pub struct NumpyGenerator {
    inner: Mutex<Generator>,
}

impl NumpyGenerator {
    /// `n` draws of `draw`, made with the GIL released.
    fn draws<'py, T: numpy::Element + Send>(
        &self,
        py: Python<'py>,
        n: usize,
        draw: impl Fn(&mut Generator) -> T + Send + Sync,
    ) -> PyResult<Bound<'py, PyArray1<T>>> {
        let out = py.detach(|| {
            guarded(|| {
                let mut g = lock(&self.inner, GENERATOR)?;
                Ok((0..n).map(|_| draw(&mut g)).collect::<Vec<T>>())
            })
        })?;
        Ok(out.into_pyarray(py))
    }
}

#[pymethods]
impl NumpyGenerator {
    /// See `_core.pyi`.
    #[new]
    #[pyo3(signature = (seed))]
    fn new(seed: &Bound<'_, PyAny>) -> PyResult<Self> {
        crate::error::guard_py(|| {
            let words = guarded(|| seed_words(seed))?;
            Ok(NumpyGenerator {
                inner: Mutex::new(Generator::from_seed_words(&words)),
            })
        })
    }

    /// `n` draws of `Generator.random()`.
    fn random<'py>(
        &self,
        py: Python<'py>,
        n: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::error::guard_py(|| {
            let n = guarded(|| count(n, "n"))?;
            self.draws(py, n, Generator::random)
        })
    }

    /// `n` draws of `Generator.uniform(low, high)`.
    fn uniform<'py>(
        &self,
        py: Python<'py>,
        low: f64,
        high: f64,
        n: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::error::guard_py(|| {
            let n = guarded(|| {
                let range = high - low;
                if !range.is_finite() {
                    return Err(CoreError::invalid(
                        "high",
                        format!("high - low must be finite, got {range}"),
                    ));
                }
                if range.is_sign_negative() {
                    return Err(CoreError::invalid(
                        "high",
                        format!("high - low must be >= 0, got {range}"),
                    ));
                }
                count(n, "n")
            })?;
            self.draws(py, n, move |g| g.uniform(low, high))
        })
    }

    /// `n` draws of `Generator.integers(low, high)` (int64, `high` exclusive).
    fn integers<'py>(
        &self,
        py: Python<'py>,
        low: &Bound<'py, PyAny>,
        high: &Bound<'py, PyAny>,
        n: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        crate::error::guard_py(|| {
            let (low, high, n) = guarded(|| {
                let low = int_in::<i64>(low, "low", "int64 range")?;
                let high = int_in::<i64>(high, "high", "int64 range")?;
                if high <= low {
                    return Err(CoreError::invalid(
                        "high",
                        format!("high must exceed low, got low={low}, high={high}"),
                    ));
                }
                Ok((low, high, count(n, "n")?))
            })?;
            self.draws(py, n, move |g| g.integers(low, high))
        })
    }

    /// `n` draws of the index `Generator.choice(seq)` picks from a sequence of length `n_pop`.
    fn choice_index<'py>(
        &self,
        py: Python<'py>,
        n_pop: &Bound<'py, PyAny>,
        n: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        crate::error::guard_py(|| {
            let (n_pop, n) = guarded(|| {
                let n_pop = population(n_pop, "n_pop")?;
                if n_pop == 0 {
                    return Err(CoreError::invalid(
                        "n_pop",
                        "the population must not be empty",
                    ));
                }
                Ok((n_pop, count(n, "n")?))
            })?;
            self.draws(py, n, move |g| g.choice_index(n_pop) as i64)
        })
    }

    /// `Generator.choice(range(n_pop), size, replace=False)`.
    fn choice_no_replace<'py>(
        &self,
        py: Python<'py>,
        n_pop: &Bound<'py, PyAny>,
        size: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        crate::error::guard_py(|| {
            let (n_pop, size) = guarded(|| {
                let n_pop = population(n_pop, "n_pop")?;
                let size = count(size, "size")?;
                // numpy's algorithm shuffles the whole population when the sample is a large share
                // of a large one (`n_pop > 10000 and size > n_pop / 50`): that array is allocated.
                if n_pop > 10_000 && size > n_pop / 50 {
                    rad_core::checked_size("n_pop", "n_pop (the population shuffled)", &[n_pop], 8)?;
                }
                if size > n_pop {
                    return Err(CoreError::invalid(
                        "size",
                        format!("cannot take {size} samples from {n_pop} without replacement"),
                    ));
                }
                Ok((n_pop, size))
            })?;
            let out = py.detach(|| {
                guarded(|| {
                    let mut g = lock(&self.inner, GENERATOR)?;
                    Ok(g.choice_no_replace(n_pop, size)
                        .into_iter()
                        .map(|v| v as i64)
                        .collect::<Vec<i64>>())
                })
            })?;
            Ok(out.into_pyarray(py))
        })
    }

    /// `n` draws of `Generator.standard_normal()`.
    fn standard_normal<'py>(
        &self,
        py: Python<'py>,
        n: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::error::guard_py(|| {
            let n = guarded(|| count(n, "n"))?;
            self.draws(py, n, Generator::standard_normal)
        })
    }

    /// `n` draws of `Generator.normal(loc, scale)`.
    fn normal<'py>(
        &self,
        py: Python<'py>,
        loc: f64,
        scale: f64,
        n: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        crate::error::guard_py(|| {
            let n = guarded(|| {
                if !scale.is_nan() && scale.is_sign_negative() {
                    return Err(CoreError::invalid(
                        "scale",
                        format!("scale must be >= 0, got {scale}"),
                    ));
                }
                count(n, "n")
            })?;
            self.draws(py, n, move |g| g.normal(loc, scale))
        })
    }

    /// The permutation `Generator.shuffle` makes of `list(range(list_len))`.
    fn shuffle<'py>(
        &self,
        py: Python<'py>,
        list_len: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        crate::error::guard_py(|| {
            let len = guarded(|| count(list_len, "list_len"))?;
            let out = py.detach(|| {
                guarded(|| {
                    let len =
                        i64::try_from(len).map_err(|_| CoreError::invalid("list_len", "too long"))?;
                    let mut xs: Vec<i64> = (0..len).collect();
                    lock(&self.inner, GENERATOR)?.shuffle(&mut xs);
                    Ok(xs)
                })
            })?;
            Ok(out.into_pyarray(py))
        })
    }

    /// The state in numpy's `bit_generator.state` format.
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::error::guard_py(|| {
            let st = guarded(|| Ok(lock(&self.inner, GENERATOR)?.state()))?;
            let inner = PyDict::new(py);
            inner.set_item("state", st.state)?;
            inner.set_item("inc", st.inc)?;
            let d = PyDict::new(py);
            d.set_item("bit_generator", "PCG64")?;
            d.set_item("state", inner)?;
            d.set_item("has_uint32", i64::from(st.has_uint32))?;
            d.set_item("uinteger", st.uinteger)?;
            Ok(d)
        })
    }

    /// Sets the state from numpy's `bit_generator.state` format.
    fn set_state(&self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        crate::error::guard_py(|| {
            guarded(|| {
                let st = parse_state(state)?;
                lock(&self.inner, GENERATOR)?.set_state(st);
                Ok(())
            })
        })
    }
}

/// Adds this module's classes to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<NumpyGenerator>()?;
    Ok(())
}
