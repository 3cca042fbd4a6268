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

use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

use crate::adam::{Adam, clip_global_norm};
use crate::dist::{Categorical, Gaussian};
use crate::env::{ActionSpace, Environment, EpisodeEnd};
use crate::gae::{End, Gae};
use crate::net::{Activation, Net, Tape};
use crate::policy::{Policy, PpoAgent};
use rfx_core::error::{Error, Result};
use rfx_core::memory::Need;
use rfx_core::seed::derive;

/// Rows of a minibatch whose gradient one task computes.
const CHUNK: usize = 16;

rfx_core::name_enum! {
    /// Which surrogate PPO optimises.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub enum ObjectiveKind as "ppo objective" {
        /// The clipped surrogate with ratio range `1 ± clip_range`.
        Clip => "clip",
        /// The KL-penalised surrogate with a coefficient adapted towards `kl_target`.
        AdaptiveKl => "adaptive-kl" | "adaptive_kl" | "kl",
    }
}

/// The policy objective: its kind and the settings of both kinds, so that a settings file
/// can switch the kind without restating the rest.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Objective {
    /// Which surrogate.
    pub kind: ObjectiveKind,
    /// `c` of the clipped surrogate, typically 0.2.
    pub clip_range: f64,
    /// The KL per iteration the adaptive coefficient aims at, typically 0.01.
    pub kl_target: f64,
    /// The adaptive coefficient's first value, typically 1.
    pub initial_beta: f64,
}

impl Default for Objective {
    fn default() -> Self {
        Objective::clip(0.2)
    }
}

impl Objective {
    /// The clipped surrogate with range `1 ± range`.
    pub fn clip(range: f64) -> Objective {
        Objective {
            kind: ObjectiveKind::Clip,
            clip_range: range,
            kl_target: 0.01,
            initial_beta: 1.0,
        }
    }

    /// The adaptive-KL surrogate aiming at `target`, starting at `initial_beta`.
    pub fn adaptive_kl(target: f64, initial_beta: f64) -> Objective {
        Objective {
            kind: ObjectiveKind::AdaptiveKl,
            kl_target: target,
            initial_beta,
            ..Objective::clip(0.2)
        }
    }
}

/// A-PPO's state-adversarial regulariser.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Regularizer {
    /// Half-width of the ball per observation dimension, in raw observation units.
    pub radius: Vec<f64>,
    /// Its weight in the loss.
    pub weight: f64,
    /// Projected gradient steps of the inner maximisation.
    pub steps: usize,
    /// The share of training over which the radius grows linearly from 0 to `radius` (SA-PPO
    /// schedules ε so the policy learns the task before it learns to be robust); 0 is the
    /// full radius from the start.
    #[serde(default)]
    pub ramp: f64,
}

impl Regularizer {
    /// The radius's multiplier when `progress` ∈ [0, 1] of training is done.
    pub fn scale(&self, progress: f64) -> f64 {
        if self.ramp > 0.0 {
            (progress / self.ramp).clamp(0.0, 1.0)
        } else {
            1.0
        }
    }
}

/// PPO's settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Worlds stepped together.
    pub envs: usize,
    /// Steps per world in one iteration's rollout.
    pub steps_per_env: usize,
    /// Passes over each rollout.
    pub epochs: usize,
    /// Transitions per minibatch (at most `envs × steps_per_env`).
    pub minibatch: usize,
    /// Discount γ.
    pub gamma: f64,
    /// GAE's λ.
    pub lambda: f64,
    /// The policy objective.
    pub objective: Objective,
    /// Adam's learning rate, for both networks.
    pub lr: f64,
    /// Decay the learning rate linearly to 0 over training.
    pub anneal_lr: bool,
    /// Weight of the entropy bonus.
    pub entropy_coef: f64,
    /// Gradient norm clip per network.
    pub max_grad_norm: f64,
    /// Hidden layer sizes of the policy and the critic.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// Normalise observations by running statistics.
    pub normalize_observations: bool,
    /// Initial log-std of continuous actions.
    pub init_log_std: f64,
    /// The state-adversarial regulariser (A-PPO); `None` for PPO.
    pub regularizer: Option<Regularizer>,
}

