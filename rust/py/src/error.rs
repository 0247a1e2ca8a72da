//! The one error model of the bindings: each core error becomes its `rad_wrappers.error` class
//! through one exhaustive `match`, the classes looked up once when `_core` is initialised, and
//! no Rust panic crosses into Python (it becomes `InternalError`, not pyo3's `PanicException`,
//! which is a `BaseException` that `except Exception` cannot catch).

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;
use rad_core::CoreError;
use rad_highway::HighwayError;
use std::sync::{Mutex, MutexGuard};

/// The exception classes of `rad_wrappers.error` that the extension raises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorClass {
    InvalidArgument,
    Shape,
    UnknownChoice,
    ObservationOutOfBounds,
    Dtype,
    Internal,
    UnsupportedConfig,
}

/// The class objects, imported from `rad_wrappers.error` once.
struct Classes {
    invalid_argument: Py<PyType>,
    shape: Py<PyType>,
    unknown_choice: Py<PyType>,
    out_of_bounds: Py<PyType>,
    dtype: Py<PyType>,
    internal: Py<PyType>,
    unsupported_config: Py<PyType>,
}

static CLASSES: PyOnceLock<Classes> = PyOnceLock::new();

fn classes(py: Python<'_>) -> PyResult<&'static Classes> {
    CLASSES.get_or_try_init(py, || {
        let m = py.import("rad_wrappers.error")?;
        let get = |name: &str| -> PyResult<Py<PyType>> { Ok(m.getattr(name)?.cast_into::<PyType>()?.unbind()) };
        Ok(Classes {
            invalid_argument: get("InvalidArgumentError")?,
            shape: get("ShapeError")?,
            unknown_choice: get("UnknownChoiceError")?,
            out_of_bounds: get("ObservationOutOfBoundsError")?,
            dtype: get("DtypeError")?,
            internal: get("InternalError")?,
            unsupported_config: get("UnsupportedConfigError")?,
        })
    })
}

/// Looks the classes up; called once from the module's init, so a missing class fails the
/// import of `_core` instead of the first error.
pub fn init(py: Python<'_>) -> PyResult<()> {
    classes(py).map(|_| ())
}

impl ErrorClass {
    fn class<'py>(self, py: Python<'py>, c: &Classes) -> Bound<'py, PyType> {
        let ty = match self {
            ErrorClass::InvalidArgument => &c.invalid_argument,
            ErrorClass::Shape => &c.shape,
            ErrorClass::UnknownChoice => &c.unknown_choice,
            ErrorClass::ObservationOutOfBounds => &c.out_of_bounds,
            ErrorClass::Dtype => &c.dtype,
            ErrorClass::Internal => &c.internal,
            ErrorClass::UnsupportedConfig => &c.unsupported_config,
        };
        ty.bind(py).clone()
    }

    /// A Python exception of this class, `cls(message, arg)`.
    pub fn err(self, message: String, arg: Option<String>) -> PyErr {
        Python::attach(|py| match classes(py) {
            Ok(c) => PyErr::from_type(self.class(py, c), (message, arg)),
            Err(_) => PyRuntimeError::new_err(message),
        })
    }
}

/// The class each core error becomes: one exhaustive match, so a new variant cannot be left out.
pub fn class_of(e: &CoreError) -> ErrorClass {
    match e {
        CoreError::InvalidValue { .. } => ErrorClass::InvalidArgument,
        CoreError::Shape { .. } => ErrorClass::Shape,
        CoreError::UnknownChoice { .. } => ErrorClass::UnknownChoice,
        CoreError::OutOfBounds { .. } => ErrorClass::ObservationOutOfBounds,
        CoreError::Dtype { .. } => ErrorClass::Dtype,
        CoreError::Internal { .. } => ErrorClass::Internal,
    }
}

/// The class each highway-twin error becomes.
pub fn highway_class_of(e: &HighwayError) -> ErrorClass {
    match e {
        HighwayError::UnsupportedConfig { .. } => ErrorClass::UnsupportedConfig,
        HighwayError::InvalidArgument { .. } => ErrorClass::InvalidArgument,
        HighwayError::Internal { .. } => ErrorClass::Internal,
    }
}

/// A Python exception of the class matching `e`, carrying its message and argument name.
pub fn to_py(e: CoreError) -> PyErr {
    class_of(&e).err(e.to_string(), e.arg().map(str::to_string))
}

/// An error the bindings can raise in Python.
pub trait IntoPyErr {
    fn into_py_err(self) -> PyErr;
}

impl IntoPyErr for CoreError {
    fn into_py_err(self) -> PyErr {
        to_py(self)
    }
}

impl IntoPyErr for HighwayError {
    fn into_py_err(self) -> PyErr {
        let arg = self.arg().map(str::to_string);
        highway_class_of(&self).err(self.to_string(), arg)
    }
}

