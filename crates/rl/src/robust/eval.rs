//! Robustness evaluations of a parametric policy: its return over fresh episodes, across a
//! sweep of a physical parameter, against an adversary searched for against it, and the
//! observation-noise robustness ratios φ.
//!
//! Every rollout's seed comes from the caller's seed and the episode index, the same for
//! every parameter value or noise level evaluated (common random numbers: differences come
//! from the change, not from other start states), and episodes run in parallel with rayon
//! without changing the result.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

use super::policy::PolicyKind;
use super::search::{
    SearchConfig, SearchResult, SystemFactory, episode_return, mean_std, search_params,
};
use rfx_core::error::{Error, Result};
use rfx_core::seed::derive;
use rfx_core::system::{Disturbable, System};
use rfx_core::task::Task;

/// Builds a fresh copy of a system with an adversarial input.
pub type DisturbableFactory<'a> = dyn Fn() -> Result<Box<dyn Disturbable>> + Sync + 'a;

/// Builds the system with one physical parameter scaled (for example the mass × `scale`).
pub type ScaledFactory<'a> = dyn Fn(f64) -> Result<Box<dyn System>> + Sync + 'a;

/// Returns over fresh episodes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Evaluation {
    /// Mean return.
    pub mean: f64,
    /// Population std of the returns.
    pub std: f64,
    /// Every episode's return, in seed order.
    pub returns: Vec<f64>,
}

impl Evaluation {
    pub(crate) fn from_returns(returns: Vec<f64>) -> Self {
        let (mean, std) = mean_std(&returns);
        Evaluation { mean, std, returns }
    }
}

fn check_episodes(episodes: usize, steps: usize) -> Result<()> {
    if episodes == 0 {
        return Err(Error::invalid("evaluation episodes", 0, "at least 1"));
    }
    if steps == 0 {
        return Err(Error::invalid("evaluation steps", 0, "at least 1"));
    }
    Ok(())
}

/// The return of `params` on `episodes` fresh systems (episode `e` reset with
/// `derive(seed, e)`).
pub fn evaluate(
    make: &SystemFactory<'_>,
    task: &dyn Task,
    policy: PolicyKind,
    params: &[f64],
    episodes: usize,
    steps: usize,
    seed: u64,
) -> Result<Evaluation> {
    check_episodes(episodes, steps)?;
    let returns = per_episode(episodes, seed, |s| {
        episode_return(make, task, policy, params, steps, s)
    })?;
    Ok(Evaluation::from_returns(returns))
}

/// `rollout(derive(seed, e))` for `e < episodes`, in parallel, in episode order.
fn per_episode(
    episodes: usize,
    seed: u64,
    rollout: impl Fn(u64) -> Result<f64> + Sync,
) -> Result<Vec<f64>> {
    (0..episodes)
        .into_par_iter()
        .map(|e| rollout(derive(seed, e as u64)))
        .collect()
}

/// The std of each observation dimension over the states a uniformly random policy visits
/// (`episodes` episodes of at most `steps` steps): the noise scale of the robustness
/// literature, which puts every dimension's noise in its own units.
pub fn random_policy_std(
    make: &SystemFactory<'_>,
    episodes: usize,
    steps: usize,
    seed: u64,
) -> Result<Vec<f64>> {
    check_episodes(episodes, steps)?;
    let mut visited: Vec<Vec<f64>> = Vec::new();
    for e in 0..episodes {
        let mut system = make()?;
        let bounds = system.action_bounds();
        let mut rng = StdRng::seed_from_u64(derive(seed, 1 << 40 | e as u64));
        let mut obs = system.reset(derive(seed, e as u64))?;
        visited.push(obs.clone());
        for _ in 0..steps {
            let action: Vec<f64> = bounds
                .low()
                .iter()
                .zip(bounds.high())
                .map(|(l, h)| {
                    let (l, h) = (l.max(-1.0), h.min(1.0));
                    rng.random_range(l..=h)
                })
                .collect();
            let step = system.step(&action)?;
            obs = step.observation;
            visited.push(obs.clone());
            if step.terminated {
                break;
            }
        }
    }
    let dim = visited.first().map_or(0, Vec::len);
    Ok((0..dim)
        .map(|j| {
            let col: Vec<f64> = visited.iter().map(|o| o[j]).collect();
            mean_std(&col).1
        })
        .collect())
}

/// The robustness ratios `φ_ij = R_ij / R_jj` from `returns[i][j]`, the mean return of the
/// policy trained at noise level `j` and tested at level `i`: how much of what a policy
/// earned where it was trained it keeps elsewhere. The diagonal is 1 by construction.
pub fn robustness_ratios(returns: &[Vec<f64>]) -> Result<Vec<Vec<f64>>> {
    let n = returns.len();
    if n == 0 {
        return Err(Error::invalid("robustness returns", "[]", "a square table"));
    }
    if let Some(row) = returns.iter().find(|r| r.len() != n) {
        return Err(Error::Dimension {
            what: "robustness returns row",
            expected: n,
            got: row.len(),
        });
    }
    for (j, row) in returns.iter().enumerate() {
        let d = row[j];
        if !(d.is_finite() && d > 0.0) {
            return Err(Error::invalid(
                format!("robustness return at training level {j}"),
                d,
                "finite and > 0 (the ratios divide by it)",
            ));
        }
    }
    Ok(returns
        .iter()
        .map(|row| {
            row.iter()
                .enumerate()
                .map(|(j, r)| r / returns[j][j])
                .collect()
        })
        .collect())
}