impl Default for PpoConfig {
    /// Stable-Baselines3's PPO defaults (one 2048-step rollout of 64-sample minibatches,
    /// 10 epochs, 64×64 tanh networks), on 8 worlds of 256 steps.
    fn default() -> Self {
        PpoConfig {
            envs: 8,
            steps_per_env: 256,
            epochs: 10,
            minibatch: 64,
            gamma: 0.99,
            lambda: 0.95,
            objective: Objective::clip(0.2),
            lr: 3e-4,
            anneal_lr: false,
            entropy_coef: 0.0,
            max_grad_norm: 0.5,
            hidden: vec![64, 64],
            activation: Activation::Tanh,
            normalize_observations: true,
            init_log_std: 0.0,
            regularizer: None,
        }
    }
}

fn positive(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(name, value, "a finite number > 0"))
    }
}

fn non_negative(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(name, value, "a finite number ≥ 0"))
    }
}

impl PpoConfig {
    /// Transitions per iteration.
    pub fn rollout_len(&self) -> usize {
        self.envs.saturating_mul(self.steps_per_env)
    }

    /// Checks every setting against an observation size, before anything is allocated.
    pub fn validate(&self, observation_dim: usize) -> Result<()> {
        for (name, v) in [
            ("ppo envs", self.envs),
            ("ppo steps_per_env", self.steps_per_env),
            ("ppo epochs", self.epochs),
            ("ppo minibatch", self.minibatch),
        ] {
            if v == 0 {
                return Err(Error::invalid(name, 0, "at least 1"));
            }
        }
        Need::count(
            "ppo envs × steps_per_env × observation values",
            &[
                self.envs,
                self.steps_per_env,
                observation_dim.max(1) * 3 + 16,
            ],
            "values",
            8,
        )
        .check()?;
        if self.minibatch > self.rollout_len() {
            return Err(Error::invalid(
                "ppo minibatch",
                self.minibatch,
                format!(
                    "at most the rollout's envs × steps_per_env = {} transitions",
                    self.rollout_len()
                ),
            ));
        }
        Gae::new(self.gamma, self.lambda)?;
        positive("ppo objective.clip_range", self.objective.clip_range)?;
        positive("ppo objective.kl_target", self.objective.kl_target)?;
        non_negative("ppo objective.initial_beta", self.objective.initial_beta)?;
        positive("ppo lr", self.lr)?;
        non_negative("ppo entropy_coef", self.entropy_coef)?;
        positive("ppo max_grad_norm", self.max_grad_norm)?;
        if self.hidden.contains(&0) {
            return Err(Error::invalid(
                "ppo hidden",
                format!("{:?}", self.hidden),
                "layer sizes of at least 1",
            ));
        }
        if !self.init_log_std.is_finite() {
            return Err(Error::invalid(
                "ppo init_log_std",
                self.init_log_std,
                "a finite number",
            ));
        }
        if let Some(r) = &self.regularizer {
            if r.radius.len() != observation_dim {
                return Err(Error::Dimension {
                    what: "regulariser radius (one per observation dimension)",
                    expected: observation_dim,
                    got: r.radius.len(),
                });
            }
            for (j, &e) in r.radius.iter().enumerate() {
                non_negative(&format!("regulariser radius[{j}]"), e)?;
            }
            non_negative("regulariser weight", r.weight)?;
            if r.steps == 0 {
                return Err(Error::invalid("regulariser steps", 0, "at least 1"));
            }
            if !(0.0..=1.0).contains(&r.ramp) {
                return Err(Error::invalid(
                    "regulariser ramp",
                    r.ramp,
                    "a share of training in [0, 1]",
                ));
            }
        }
        Ok(())
    }
}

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

/// One iteration's rollout, time-major (`index = step × envs + world`).
struct Rollout {
    z: Vec<f64>,
    actions: Vec<f64>,
    log_probs: Vec<f64>,
    outputs: Vec<f64>,
    advantages: Vec<f64>,
    returns: Vec<f64>,
}

/// The gradient and losses of one chunk of a minibatch.
struct ChunkGrad {
    actor: Vec<f64>,
    log_std: Vec<f64>,
    critic: Vec<f64>,
    policy_loss: f64,
    value_loss: f64,
    clipped: usize,
    regularizer: f64,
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

