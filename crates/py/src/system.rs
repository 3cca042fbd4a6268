//! A Python environment (Gymnasium's API) as an engine [`System`].
//!
//! The explorer runs without the GIL; each `reset`/`step` re-acquires it to call Python. An
//! exception raised there is kept in [`Raised`] and the run stops with a system error; the
//! caller re-raises the original exception, unchanged.

use std::sync::{Arc, Mutex};

use numpy::PyArray1;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rfx_core::{Bounds, Step, System};

use crate::conv;

/// The first Python exception of a run, shared between the run and its caller.
#[derive(Clone, Default)]
pub struct Raised(Arc<Mutex<Option<PyErr>>>);

impl Raised {
    /// Keeps `err` unless an earlier one is kept; returns the engine error to stop with.
    pub fn keep(&self, system: &str, err: PyErr) -> rfx_core::Error {
        let message = err.to_string();
        self.keep_error(err);
        rfx_core::Error::System {
            system: system.to_string(),
            source: message.into(),
        }
    }

    /// Keeps `err` (an exception rfx made for the caller, with its cause) unless an earlier
    /// one is kept.
    pub fn keep_error(&self, err: PyErr) {
        if let Ok(mut slot) = self.0.lock()
            && slot.is_none()
        {
            *slot = Some(err);
        }
    }

    /// Python's pending signals: a Ctrl-C is kept (to re-raise as `KeyboardInterrupt`) and
    /// becomes the engine error that stops the run between steps.
    pub fn check_signals(&self) -> rfx_core::Result<()> {
        Python::attach(|py| py.check_signals())
            .map_err(|e| self.keep("signal", e))
            .map_err(|_| rfx_core::Error::Interrupted {
                reason: "a signal (Ctrl-C) arrived".into(),
            })
    }

    /// Runs `work` with the GIL released; an exception kept meanwhile (a callback's, or a
    /// Ctrl-C) is raised in place of its outcome.
    pub fn detach<T: Send>(&self, py: Python<'_>, work: impl FnOnce() -> T + Send) -> PyResult<T> {
        let outcome = py.detach(work);
        match self.take() {
            Some(original) => Err(original),
            None => Ok(outcome),
        }
    }

    /// The kept exception, if any.
    pub fn take(&self) -> Option<PyErr> {
        self.0.lock().ok().and_then(|mut slot| slot.take())
    }
}

/// How the engine's actions reach a Python environment.
#[derive(Debug, Clone, PartialEq)]
pub enum PyActions {
    /// A `Box`, in its own units (clipped to its bounds): what exploration plans.
    Box(Bounds),
    /// A `Box` seen as `[−1, 1]` per dimension and mapped affinely onto its bounds: what a
    /// model-free learner's continuous actions are.
    Unit(Bounds),
    /// `Discrete(n)`: one value, rounded to an index in `0..n` and passed as an `int`.
    Discrete(usize),
}

impl PyActions {
    /// The engine's action dimension (1 for `Discrete`: the index).
    pub fn dim(&self) -> usize {
        match self {
            PyActions::Box(b) | PyActions::Unit(b) => b.dim(),
            PyActions::Discrete(_) => 1,
        }
    }

    /// The bounds the engine sees.
    fn bounds(&self) -> Bounds {
        match self {
            PyActions::Box(b) => b.clone(),
            PyActions::Unit(b) => Bounds::symmetric_unit(b.dim()),
            PyActions::Discrete(n) => Bounds::new(vec![0.0], vec![n.saturating_sub(1) as f64])
                .unwrap_or_else(|_| Bounds::symmetric_unit(1)),
        }
    }
}

/// A Gymnasium-style environment: `reset(seed=) -> (obs, info)` and
/// `step(action) -> (obs, reward, terminated, truncated, info)`.
pub struct PySystem {
    env: Py<PyAny>,
    name: String,
    observation: Bounds,
    actions: PyActions,
    dt: f64,
    /// Whether the environment's own truncation (its time limit) ends an episode as a
    /// termination: exploration's episodes do; a learner's worlds truncate at their own
    /// horizon, set to the environment's limit, and bootstrap there.
    truncation_ends: bool,
    raised: Raised,
}

impl PySystem {
    /// Wraps `env` with the dimensions and bounds of its spaces, for exploration.
    pub fn new(
        env: Py<PyAny>,
        name: String,
        observation: Bounds,
        action: Bounds,
        dt: f64,
        raised: Raised,
    ) -> Self {
        PySystem {
            truncation_ends: true,
            ..Self::for_learner(env, name, observation, PyActions::Box(action), dt, raised)
        }
    }

