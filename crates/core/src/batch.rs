//! Many independent copies of a system stepped together on all cores.
//!
//! Robustness sweeps and policy search roll out hundreds of worlds that differ only in seed or
//! parameters. Each world is stepped by exactly one thread and worlds never interact, so the
//! results are bit-identical whatever the number of threads.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::system::System;

/// A vector of systems of equal dimensions, stepped in parallel.
pub struct Batch<S: System> {
    systems: Vec<S>,
    observation_dim: usize,
    action_dim: usize,
}

/// What [`Batch::step`] returns: observations row-major (`n × observation_dim`) and the
/// termination flag of each world.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchStep {
    /// Observations, one row per world.
    pub observations: Vec<f64>,
    /// Whether each world's episode ended at this step.
    pub terminated: Vec<bool>,
}

impl<S: System> Batch<S> {
    /// Wraps `systems`; they must be non-empty and share their observation and action sizes.
    pub fn new(systems: Vec<S>) -> Result<Self> {
        let first = systems
            .first()
            .ok_or_else(|| Error::invalid("batch size", 0, "at least one system"))?;
        let (observation_dim, action_dim) = (first.observation_dim(), first.action_dim());
        if observation_dim == 0 || action_dim == 0 {
            return Err(Error::invalid(
                "batch member dimensions",
                format!("observation_dim {observation_dim}, action_dim {action_dim}"),
                "both at least 1",
            ));
        }
        for s in &systems {
            if s.observation_dim() != observation_dim || s.action_dim() != action_dim {
                return Err(Error::invalid(
                    "batch member",
                    s.name(),
                    format!(
                        "observation_dim {observation_dim} and action_dim {action_dim} like the first member"
                    ),
                ));
            }
        }
        Ok(Batch {
            systems,
            observation_dim,
            action_dim,
        })
    }

    /// Number of worlds.
    pub fn len(&self) -> usize {
        self.systems.len()
    }

    /// Always `false`: a batch holds at least one world.
    pub fn is_empty(&self) -> bool {
        self.systems.is_empty()
    }

    /// The worlds themselves.
    pub fn systems(&self) -> &[S] {
        &self.systems
    }

    /// Mutable access to the worlds (to change parameters between episodes).
    pub fn systems_mut(&mut self) -> &mut [S] {
        &mut self.systems
    }

    /// Runs `f(i, world_i)` on every world in parallel and returns the results in world
    /// order: for per-world work the fixed-shape [`Batch::step`] does not cover (stepping and
    /// resetting in one pass, say). The first error in world order is returned.
    pub fn map_each<T: Send>(
        &mut self,
        f: impl Fn(usize, &mut S) -> Result<T> + Sync + Send,
    ) -> Result<Vec<T>> {
        self.systems
            .par_iter_mut()
            .enumerate()
            .map(|(i, s)| f(i, s))
            .collect::<Vec<Result<T>>>()
            .into_iter()
            .collect()
    }

    /// Resets world `i` with `seeds[i]`; returns the observations row-major.
    pub fn reset(&mut self, seeds: &[u64]) -> Result<Vec<f64>> {
        if seeds.len() != self.systems.len() {
            return Err(Error::Dimension {
                what: "batch seeds",
                expected: self.systems.len(),
                got: seeds.len(),
            });
        }
        let rows: Vec<Vec<f64>> = self
            .systems
            .par_iter_mut()
            .zip(seeds.par_iter())
            .map(|(s, &seed)| s.reset(seed))
            .collect::<Result<_>>()?;
        Ok(rows.concat())
    }

    /// Steps world `i` with row `i` of `actions` (`n × action_dim`, row-major).
    pub fn step(&mut self, actions: &[f64]) -> Result<BatchStep> {
        let n = self.systems.len();
        if actions.len() != n * self.action_dim {
            return Err(Error::Dimension {
                what: "batch actions (n × action_dim)",
                expected: n * self.action_dim,
                got: actions.len(),
            });
        }
        let mut observations = vec![0.0; n * self.observation_dim];
        let mut terminated = vec![false; n];
        let (d_a, d_o) = (self.action_dim, self.observation_dim);
        self.systems
            .par_iter_mut()
            .zip(actions.par_chunks(d_a))
            .zip(observations.par_chunks_mut(d_o))
            .zip(terminated.par_iter_mut())
            .try_for_each(|(((s, a), o), t)| {
                let step = s.step(a)?;
                if step.observation.len() != o.len() {
                    return Err(Error::Dimension {
                        what: "observation returned by a batch member",
                        expected: o.len(),
                        got: step.observation.len(),
                    });
                }
                o.copy_from_slice(&step.observation);
                *t = step.terminated;
                Ok::<(), Error>(())
            })?;
        Ok(BatchStep {
            observations,
            terminated,
        })
    }
}
