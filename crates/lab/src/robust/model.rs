//! The `model` experiment: RH-UCRL and its baselines searched on a learned model of the
//! disturbed cart-pole, judged on the true one.

use std::path::Path;

use rfx_core::explore::ExplorerConfig;
use rfx_core::model::{AnyModel, ModelKind};
use rfx_core::plan::{RobustStrategy, Strategy};
use rfx_core::record::Recorder;
use rfx_core::{Disturbable, JointInputs, Model, System};
use rfx_rl::robust::{self, RobustPolicy, SearchConfig, SearchMethod, SweepPoint, WorstCase};
use rfx_sim::{CartPoleBalance, EnvKind};

use super::train::{cartpole, scaled};
use super::{CheckedRobust, RobustConfig};
use crate::error::{Error, Result};

/// A learned model of the disturbed cart-pole, and the log of the run that learned it.
pub struct LearnedModel {
    /// `(s, a, d) → Δs`.
    pub model: AnyModel,
    /// Its calibration per state dimension.
    pub alpha: Vec<f64>,
    /// The exploration's run log, still open for results ([`Recorder::record_result`]).
    pub log: Option<Recorder>,
}

/// A model of the disturbed cart-pole, `(s, a, d) → Δs`, learned from random exploration of
/// the joint input. With `log`, the exploration is recorded there (an MCAP run log, left
/// open so that results can follow; a failed exploration finishes it with the error).
/// `check` runs at every exploration event: its error (a Ctrl-C, say) stops the exploration.
pub fn learn_model(
    config: &CheckedRobust,
    seed: u64,
    log: Option<&Path>,
    mut check: impl FnMut() -> rfx_core::Result<()>,
) -> Result<LearnedModel> {
    let m = &config.model;
    let explore = explore_config(config, seed);
    let bound = m.bound;
    let joint = JointInputs::new(Box::new(cartpole(|c| c.disturbance_bound = bound)?))?;
    let testbed = crate::testbed::Testbed {
        name: joint.name().to_string(),
        system: Box::new(joint),
        sets: Vec::new(),
        zero_shot: Vec::new(),
        sigma_map: None,
    };
    let log = log.map(crate::session::LogTarget::file);
    let run = crate::session::run_open(testbed, explore, log.as_ref(), |_| check())?;
    if let Err(e) = run.outcome {
        if let Some(recorder) = run.recorder {
            recorder.finish(Some(&e))?;
        }
        return Err(e.into());
    }
    let alpha = run.explorer.alpha().to_vec();
    Ok(LearnedModel {
        model: run.explorer.into_any_model(),
        alpha,
        log: run.recorder,
    })
}

/// The settings of the `model` experiment's exploration of the joint input.
pub(super) fn explore_config(config: &RobustConfig, seed: u64) -> ExplorerConfig {
    let m = &config.model;
    let mut explore = crate::preset::Preset::Fast.config(
        EnvKind::CartPole,
        Strategy::Random,
        ModelKind::SparseGp,
        m.explore_episodes,
        seed,
    );
    explore.steps = config.search.steps;
    explore.zero_shot_every = 0;
    explore.model.sparse_gp.inducing_points = m.inducing_points;
    explore
}

/// The `kind` of the `model` experiment's results in a run log's `/results`.
pub const MODEL_RESULT: &str = "robust-model";

/// One strategy's result in the `model` experiment.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelRun {
    /// The strategy.
    pub strategy: RobustStrategy,
    /// The agent's search method.
    pub method: SearchMethod,
    /// The seed (model, start states, searches).
    pub seed: u64,
    /// What the search on the model found.
    pub policy: RobustPolicy,
    /// Average and worst-case return on the true cart-pole, the adversary searched with the
    /// config's `adversary` settings within `model.bound`.
    pub worst_case: WorstCase,
    /// Return on the true cart-pole, without disturbance, as the config's parameter is
    /// scaled by its `scales`.
    pub sweep: Vec<SweepPoint>,
}