    fn collect(&mut self, env: &mut dyn Environment) -> Result<(Rollout, Vec<Episode>)> {
        let (n, t) = (self.config.envs, self.config.steps_per_env);
        let d = self.agent.policy.observation_dim();
        let space = self.agent.policy.space().clone();
        let (pd, k) = (space.policy_dim(), space.net_outputs());
        let total = n * t;
        let mut z = Vec::with_capacity(total * d);
        let mut actions = Vec::with_capacity(total * pd);
        let mut log_probs = Vec::with_capacity(total);
        let mut outputs = Vec::with_capacity(total * k);
        let mut values = Vec::with_capacity(total);
        let mut rewards = Vec::with_capacity(total);
        let mut ends = Vec::with_capacity(total);
        let mut episodes = Vec::new();
        for _ in 0..t {
            let obs = env.observations().to_vec();
            self.agent.policy.normalizer_mut().update(&obs, n)?;
            let (a, lp, out) = self.agent.policy.sample(&obs, n, &mut self.rng)?;
            let zs = self.agent.policy.normalizer().apply(&obs)?;
            let v = self
                .agent
                .critic
                .forward(&zs, n, &mut Tape::default())?
                .to_vec();
            let step = env.step(&a)?;
            let truncated: Vec<usize> = (0..n).filter(|&i| step.truncated[i]).collect();
            let mut bootstrap = vec![0.0; n];
            if !truncated.is_empty() {
                let rows: Vec<f64> = truncated
                    .iter()
                    .flat_map(|&i| step.final_observations[i * d..(i + 1) * d].iter().copied())
                    .collect();
                let vb = self.agent.values(&rows, truncated.len())?;
                for (&i, v) in truncated.iter().zip(vb) {
                    bootstrap[i] = v;
                }
            }
            for ((&terminated, &truncated), &v) in
                step.terminated.iter().zip(&step.truncated).zip(&bootstrap)
            {
                ends.push(if terminated {
                    End::Terminated
                } else if truncated {
                    End::Truncated(v)
                } else {
                    End::Continue
                });
            }
            z.extend_from_slice(&zs);
            actions.extend_from_slice(&a);
            log_probs.extend_from_slice(&lp);
            outputs.extend_from_slice(&out);
            values.extend_from_slice(&v);
            rewards.extend_from_slice(&step.rewards);
            episodes.extend(step.ended.into_iter().map(Episode::from));
        }
        self.steps += total as u64;
        // The rollout's last step bootstraps from the critic wherever the episode goes on.
        let last = self.agent.values(env.observations(), n)?;
        for (i, v) in last.into_iter().enumerate() {
            let e = &mut ends[(t - 1) * n + i];
            if *e == End::Continue {
                *e = End::Truncated(v);
            }
        }
        let gae = Gae::new(self.config.gamma, self.config.lambda)?;
        let mut advantages = vec![0.0; total];
        let mut returns = vec![0.0; total];
        let (mut r_w, mut v_w, mut e_w) = (vec![0.0; t], vec![0.0; t], vec![End::Continue; t]);
        let (mut a_w, mut ret_w) = (vec![0.0; t], vec![0.0; t]);
        for i in 0..n {
            for s in 0..t {
                r_w[s] = rewards[s * n + i];
                v_w[s] = values[s * n + i];
                e_w[s] = ends[s * n + i];
            }
            gae.compute(&r_w, &v_w, &e_w, &mut a_w, &mut ret_w)?;
            for s in 0..t {
                advantages[s * n + i] = a_w[s];
                returns[s * n + i] = ret_w[s];
            }
        }
        Ok((
            Rollout {
                z,
                actions,
                log_probs,
                outputs,
                advantages,
                returns,
            },
            episodes,
        ))
    }