    /// Wraps `env` for a model-free learner: actions as `actions` says, and the
    /// environment's time limit left to the learner's horizon.
    pub fn for_learner(
        env: Py<PyAny>,
        name: String,
        observation: Bounds,
        actions: PyActions,
        dt: f64,
        raised: Raised,
    ) -> Self {
        PySystem {
            env,
            name,
            observation,
            actions,
            dt,
            truncation_ends: false,
            raised,
        }
    }

    fn observation_from(&self, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        conv::vector(
            obj,
            "observation returned by the environment",
            self.observation.dim(),
        )
    }
}

/// `out` as the `len`-tuple Gymnasium's API returns, or a `TypeError` explaining it: an old
/// Gym environment's `(obs, reward, done, info)` would otherwise be read with `info` as
/// `truncated`, ending every episode after one step.
fn gymnasium_tuple<'py>(
    name: &str,
    call: &str,
    out: Bound<'py, PyAny>,
    len: usize,
) -> PyResult<Bound<'py, PyTuple>> {
    let got = match out.cast::<PyTuple>() {
        Ok(t) if t.len() == len => return Ok(t.clone()),
        Ok(t) => format!("a {}-tuple", t.len()),
        Err(_) => format!(
            "a {}",
            out.get_type()
                .name()
                .map_or_else(|_| "value".to_string(), |n| n.to_string())
        ),
    };
    let expected = if len == 5 {
        "(observation, reward, terminated, truncated, info)"
    } else {
        "(observation, info)"
    };
    Err(PyTypeError::new_err(format!(
        "environment '{name}': {call} returned {got}; a Gymnasium environment returns \
         {expected}. An old Gym environment (step returning (observation, reward, done, info), \
         reset returning the observation) can be wrapped with \
         gymnasium.make(\"GymV21Environment-v0\", env=old_env) (pip install \"shimmy[gym-v21]\")"
    )))
}

impl System for PySystem {
    fn name(&self) -> &str {
        &self.name
    }

    fn observation_dim(&self) -> usize {
        self.observation.dim()
    }

    fn action_dim(&self) -> usize {
        self.actions.dim()
    }

    fn action_bounds(&self) -> Bounds {
        self.actions.bounds()
    }

    fn observation_bounds(&self) -> Bounds {
        self.observation.clone()
    }

    fn dt(&self) -> f64 {
        self.dt
    }

    fn reset(&mut self, seed: u64) -> rfx_core::Result<Vec<f64>> {
        Python::attach(|py| {
            let kwargs = PyDict::new(py);
            kwargs.set_item("seed", seed)?;
            let out = self.env.bind(py).call_method("reset", (), Some(&kwargs))?;
            let out = gymnasium_tuple(&self.name, "reset(seed=...)", out, 2)?;
            self.observation_from(&out.get_item(0)?)
        })
        .map_err(|e| self.raised.keep(&self.name, e))
    }

    fn step(&mut self, action: &[f64]) -> rfx_core::Result<Step> {
        let bounds = self.actions.bounds();
        let mut clipped = vec![0.0; bounds.dim()];
        bounds.clip_into("action", action, &mut clipped)?;
        Python::attach(|py| {
            let a = match &self.actions {
                PyActions::Box(_) => PyArray1::from_vec(py, clipped).into_any(),
                PyActions::Unit(b) => {
                    let mapped: Vec<f64> = clipped
                        .iter()
                        .zip(b.low().iter().zip(b.high()))
                        .map(|(u, (lo, hi))| lo + (u + 1.0) * 0.5 * (hi - lo))
                        .collect();
                    PyArray1::from_vec(py, mapped).into_any()
                }
                PyActions::Discrete(_) => (clipped[0].round() as i64).into_pyobject(py)?.into_any(),
            };
            let out = self.env.bind(py).call_method1("step", (a,))?;
            let out = gymnasium_tuple(&self.name, "step(action)", out, 5)?;
            let observation = self.observation_from(&out.get_item(0)?)?;
            // Exploration is reward-free and reads none; a learner needs a number.
            let reward: Option<f64> = match out.get_item(1)?.extract::<f64>() {
                Ok(r) => Some(r),
                Err(_) if self.truncation_ends => None,
                Err(_) => {
                    return Err(PyTypeError::new_err(format!(
                        "environment '{}': step(action) returned a reward that is not a number",
                        self.name
                    )));
                }
            };
            let terminated: bool = out.get_item(2)?.is_truthy()?;
            let truncated: bool = out.get_item(3)?.is_truthy()?;
            Ok(Step {
                observation,
                terminated: terminated || (self.truncation_ends && truncated),
                reward,
            })
        })
        .map_err(|e| self.raised.keep(&self.name, e))
    }
}
