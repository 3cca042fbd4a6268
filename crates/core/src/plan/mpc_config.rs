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
        if let Some(safety) = &self.safety {
            safety.validate(None).map_err(|e| e.within("safety"))?;
        }
        Ok(())
    }
}
