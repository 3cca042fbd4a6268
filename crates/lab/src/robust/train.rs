//! Policies searched on the true cart-pole, and what the noise, sweep and adversary
//! experiments measure of them.

use rfx_core::Disturbable;
use rfx_core::System;
use rfx_rl::robust::{self, Evaluation, SearchConfig, SearchMethod, SweepPoint, WorstCase};
use rfx_sim::{
    CartPole, CartPoleBalance, CartPoleConfig, Multiplier, ObservationNoise, Randomization,
};

use super::{Parameter, RobustConfig, Training};
use crate::error::Result;

fn to_core(e: rfx_sim::Error) -> rfx_core::Error {
    rfx_core::Error::System {
        system: "cartpole".into(),
        source: Box::new(e),
    }
}

/// The balance cart-pole with the given changes.
pub(super) fn cartpole(edit: impl Fn(&mut CartPoleConfig)) -> rfx_core::Result<CartPole> {
    let mut c = CartPoleConfig::balance();
    edit(&mut c);
    CartPole::new(c).map_err(to_core)
}

pub(super) fn scaled(parameter: Parameter, scale: f64) -> impl Fn(&mut CartPoleConfig) {
    move |c: &mut CartPoleConfig| match parameter {
        Parameter::Mass => c.params.pole_mass *= scale,
        Parameter::Length => c.params.half_length *= scale,
    }
}

/// A policy found by search and what it scored.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Trained {
    /// The method.
    pub method: SearchMethod,
    /// The search seed.
    pub seed: u64,
    /// The parameters.
    pub params: Vec<f64>,
    /// Rollouts the search ran.
    pub rollouts: usize,
}

/// Trains a policy with `method` on the cart-pole with observation noise `noise` (`None`: no
/// noise) and the config's training scheme.
pub fn train(
    config: &RobustConfig,
    method: SearchMethod,
    seed: u64,
    noise: Option<ObservationNoise>,
    training: &Training,
) -> Result<Trained> {
    config.validate()?;
    let mut search = SearchConfig {
        method,
        seed,
        ..config.search.clone()
    };
    let range = match *training {
        Training::Nominal => None,
        Training::Randomised { low, high } => Some(Multiplier::new(low, high)),
        Training::Epopt {
            low,
            high,
            fraction,
        } => {
            search.worst_fraction = fraction;
            Some(Multiplier::new(low, high))
        }
    };
    let parameter = config.parameter;
    let make = move || -> rfx_core::Result<Box<dyn System>> {
        Ok(Box::new(cartpole(|c| {
            c.noise = noise.clone();
            if let Some(r) = range {
                c.randomization = match parameter {
                    Parameter::Mass => Randomization {
                        mass: Some(r),
                        ..Default::default()
                    },
                    Parameter::Length => Randomization {
                        length: Some(r),
                        ..Default::default()
                    },
                };
            }
        })?))
    };
    let found = robust::search(&make, &CartPoleBalance::default(), config.policy, &search)?;
    Ok(Trained {
        method,
        seed,
        params: found.params,
        rollouts: found.rollouts,
    })
}

/// The observation-noise experiment for one method and seed.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NoiseTable {
    /// The method.
    pub method: SearchMethod,
    /// The seed.
    pub seed: u64,
    /// The noise levels β (rows: testing, columns: training).
    pub levels: Vec<f64>,
    /// σ per observation dimension (states a random policy visits).
    pub std: Vec<f64>,
    /// `returns[i][j]`: mean return of the policy trained at level `j`, tested at level `i`.
    pub returns: Vec<Vec<f64>>,
    /// `phi[i][j] = returns[i][j] / returns[j][j]`.
    pub phi: Vec<Vec<f64>>,
}

