//! Proximal policy optimisation, and A-PPO: PPO with the state-adversarial regulariser.
//!
//! Each iteration collects `envs × steps_per_env` transitions with the current policy,
//! computes GAE(λ) advantages, and takes `epochs` passes of minibatch Adam steps on
//! - the clipped surrogate `−min(r A, clip(r, 1 ± c) A)`, or the adaptive-KL objective
//!   `−r A + β KL(π_old ‖ π)` whose β doubles when the iteration's KL exceeds 1.5× its
//!   target and halves below target / 1.5 (Schulman et al. 2017, §4);
//! - minus `entropy_coef` times the entropy;
//! - for A-PPO, plus `weight · max_{s̄ ∈ B(s)} KL(π(·|s) ‖ π(·|s̄))`, the maximum found by
//!   projected sign-gradient ascent from a random point of the ball (`B(s)`: `|s̄_j − s_j| ≤
//!   radius_j`). As in SA-PPO, π(·|s) is held fixed and only the means (or logits) at s̄
//!   carry gradient, so the regulariser smooths the policy instead of widening its std;
//! - the critic's `(V(s) − R)²`, with its own Adam.
//!
//! Advantages are normalised per minibatch, gradients clipped to a global norm per network.
//! A minibatch's gradient is summed over fixed chunks of rows computed in parallel and
//! added in chunk order, so the result is the same whatever the thread count.
//!
//! The module follows the seams of the algorithm: `config` holds the settings and their
//! validation, `rollout` the collection of one iteration's transitions and their advantages,
//! `update` the minibatch epochs that learn from them.

mod config;
mod rollout;
mod update;

use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::adam::Adam;
use crate::env::{ActionSpace, Environment, EpisodeEnd};
use crate::net::Net;
use crate::policy::{Policy, PpoAgent};
use rfx_core::error::{Error, Result};
use rfx_core::seed::derive;

pub use config::{Objective, ObjectiveKind, PpoConfig, Regularizer};
pub use update::{maximize_divergence, regularizer_grad};

/// What one PPO iteration did.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Iteration {
    /// Iterations done, this one included.
    pub iteration: u64,
    /// Environment steps taken so far (all worlds).
    pub steps: u64,
    /// Episodes that ended during this iteration's rollout.
    pub episodes: Vec<Episode>,
    /// The surrogate loss of the last epoch (mean over its minibatches).
    pub policy_loss: f64,
    /// The critic's loss of the last epoch.
    pub value_loss: f64,
    /// Mean entropy of the policy on the rollout, after the update.
    pub entropy: f64,
    /// Mean `KL(π_old ‖ π_new)` over the rollout, after the update.
    pub kl: f64,
    /// The KL coefficient used (0 for the clipped objective).
    pub beta: f64,
    /// Share of samples whose ratio left the clip range, last epoch.
    pub clip_fraction: f64,
    /// The regulariser's mean maximised KL, last epoch (0 without one).
    pub regularizer: f64,
    /// The learning rate used.
    pub lr: f64,
}

/// One finished episode.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Episode {
    /// The return.
    pub reward: f64,
    /// The number of steps.
    pub length: usize,
}

impl From<EpisodeEnd> for Episode {
    fn from(e: EpisodeEnd) -> Self {
        Episode {
            reward: e.reward,
            length: e.length,
        }
    }
}

impl Iteration {
    /// The mean return of the episodes that ended in this iteration, if any did.
    pub fn mean_return(&self) -> Option<f64> {
        (!self.episodes.is_empty()).then(|| {
            self.episodes.iter().map(|e| e.reward).sum::<f64>() / self.episodes.len() as f64
        })
    }
}

/// A PPO learner: the agent, its optimisers and its random stream.
pub struct Ppo {
    config: PpoConfig,
    agent: PpoAgent,
    actor_opt: Adam,
    critic_opt: Adam,
    beta: f64,
    rng: StdRng,
    steps: u64,
    iterations: u64,
}

