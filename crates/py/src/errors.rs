//! The engine's errors as the exception classes of `rfx.errors`.
//!
//! The classes are defined in Python (so `ConfigError` can also be a `ValueError`); this
//! module only picks the class for each error and keeps the engine's message.

use pyo3::exceptions::{PyOSError, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::PyType;

/// The `rfx.errors` class a core error maps to.
fn class_of(e: &rfx_core::Error) -> &'static str {
    use rfx_core::Error as E;
    match e {
        E::InvalidOption { .. } | E::UnknownName { .. } => "ConfigError",
        E::Dimension { .. } | E::NonFinite { .. } | E::EmptyData { .. } => "DataError",
        E::NotFitted { .. } | E::NotPositiveDefinite { .. } => "ModelError",
        E::Plan { .. } => "PlanError",
        E::Numerical { .. } => "ModelError",
        E::EpisodeTerminated { .. } | E::System { .. } => "SimError",
        E::Log { .. } => "LogError",
        E::Interrupted { .. } => "Interrupted",
        E::Memory { .. } => "MemoryLimitError",
        _ => "RfxError",
    }
}

fn raise(py: Python<'_>, class: &str, message: String) -> PyErr {
    let found = py
        .import("rfx.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from));
    match found {
        Ok(ty) => PyErr::from_type(ty, message),
        Err(e) => PyRuntimeError::new_err(format!("{message} (and rfx.errors.{class}: {e})")),
    }
}

/// A core error as its Python exception.
pub fn core(e: rfx_core::Error) -> PyErr {
    Python::attach(|py| raise(py, class_of(&e), e.to_string()))
}

/// A simulator error as its Python exception.
pub fn sim(e: rfx_sim::Error) -> PyErr {
    match e {
        rfx_sim::Error::Core(c) => core(c),
        rfx_sim::Error::InvalidParameter { .. } => {
            Python::attach(|py| raise(py, "ConfigError", e.to_string()))
        }
        other => Python::attach(|py| raise(py, "SimError", other.to_string())),
    }
}

/// An application-layer error as its Python exception.
pub fn lab(e: rfx_lab::Error) -> PyErr {
    match e {
        rfx_lab::Error::Core(c) => core(c),
        rfx_lab::Error::Sim(s) => sim(s),
        rfx_lab::Error::Config(m) => Python::attach(|py| raise(py, "ConfigError", m)),
        rfx_lab::Error::Io(io) => PyOSError::new_err(io.to_string()),
        e @ rfx_lab::Error::File { .. } => PyOSError::new_err(e.to_string()),
        other => Python::attach(|py| raise(py, "RfxError", other.to_string())),
    }
}

/// A `serde_json` error on settings the caller passed.
pub fn config(what: &str, e: impl std::fmt::Display) -> PyErr {
    Python::attach(|py| raise(py, "ConfigError", format!("{what}: {e}")))
}
