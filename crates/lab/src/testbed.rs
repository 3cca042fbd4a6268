//! What a run explores: a system, the sets its uncertainty is measured on, its zero-shot
//! tasks and the grid of its uncertainty picture.

use rfx_core::System;
use rfx_core::explore::{EvaluationSet, SigmaMap, ZeroShot};
use rfx_sim::{EnvKind, SystemConfig};

use crate::error::Result;

/// Points per evaluation set.
pub const EVALUATION_POINTS: usize = 10_000;

/// What a run explores: a system with the sets its uncertainty is measured on, its zero-shot
/// tasks and, optionally, the grid of its uncertainty picture.
pub struct Testbed {
    /// The system's name, as results and logs show it.
    pub name: String,
    /// The system.
    pub system: Box<dyn System>,
    /// Where the uncertainty is measured after each episode (may be empty).
    pub sets: Vec<EvaluationSet>,
    /// Downstream tasks solved zero-shot (may be empty).
    pub zero_shot: Vec<ZeroShot>,
    /// The `/sigma_map` grid of the run log.
    pub sigma_map: Option<SigmaMap>,
}

impl Testbed {
    /// A built-in system with its evaluation sets (drawn from `seed`, with their true
    /// transitions), tasks and σ map (with its true transitions too).
    pub fn builtin(env: EnvKind, seed: u64) -> Result<Self> {
        Self::configured(&SystemConfig::default_for(env), seed)
    }

    /// [`Testbed::builtin`] for the system of `config` (the same kind, other settings): its
    /// evaluation sets' and σ map's true transitions are those of this system.
    pub fn configured(config: &SystemConfig, seed: u64) -> Result<Self> {
        let env = config.kind();
        let sets = config.evaluation_sets(EVALUATION_POINTS, rfx_core::seed::derive(seed, 77))?;
        Ok(Testbed {
            name: env.name().to_string(),
            system: config.build()?,
            sets,
            zero_shot: env.zero_shot()?,
            sigma_map: Some(config.sigma_map()?),
        })
    }
}
