//! The native module `rfx._rfx` behind the Python package `rfx`.
//!
//! This crate only converts between Python and the Rust engine; everything it exposes is
//! implemented in `rfx-core` and `rfx-sim`.

use pyo3::prelude::*;

/// Names of the built-in environments, as `rfx` CLI and Python functions accept them.
#[pyfunction]
fn environments() -> Vec<&'static str> {
    rfx_sim::EnvKind::names()
}

/// The native half of the `rfx` package.
#[pymodule]
fn _rfx(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(environments, m)?)?;
    Ok(())
}