/// One point of a parameter sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SweepPoint {
    /// The multiplier of the parameter.
    pub scale: f64,
    /// Mean return.
    pub mean: f64,
    /// Std of the returns.
    pub std: f64,
}

/// The return of `params` as a physical parameter is scaled by each of `scales`.
#[allow(clippy::too_many_arguments)] // the pieces of one evaluation
pub fn parameter_sweep(
    make_at: &ScaledFactory<'_>,
    scales: &[f64],
    task: &dyn Task,
    policy: PolicyKind,
    params: &[f64],
    episodes: usize,
    steps: usize,
    seed: u64,
) -> Result<Vec<SweepPoint>> {
    if scales.is_empty() {
        return Err(Error::invalid(
            "sweep scales",
            "[]",
            "at least one multiplier",
        ));
    }
    if let Some(s) = scales.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
        return Err(Error::invalid("sweep scale", s, "finite and > 0"));
    }
    scales
        .iter()
        .map(|&scale| {
            let make = move || make_at(scale);
            let e = evaluate(&make, task, policy, params, episodes, steps, seed)?;
            Ok(SweepPoint {
                scale,
                mean: e.mean,
                std: e.std,
            })
        })
        .collect()
}

/// A policy's return with and without an adversary searched for against it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WorstCase {
    /// Mean return without a disturbance (the average return of the literature).
    pub average: f64,
    /// Mean return against the adversary found (the worst-case return).
    pub worst: f64,
    /// The adversary: a linear policy from observations to the disturbance in `[−1, 1]`.
    pub adversary: Vec<f64>,
    /// The adversary search's record.
    pub search: SearchResult,
}

/// The return of `task` under `policy`/`params` on a disturbed system, with the disturbance
/// chosen by `adversary(observation)`.
#[allow(clippy::too_many_arguments)]
fn disturbed_return(
    make: &DisturbableFactory<'_>,
    task: &dyn Task,
    policy: PolicyKind,
    params: &[f64],
    adversary: Option<&[f64]>,
    steps: usize,
    seed: u64,
) -> Result<f64> {
    let mut system = make()?;
    let (ds, da, dd) = (
        system.observation_dim(),
        system.action_dim(),
        system.disturbance_dim(),
    );
    let mut obs = system.reset(seed)?;
    let mut action = vec![0.0; da];
    let mut disturbance = vec![0.0; dd];
    let mut total = 0.0;
    for _ in 0..steps {
        policy.act(params, ds, &obs, &mut action)?;
        if let Some(adv) = adversary {
            PolicyKind::Linear.act(adv, ds, &obs, &mut disturbance)?;
        }
        total += task.reward(&obs, &action)?;
        let step = system.step_disturbed(&action, &disturbance)?;
        obs = step.observation;
        if step.terminated {
            break;
        }
    }
    Ok(total)
}

/// Average against worst-case return of a fixed policy: an adversary (a linear policy on the
/// observation, whose output in `[−1, 1]` the system scales by its disturbance bound) is
/// searched for with `adversary` to minimise the policy's mean return; both returns are
/// then measured on `episodes` fresh episodes from `seed`, which the search never saw.
#[allow(clippy::too_many_arguments)]
pub fn worst_case(
    make: &DisturbableFactory<'_>,
    task: &dyn Task,
    policy: PolicyKind,
    params: &[f64],
    adversary: &SearchConfig,
    episodes: usize,
    steps: usize,
    seed: u64,
) -> Result<WorstCase> {
    check_episodes(episodes, steps)?;
    let probe = make()?;
    let (ds, dd) = (probe.observation_dim(), probe.disturbance_dim());
    if dd == 0 {
        return Err(Error::invalid(
            "adversary",
            probe.name().to_string(),
            "a system with a disturbance input",
        ));
    }
    let n = PolicyKind::Linear.params(ds, dd)?;
    let search_steps = adversary.steps;
    let episode = |adv: &[f64], s: u64| -> Result<f64> {
        Ok(-disturbed_return(
            make,
            task,
            policy,
            params,
            Some(adv),
            search_steps,
            s,
        )?)
    };
    let found = search_params(n, &episode, adversary)?;
    let run = |adv: Option<&[f64]>| -> Result<f64> {
        let rets = per_episode(episodes, seed, |s| {
            disturbed_return(make, task, policy, params, adv, steps, s)
        })?;
        Ok(mean_std(&rets).0)
    };
    Ok(WorstCase {
        average: run(None)?,
        worst: run(Some(&found.params))?,
        adversary: found.params.clone(),
        search: found,
    })
}