impl IntoPyErr for PyErr {
    fn into_py_err(self) -> PyErr {
        self
    }
}

/// Locks `m`; a lock poisoned by an earlier panic is an internal error (not a bad argument),
/// saying the {what} must be made anew.
pub fn lock<'a, T>(m: &'a Mutex<T>, what: &str) -> Result<MutexGuard<'a, T>, CoreError> {
    m.lock().map_err(|_| {
        CoreError::internal(format!("the {what}'s lock is poisoned by an earlier internal error; make a new {what}"))
    })
}

/// Runs `f`, turning a core error into its Python class and a panic into
/// `rad_wrappers.error.InternalError` instead of letting it unwind into Python. Every entry
/// point of the extension runs its work inside this (or [`guard`]).
pub fn guarded<T>(f: impl FnOnce() -> Result<T, CoreError>) -> PyResult<T> {
    guard(f)
}

/// [`guard`] for a body that already raises Python errors: the wrapper of every entry point's
/// whole body, so no panic anywhere in it (conversions included) reaches Python.
pub fn guard_py<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    guard(f)
}

/// [`guarded`] for any error the bindings raise (a core, highway or Python error).
pub fn guard<T, E: IntoPyErr>(f: impl FnOnce() -> Result<T, E>) -> PyResult<T> {
    // State touched by a panicking call is not reused: its lock is poisoned and reported as
    // an internal error, so asserting unwind safety is sound here.
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(e.into_py_err()),
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(to_py(CoreError::internal(what)))
        }
    }
}

/// Raises the error of `kind` the way the extension raises it, for the boundary tests:
/// each core error variant (`"invalid"`, `"shape"`, `"unknown_choice"`, `"out_of_bounds"`,
/// `"dtype"`, `"internal"`), a caught panic (`"panic"`) and a poisoned lock (`"poisoned_lock"`).
#[pyfunction]
#[allow(clippy::panic)] // panicking on purpose is what the "panic" and "poisoned_lock" kinds test
pub fn _raise_for_test(kind: &str) -> PyResult<()> {
    crate::error::guard_py(|| {
        guarded(|| {
            let e = match kind {
                "invalid" => CoreError::invalid("k", "it is 0: ask for at least one neighbour (k >= 1)"),
                "shape" => CoreError::shape("obs", "[N, 3]", "[2, 4]"),
                "unknown_choice" => CoreError::UnknownChoice { arg: "norm", got: "l1".into(), choices: "'linf', 'l2'" },
                "out_of_bounds" => CoreError::OutOfBounds { arg: "obs", row: 0, feature: 1, value: 2.0, low: -1.0, high: 1.0 },
                "dtype" => CoreError::dtype("obs", "float32, float64 or uint8", "an array of dtype int32"),
                "internal" => CoreError::internal("a test of the internal error"),
                "panic" => std::panic::panic_any(String::from("a test panic")),
                "poisoned_lock" => {
                    let m = Mutex::new(0u8);
                    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        let _held = m.lock();
                        std::panic::panic_any(String::from("a test panic holding the lock"));
                    }));
                    return lock(&m, "test kernel").map(|_| ());
                }
                other => CoreError::UnknownChoice {
                    arg: "kind",
                    got: other.to_string(),
                    choices: "'invalid', 'shape', 'unknown_choice', 'out_of_bounds', 'dtype', 'internal', 'panic', 'poisoned_lock'",
                },
            };
            Err(e)
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_core_variant_has_its_class() {
        let cases = [
            (CoreError::invalid("k", "x"), ErrorClass::InvalidArgument),
            (CoreError::shape("obs", "a", "b"), ErrorClass::Shape),
            (CoreError::UnknownChoice { arg: "norm", got: "x".into(), choices: "y" }, ErrorClass::UnknownChoice),
            (CoreError::OutOfBounds { arg: "obs", row: 0, feature: 0, value: 0.0, low: 0.0, high: 0.0 }, ErrorClass::ObservationOutOfBounds),
            (CoreError::dtype("obs", "float64", "int32"), ErrorClass::Dtype),
            (CoreError::internal("x"), ErrorClass::Internal),
        ];
        for (e, class) in cases {
            assert_eq!(class_of(&e), class, "{e}");
        }
        assert_eq!(highway_class_of(&HighwayError::config("k", "m")), ErrorClass::UnsupportedConfig);
        assert_eq!(highway_class_of(&HighwayError::invalid("a", "m")), ErrorClass::InvalidArgument);
        assert_eq!(highway_class_of(&HighwayError::internal("m")), ErrorClass::Internal);
    }

    #[test]
    #[allow(clippy::panic)] // poisons the lock on purpose
    fn a_poisoned_lock_is_internal() {
        let m = Mutex::new(1);
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let _g = m.lock();
            std::panic::panic_any(0);
        }));
        assert!(matches!(lock(&m, "sampler"), Err(CoreError::Internal { .. })));
    }
}