    fn update(&mut self, r: &Rollout, remaining: f64) -> Result<Iteration> {
        let total = r.log_probs.len();
        let d = self.agent.policy.observation_dim();
        let n_actor = self.agent.policy.actor().param_count();
        let n_std = self.agent.policy.log_std().len();
        // The ball in normalised units: the normaliser's scale maps raw radii into it.
        let z_radius: Option<Vec<f64>> = self.config.regularizer.as_ref().map(|reg| {
            let scale = reg.scale(1.0 - remaining);
            let var = self
                .agent
                .policy
                .normalizer()
                .stats()
                .filter(|s| s.count() > 0.0)
                .map(|s| s.variance());
            reg.radius
                .iter()
                .enumerate()
                .map(|(j, e)| match &var {
                    Some(v) => scale * e / (v[j] + 1e-8).sqrt(),
                    None => scale * e,
                })
                .collect()
        });
        let mut index: Vec<usize> = (0..total).collect();
        let (mut policy_loss, mut value_loss, mut clipped, mut reg_sum) = (0.0, 0.0, 0, 0.0);
        for epoch in 0..self.config.epochs {
            index.shuffle(&mut self.rng);
            let last_epoch = epoch + 1 == self.config.epochs;
            if last_epoch {
                (policy_loss, value_loss, clipped, reg_sum) = (0.0, 0.0, 0, 0.0);
            }
            let mut batches = 0usize;
            for batch in index.chunks(self.config.minibatch) {
                let m = batch.len();
                let adv = normalized(batch.iter().map(|&i| r.advantages[i]));
                let noise: Vec<f64> = if z_radius.is_some() {
                    (0..m * d)
                        .map(|_| self.rng.random_range(-1.0..=1.0))
                        .collect()
                } else {
                    Vec::new()
                };
                let grads: Vec<ChunkGrad> = batch
                    .par_chunks(CHUNK)
                    .enumerate()
                    .map(|(c, rows)| {
                        let lo = c * CHUNK;
                        let noise = if noise.is_empty() {
                            &[][..]
                        } else {
                            &noise[lo * d..(lo + rows.len()) * d]
                        };
                        self.chunk_grad(
                            r,
                            rows,
                            &adv[lo..lo + rows.len()],
                            m,
                            z_radius.as_deref(),
                            noise,
                        )
                    })
                    .collect::<Vec<Result<ChunkGrad>>>()
                    .into_iter()
                    .collect::<Result<_>>()?;
                let mut g_actor = vec![0.0; n_actor + n_std];
                let mut g_critic = vec![0.0; self.agent.critic.param_count()];
                for g in &grads {
                    for (a, b) in g_actor.iter_mut().zip(g.actor.iter().chain(&g.log_std)) {
                        *a += b;
                    }
                    for (a, b) in g_critic.iter_mut().zip(&g.critic) {
                        *a += b;
                    }
                    if last_epoch {
                        policy_loss += g.policy_loss;
                        value_loss += g.value_loss;
                        clipped += g.clipped;
                        reg_sum += g.regularizer;
                    }
                }
                clip_global_norm(&mut g_actor, self.config.max_grad_norm);
                clip_global_norm(&mut g_critic, self.config.max_grad_norm);
                let mut params = Vec::with_capacity(n_actor + n_std);
                params.extend_from_slice(self.agent.policy.actor().params());
                params.extend_from_slice(self.agent.policy.log_std());
                self.actor_opt.step(&mut params, &g_actor)?;
                self.agent
                    .policy
                    .actor_mut()
                    .params_mut()
                    .copy_from_slice(&params[..n_actor]);
                self.agent
                    .policy
                    .log_std_mut()
                    .copy_from_slice(&params[n_actor..]);
                self.critic_opt
                    .step(self.agent.critic.params_mut(), &g_critic)?;
                batches += 1;
            }
            if last_epoch {
                let b = batches.max(1) as f64;
                policy_loss /= b;
                value_loss /= b;
                reg_sum /= b;
            }
        }
        let (kl, entropy) = self.kl_and_entropy(r)?;
        let beta_used = self.beta;
        if self.config.objective.kind == ObjectiveKind::AdaptiveKl {
            let target = self.config.objective.kl_target;
            if kl > 1.5 * target {
                self.beta *= 2.0;
            } else if kl < target / 1.5 {
                self.beta /= 2.0;
            }
        }
        Ok(Iteration {
            iteration: 0,
            steps: 0,
            episodes: Vec::new(),
            policy_loss,
            value_loss,
            entropy,
            kl,
            beta: beta_used,
            clip_fraction: clipped as f64 / total as f64,
            regularizer: reg_sum,
            lr: 0.0,
        })
    }

