//! A Gymnasium environment as the worlds of an `rfx.rl` run: each world is a fresh copy from
//! a Python factory, stepped through [`PySystem`] with the environment's own reward.

use pyo3::prelude::*;
use rfx_core::{Bounds, System, Task};
use rfx_lab::rl::{RlEnv, Worlds};
use rfx_rl::env::{ActionSpace, SystemReward};
use rfx_sim::ObservationNoise;

use crate::errors;
use crate::system::{PyActions, PySystem, Raised};

/// A Gymnasium environment's factory and spaces, as Python describes them.
#[pyclass(module = "rfx._rfx", name = "ExternalWorlds", frozen)]
pub struct ExternalWorlds {
    factory: Py<PyAny>,
    name: String,
    observation: Bounds,
    actions: PyActions,
    horizon: usize,
    dt: f64,
}

#[pymethods]
impl ExternalWorlds {
    /// `factory()` returns a fresh environment; `discrete` is `n` for `Discrete(n)` actions,
    /// else `action_bounds` is the `Box`'s `(low, high)`; episodes end at `horizon` steps
    /// (the environment's time limit).
    #[new]
    #[pyo3(signature = (factory, name, observation_bounds, horizon, dt, discrete = None, action_bounds = None))]
    fn new(
        factory: Py<PyAny>,
        name: String,
        observation_bounds: (Vec<f64>, Vec<f64>),
        horizon: usize,
        dt: f64,
        discrete: Option<usize>,
        action_bounds: Option<(Vec<f64>, Vec<f64>)>,
    ) -> PyResult<Self> {
        let observation =
            Bounds::new(observation_bounds.0, observation_bounds.1).map_err(errors::core)?;
        let actions = match (discrete, action_bounds) {
            (Some(n), None) if n >= 2 => PyActions::Discrete(n),
            (Some(n), None) => {
                return Err(errors::config(
                    "action space",
                    format!("Discrete({n}): expected at least two actions"),
                ));
            }
            (None, Some((low, high))) => {
                let b = Bounds::new(low, high).map_err(errors::core)?;
                if b.low().iter().chain(b.high()).any(|v| !v.is_finite()) {
                    return Err(errors::config(
                        "action space",
                        format!(
                            "Box from {:?} to {:?}: expected finite bounds (continuous actions \
                             in [−1, 1] are mapped onto them)",
                            b.low(),
                            b.high()
                        ),
                    ));
                }
                PyActions::Unit(b)
            }
            _ => {
                return Err(errors::config(
                    "action space",
                    "expected either Discrete(n) or a bounded Box",
                ));
            }
        };
        if horizon == 0 {
            return Err(errors::config("horizon", "0: expected at least 1 step"));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(errors::config(
                "dt",
                format!("{dt}: expected a time step > 0"),
            ));
        }
        Ok(ExternalWorlds {
            factory,
            name,
            observation,
            actions,
            horizon,
            dt,
        })
    }
}

/// [`ExternalWorlds`] for one call: exceptions raised in the environment are kept in `raised`.
pub struct CallWorlds<'a> {
    /// The environment.
    pub spec: &'a ExternalWorlds,
    /// Where its first exception goes.
    pub raised: Raised,
}

impl<'a> CallWorlds<'a> {
    /// `spec`'s worlds for one call, or none (the run's built-in environment).
    pub fn of(spec: Option<&'a Py<ExternalWorlds>>, raised: &Raised) -> Option<Self> {
        spec.map(|w| CallWorlds {
            spec: w.get(),
            raised: raised.clone(),
        })
    }
}

/// The worlds a call runs in: `external` when given, else the built-in `env`.
pub fn chosen<'a>(external: &'a Option<CallWorlds<'_>>, env: &'a RlEnv) -> &'a dyn Worlds {
    match external {
        Some(w) => w,
        None => env,
    }
}

impl Worlds for CallWorlds<'_> {
    fn label(&self) -> String {
        self.spec.name.clone()
    }

    fn make(
        &self,
        n: usize,
        noise: Option<&ObservationNoise>,
    ) -> rfx_lab::Result<Vec<Box<dyn System>>> {
        if noise.is_some() {
            return Err(rfx_lab::Error::Config(format!(
                "rl noise: observation noise is for the built-in systems; environment `{}` \
                 would need it in a Gymnasium wrapper",
                self.spec.name
            )));
        }
        let envs = Python::attach(|py| -> PyResult<Vec<Py<PyAny>>> {
            (0..n)
                .map(|_| Ok(self.spec.factory.bind(py).call0()?.unbind()))
                .collect()
        })
        .map_err(|e| rfx_lab::Error::Core(self.raised.keep(&self.spec.name, e)))?;
        Ok(envs
            .into_iter()
            .map(|env| {
                Box::new(PySystem::for_learner(
                    env,
                    self.spec.name.clone(),
                    self.spec.observation.clone(),
                    self.spec.actions.clone(),
                    self.spec.dt,
                    self.raised.clone(),
                )) as Box<dyn System>
            })
            .collect())
    }

    fn reward(&self) -> Box<dyn Task> {
        Box::new(SystemReward::new(
            self.spec.observation.dim(),
            self.spec.actions.dim(),
        ))
    }

    fn actions(&self) -> ActionSpace {
        match &self.spec.actions {
            PyActions::Discrete(n) => ActionSpace::Discrete {
                actions: (0..*n).map(|i| vec![i as f64]).collect(),
            },
            PyActions::Box(b) | PyActions::Unit(b) => ActionSpace::Continuous { dim: b.dim() },
        }
    }

    fn episode_steps(&self) -> usize {
        self.spec.horizon
    }
}
