//! A zero-shot task whose reward is a Python function of batches, as an engine [`Task`].
//!
//! The planner scores a whole population at once, so the function is called once per
//! horizon step per iCEM iteration with every candidate's row; the GIL is taken for that call
//! alone. What the function does wrong (raises, returns the wrong shape, NaN) becomes a
//! `rfx.errors.TaskError` naming the task, with the function's own exception as its
//! `__cause__`; it is kept in the run's [`Raised`], so the caller gets it and not the engine's
//! summary of it.

use pyo3::prelude::*;
use rfx_core::Task;
use rfx_core::task::check_batch;

use crate::conv;
use crate::errors;
use crate::system::Raised;

/// `reward(observations (n × d_obs), actions (n × d_act)) -> (n,)`, called from the engine.
pub struct PyTask {
    name: String,
    reward: Py<PyAny>,
    observation_dim: usize,
    action_dim: usize,
    /// The true episode's return is the environment's own reward, not the function's.
    system_reward: bool,
    raised: Raised,
}

impl PyTask {
    /// A task `name` whose reward is `reward`, for a system of these dimensions.
    pub fn new(
        name: String,
        reward: Py<PyAny>,
        (observation_dim, action_dim): (usize, usize),
        system_reward: bool,
        raised: Raised,
    ) -> Self {
        PyTask {
            name,
            reward,
            observation_dim,
            action_dim,
            system_reward,
            raised,
        }
    }

    /// The function's rewards of `n` rows; an error says whether the function raised
    /// (`false`) or returned something that is not `n` finite rewards (`true`).
    fn call(
        &self,
        observations: &[f64],
        actions: &[f64],
        n: usize,
    ) -> Result<Vec<f64>, (PyErr, bool)> {
        Python::attach(|py| {
            let o = conv::to_array(py, observations.to_vec(), n, self.observation_dim)
                .map_err(|e| (e, false))?;
            let a =
                conv::to_array(py, actions.to_vec(), n, self.action_dim).map_err(|e| (e, false))?;
            let out = self.reward.bind(py).call1((o, a)).map_err(|e| (e, false))?;
            conv::vector(&out, "the rewards it returned", n).map_err(|e| (e, true))
        })
    }

    /// `err` as the `TaskError` the caller sees (kept for it), and the engine error that
    /// stops the run.
    fn fail(&self, (err, returned): (PyErr, bool), n: usize) -> rfx_core::Error {
        let reason = Python::attach(|py| {
            let what = if returned {
                format!(
                    "reward(observations ({n}, {}), actions ({n}, {})) must return {n} finite \
                     rewards, shape ({n},): {}",
                    self.observation_dim,
                    self.action_dim,
                    err.value(py)
                )
            } else {
                format!(
                    "reward(observations, actions) raised {}",
                    err.value(py)
                        .repr()
                        .map_or_else(|_| err.to_string(), |r| r.to_string())
                )
            };
            let wrapped = errors::task_error(py, &self.name, &what);
            wrapped.set_cause(py, Some(err));
            self.raised.keep_error(wrapped);
            what
        });
        rfx_core::Error::Task {
            task: self.name.clone(),
            reason,
        }
    }
}

impl Task for PyTask {
    fn name(&self) -> &str {
        &self.name
    }

    fn observation_dim(&self) -> usize {
        self.observation_dim
    }

    fn action_dim(&self) -> usize {
        self.action_dim
    }

    fn reward_batch(
        &self,
        observations: &[f64],
        actions: &[f64],
        out: &mut [f64],
    ) -> rfx_core::Result<()> {
        let n = check_batch(self, observations, actions, out)?;
        let rewards = self
            .call(observations, actions, n)
            .map_err(|e| self.fail(e, n))?;
        out.copy_from_slice(&rewards);
        Ok(())
    }

    fn is_system_reward(&self) -> bool {
        self.system_reward
    }
}

/// Calls `task` once on `rows` (row-major `(s, a)` rows) before a run starts, so that a
/// function with the wrong signature or shape fails at once, not after the first episode.
pub fn probe(task: &PyTask, rows: &[f64]) -> rfx_core::Result<()> {
    let (ds, da) = (task.observation_dim, task.action_dim);
    let n = rows.len() / (ds + da);
    let mut observations = Vec::with_capacity(n * ds);
    let mut actions = Vec::with_capacity(n * da);
    for row in rows.chunks_exact(ds + da) {
        observations.extend_from_slice(&row[..ds]);
        actions.extend_from_slice(&row[ds..]);
    }
    task.reward_batch(&observations, &actions, &mut vec![0.0; n])
}
