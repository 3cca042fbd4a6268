//! What a run explores: a system, the sets its uncertainty is measured on, its zero-shot
//! tasks and the grid of its uncertainty picture.

use rfx_core::System;
use rfx_core::explore::{EvaluationSet, SigmaMap, ZeroShot};
use rfx_sim::EnvKind;

use crate::error::Result;

/// Points per evaluation set.
pub const EVALUATION_POINTS: usize = 10_000;

/// What a run explores: a system with the sets its uncertainty is measured on, its zero-shot
/// tasks and, optionally, the grid of its uncertainty picture.
pub struct Target {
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

impl Target {
    /// A built-in system with its evaluation sets (drawn from `seed`), tasks and σ map.
    pub fn builtin(env: EnvKind, seed: u64) -> Result<Self> {
        Self::builtin_with(env, env.make()?, seed)
    }

    /// [`Target::builtin`] with `system` (the same kind, other settings) explored instead
    /// of the default one.
    pub fn builtin_with(env: EnvKind, system: Box<dyn System>, seed: u64) -> Result<Self> {
        Ok(Target {
            name: env.name().to_string(),
            system,
            sets: env.evaluation_sets(EVALUATION_POINTS, rfx_core::seed::derive(seed, 77)),
            zero_shot: env.zero_shot()?,
            sigma_map: Some(env.sigma_map()),
        })
    }
}