/// Every strategy of the `model` experiment on `model` (from [`learn_model`]) with the agent
/// searched by `method`.
pub fn model_runs(
    config: &CheckedRobust,
    model: &dyn Model,
    alpha: &[f64],
    method: SearchMethod,
    seed: u64,
) -> Result<Vec<ModelRun>> {
    let m = &config.model;
    let task = CartPoleBalance::default();
    let derive = rfx_core::seed::derive;
    let starts = (0..m.starts as u64)
        .map(|k| cartpole(|_| {})?.reset(derive(seed, 500 + k)))
        .collect::<rfx_core::Result<Vec<_>>>()?;
    let bound = m.bound;
    let disturbed = move || -> rfx_core::Result<Box<dyn Disturbable>> {
        Ok(Box::new(cartpole(|c| c.disturbance_bound = bound)?))
    };
    let parameter = config.parameter;
    let make_at = move |scale: f64| -> rfx_core::Result<Box<dyn System>> {
        Ok(Box::new(cartpole(scaled(parameter, scale))?))
    };
    let adversary = SearchConfig {
        seed: derive(seed, 41),
        ..config.adversary.clone()
    };
    m.strategies
        .iter()
        .map(|&strategy| {
            let mut search = m.search.clone();
            search.strategy = strategy;
            search.agent.method = method;
            search.agent.seed = derive(seed, 61);
            search.adversary.seed = derive(seed, 62);
            let policy = robust::search_on_model(model, alpha, &task, &starts, 1, 1, &search)?;
            let worst_case = robust::worst_case(
                &disturbed,
                &task,
                search.policy,
                &policy.params,
                &adversary,
                config.eval_episodes,
                config.search.steps,
                derive(seed, 7000),
            )?;
            let sweep = robust::parameter_sweep(
                &make_at,
                &config.scales,
                &task,
                search.policy,
                &policy.params,
                config.eval_episodes,
                config.search.steps,
                derive(seed, 7000),
            )?;
            Ok(ModelRun {
                strategy,
                method,
                seed,
                policy,
                worst_case,
                sweep,
            })
        })
        .collect()
}

/// One seed of the `model` experiment: the model learned (logged to `log` when given), then
/// every strategy for every method on it. Each method's results reach the log as soon as
/// they exist; a failure finishes the log with it.
pub(super) fn model_seed(
    config: &CheckedRobust,
    methods: &[SearchMethod],
    seed: u64,
    log: Option<&Path>,
    progress: &mut impl FnMut(String),
    check: &mut impl FnMut() -> rfx_core::Result<()>,
) -> Result<Vec<ModelRun>> {
    let learned = learn_model(config, seed, log, &mut *check)?;
    let mut log = learned.log;
    let mut runs = Vec::new();
    for &m in methods {
        let found = check()
            .map_err(Error::from)
            .and_then(|()| model_runs(config, learned.model.as_model(), &learned.alpha, m, seed))
            .and_then(|found| {
                if let Some(log) = log.as_mut() {
                    for r in &found {
                        let value =
                            serde_json::to_value(r).map_err(|e| Error::Config(e.to_string()))?;
                        log.record_result(MODEL_RESULT, &value)?;
                    }
                }
                Ok(found)
            });
        let found = match found {
            Ok(found) => found,
            Err(e) => {
                if let Some(log) = log.take() {
                    finish_log(log, Some(&e))?;
                }
                return Err(e);
            }
        };
        for run in found {
            progress(format!(
                "{m} seed {seed} {}: model value {:.1}, average {:.1}, worst case {:.1}",
                run.strategy, run.policy.value, run.worst_case.average, run.worst_case.worst
            ));
            runs.push(run);
        }
    }
    if let Some(log) = log {
        finish_log(log, None)?;
    }
    Ok(runs)
}

/// Finishes a run log with the experiment's outcome, so that a failed run's log says why.
fn finish_log(log: Recorder, failure: Option<&Error>) -> Result<()> {
    let other;
    let error = match failure {
        None => None,
        Some(Error::Core(e)) => Some(e),
        Some(e) => {
            other = rfx_core::Error::System {
                system: "rfx robust model".into(),
                source: e.to_string().into(),
            };
            Some(&other)
        }
    };
    log.finish(error)?;
    Ok(())
}

/// A run log's `/results` for `rfx inspect`: a row per `model` experiment result, a count for
/// any other kind (or a result this version cannot read).
pub fn results_table(log: &rfx_core::record::RunLog) -> String {
    use std::fmt::Write as _;
    let results = log.messages("/results");
    if results.is_empty() {
        return String::new();
    }
    let mut rows = String::new();
    let mut other: std::collections::BTreeMap<String, usize> = Default::default();
    for (_, m) in results {
        let kind = m["kind"].as_str().unwrap_or("?");
        let run = (kind == MODEL_RESULT)
            .then(|| serde_json::from_value::<ModelRun>(m["result"].clone()).ok())
            .flatten();
        match run {
            Some(r) => {
                let _ = writeln!(
                    rows,
                    "{:<8} {:<22} {:>11.1} {:>9.1} {:>10.1}",
                    r.method.to_string(),
                    r.strategy.to_string(),
                    r.policy.value,
                    r.worst_case.average,
                    r.worst_case.worst
                );
            }
            None => *other.entry(kind.to_string()).or_default() += 1,
        }
    }
    let mut out = format!("\n[results] {}\n", results.len());
    if !rows.is_empty() {
        let _ = writeln!(
            out,
            "{:<8} {:<22} {:>11} {:>9} {:>10}",
            "method", "strategy", "model value", "average", "worst case"
        );
        out.push_str(&rows);
    }
    for (kind, n) in other {
        let _ = writeln!(out, "{kind}: {n} results");
    }
    out
}
