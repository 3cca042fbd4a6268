//! Policies, and [`Agent`]: what an observation attack needs from a trained agent.
//!
//! A [`Policy`] is an observation normaliser, a network and (for continuous actions) a
//! state-independent log standard deviation: a diagonal Gaussian over the actions, or a
//! softmax over a discrete set. [`PpoAgent`] adds PPO's critic. Both serialise with serde,
//! so a trained agent is saved and loaded whole, normaliser included.

use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};

use crate::dist::{Categorical, Gaussian};
use crate::env::ActionSpace;
use crate::net::{Activation, Net, Tape};
use crate::normalize::RunningStats;
use rfx_core::error::{Error, Result};

/// Normalised observations are clipped to ±10 standard deviations (SB3's `VecNormalize`).
pub const OBSERVATION_CLIP: f64 = 10.0;

/// Running observation normalisation, or the identity.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalizer {
    stats: Option<RunningStats>,
}

impl Normalizer {
    /// Statistics over `dim` values when `enabled`, else the identity.
    pub fn new(dim: usize, enabled: bool) -> Result<Normalizer> {
        Ok(Normalizer {
            stats: if enabled {
                Some(RunningStats::new(dim, OBSERVATION_CLIP)?)
            } else {
                None
            },
        })
    }

    /// The running statistics, when normalisation is on.
    pub fn stats(&self) -> Option<&RunningStats> {
        self.stats.as_ref()
    }

    /// Adds `rows` observations to the statistics (nothing for the identity).
    pub fn update(&mut self, x: &[f64], rows: usize) -> Result<()> {
        match &mut self.stats {
            Some(s) => s.update(x, rows),
            None => Ok(()),
        }
    }

    /// The normalised observations (a copy for the identity). Before the first update the
    /// statistics are empty and the identity is used too.
    pub fn apply(&self, x: &[f64]) -> Result<Vec<f64>> {
        match &self.stats {
            Some(s) if s.count() > 0.0 => {
                let mut out = vec![0.0; x.len()];
                s.normalize(x, &mut out)?;
                Ok(out)
            }
            _ => Ok(x.to_vec()),
        }
    }

    /// The gradient with respect to raw observations `x` from one with respect to
    /// `apply(x)`.
    pub fn backprop(&self, x: &[f64], grad_z: &[f64]) -> Result<Vec<f64>> {
        match &self.stats {
            Some(s) if s.count() > 0.0 => {
                let mut out = vec![0.0; x.len()];
                s.backprop(x, grad_z, &mut out)?;
                Ok(out)
            }
            _ => Ok(grad_z.to_vec()),
        }
    }
}

/// A stochastic policy over an [`ActionSpace`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Policy {
    space: ActionSpace,
    normalizer: Normalizer,
    actor: Net,
    log_std: Vec<f64>,
}

impl Policy {
    /// A new policy on `observation_dim` observations with the given hidden layers (may be
    /// empty: a linear policy); `init_log_std` starts every action's log-std (continuous
    /// spaces only).
    pub fn new(
        space: ActionSpace,
        observation_dim: usize,
        hidden: &[usize],
        activation: Activation,
        normalize: bool,
        init_log_std: f64,
        seed: u64,
    ) -> Result<Policy> {
        if !init_log_std.is_finite() {
            return Err(Error::invalid(
                "initial log-std",
                init_log_std,
                "a finite number",
            ));
        }
        let mut sizes = vec![observation_dim];
        sizes.extend_from_slice(hidden);
        sizes.push(space.net_outputs());
        let actor = Net::new(&sizes, activation, seed)?;
        let log_std = match space {
            ActionSpace::Continuous { dim } => vec![init_log_std; dim],
            ActionSpace::Discrete { .. } => Vec::new(),
        };
        Ok(Policy {
            normalizer: Normalizer::new(observation_dim, normalize)?,
            space,
            actor,
            log_std,
        })
    }

    /// The action space.
    pub fn space(&self) -> &ActionSpace {
        &self.space
    }

    /// Length of an observation.
    pub fn observation_dim(&self) -> usize {
        self.actor.input_dim()
    }

    /// The network (means or logits).
    pub fn actor(&self) -> &Net {
        &self.actor
    }

    /// The network, for an optimiser step.
    pub fn actor_mut(&mut self) -> &mut Net {
        &mut self.actor
    }

    /// The log standard deviations (empty for a discrete space).
    pub fn log_std(&self) -> &[f64] {
        &self.log_std
    }

    /// The log standard deviations, for an optimiser step.
    pub fn log_std_mut(&mut self) -> &mut [f64] {
        &mut self.log_std
    }

