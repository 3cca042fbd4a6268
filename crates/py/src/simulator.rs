//! The built-in simulators as one Python class, `rfx._rfx.Env`; `rfx.envs` wraps it in
//! Gymnasium environments.

use std::sync::Mutex;

use pyo3::prelude::*;
use rfx_core::{System, Task};
use rfx_sim::{ArmConfig, CartPoleConfig, EnvKind, PendulumConfig};

use crate::{conv, errors, settings};

/// `(name, x, z, angle, width, height)` of one body, as Python receives it.
type BodyTuple = (String, f64, f64, f64, f64, f64);

/// A built-in system with its configuration and tasks.
#[pyclass(module = "rfx._rfx", name = "Env")]
pub struct Env {
    pub(crate) kind: EnvKind,
    pub(crate) config: Config,
    // `Sync` for Python's threads; `&mut self` methods already hold the only borrow.
    system: Mutex<Box<dyn System>>,
    tasks: Vec<Box<dyn Task>>,
    observation: Option<Vec<f64>>,
}

/// The simulator's configuration, by kind.
pub(crate) type Config = rfx_sim::SystemConfig;

impl Env {
    fn task(&self, name: &str) -> PyResult<usize> {
        self.tasks
            .iter()
            .position(|t| t.name() == name)
            .ok_or_else(|| {
                let valid: Vec<&str> = self.tasks.iter().map(|t| t.name()).collect();
                errors::core(rfx_core::Error::unknown("task", name, &valid))
            })
    }

    fn system(&self) -> PyResult<std::sync::MutexGuard<'_, Box<dyn System>>> {
        self.system
            .lock()
            .map_err(|_| pyo3::exceptions::PyRuntimeError::new_err("environment lock poisoned"))
    }
}

#[pymethods]
impl Env {
    /// `kind` is a built-in name; `config` a JSON object merged over its default settings.
    #[new]
    #[pyo3(signature = (kind, config = "{}"))]
    fn new(kind: &str, config: &str) -> PyResult<Self> {
        let kind: EnvKind = kind.parse().map_err(errors::core)?;
        let config = match kind {
            EnvKind::Pendulum => Config::Pendulum(settings::merged(
                "pendulum",
                &PendulumConfig::default(),
                config,
            )?),
            EnvKind::CartPole => Config::CartPole(settings::merged(
                "cartpole",
                &CartPoleConfig::default(),
                config,
            )?),
            EnvKind::Arm => Config::Arm(settings::merged("arm", &ArmConfig::default(), config)?),
        };
        let system = Mutex::new(config.build().map_err(errors::sim)?);
        Ok(Env {
            kind,
            config,
            system,
            tasks: kind.tasks(),
            observation: None,
        })
    }

    /// The built-in name.
    #[getter]
    fn kind(&self) -> &'static str {
        self.kind.name()
    }

    /// The full configuration as JSON.
    fn config_json(&self) -> PyResult<String> {
        match &self.config {
            Config::Pendulum(c) => settings::to_json("pendulum", c),
            Config::CartPole(c) => settings::to_json("cartpole", c),
            Config::Arm(c) => settings::to_json("arm", c),
        }
    }

    #[getter]
    fn observation_dim(&self) -> PyResult<usize> {
        Ok(self.system()?.observation_dim())
    }

    #[getter]
    fn action_dim(&self) -> PyResult<usize> {
        Ok(self.system()?.action_dim())
    }

    #[getter]
    fn dt(&self) -> PyResult<f64> {
        Ok(self.system()?.dt())
    }

    /// `(low, high)` of the observations (infinite where unbounded).
    fn observation_bounds(&self) -> PyResult<(Vec<f64>, Vec<f64>)> {
        let b = self.system()?.observation_bounds();
        Ok((b.low().to_vec(), b.high().to_vec()))
    }

    /// `(low, high)` of the actions.
    fn action_bounds(&self) -> PyResult<(Vec<f64>, Vec<f64>)> {
        let b = self.system()?.action_bounds();
        Ok((b.low().to_vec(), b.high().to_vec()))
    }

    /// The tasks' names.
    fn task_names(&self) -> Vec<String> {
        self.tasks.iter().map(|t| t.name().to_string()).collect()
    }

    /// Starts an episode; every random draw of it is a function of `seed`.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyAny>> {
        let obs = self.system()?.reset(seed).map_err(errors::core)?;
        self.observation = Some(obs.clone());
        Ok(conv::to_vector(py, obs))
    }

    /// One step: `(observation, terminated, reward)`, the reward being `task`'s at the
    /// observation before the step and the action as applied (clipped to its bounds).
    #[pyo3(signature = (action, task = None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        task: Option<&str>,
    ) -> PyResult<(Bound<'py, PyAny>, bool, Option<f64>)> {
        let task = task.map(|t| self.task(t)).transpose()?;
        let mut system = self.system()?;
        let raw = conv::vector(action, "action", system.action_dim())?;
        let mut clipped = raw.clone();
        system
            .action_bounds()
            .clip_into("action", &raw, &mut clipped)
            .map_err(errors::core)?;
        let reward = match (task, &self.observation) {
            (Some(t), Some(obs)) => {
                Some(self.tasks[t].reward(obs, &clipped).map_err(errors::core)?)
            }
            _ => None,
        };
        let step = system.step(&clipped).map_err(errors::core)?;
        drop(system);
        self.observation = Some(step.observation.clone());
        Ok((
            conv::to_vector(py, step.observation),
            step.terminated,
            reward,
        ))
    }

    /// The reward of task `task` at (observation, action).
    fn reward(
        &self,
        task: &str,
        observation: &Bound<'_, PyAny>,
        action: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        let t = self.task(task)?;
        let system = self.system()?;
        let obs = conv::vector(observation, "observation", system.observation_dim())?;
        let act = conv::vector(action, "action", system.action_dim())?;
        self.tasks[t].reward(&obs, &act).map_err(errors::core)
    }

    /// The bodies at `observation`: `(name, x, z, angle, width, height)` per body, metres.
    fn bodies(&self, observation: &Bound<'_, PyAny>) -> PyResult<Vec<BodyTuple>> {
        let system = self.system()?;
        let obs = conv::vector(observation, "observation", system.observation_dim())?;
        Ok(system
            .bodies(&obs)
            .into_iter()
            .map(|b| {
                (
                    b.name.to_string(),
                    b.position[0],
                    b.position[2],
                    b.angle,
                    b.size[0],
                    b.size[2],
                )
            })
            .collect())
    }
}
