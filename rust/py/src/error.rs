//! Maps core errors onto the exception classes of `rad_wrappers.error`, and
//! keeps Rust panics from crossing into Python.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use rad_core::CoreError;

/// The `rad_wrappers.error` class that a core error becomes.
fn class_name(e: &CoreError) -> &'static str {
    match e {
        CoreError::InvalidValue { .. } => "InvalidArgumentError",
        CoreError::Shape { .. } => "ShapeError",
        CoreError::UnknownChoice { .. } => "UnknownChoiceError",
        CoreError::OutOfBounds { .. } => "ObservationOutOfBoundsError",
    }
}

/// A Python exception of the class matching `e`, carrying its message and argument name.
pub fn to_py(e: CoreError) -> PyErr {
    Python::attach(|py| {
        let msg = e.to_string();
        let arg = match &e {
            CoreError::InvalidValue { arg, .. }
            | CoreError::Shape { arg, .. }
            | CoreError::UnknownChoice { arg, .. }
            | CoreError::OutOfBounds { arg, .. } => *arg,
        };
        match py.import("rad_wrappers.error").and_then(|m| m.getattr(class_name(&e))) {
            Ok(cls) => match cls.call1((msg.clone(), arg)) {
                Ok(inst) => PyErr::from_value(inst),
                Err(err) => err,
            },
            Err(_) => PyRuntimeError::new_err(msg),
        }
    })
}

/// Runs `f`, turning a core error into its Python class and a panic into a
/// `rad_wrappers.error.InternalError` instead of letting it unwind into Python.
pub fn guarded<T>(f: impl FnOnce() -> Result<T, CoreError>) -> PyResult<T> {
    // State touched by a panicking call is not reused: the sampler's lock is
    // poisoned and reported as such, so asserting unwind safety is sound here.
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(to_py(e)),
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(Python::attach(|py| {
                match py.import("rad_wrappers.error").and_then(|m| m.getattr("InternalError")) {
                    Ok(cls) => match cls.call1((format!("internal error in the Rust core: {what}; please report it"),)) {
                        Ok(inst) => PyErr::from_value(inst),
                        Err(err) => err,
                    },
                    Err(_) => PyRuntimeError::new_err(what),
                }
            }))
        }
    }
}