    /// The loss gradients of minibatch rows `rows` (global rollout indices); `adv` their
    /// normalised advantages, `m` the minibatch size every mean divides by.
    fn chunk_grad(
        &self,
        r: &Rollout,
        rows: &[usize],
        adv: &[f64],
        m: usize,
        z_radius: Option<&[f64]>,
        noise: &[f64],
    ) -> Result<ChunkGrad> {
        let policy = &self.agent.policy;
        let space = policy.space();
        let d = policy.observation_dim();
        let (pd, k) = (space.policy_dim(), space.net_outputs());
        let c = rows.len();
        let inv_m = 1.0 / m as f64;
        let z: Vec<f64> = rows
            .iter()
            .flat_map(|&i| r.z[i * d..(i + 1) * d].iter().copied())
            .collect();
        let mut tape = Tape::default();
        let out = policy.actor().forward(&z, c, &mut tape)?.to_vec();
        let mut d_out = vec![0.0; c * k];
        let mut d_log_std = vec![0.0; policy.log_std().len()];
        let (mut policy_loss, mut clipped) = (0.0, 0usize);
        for (j, &i) in rows.iter().enumerate() {
            let new = &out[j * k..(j + 1) * k];
            let old = &r.outputs[i * k..(i + 1) * k];
            let action = &r.actions[i * pd..(i + 1) * pd];
            let ratio = (policy.log_prob(new, action) - r.log_probs[i]).exp();
            let a = adv[j];
            // ∂loss/∂ log π(a|s) of this row, before the 1/m of the mean.
            let (loss, d_logp) = match self.config.objective.kind {
                ObjectiveKind::Clip => {
                    let range = self.config.objective.clip_range;
                    let clamped = ratio.clamp(1.0 - range, 1.0 + range);
                    if (ratio - clamped).abs() > 0.0 {
                        clipped += 1;
                    }
                    if ratio * a <= clamped * a {
                        (-ratio * a, -ratio * a)
                    } else {
                        (-clamped * a, 0.0)
                    }
                }
                ObjectiveKind::AdaptiveKl => (-ratio * a, -ratio * a),
            };
            policy_loss += loss * inv_m;
            let row_grad = &mut d_out[j * k..(j + 1) * k];
            let ent = self.config.entropy_coef;
            match space {
                ActionSpace::Continuous { .. } => {
                    let g_new = Gaussian {
                        mean: new,
                        log_std: policy.log_std(),
                    };
                    g_new.log_prob_grad(action, d_logp * inv_m, row_grad, &mut d_log_std);
                    for s in d_log_std.iter_mut() {
                        *s -= ent * inv_m;
                    }
                    if self.beta > 0.0 {
                        let g_old = Gaussian {
                            mean: old,
                            log_std: policy.log_std(),
                        };
                        // The old log-std is the one the data was collected with; the policy
                        // stores only the current one, so the KL term treats the std as
                        // unchanged within an update and penalises the mean's move.
                        g_old.kl_grad_mean(&g_new, self.beta * inv_m, row_grad);
                    }
                }
                ActionSpace::Discrete { .. } => {
                    let c_new = Categorical::new(new);
                    c_new.log_prob_grad(action[0] as usize, d_logp * inv_m, row_grad);
                    if ent > 0.0 {
                        c_new.entropy_grad(-ent * inv_m, row_grad);
                    }
                    if self.beta > 0.0 {
                        Categorical::new(old).kl_grad_other(&c_new, self.beta * inv_m, row_grad);
                    }
                }
            }
        }
        let mut g_actor = vec![0.0; policy.actor().param_count()];
        policy.actor().backward(&tape, &d_out, &mut g_actor, None)?;
        let mut regularizer = 0.0;
        if let (Some(reg), Some(radius)) = (&self.config.regularizer, z_radius) {
            let (value, _) = regularizer_grad(
                policy,
                &z,
                &out,
                radius,
                noise,
                reg.steps,
                reg.weight * inv_m,
                &mut g_actor,
            )?;
            regularizer = value * inv_m;
        }
        // The critic.
        let mut tape_v = Tape::default();
        let v = self.agent.critic.forward(&z, c, &mut tape_v)?.to_vec();
        let mut d_v = vec![0.0; c];
        let mut value_loss = 0.0;
        for (j, &i) in rows.iter().enumerate() {
            let err = v[j] - r.returns[i];
            value_loss += err * err * inv_m;
            d_v[j] = 2.0 * err * inv_m;
        }
        let mut g_critic = vec![0.0; self.agent.critic.param_count()];
        self.agent
            .critic
            .backward(&tape_v, &d_v, &mut g_critic, None)?;
        Ok(ChunkGrad {
            actor: g_actor,
            log_std: d_log_std,
            critic: g_critic,
            policy_loss,
            value_loss,
            clipped,
            regularizer,
        })
    }