/// The noise σ per observation dimension: the std of the states a uniformly random policy
/// visits on the (noise-free) balance cart-pole.
pub fn noise_std(config: &RobustConfig, seed: u64) -> Result<Vec<f64>> {
    let make = || -> rfx_core::Result<Box<dyn System>> { Ok(Box::new(cartpole(|_| {})?)) };
    Ok(robust::random_policy_std(
        &make,
        config.noise_reference_episodes,
        config.search.steps,
        rfx_core::seed::derive(seed, 31),
    )?)
}

/// Evaluates `params` on the cart-pole with observation noise `noise` and the parameter
/// scaled by `scale`, over the config's fresh episodes from `seed`.
pub fn evaluate(
    config: &RobustConfig,
    params: &[f64],
    noise: Option<ObservationNoise>,
    scale: f64,
    seed: u64,
) -> Result<Evaluation> {
    let parameter = config.parameter;
    let make = move || -> rfx_core::Result<Box<dyn System>> {
        Ok(Box::new(cartpole(|c| {
            c.noise = noise.clone();
            scaled(parameter, scale)(c);
        })?))
    };
    Ok(robust::evaluate(
        &make,
        &CartPoleBalance::default(),
        config.policy,
        params,
        config.eval_episodes,
        config.search.steps,
        rfx_core::seed::derive(seed, 7000),
    )?)
}

/// Trains one policy per noise level and tests each at every level: the φ table of one
/// method and seed.
pub fn noise_table(config: &RobustConfig, method: SearchMethod, seed: u64) -> Result<NoiseTable> {
    config.validate()?;
    let std = noise_std(config, seed)?;
    let noise = |beta: f64| Some(ObservationNoise::new(std.clone(), beta));
    let policies = config
        .noise_levels
        .iter()
        .map(|&b| train(config, method, seed, noise(b), &Training::Nominal))
        .collect::<Result<Vec<_>>>()?;
    let returns = config
        .noise_levels
        .iter()
        .map(|&test| {
            policies
                .iter()
                .map(|p| Ok(evaluate(config, &p.params, noise(test), 1.0, seed)?.mean))
                .collect::<Result<Vec<f64>>>()
        })
        .collect::<Result<Vec<_>>>()?;
    let phi = robust::robustness_ratios(&returns)?;
    Ok(NoiseTable {
        method,
        seed,
        levels: config.noise_levels.clone(),
        std,
        returns,
        phi,
    })
}

/// The parameter sweep of a policy trained with the config's training scheme.
pub fn sweep(
    config: &RobustConfig,
    method: SearchMethod,
    seed: u64,
) -> Result<(Trained, Vec<SweepPoint>)> {
    let trained = train(config, method, seed, None, &config.training)?;
    let parameter = config.parameter;
    let make_at = move |scale: f64| -> rfx_core::Result<Box<dyn System>> {
        Ok(Box::new(cartpole(scaled(parameter, scale))?))
    };
    let points = robust::parameter_sweep(
        &make_at,
        &config.scales,
        &CartPoleBalance::default(),
        config.policy,
        &trained.params,
        config.eval_episodes,
        config.search.steps,
        rfx_core::seed::derive(seed, 7000),
    )?;
    Ok((trained, points))
}

/// Average against worst-case return of a policy trained with the config's scheme, the
/// adversary pushing the cart with up to `adversary_bound` newtons.
pub fn adversarial(
    config: &RobustConfig,
    method: SearchMethod,
    seed: u64,
) -> Result<(Trained, WorstCase)> {
    let trained = train(config, method, seed, None, &config.training)?;
    let bound = config.adversary_bound;
    let make = move || -> rfx_core::Result<Box<dyn Disturbable>> {
        Ok(Box::new(cartpole(|c| c.disturbance_bound = bound)?))
    };
    let adversary = SearchConfig {
        seed: rfx_core::seed::derive(seed, 41),
        ..config.adversary.clone()
    };
    let result = robust::worst_case(
        &make,
        &CartPoleBalance::default(),
        config.policy,
        &trained.params,
        &adversary,
        config.eval_episodes,
        config.search.steps,
        rfx_core::seed::derive(seed, 7000),
    )?;
    Ok((trained, result))
}
