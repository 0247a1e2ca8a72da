//! Maps core errors onto the exception classes of `rad_wrappers.error`, and
//! keeps Rust panics from crossing into Python.

use pyo3::call::PyCallArgs;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use rad_core::CoreError;
use std::sync::{Mutex, MutexGuard};

/// The `rad_wrappers.error` class that a core error becomes.
fn class_name(e: &CoreError) -> &'static str {
    match e {
        CoreError::InvalidValue { .. } => "InvalidArgumentError",
        CoreError::Shape { .. } => "ShapeError",
        CoreError::UnknownChoice { .. } => "UnknownChoiceError",
        CoreError::OutOfBounds { .. } => "ObservationOutOfBoundsError",
    }
}

/// An instance of `rad_wrappers.error.<class>` built from `args` (or the error raised building
/// it), or a `RuntimeError` carrying `fallback` when the module or class cannot be had.
pub fn error_instance<A: for<'py> PyCallArgs<'py>>(class: &str, args: A, fallback: String) -> PyErr {
    Python::attach(|py| match py.import("rad_wrappers.error").and_then(|m| m.getattr(class)) {
        Ok(cls) => match cls.call1(args) {
            Ok(inst) => PyErr::from_value(inst),
            Err(err) => err,
        },
        Err(_) => PyRuntimeError::new_err(fallback),
    })
}

/// A Python exception of the class matching `e`, carrying its message and argument name.
pub fn to_py(e: CoreError) -> PyErr {
    let msg = e.to_string();
    let arg = match &e {
        CoreError::InvalidValue { arg, .. }
        | CoreError::Shape { arg, .. }
        | CoreError::UnknownChoice { arg, .. }
        | CoreError::OutOfBounds { arg, .. } => *arg,
    };
    error_instance(class_name(&e), (msg.clone(), arg), msg)
}

/// Locks `m`; a lock poisoned by a panic gives an `InvalidValue` error on `arg` saying
/// "the {what}'s lock is poisoned".
pub fn lock<'a, T>(m: &'a Mutex<T>, arg: &'static str, what: &str) -> Result<MutexGuard<'a, T>, CoreError> {
    m.lock().map_err(|_| CoreError::invalid(arg, format!("the {what}'s lock is poisoned")))
}

/// Runs `f`, turning a core error into its Python class and a panic into a
/// `rad_wrappers.error.InternalError` instead of letting it unwind into Python.
pub fn guarded<T>(f: impl FnOnce() -> Result<T, CoreError>) -> PyResult<T> {
    guarded_by("the Rust core", to_py, f)
}

/// [`guarded`] for a crate with its own error type: `to_py_err` maps its errors, a panic becomes an
/// `InternalError` naming `component`.
pub fn guarded_by<T, E>(component: &str, to_py_err: impl FnOnce(E) -> PyErr, f: impl FnOnce() -> Result<T, E>) -> PyResult<T> {
    // State touched by a panicking call is not reused: the sampler's lock is
    // poisoned and reported as such, so asserting unwind safety is sound here.
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(to_py_err(e)),
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            let msg = format!("internal error in {component}: {what}; please report it");
            Err(error_instance("InternalError", (msg,), what))
        }
    }
}