    fn kl_and_entropy(&self, r: &Rollout) -> Result<(f64, f64)> {
        let policy = &self.agent.policy;
        let total = r.log_probs.len();
        let out = policy
            .actor()
            .forward(&r.z, total, &mut Tape::default())?
            .to_vec();
        let k = policy.space().net_outputs();
        let (mut kl, mut entropy) = (0.0, 0.0);
        for (new, old) in out.chunks_exact(k).zip(r.outputs.chunks_exact(k)) {
            match policy.space() {
                ActionSpace::Continuous { .. } => {
                    let g_old = Gaussian {
                        mean: old,
                        log_std: policy.log_std(),
                    };
                    let g_new = Gaussian {
                        mean: new,
                        log_std: policy.log_std(),
                    };
                    kl += g_old.kl(&g_new);
                    entropy += g_new.entropy();
                }
                ActionSpace::Discrete { .. } => {
                    let c_new = Categorical::new(new);
                    kl += Categorical::new(old).kl(&c_new);
                    entropy += c_new.entropy();
                }
            }
        }
        Ok((kl / total as f64, entropy / total as f64))
    }
}

/// Mean 0, std 1 (unchanged for fewer than two values or a constant batch).
fn normalized(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let v: Vec<f64> = values.collect();
    if v.len() < 2 {
        return v;
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (v.len() - 1) as f64;
    let std = var.sqrt() + 1e-8;
    v.iter().map(|x| (x - mean) / std).collect()
}

/// The perturbed (normalised) observations that maximise `KL(π(·|s) ‖ π(·|s̄))` in the box
/// `|s̄ − z| ≤ radius`, by `steps` projected sign-gradient steps from `z + noise ∘ radius`
/// (`noise` in `[−1, 1]`, one value per entry of `z`).
pub fn maximize_divergence(
    policy: &Policy,
    z: &[f64],
    clean: &[f64],
    radius: &[f64],
    noise: &[f64],
    steps: usize,
) -> Result<Vec<f64>> {
    let d = radius.len();
    let rows = z.len() / d.max(1);
    let mut zbar: Vec<f64> = z
        .iter()
        .zip(noise)
        .enumerate()
        .map(|(i, (x, u))| x + u * radius[i % d])
        .collect();
    let mut tape = Tape::default();
    let (mut out, mut d_out, mut d_z) = (Vec::new(), Vec::new(), vec![0.0; zbar.len()]);
    for _ in 0..steps {
        out.clear();
        out.extend_from_slice(policy.actor().forward(&zbar, rows, &mut tape)?);
        d_out.clear();
        d_out.resize(out.len(), 0.0);
        policy.divergence_rows(clean, &out, 1.0, &mut d_out);
        policy.actor().input_gradient(&tape, &d_out, &mut d_z)?;
        for (i, (x, g)) in zbar.iter_mut().zip(&d_z).enumerate() {
            let r = radius[i % d];
            let centre = z[i];
            *x = (*x + 2.5 * r / steps as f64 * g.signum()).clamp(centre - r, centre + r);
        }
    }
    Ok(zbar)
}

/// A-PPO's regulariser on rows `z` (normalised observations, policy outputs `clean` there):
/// finds s̄ by [`maximize_divergence`] and adds `scale ·` the gradient of
/// `Σ_rows KL(π(·|s) ‖ π(·|s̄))` with respect to the actor's parameters (π(·|s) held fixed)
/// to `grad`. Returns the sum of the KLs and the s̄ found.
#[allow(clippy::too_many_arguments)]
pub fn regularizer_grad(
    policy: &Policy,
    z: &[f64],
    clean: &[f64],
    radius: &[f64],
    noise: &[f64],
    steps: usize,
    scale: f64,
    grad: &mut [f64],
) -> Result<(f64, Vec<f64>)> {
    let d = policy.observation_dim();
    let rows = z.len() / d;
    let zbar = maximize_divergence(policy, z, clean, radius, noise, steps)?;
    let mut tape = Tape::default();
    let out = policy.actor().forward(&zbar, rows, &mut tape)?.to_vec();
    let mut d_out = vec![0.0; out.len()];
    let total = policy.divergence_rows(clean, &out, scale, &mut d_out);
    policy.actor().backward(&tape, &d_out, grad, None)?;
    Ok((total, zbar))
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
