//! The observation-noise experiment of `rfx robust noise` (source document 004's φ table) for
//! learned agents: one agent per training noise level β, each tested at every level on the
//! same episodes, and `φ_ij = R(test i, train j) / R(test j, train j)`.
//!
//! Noise is Gaussian with each dimension's std β times its random-policy std (the unit of ε),
//! so the searchers' table and this one share their axis.

use rfx_core::seed::derive;
use rfx_rl::attack::{self, Attack};
use rfx_sim::ObservationNoise;

use super::{Algorithm, RlConfig, RlEnv, run};
use crate::error::{Error, Result};

/// The noise experiment for one algorithm and seed.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RlNoiseTable {
    /// The environment.
    pub env: RlEnv,
    /// The algorithm.
    pub algorithm: Algorithm,
    /// The training seed.
    pub seed: u64,
    /// The noise levels β (rows: testing, columns: training).
    pub levels: Vec<f64>,
    /// σ per observation dimension (the random-policy std).
    pub std: Vec<f64>,
    /// `returns[i][j]`: mean return of the agent trained at level `j`, tested at level `i`.
    pub returns: Vec<Vec<f64>>,
    /// `phi[i][j] = returns[i][j] / returns[j][j]`.
    pub phi: Vec<Vec<f64>>,
    /// Wall-clock seconds of the whole table.
    pub seconds: f64,
}

/// Checks `levels` (at least one, each finite and ≥ 0) before anything trains.
pub fn check_levels(levels: &[f64]) -> Result<()> {
    if levels.is_empty() {
        return Err(Error::Config(
            "noise levels: none given; expected at least one β ≥ 0".into(),
        ));
    }
    if let Some(b) = levels.iter().find(|b| !(b.is_finite() && **b >= 0.0)) {
        return Err(Error::Config(format!(
            "noise level {b}: expected a finite β ≥ 0 (in units of each observation's std)"
        )));
    }
    Ok(())
}

/// Trains `config` once per level in `levels` (its `noise` set to the level) and tests each
/// agent at every level with `config.evaluation.episodes` deterministic episodes from common
/// seeds (those of a run's nominal evaluation, so the exact-observation entries are the
/// runs' own nominal returns). `check` runs between iterations (a Ctrl-C stops the table).
pub fn noise_table(
    config: &RlConfig,
    levels: &[f64],
    check: &dyn Fn() -> rfx_core::Result<()>,
) -> Result<RlNoiseTable> {
    config.validate()?;
    check_levels(levels)?;
    let start = std::time::Instant::now();
    let env = config.env;
    let mut agents = Vec::with_capacity(levels.len());
    for &beta in levels {
        let at = RlConfig {
            noise: beta,
            ..config.clone()
        };
        agents.push(run::train(&at, None, |_| check())?.file);
    }
    // Every agent trains from the same seed, so they share the random-policy σ.
    let std = agents
        .first()
        .map(|a| a.observation_std.clone())
        .unwrap_or_default();
    let eval = &config.evaluation;
    let mut returns = Vec::with_capacity(levels.len());
    for &test in levels {
        let noise = (test > 0.0).then(|| ObservationNoise::new(std.clone(), test));
        let mut row = Vec::with_capacity(agents.len());
        for agent in &agents {
            check()?;
            let e = attack::evaluate(
                agent.agent.as_agent(),
                env.noisy_worlds(eval.episodes, noise.as_ref())?,
                env.task().as_ref(),
                env.horizon(),
                derive(config.seed, 0xE7A1),
                &Attack::none(std.len()),
            )?;
            row.push(e.mean);
        }
        returns.push(row);
    }
    let phi = rfx_rl::robust::robustness_ratios(&returns)?;
    Ok(RlNoiseTable {
        env,
        algorithm: config.algorithm,
        seed: config.seed,
        levels: levels.to_vec(),
        std,
        returns,
        phi,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Per algorithm, the mean φ and the mean return over its tables (markdown, rows: test
/// noise, columns: training noise).
pub fn noise_markdown(tables: &[RlNoiseTable]) -> String {
    let mut out = String::new();
    let mut algorithms: Vec<Algorithm> = Vec::new();
    for t in tables {
        if !algorithms.contains(&t.algorithm) {
            algorithms.push(t.algorithm);
        }
    }
    for algorithm in algorithms {
        let mine: Vec<&RlNoiseTable> = tables.iter().filter(|t| t.algorithm == algorithm).collect();
        let Some(first) = mine.first() else { continue };
        let levels = &first.levels;
        let same: Vec<&&RlNoiseTable> = mine.iter().filter(|t| &t.levels == levels).collect();
        let columns: Vec<String> = levels.iter().map(|b| b.to_string()).collect();
        let phi: fn(&RlNoiseTable) -> &Vec<Vec<f64>> = |t| &t.phi;
        for (what, pick, digits) in [("φ", phi, 2), ("mean return", |t| &t.returns, 1)] {
            let tables: Vec<&Vec<Vec<f64>>> = same.iter().map(|t| pick(t)).collect();
            let rows: Vec<(String, Vec<f64>)> = levels
                .iter()
                .enumerate()
                .map(|(i, test)| {
                    let mean = (0..levels.len())
                        .map(|j| tables.iter().map(|t| t[i][j]).sum::<f64>() / tables.len() as f64)
                        .collect();
                    (format!("test {test}"), mean)
                })
                .collect();
            out.push_str(&format!(
                "\n{algorithm}, {what} (mean over {} seeds; rows: test noise, columns: training noise)\n\n",
                same.len()
            ));
            out.push_str(&crate::report::markdown_table(
                what, &columns, &rows, digits,
            ));
        }
    }
    out.push('\n');
    out
}
