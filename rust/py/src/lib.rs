//! Python bindings of `rad-core`, built as `rad_wrappers._core`. Thin: each
//! function converts its arguments (`args`), calls the core inside `py.detach` where the
//! work is heavy, and maps `CoreError` onto `rad_wrappers.error` (`error`), every body inside
//! `error::guarded` so no Rust panic reaches Python.

use pyo3::prelude::*;

mod args;
mod attack;
mod cht;
mod critical;
mod error;
mod highway;
mod highway_rng;
mod neighbourhood;
mod oracles;
mod regret;
mod schedule;

#[pymodule(gil_used = false)]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // The exception classes are looked up once, here, not at each error.
    error::init(m.py())?;
    m.add_class::<neighbourhood::NeighbourhoodKernel>()?;
    m.add_function(wrap_pyfunction!(regret::ccer_regret, m)?)?;
    m.add_function(wrap_pyfunction!(regret::ccer_step, m)?)?;
    m.add_function(wrap_pyfunction!(regret::ccer_step_one, m)?)?;
    oracles::register(m)?;
    attack::register(m)?;
    schedule::register(m)?;
    critical::register(m)?;
    cht::register(m)?;
    highway::register(m)?;
    highway_rng::register(m)?;
    m.add_function(wrap_pyfunction!(error::_raise_for_test, m)?)?;
    m.add("MAX_ELEMENTS", rad_core::MAX_ELEMENTS)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
