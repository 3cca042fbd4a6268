//! PPO's settings (objective, A-PPO's regulariser, the rest) and their validation.

use rfx_core::error::{Error, Result};
use rfx_core::memory::Need;

use crate::gae::Gae;
use crate::net::Activation;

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