impl Ppo {
    /// A new learner on `observation_dim` observations and `space`, from `seed`.
    pub fn new(
        config: PpoConfig,
        observation_dim: usize,
        space: ActionSpace,
        seed: u64,
    ) -> Result<Ppo> {
        config.validate(observation_dim)?;
        let policy = Policy::new(
            space,
            observation_dim,
            &config.hidden,
            config.activation,
            config.normalize_observations,
            config.init_log_std,
            derive(seed, 1),
        )?;
        let mut sizes = vec![observation_dim];
        sizes.extend_from_slice(&config.hidden);
        sizes.push(1);
        let critic = Net::new(&sizes, config.activation, derive(seed, 2))?;
        let actor_len = policy.actor().param_count() + policy.log_std().len();
        let critic_len = critic.param_count();
        let beta = match config.objective.kind {
            ObjectiveKind::Clip => 0.0,
            ObjectiveKind::AdaptiveKl => config.objective.initial_beta,
        };
        Ok(Ppo {
            actor_opt: Adam::with_epsilon(actor_len, config.lr, 1e-5)?,
            critic_opt: Adam::with_epsilon(critic_len, config.lr, 1e-5)?,
            agent: PpoAgent { policy, critic },
            beta,
            rng: StdRng::seed_from_u64(derive(seed, 3)),
            steps: 0,
            iterations: 0,
            config,
        })
    }

    /// The agent as trained so far.
    pub fn agent(&self) -> &PpoAgent {
        &self.agent
    }

    /// The settings.
    pub fn config(&self) -> &PpoConfig {
        &self.config
    }

    /// Environment steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One rollout in `env` and its update. `remaining` ∈ (0, 1] is the share of training
    /// still to go, for the learning-rate schedule and the regulariser's ramp.
    pub fn iterate(&mut self, env: &mut dyn Environment, remaining: f64) -> Result<Iteration> {
        let d = self.agent.policy.observation_dim();
        if env.observation_dim() != d || env.len() != self.config.envs {
            return Err(Error::invalid(
                "ppo environment",
                format!(
                    "{} worlds of {} observations",
                    env.len(),
                    env.observation_dim()
                ),
                format!("{} worlds of {d} observations", self.config.envs),
            ));
        }
        let lr = if self.config.anneal_lr {
            self.config.lr * remaining.clamp(0.0, 1.0)
        } else {
            self.config.lr
        };
        self.actor_opt.set_lr(lr.max(f64::MIN_POSITIVE))?;
        self.critic_opt.set_lr(lr.max(f64::MIN_POSITIVE))?;
        let (rollout, episodes) = self.collect(env)?;
        let stats = self.update(&rollout, remaining)?;
        self.iterations += 1;
        Ok(Iteration {
            iteration: self.iterations,
            steps: self.steps,
            episodes,
            lr,
            ..stats
        })
    }
}

/// Trains PPO in `env` for at least `total_steps` environment steps (whole iterations),
/// calling `on_iteration` after each; an error from it stops training.
pub fn train(
    config: PpoConfig,
    env: &mut dyn Environment,
    space: ActionSpace,
    total_steps: u64,
    seed: u64,
    mut on_iteration: impl FnMut(&Iteration, &PpoAgent) -> Result<()>,
) -> Result<(PpoAgent, Vec<Iteration>)> {
    let mut ppo = Ppo::new(config, env.observation_dim(), space, seed)?;
    let per = ppo.config.rollout_len() as u64;
    let iterations = total_steps.div_ceil(per).max(1);
    let mut history = Vec::new();
    for i in 0..iterations {
        let remaining = 1.0 - i as f64 / iterations as f64;
        let it = ppo.iterate(env, remaining)?;
        on_iteration(&it, &ppo.agent)?;
        history.push(it);
    }
    Ok((ppo.agent, history))
}