    /// The observation normaliser.
    pub fn normalizer(&self) -> &Normalizer {
        &self.normalizer
    }

    /// The observation normaliser, to update during training.
    pub fn normalizer_mut(&mut self) -> &mut Normalizer {
        &mut self.normalizer
    }

    /// The network's outputs for raw observations (normalised first), recorded on `tape`.
    pub fn outputs(&self, observations: &[f64], rows: usize, tape: &mut Tape) -> Result<Vec<f64>> {
        let z = self.normalizer.apply(observations)?;
        Ok(self.actor.forward(&z, rows, tape)?.to_vec())
    }

    /// Samples one action per row; returns the policy actions (`rows × policy_dim`: the
    /// unclipped sample, or the index), their log-probabilities and the network outputs.
    pub fn sample(
        &self,
        observations: &[f64],
        rows: usize,
        rng: &mut impl Rng,
    ) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        let out = self.outputs(observations, rows, &mut Tape::default())?;
        let k = self.space.net_outputs();
        let mut actions = Vec::with_capacity(rows * self.space.policy_dim());
        let mut log_probs = Vec::with_capacity(rows);
        for row in out.chunks_exact(k) {
            match &self.space {
                ActionSpace::Continuous { .. } => {
                    let start = actions.len();
                    for (m, s) in row.iter().zip(&self.log_std) {
                        let e: f64 = StandardNormal.sample(rng);
                        actions.push(m + s.exp() * e);
                    }
                    let g = Gaussian {
                        mean: row,
                        log_std: &self.log_std,
                    };
                    log_probs.push(g.log_prob(&actions[start..]));
                }
                ActionSpace::Discrete { .. } => {
                    let c = Categorical::new(row);
                    let u: f64 = rng.random();
                    let mut acc = 0.0;
                    let mut choice = c.len() - 1;
                    for (i, p) in c.probs().iter().enumerate() {
                        acc += p;
                        if u < acc {
                            choice = i;
                            break;
                        }
                    }
                    actions.push(choice as f64);
                    log_probs.push(c.log_prob(choice));
                }
            }
        }
        Ok((actions, log_probs, out))
    }

    /// The deterministic action of each row (the mean, or the most probable choice).
    pub fn act(&self, observations: &[f64], rows: usize) -> Result<Vec<f64>> {
        let out = self.outputs(observations, rows, &mut Tape::default())?;
        Ok(self.mode_of(&out))
    }

    /// The deterministic actions for network outputs.
    pub fn mode_of(&self, outputs: &[f64]) -> Vec<f64> {
        match &self.space {
            ActionSpace::Continuous { .. } => outputs.to_vec(),
            ActionSpace::Discrete { actions } => outputs
                .chunks_exact(actions.len())
                .map(|row| Categorical::new(row).mode() as f64)
                .collect(),
        }
    }

    /// `log π(action | ·)` for one row of network outputs.
    pub fn log_prob(&self, outputs: &[f64], action: &[f64]) -> f64 {
        match &self.space {
            ActionSpace::Continuous { .. } => Gaussian {
                mean: outputs,
                log_std: &self.log_std,
            }
            .log_prob(action),
            ActionSpace::Discrete { .. } => Categorical::new(outputs).log_prob(action[0] as usize),
        }
    }

    /// `KL(π(·|s) ‖ π(·|s̄))` for one row, from the network outputs at `s` (`clean`) and at
    /// `s̄` (`perturbed`); adds `scale · ∂KL/∂perturbed` to `grad`. The log-std is shared by
    /// both states, so the Gaussian's KL is `Σ (μ(s̄) − μ(s))² / 2σ²`.
    pub fn divergence_row(
        &self,
        clean: &[f64],
        perturbed: &[f64],
        scale: f64,
        grad: &mut [f64],
    ) -> f64 {
        match &self.space {
            ActionSpace::Continuous { .. } => {
                let p = Gaussian {
                    mean: clean,
                    log_std: &self.log_std,
                };
                let q = Gaussian {
                    mean: perturbed,
                    log_std: &self.log_std,
                };
                p.kl_grad_mean(&q, scale, grad);
                p.kl(&q)
            }
            ActionSpace::Discrete { .. } => {
                let (p, q) = (Categorical::new(clean), Categorical::new(perturbed));
                p.kl_grad_other(&q, scale, grad);
                p.kl(&q)
            }
        }
    }

    /// Over rows of outputs: adds `scale ·` the gradient of each row's divergence with respect
    /// to `perturbed` into `grad` (same shape) and returns the divergences' sum.
    pub fn divergence_rows(
        &self,
        clean: &[f64],
        perturbed: &[f64],
        scale: f64,
        grad: &mut [f64],
    ) -> f64 {
        let k = self.space.net_outputs();
        clean
            .chunks_exact(k)
            .zip(perturbed.chunks_exact(k))
            .zip(grad.chunks_exact_mut(k))
            .map(|((c, p), g)| self.divergence_row(c, p, scale, g))
            .sum()
    }

    /// The per-row divergence of the policy at raw observations `perturbed` from its outputs
    /// `clean` (taken at the true states), and its gradient with respect to `perturbed`.
    pub fn divergence_input_grad(
        &self,
        clean: &[f64],
        perturbed: &[f64],
        rows: usize,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        let mut tape = Tape::default();
        let z = self.normalizer.apply(perturbed)?;
        let out = self.actor.forward(&z, rows, &mut tape)?.to_vec();
        if clean.len() != out.len() {
            return Err(Error::Dimension {
                what: "policy outputs at the true states",
                expected: out.len(),
                got: clean.len(),
            });
        }
        let k = self.space.net_outputs();
        let mut d_out = vec![0.0; out.len()];
        let kl: Vec<f64> = clean
            .chunks_exact(k)
            .zip(out.chunks_exact(k))
            .zip(d_out.chunks_exact_mut(k))
            .map(|((c, p), d)| self.divergence_row(c, p, 1.0, d))
            .collect();
        let mut d_z = vec![0.0; z.len()];
        self.actor.input_gradient(&tape, &d_out, &mut d_z)?;
        let grad = self.normalizer.backprop(perturbed, &d_z)?;
        Ok((kl, grad))
    }
}

