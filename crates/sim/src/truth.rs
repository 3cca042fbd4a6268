//! The true transitions of a built-in system, for measuring a learned model against them.
//!
//! Every point `(s, a)` of an evaluation set can be stepped on the simulator itself: put the
//! system at `s`, apply `a`, and `Δs = s' − s` is what a perfect model would predict. The
//! truth is the noise-free system with its nominal parameters (observation noise and
//! per-episode randomisation off), so that it is one function of `(s, a)`.

use rayon::prelude::*;
use rfx_core::explore::{EvaluationSet, SigmaMap};
use rfx_core::{Step, System, Task};

use crate::arm::{Arm, ArmConfig, set_fingertips};
use crate::cartpole::{CartPole, CartPoleConfig};
use crate::error::{Error, Result};
use crate::pendulum::{Pendulum, PendulumConfig};
use crate::randomize::Randomization;
use crate::systems::SystemConfig;

/// Points stepped on one fresh simulator. Setting a state moves the chain from the one before
/// (in f32), so the chunks are fixed, not sized by the thread count: the same points give the
/// same bits with any number of threads.
const CHUNK: usize = 256;

impl SystemConfig {
    /// The kind's evaluation sets
    /// ([`EnvKind::evaluation_sets`](crate::EnvKind::evaluation_sets)) of `n` points each,
    /// with their true transitions on this system.
    pub fn evaluation_sets(&self, n: usize, seed: u64) -> Result<Vec<EvaluationSet>> {
        let mut sets = self.kind().evaluation_sets(n, seed);
        for set in &mut sets {
            self.own_fingertips(&mut set.inputs);
            set.targets = Some(self.true_transitions(&set.inputs)?);
        }
        Ok(sets)
    }

    /// The kind's σ-map grid ([`EnvKind::sigma_map`](crate::EnvKind::sigma_map)) with its true
    /// transitions on this system, so that the run log shows the model's error beside σ.
    pub fn sigma_map(&self) -> Result<SigmaMap> {
        let mut map = self.kind().sigma_map();
        self.own_fingertips(&mut map.inputs);
        map.targets = Some(self.true_transitions(&map.inputs)?);
        Ok(map)
    }

    /// The true `Δs` of every row `(s, a)` of `inputs` (row-major, observation then action):
    /// `n × observation_dim` values, on the noise-free system with nominal parameters.
    pub fn true_transitions(&self, inputs: &[f64]) -> Result<Vec<f64>> {
        let system = self.build()?;
        let (ds, da) = (system.observation_dim(), system.action_dim());
        let width = ds + da;
        if !inputs.len().is_multiple_of(width) {
            return Err(Error::Core(rfx_core::Error::Dimension {
                what: "points to step for their true transitions",
                expected: inputs.len().div_ceil(width) * width,
                got: inputs.len(),
            }));
        }
        let chunks: Vec<Result<Vec<f64>>> = inputs
            .par_chunks(CHUNK * width)
            .map(|rows| self.step_each(rows, ds, da))
            .collect();
        let mut out = Vec::with_capacity(inputs.len() / width * ds);
        for chunk in chunks {
            out.extend(chunk?);
        }
        Ok(out)
    }

