//! Argument conversion shared by every binding: integers of any size, float64 arrays and the
//! one dtype dispatch over observation arrays. Every failure is a typed core error naming the
//! argument (never pyo3's bare `OverflowError` / `TypeError`).

use numpy::{Element, PyArrayDescrMethods, PyReadonlyArray, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::PyOverflowError;
use pyo3::prelude::*;
use pyo3::types::PyBool;
use rad_core::CoreError;

/// Integer types an argument may be converted to, with their ranges for messages.
pub trait IntTarget: TryFrom<i128> + Copy {
    const MIN: i128;
    const MAX: i128;
}

macro_rules! int_target {
    ($($t:ty),*) => {$(
        impl IntTarget for $t {
            const MIN: i128 = <$t>::MIN as i128;
            const MAX: i128 = <$t>::MAX as i128;
        }
    )*};
}
int_target!(u8, u32, u64, usize, i64);

/// A Python integer argument of any size, as given: converted to its Rust type (with a typed
/// error naming the argument) by [`PyIndex::get`], not by pyo3's extraction, whose errors are a
/// bare `OverflowError` or `TypeError`. Extracting it never fails.
#[derive(Debug, Clone)]
pub struct PyIndex(Result<i128, String>);

impl PyIndex {
    /// The value `v` (for defaults).
    pub const fn of(v: i128) -> Self {
        PyIndex(Ok(v))
    }

    /// The value as a `T`, or an `InvalidValue` on `arg` saying what it takes.
    pub fn get<T: IntTarget>(&self, arg: &'static str) -> Result<T, CoreError> {
        let range = || format!("an integer in [{}, {}]", T::MIN, T::MAX);
        match &self.0 {
            Ok(v) => T::try_from(*v).map_err(|_| CoreError::invalid(arg, format!("it is {v}: pass {}", range()))),
            Err(got) => Err(CoreError::invalid(arg, format!("got {got}: pass {}", range()))),
        }
    }

    /// Reads `obj`: a Python or numpy integer (not a bool), else a description of it.
    pub fn read(obj: &Bound<'_, PyAny>) -> Self {
        if obj.is_instance_of::<PyBool>() {
            return PyIndex(Err(format!("a bool ({obj})")));
        }
        match obj.extract::<i128>() {
            Ok(v) => PyIndex(Ok(v)),
            Err(e) if e.is_instance_of::<PyOverflowError>(obj.py()) => {
                let digits = obj.str().map(|s| s.to_string()).unwrap_or_default();
                let shown = if digits.len() > 40 { format!("an integer of {} digits", digits.len()) } else { digits };
                PyIndex(Err(shown))
            }
            Err(_) => PyIndex(Err(describe(obj))),
        }
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for PyIndex {
    type Error = PyErr;
    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        Ok(PyIndex::read(&obj))
    }
}

/// A list of non-negative integers (steps, episodes) as `u64`, naming the first bad entry.
pub fn u64_list(obj: &Bound<'_, PyAny>, arg: &'static str) -> Result<Vec<u64>, CoreError> {
    if let Ok(v) = obj.extract::<Vec<u64>>() {
        return Ok(v);
    }
    let items = obj
        .try_iter()
        .map_err(|_| CoreError::invalid(arg, format!("got {}: pass a list of integers >= 0", describe(obj))))?;
    let mut out = Vec::new();
    for (i, item) in items.enumerate() {
        let item = item.map_err(|e| CoreError::invalid(arg, format!("reading entry {i}: {e}")))?;
        let v = PyIndex::read(&item)
            .get::<u64>(arg)
            .map_err(|_| CoreError::invalid(arg, format!("entry {i} is {}: pass integers in [0, {}]", describe_value(&item), u64::MAX)))?;
        out.push(v);
    }
    Ok(out)
}

/// `obj` for messages: `a float`, `an array of dtype int32 and shape [2, 3]`.
pub fn describe(obj: &Bound<'_, PyAny>) -> String {
    match obj.cast::<PyUntypedArray>() {
        Ok(a) => format!("an array of dtype {} and shape {:?}", a.dtype(), a.shape()),
        Err(_) => obj.get_type().name().map_or_else(|_| "an object".to_string(), |n| format!("a {n}")),
    }
}

fn describe_value(obj: &Bound<'_, PyAny>) -> String {
    obj.repr().map(|r| r.to_string()).unwrap_or_else(|_| describe(obj))
}

/// `obj` as a read-only array of `T` with `D` dimensions (any memory layout), or a typed error
/// on `arg`: `Dtype` for a non-array or another dtype, `Shape` for another number of dimensions.
pub fn array<'py, T: Element, D: ndarray::Dimension>(
    obj: &Bound<'py, PyAny>,
    arg: &'static str,
    dtype_name: &str,
) -> Result<PyReadonlyArray<'py, T, D>, CoreError> {
    let untyped = obj
        .cast::<PyUntypedArray>()
        .map_err(|_| CoreError::dtype(arg, format!("a numpy array of {dtype_name}"), describe(obj)))?;
    if !untyped.dtype().is_equiv_to(&numpy::dtype::<T>(obj.py())) {
        return Err(CoreError::dtype(arg, format!("a {dtype_name} array"), describe(obj)));
    }
    if let Some(n) = D::NDIM {
        if untyped.ndim() != n {
            return Err(CoreError::shape(arg, format!("a {n}-D array"), format!("{:?}", untyped.shape())));
        }
    }
    obj.extract::<PyReadonlyArray<'py, T, D>>()
        .map_err(|e| CoreError::invalid(arg, format!("cannot read it ({e}): is it also being written (passed as `out`)?")))
}

