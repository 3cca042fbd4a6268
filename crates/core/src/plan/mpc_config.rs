//! The settings of the model-predictive controllers.

use super::icem::IcemConfig;
use super::objective::ExplorationReward;
use super::safety::Safety;
use crate::error::{Error, Result};

/// MPC settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct MpcConfig {
    /// The planner.
    pub icem: IcemConfig,
    /// What exploring rollouts maximise.
    pub reward: ExplorationReward,
    /// Optimism scale β (multiplies the calibration scale α).
    pub beta: f64,
    /// Lower bound on σ_al in the information-gain ratio, in target units.
    pub noise_floor: f64,
    /// Rollouts per candidate; the candidate's score is their mean. Particles differ only
    /// through `sample_aleatoric` (and ORX's and PETS's draws), so more than one is useful
    /// only with it.
    pub particles: usize,
    /// Add `σ_al ∘ ε`, ε ~ N(0, I), to every predicted step (the reference's particles).
    /// Off by default: one mean-propagated particle (the reference implementation's ten
    /// particles are nearly identical when σ_al is fixed at 10⁻³).
    pub sample_aleatoric: bool,
    /// State constraints to respect while planning (safe exploration); none by default.
    pub safety: Option<Safety>,
    /// Bound on hallucinated states, in the model's normalised input units: each state
    /// dimension is kept within the training data's mean ± `trust_region` of its standard
    /// deviations, so that a rollout cannot run away from where the model has seen data.
    /// Off by default (`None`); models that keep no input scaling are not bounded.
    pub trust_region: Option<f64>,
    /// Cap on each output's σ_ep in the exploration reward, in units of that output's spread
    /// in the training targets: the reward reads `min(σ_ep,j, sigma_cap · std_j)`. An
    /// ensemble's σ_ep grows without bound away from its data (a GP's is bounded by its prior
    /// variance), so without a cap the planner can gain ever more by driving an unbounded
    /// coordinate (a joint's speed) ever further; with one, every unexplored state is worth
    /// the same. Off by default (`None`); models that keep no target scaling are not capped.
    /// The hallucinated dynamics μ + β σ_ep η are not capped.
    pub sigma_cap: Option<f64>,
    /// Weight of an action cost in the exploration reward (the reference implementation's
    /// `action_cost`): each step's reward loses `action_cost · Σ_j u_j²`, with `u` the action
    /// rescaled to [-1, 1] by its bounds. It makes the planner pay for sustained full torque,
    /// which on a system with an unbounded coordinate buys ever faster and ever less useful
    /// states. Exploration only: a task's reward is its own. Off by default (0).
    pub action_cost: f64,
}

impl Default for MpcConfig {
    fn default() -> Self {
        MpcConfig {
            icem: IcemConfig::default(),
            reward: ExplorationReward::default(),
            beta: 1.0,
            noise_floor: 1e-3,
            particles: 1,
            sample_aleatoric: false,
            safety: None,
            trust_region: None,
            sigma_cap: None,
            action_cost: 0.0,
        }
    }
}

impl MpcConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.icem.validate().map_err(|e| e.within("icem"))?;
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return Err(Error::invalid("beta", self.beta, "a finite number >= 0"));
        }
        if !(self.noise_floor.is_finite() && self.noise_floor > 0.0) {
            return Err(Error::invalid(
                "noise_floor",
                self.noise_floor,
                "a finite number > 0",
            ));
        }
        if self.particles == 0 {
            return Err(Error::invalid("particles", 0, "at least 1"));
        }
        if !(self.action_cost.is_finite() && self.action_cost >= 0.0) {
            return Err(Error::invalid(
                "action_cost",
                self.action_cost,
                "a finite number >= 0 (0: no action cost)",
            ));
        }
        if let Some(safety) = &self.safety {
            safety.validate(None).map_err(|e| e.within("safety"))?;
        }
        if let Some(c) = self.sigma_cap
            && !(c.is_finite() && c > 0.0)
        {
            return Err(Error::invalid(
                "sigma_cap",
                c,
                "a finite number of target standard deviations > 0 (or no setting: no cap)",
            ));
        }
        if let Some(k) = self.trust_region
            && !(k.is_finite() && k > 0.0)
        {
            return Err(Error::invalid(
                "trust_region",
                k,
                "a finite number of standard deviations > 0 (or no setting: unbounded)",
            ));
        }
        Ok(())
    }
}
