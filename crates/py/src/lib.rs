//! The native module `rfx._rfx` behind the Python package `rfx`.
//!
//! It wraps these rfx objects:
//!
//! - `Env` ([`simulator`]): a built-in system of `rfx-sim` ([`rfx_sim::EnvKind`] with its
//!   [`rfx_sim::SystemConfig`]) and its tasks, stepped from Python;
//! - `Model` ([`model`]): `rfx-core`'s [`rfx_core::model::AnyModel`] (exact GP, sparse GP,
//!   ensemble), fitted and queried on numpy arrays;
//! - `explore_builtin`, `explore_python` and `Run` ([`explore`]): an
//!   [`rfx_core::explore::Explorer`] run through `rfx-lab`'s session on a built-in
//!   [`rfx_lab::Testbed`] or on a Gymnasium environment (as a [`system::PySystem`]), and the
//!   [`rfx_lab::RunResult`] it hands back, with zero-shot tasks whose rewards are Python
//!   functions ([`task::PyTask`]);
//! - `robust_run` ([`robust`]), `rl_train`, `rl_compare` and `RlAgent` ([`rl`]), and
//!   `ExternalWorlds` ([`worlds`]): `rfx-lab`'s robustness experiments and model-free RL;
//! - `Sweep` and `SweepTable` ([`sweep`]): one point of an `rfx-lab` sweep and the merged
//!   table;
//! - the `*_config` functions: settings merged by [`rfx_lab::settings`] ([`settings`]).
//!
//! This crate only converts between Python and the Rust engine; everything it exposes is
//! implemented in `rfx-core`, `rfx-sim` and `rfx-lab`. Array conversions live in [`conv`], the
//! mapping of errors to `rfx.errors` in [`errors`]. Long work (fitting, planning, whole runs)
//! releases the GIL.

use pyo3::prelude::*;

mod conv;
mod errors;
mod explore;
mod model;
mod rl;
mod robust;
mod settings;
mod simulator;
mod sweep;
mod system;
mod task;
mod worlds;

/// Names of the built-in environments, as `rfx` CLI and Python functions accept them.
#[pyfunction]
fn environments() -> Vec<&'static str> {
    rfx_sim::EnvKind::names()
}

/// Names of the strategies that plan a task's reward (`exploration_task`); the others are
/// reward-free.
#[pyfunction]
fn task_strategies() -> Vec<&'static str> {
    rfx_core::plan::Strategy::ALL
        .into_iter()
        .filter(|s| s.plans_task())
        .map(|s| s.name())
        .collect()
}

/// The native half of the `rfx` package.
#[pymodule]
fn _rfx(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(environments, m)?)?;
    m.add_function(wrap_pyfunction!(task_strategies, m)?)?;
    m.add_function(wrap_pyfunction!(explore::explorer_config, m)?)?;
    m.add_function(wrap_pyfunction!(explore::explore_builtin, m)?)?;
    m.add_function(wrap_pyfunction!(explore::explore_python, m)?)?;
    m.add_function(wrap_pyfunction!(robust::robust_config, m)?)?;
    m.add_function(wrap_pyfunction!(robust::robust_run, m)?)?;
    m.add_function(wrap_pyfunction!(rl::rl_config, m)?)?;
    m.add_function(wrap_pyfunction!(rl::rl_train, m)?)?;
    m.add_function(wrap_pyfunction!(rl::rl_compare, m)?)?;
    m.add_class::<sweep::PySweep>()?;
    m.add_class::<sweep::SweepTable>()?;
    m.add_class::<rl::RlAgent>()?;
    m.add_class::<worlds::ExternalWorlds>()?;
    m.add_class::<simulator::Env>()?;
    m.add_class::<model::Model>()?;
    m.add_class::<explore::Run>()?;
    Ok(())
}