/// A float64 array argument.
pub fn f64_array<'py, D: ndarray::Dimension>(obj: &Bound<'py, PyAny>, arg: &'static str) -> Result<PyReadonlyArray<'py, f64, D>, CoreError> {
    array::<f64, D>(obj, arg, "float64")
}

/// The numpy name of an element type, for messages.
pub trait DtypeName {
    const NAME: &'static str;
}
impl DtypeName for f32 {
    const NAME: &'static str = "float32";
}
impl DtypeName for f64 {
    const NAME: &'static str = "float64";
}
impl DtypeName for u8 {
    const NAME: &'static str = "uint8";
}

/// The dtypes an observation may have.
pub const OBS_DTYPES: &str = "float32, float64 or uint8";

/// An observation array of one of the dtypes the core samples (any shape and memory layout).
/// Match on it with [`with_obs!`] to run one generic body for each dtype: the one dtype
/// dispatch of the bindings.
pub enum ObsArray<'py> {
    F32(PyReadonlyArray<'py, f32, ndarray::IxDyn>),
    F64(PyReadonlyArray<'py, f64, ndarray::IxDyn>),
    U8(PyReadonlyArray<'py, u8, ndarray::IxDyn>),
}

impl<'py> ObsArray<'py> {
    /// `obj` as an observation array, or a `Dtype` error on `arg`.
    pub fn read(obj: &Bound<'py, PyAny>, arg: &'static str) -> Result<Self, CoreError> {
        let untyped = obj
            .cast::<PyUntypedArray>()
            .map_err(|_| CoreError::dtype(arg, format!("a numpy array of {OBS_DTYPES}"), describe(obj)))?;
        let py = obj.py();
        let dt = untyped.dtype();
        if dt.is_equiv_to(&numpy::dtype::<f32>(py)) {
            Ok(ObsArray::F32(array(obj, arg, "float32")?))
        } else if dt.is_equiv_to(&numpy::dtype::<f64>(py)) {
            Ok(ObsArray::F64(array(obj, arg, "float64")?))
        } else if dt.is_equiv_to(&numpy::dtype::<u8>(py)) {
            Ok(ObsArray::U8(array(obj, arg, "uint8")?))
        } else {
            Err(CoreError::dtype(arg, format!("an array of {OBS_DTYPES}"), describe(obj)))
        }
    }

    /// The dtype's numpy name.
    pub fn dtype_name(&self) -> &'static str {
        match self {
            ObsArray::F32(_) => "float32",
            ObsArray::F64(_) => "float64",
            ObsArray::U8(_) => "uint8",
        }
    }
}

/// Runs `$body` with `$a` bound to the typed array of an [`ObsArray`], whatever its dtype.
#[macro_export]
macro_rules! with_obs {
    ($arr:expr, $a:ident => $body:expr) => {
        match $arr {
            $crate::args::ObsArray::F32($a) => $body,
            $crate::args::ObsArray::F64($a) => $body,
            $crate::args::ObsArray::U8($a) => $body,
        }
    };
}

/// `view` (any shape and layout, `rows * cols` elements) as `rows` rows of its remaining elements in logical (C) order:
/// borrowed when it is already in standard layout, else copied into it.
pub fn rows_of<'a, T: Clone>(view: ndarray::ArrayViewD<'a, T>, rows: usize, cols: usize) -> Result<ndarray::CowArray<'a, T, ndarray::Ix2>, CoreError> {
    let bad = |e: ndarray::ShapeError| CoreError::internal(format!("reshaping an array: {e}"));
    if view.is_standard_layout() {
        return view.into_shape_with_order((rows, cols)).map(ndarray::CowArray::from).map_err(bad);
    }
    // Fortran order, transposed or negative strides: copy in logical order, never read the
    // memory as if it were row-major.
    let data: Vec<T> = view.iter().cloned().collect();
    ndarray::Array2::from_shape_vec((rows, cols), data).map(ndarray::CowArray::from).map_err(bad)
}
