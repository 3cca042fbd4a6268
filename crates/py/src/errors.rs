//! The engine's errors as the exception classes of `rfx.errors`.
//!
//! The classes are defined in Python (so `ConfigError` can also be a `ValueError`); this
//! module only picks the class for each error and keeps the engine's message.

use pyo3::exceptions::{PyOSError, PyRuntimeError, PyTypeError};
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
        E::Task { .. } => "TaskError",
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

/// The `TaskError` of a task's reward function that failed in the way `what` says.
pub fn task_error(py: Python<'_>, task: &str, what: &str) -> PyErr {
    raise(py, "TaskError", format!("task '{task}': {what}"))
}

/// A core error as its Python exception.
pub fn core(e: rfx_core::Error) -> PyErr {
    Python::attach(|py| raise(py, class_of(&e), e.to_string()))
}

/// The `rfx.errors` class a simulator error maps to.
fn sim_class(e: &rfx_sim::Error) -> &'static str {
    match e {
        rfx_sim::Error::Core(c) => class_of(c),
        rfx_sim::Error::InvalidParameter { .. } => "ConfigError",
        _ => "SimError",
    }
}

/// A simulator error as its Python exception.
pub fn sim(e: rfx_sim::Error) -> PyErr {
    Python::attach(|py| raise(py, sim_class(&e), e.to_string()))
}

/// An application-layer error as its Python exception: the class of its cause (a run stopped
/// by a log error is a `LogError`), the message in full.
pub fn lab(e: rfx_lab::Error) -> PyErr {
    use rfx_lab::Error as E;
    let message = e.to_string();
    let class = match e.cause() {
        E::Core(c) => class_of(c),
        E::Sim(s) => sim_class(s),
        E::Config(_) => "ConfigError",
        E::ConfigType(_) => return PyTypeError::new_err(message),
        // (errno, message, filename): Python picks the subclass (FileNotFoundError, ...) and
        // prints the errno itself: "[Errno 2] config file: No such file …: 'x.toml'".
        E::ConfigFile { path, source } => {
            let text = source.to_string();
            let reason = text.split(" (os error").next().unwrap_or(&text);
            return PyOSError::new_err((
                source.raw_os_error().unwrap_or(0),
                format!("config file: {reason}"),
                path.display().to_string(),
            ));
        }
        E::Io(_) | E::File { .. } | E::Output { .. } => return PyOSError::new_err(message),
        _ => "RfxError",
    };
    Python::attach(|py| raise(py, class, message))
}

/// A `serde_json` error on settings the caller passed.
pub fn config(what: &str, e: impl std::fmt::Display) -> PyErr {
    Python::attach(|py| raise(py, "ConfigError", format!("{what}: {e}")))
}