/// What an observation attack needs from an agent: its actions, how far its action
/// distribution moves when the observation does, and its own value of an observation, each
/// with its gradient with respect to the observation.
pub trait Agent: Sync {
    /// Length of an observation.
    fn observation_dim(&self) -> usize;
    /// The agent's action space.
    fn space(&self) -> &ActionSpace;
    /// The deterministic policy actions (`rows × policy_dim`) for raw observations.
    fn act(&self, observations: &[f64], rows: usize) -> Result<Vec<f64>>;
    /// The network outputs the divergence compares (means, logits or Q-values).
    fn outputs(&self, observations: &[f64], rows: usize) -> Result<Vec<f64>>;
    /// Per row, the divergence of the action distribution at `perturbed` from the one given
    /// by `clean_outputs` (from [`Agent::outputs`] at the true states), and its gradient
    /// with respect to `perturbed`.
    fn divergence(
        &self,
        clean_outputs: &[f64],
        perturbed: &[f64],
        rows: usize,
    ) -> Result<(Vec<f64>, Vec<f64>)>;
    /// Per row, the agent's value of the observation, and its gradient with respect to it.
    fn value(&self, observations: &[f64], rows: usize) -> Result<(Vec<f64>, Vec<f64>)>;
}

/// A PPO agent: the policy and its critic, which reads the policy's normalised observations.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PpoAgent {
    /// The policy.
    pub policy: Policy,
    /// `V(s)`, on normalised observations.
    pub critic: Net,
}

impl PpoAgent {
    /// The critic's values for raw observations.
    pub fn values(&self, observations: &[f64], rows: usize) -> Result<Vec<f64>> {
        let z = self.policy.normalizer().apply(observations)?;
        Ok(self
            .critic
            .forward(&z, rows, &mut Tape::default())?
            .to_vec())
    }
}

impl Agent for PpoAgent {
    fn observation_dim(&self) -> usize {
        self.policy.observation_dim()
    }
    fn space(&self) -> &ActionSpace {
        self.policy.space()
    }
    fn act(&self, observations: &[f64], rows: usize) -> Result<Vec<f64>> {
        self.policy.act(observations, rows)
    }
    fn outputs(&self, observations: &[f64], rows: usize) -> Result<Vec<f64>> {
        self.policy
            .outputs(observations, rows, &mut Tape::default())
    }
    fn divergence(
        &self,
        clean_outputs: &[f64],
        perturbed: &[f64],
        rows: usize,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        self.policy
            .divergence_input_grad(clean_outputs, perturbed, rows)
    }
    fn value(&self, observations: &[f64], rows: usize) -> Result<(Vec<f64>, Vec<f64>)> {
        let normalizer = self.policy.normalizer();
        let z = normalizer.apply(observations)?;
        let mut tape = Tape::default();
        let v = self.critic.forward(&z, rows, &mut tape)?.to_vec();
        let mut d_z = vec![0.0; z.len()];
        self.critic
            .input_gradient(&tape, &vec![1.0; rows], &mut d_z)?;
        Ok((v, normalizer.backprop(observations, &d_z)?))
    }
}