    /// The true return of each plan run open loop from its start: plan `i` (`horizon` actions,
    /// rows `i·horizon … (i+1)·horizon` of `plans`, row-major) is applied from observation `i`
    /// of `starts` on the noise-free system with nominal parameters, and
    /// `Σ_k task.reward(s_k, a_k)` is summed over its steps, `s_0` the start. A plan whose
    /// episode terminates (the balance task's cart-pole off the track or past 12°) collects
    /// nothing after that step, as a real episode would not.
    pub fn open_loop_returns(
        &self,
        task: &dyn Task,
        starts: &[f64],
        plans: &[f64],
        horizon: usize,
    ) -> Result<Vec<f64>> {
        let system = self.build()?;
        let (ds, da) = (system.observation_dim(), system.action_dim());
        if task.observation_dim() != ds || task.action_dim() != da {
            return Err(Error::Core(rfx_core::Error::Dimension {
                what: "open-loop task (observation + action)",
                expected: ds + da,
                got: task.observation_dim() + task.action_dim(),
            }));
        }
        if horizon == 0 || !starts.len().is_multiple_of(ds) {
            return Err(Error::Core(rfx_core::Error::invalid(
                "open-loop plans",
                format!("horizon {horizon}, {} start values", starts.len()),
                format!("a horizon of at least 1 and starts of {ds} values each"),
            )));
        }
        let n = starts.len() / ds;
        if plans.len() != n * horizon * da {
            return Err(Error::Core(rfx_core::Error::Dimension {
                what: "open-loop plans (starts × horizon × action_dim)",
                expected: n * horizon * da,
                got: plans.len(),
            }));
        }
        // One fresh system per plan: each return depends on its own start and actions only,
        // whatever the thread count.
        starts
            .par_chunks_exact(ds)
            .zip(plans.par_chunks_exact(horizon * da))
            .map(|(start, plan)| {
                let mut truth = Truth::new(self)?;
                truth.set(start)?;
                let mut obs = start.to_vec();
                let mut total = 0.0;
                for action in plan.chunks_exact(da) {
                    total += task.reward(&obs, action)?;
                    let step = truth.step(action)?;
                    if step.terminated {
                        break;
                    }
                    obs = step.observation;
                }
                Ok(total)
            })
            .collect()
    }

    /// The kind's points carry the default arm's fingertip: this arm's lengths may differ.
    fn own_fingertips(&self, inputs: &mut [f64]) {
        if let SystemConfig::Arm(c) = self {
            set_fingertips(&c.params, inputs);
        }
    }

    fn step_each(&self, rows: &[f64], ds: usize, da: usize) -> Result<Vec<f64>> {
        let mut out = Vec::with_capacity(rows.len() / (ds + da) * ds);
        let mut truth = Truth::new(self)?;
        for row in rows.chunks_exact(ds + da) {
            let (obs, action) = row.split_at(ds);
            truth.set(obs)?;
            let next = truth.step(action)?.observation;
            out.extend(next.iter().zip(obs).map(|(n, o)| n - o));
        }
        Ok(out)
    }
}

/// A system as its truth: noise-free, nominal parameters, put in any observed state.
enum Truth {
    Pendulum(Pendulum),
    CartPole(CartPole),
    Arm(Arm),
}

impl Truth {
    fn new(config: &SystemConfig) -> Result<Self> {
        Ok(match config {
            SystemConfig::Pendulum(c) => Truth::Pendulum(Pendulum::new(PendulumConfig {
                noise: None,
                randomization: Randomization::default(),
                ..c.clone()
            })?),
            SystemConfig::CartPole(c) => Truth::CartPole(CartPole::new(CartPoleConfig {
                noise: None,
                randomization: Randomization::default(),
                ..c.clone()
            })?),
            SystemConfig::Arm(c) => Truth::Arm(Arm::new(ArmConfig {
                noise: None,
                randomization: Randomization::default(),
                ..c.clone()
            })?),
        })
    }

    /// Puts the system at an observation (angles from their cosines and sines; the arm's
    /// fingertip follows from them).
    fn set(&mut self, obs: &[f64]) -> Result<()> {
        match self {
            Truth::Pendulum(p) => p.set_state(obs[1].atan2(obs[0]), obs[2]),
            Truth::CartPole(c) => c.set_state([obs[0], obs[1], obs[3].atan2(obs[2]), obs[4]]),
            Truth::Arm(a) => {
                a.set_state([obs[1].atan2(obs[0]), obs[3].atan2(obs[2]), obs[4], obs[5]])
            }
        }
    }

    fn step(&mut self, action: &[f64]) -> Result<Step> {
        Ok(match self {
            Truth::Pendulum(p) => p.step(action)?,
            Truth::CartPole(c) => c.step(action)?,
            Truth::Arm(a) => a.step(action)?,
        })
    }
}
