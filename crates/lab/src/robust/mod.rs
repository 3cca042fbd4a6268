//! Robustness experiments on the built-in cart-pole (balance task, linear or MLP policies),
//! behind `rfx robust`: the observation-noise table φ, parameter sweeps and the
//! average-against-worst-case return. Policies are found by
//! [`rfx_core::robust::search`] with nominal, randomised (domain randomisation) or
//! worst-fraction (EPOpt) training; the settings are one [`RobustConfig`], read from TOML.
//! The `model` experiment learns the disturbed cart-pole instead and compares RH-UCRL with
//! its baselines as policy search on that model ([`rfx_core::robust::search_on_model`]).

use std::path::Path;

use rfx_core::explore::ModelKind;
use rfx_core::plan::{RobustStrategy, Strategy};
use rfx_core::record::Recorder;
use rfx_core::robust::{
    self, Evaluation, ModelSearchConfig, PolicyKind, RobustPolicy, SearchConfig, SearchMethod,
    SweepPoint, WorstCase,
};
use rfx_core::{Disturbable, JointInputs, Model, System};
use rfx_sim::{
    CartPole, CartPoleBalance, CartPoleConfig, EnvKind, Multiplier, ObservationNoise, Randomization,
};

use crate::{Error, Result};

/// How policies are trained.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Training {
    /// On the nominal system.
    Nominal,
    /// Domain randomisation: the swept parameter redrawn uniformly in `[low, high]` × its
    /// nominal value at every episode.
    Randomised {
        /// Smallest multiplier.
        low: f64,
        /// Largest multiplier.
        high: f64,
    },
    /// EPOpt: randomised as above, scored on the worst `fraction` of the episodes.
    Epopt {
        /// Smallest multiplier.
        low: f64,
        /// Largest multiplier.
        high: f64,
        /// The fraction of episodes scored (EPOpt's ε).
        fraction: f64,
    },
}

/// The physical parameter a sweep or randomisation scales.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Parameter {
    /// The pole's mass.
    Mass,
    /// The pole's length.
    Length,
}

/// Settings of every robustness experiment.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct RobustConfig {
    /// The policy family.
    pub policy: PolicyKind,
    /// The search (its method and seed are set per run).
    pub search: SearchConfig,
    /// Fresh episodes per evaluation.
    pub eval_episodes: usize,
    /// Noise levels β of the φ table (training and testing).
    pub noise_levels: Vec<f64>,
    /// Episodes of the random policy whose visited states set the noise's σ per dimension.
    pub noise_reference_episodes: usize,
    /// The swept (and randomised) parameter.
    pub parameter: Parameter,
    /// Multipliers of the sweep.
    pub scales: Vec<f64>,
    /// How policies are trained for the sweep and the adversary.
    pub training: Training,
    /// The adversary's force bound (N): a disturbance in `[−1, 1]` pushes the cart by this.
    pub adversary_bound: f64,
    /// The adversary's search.
    pub adversary: SearchConfig,
    /// The `model` experiment's settings.
    pub model: ModelExperiment,
}

/// Settings of `rfx robust model`: RH-UCRL and its baselines as policy search on a learned
/// model of the disturbed cart-pole, judged on the true one.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ModelExperiment {
    /// The disturbance's force bound (N): the model learns it, the strategies train against
    /// it and the worst case is measured with it.
    pub bound: f64,
    /// Episodes of uniformly random agent actions and disturbances the model learns from.
    pub explore_episodes: usize,
    /// Inducing points of the sparse GP model.
    pub inducing_points: usize,
    /// Start states of the model rollouts, drawn from the cart-pole's start distribution.
    pub starts: usize,
    /// The strategies compared.
    pub strategies: Vec<RobustStrategy>,
    /// The search on the model; the agent's method and both seeds are set per run.
    pub search: ModelSearchConfig,
}

impl Default for ModelExperiment {
    fn default() -> Self {
        ModelExperiment {
            bound: 5.0,
            explore_episodes: 40,
            inducing_points: 50,
            starts: 4,
            strategies: RobustStrategy::ALL.to_vec(),
            search: ModelSearchConfig::default(),
        }
    }
}

impl ModelExperiment {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.search.validate()?;
        if !(self.bound.is_finite() && self.bound >= 0.0) {
            return Err(rfx_core::Error::invalid(
                "robust model bound",
                self.bound,
                "finite and >= 0",
            )
            .into());
        }
        for (name, v) in [
            ("robust model explore_episodes", self.explore_episodes),
            ("robust model inducing_points", self.inducing_points),
            ("robust model starts", self.starts),
            ("robust model strategies", self.strategies.len()),
        ] {
            if v == 0 {
                return Err(rfx_core::Error::invalid(name, 0, "at least 1").into());
            }
        }
        Ok(())
    }
}

impl Default for RobustConfig {
    fn default() -> Self {
        RobustConfig {
            policy: PolicyKind::Linear,
            search: SearchConfig {
                iterations: 30,
                population: 16,
                elites: 4,
                episodes: 2,
                steps: 200,
                ..Default::default()
            },
            eval_episodes: 20,
            noise_levels: vec![0.0, 0.25, 0.5, 1.0],
            noise_reference_episodes: 20,
            parameter: Parameter::Length,
            scales: vec![0.1, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0],
            training: Training::Nominal,
            adversary_bound: 2.0,
            adversary: SearchConfig {
                method: SearchMethod::Cem,
                iterations: 15,
                population: 16,
                elites: 4,
                episodes: 2,
                steps: 200,
                ..Default::default()
            },
            model: ModelExperiment::default(),
        }
    }
}

impl RobustConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.search.validate()?;
        self.adversary.validate()?;
        self.model.validate()?;
        if self.eval_episodes == 0 || self.noise_reference_episodes == 0 {
            return Err(rfx_core::Error::invalid(
                "robust eval_episodes/noise_reference_episodes",
                format!("{}/{}", self.eval_episodes, self.noise_reference_episodes),
                "both at least 1",
            )
            .into());
        }
        if self.noise_levels.is_empty() {
            return Err(rfx_core::Error::invalid(
                "robust noise_levels",
                "[]",
                "at least one level",
            )
            .into());
        }
        if let Some(b) = self
            .noise_levels
            .iter()
            .find(|b| !(b.is_finite() && **b >= 0.0))
        {
            return Err(
                rfx_core::Error::invalid("robust noise level", b, "finite and >= 0").into(),
            );
        }
        if self.scales.is_empty() {
            return Err(
                rfx_core::Error::invalid("robust scales", "[]", "at least one multiplier").into(),
            );
        }
        if let Some(s) = self.scales.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
            return Err(rfx_core::Error::invalid("robust scale", s, "finite and > 0").into());
        }
        if !(self.adversary_bound.is_finite() && self.adversary_bound >= 0.0) {
            return Err(rfx_core::Error::invalid(
                "robust adversary_bound",
                self.adversary_bound,
                "finite and >= 0 (N)",
            )
            .into());
        }
        match self.training {
            Training::Nominal => {}
            Training::Randomised { low, high } | Training::Epopt { low, high, .. } => {
                if !(low.is_finite() && high.is_finite() && low > 0.0 && low <= high) {
                    return Err(rfx_core::Error::invalid(
                        "robust training range",
                        format!("[{low}, {high}]"),
                        "0 < low <= high",
                    )
                    .into());
                }
            }
        }
        if let Training::Epopt { fraction, .. } = self.training
            && !(fraction > 0.0 && fraction <= 1.0)
        {
            return Err(
                rfx_core::Error::invalid("robust epopt fraction", fraction, "in (0, 1]").into(),
            );
        }
        Ok(())
    }
}

fn to_core(e: rfx_sim::Error) -> rfx_core::Error {
    rfx_core::Error::System {
        system: "cartpole".into(),
        source: Box::new(e),
    }
}

/// The balance cart-pole with the given changes.
fn cartpole(edit: impl Fn(&mut CartPoleConfig)) -> rfx_core::Result<CartPole> {
    let mut c = CartPoleConfig::balance();
    edit(&mut c);
    CartPole::new(c).map_err(to_core)
}

fn scaled(parameter: Parameter, scale: f64) -> impl Fn(&mut CartPoleConfig) {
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

/// A learned model of the disturbed cart-pole, and the log of the run that learned it.
pub struct LearnedModel {
    /// `(s, a, d) → Δs`.
    pub model: Box<dyn Model>,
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
    config: &RobustConfig,
    seed: u64,
    log: Option<&Path>,
    mut check: impl FnMut() -> rfx_core::Result<()>,
) -> Result<LearnedModel> {
    config.validate()?;
    let m = &config.model;
    let mut explore = crate::explore::preset(
        EnvKind::CartPole,
        Strategy::Random,
        ModelKind::SparseGp,
        m.explore_episodes,
        seed,
    );
    explore.steps = config.search.steps;
    explore.zero_shot_every = 0;
    explore.model.sparse_gp.inducing_points = m.inducing_points;
    let bound = m.bound;
    let joint = JointInputs::new(Box::new(cartpole(|c| c.disturbance_bound = bound)?))?;
    let target = crate::explore::Target {
        name: joint.name().to_string(),
        system: Box::new(joint),
        sets: Vec::new(),
        zero_shot: Vec::new(),
        sigma_map: None,
    };
    let run = crate::explore::run_open(target, explore, log, |_| check())?;
    if let Err(e) = run.outcome {
        if let Some(recorder) = run.recorder {
            recorder.finish(Some(&e))?;
        }
        return Err(e.into());
    }
    let alpha = run.explorer.alpha().to_vec();
    Ok(LearnedModel {
        model: run.explorer.into_model(),
        alpha,
        log: run.recorder,
    })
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
    config: &RobustConfig,
    model: &dyn Model,
    alpha: &[f64],
    method: SearchMethod,
    seed: u64,
) -> Result<Vec<ModelRun>> {
    config.validate()?;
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

/// Reads a [`RobustConfig`] from TOML; keys it does not know are an error.
pub fn load(path: &std::path::Path) -> Result<RobustConfig> {
    let text = std::fs::read_to_string(path)?;
    let file: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| Error::Config(format!("{}: {e}", path.display())))?;
    let config: RobustConfig = file
        .clone()
        .try_into()
        .map_err(|e: toml::de::Error| Error::Config(format!("{}: {e}", path.display())))?;
    let known = toml::Table::try_from(&config).map_err(|e| Error::Config(e.to_string()))?;
    crate::explore::refuse_unknown(path, &file, &known)?;
    config.validate()?;
    Ok(config)
}

/// A table as Markdown: a header row of `columns` and one row per `(label, values)`.
pub fn markdown_table(
    corner: &str,
    columns: &[String],
    rows: &[(String, Vec<f64>)],
    digits: usize,
) -> String {
    let mut s = format!("| {corner} | {} |\n|---|", columns.join(" | "));
    s.push_str(&"---|".repeat(columns.len()));
    s.push('\n');
    for (label, values) in rows {
        let cells: Vec<String> = values.iter().map(|v| format!("{v:.digits$}")).collect();
        s.push_str(&format!("| {label} | {} |\n", cells.join(" | ")));
    }
    s
}

/// The experiments of `rfx robust`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Experiment {
    /// The observation-noise table φ.
    Noise,
    /// The parameter sweep.
    Sweep,
    /// Average against worst-case return.
    Adversary,
    /// RH-UCRL and its baselines on a learned model: worst case and sweep on the true system.
    Model,
}

impl std::str::FromStr for Experiment {
    type Err = rfx_core::Error;
    fn from_str(s: &str) -> rfx_core::Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "noise" => Ok(Experiment::Noise),
            "sweep" => Ok(Experiment::Sweep),
            "adversary" => Ok(Experiment::Adversary),
            "model" => Ok(Experiment::Model),
            _ => Err(rfx_core::Error::unknown(
                "robust experiment",
                s,
                &["noise", "sweep", "adversary", "model"],
            )),
        }
    }
}

/// The settings as TOML, the format `--config` reads.
pub fn config_toml(config: &RobustConfig) -> Result<String> {
    toml::to_string(config).map_err(|e| Error::Config(e.to_string()))
}

/// What `run` produced: tables for people and every number for programs.
pub struct Report {
    /// Markdown tables (means over seeds).
    pub markdown: String,
    /// Every result as JSON.
    pub json: String,
    /// One row per measured value, as CSV.
    pub csv: String,
}

fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len().max(1) as f64;
    let m = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}

/// Runs `experiment` for every method and every seed in `seeds`; `progress` gets a line per run.
/// With `log_dir` (the `model` experiment only), each seed's exploration and every result
/// on its model go to the run log `log_dir/model_seed{seed}.mcap`. `check` runs before each
/// method's run on each seed and at every exploration event; its error (a Ctrl-C, say) stops the experiment,
/// and a run log open at that point is finished with it.
pub fn run(
    experiment: Experiment,
    config: &RobustConfig,
    methods: &[SearchMethod],
    seeds: std::ops::Range<u64>,
    log_dir: Option<&Path>,
    mut progress: impl FnMut(String),
    mut check: impl FnMut() -> rfx_core::Result<()>,
) -> Result<Report> {
    config.validate()?;
    if log_dir.is_some() && experiment != Experiment::Model {
        return Err(rfx_core::Error::invalid(
            "robust log directory",
            format!("{experiment:?}").to_lowercase(),
            "the model experiment (the others run no exploration to log)",
        )
        .into());
    }
    let count = seeds.end.saturating_sub(seeds.start);
    if methods.is_empty() || count == 0 {
        return Err(rfx_core::Error::invalid(
            "robust methods/seeds",
            format!("{}/{}", methods.len(), count),
            "at least one of each",
        )
        .into());
    }
    let json_err = |e: serde_json::Error| Error::Config(e.to_string());
    let levels: Vec<String> = config.noise_levels.iter().map(|b| format!("{b}")).collect();
    let mut markdown = String::new();
    let mut csv = String::new();
    let training = match config.training {
        Training::Nominal => "nominal",
        Training::Randomised { .. } => "randomised",
        Training::Epopt { .. } => "epopt",
    };
    let json = match experiment {
        Experiment::Noise => {
            let mut tables = Vec::new();
            for &m in methods {
                for seed in seeds.clone() {
                    check()?;
                    let t = noise_table(config, m, seed)?;
                    progress(format!("{m} seed {seed}: φ row 0 {:?}", t.phi[0]));
                    tables.push(t);
                }
            }
            let n = config.noise_levels.len();
            let average = |of: &[&NoiseTable], pick: &dyn Fn(&NoiseTable) -> &Vec<Vec<f64>>| {
                (0..n)
                    .map(|i| {
                        let row: Vec<f64> = (0..n)
                            .map(|j| {
                                mean_sd(&of.iter().map(|t| pick(t)[i][j]).collect::<Vec<_>>()).0
                            })
                            .collect();
                        (format!("test {}", config.noise_levels[i]), row)
                    })
                    .collect::<Vec<_>>()
            };
            let all: Vec<&NoiseTable> = tables.iter().collect();
            markdown.push_str(&format!(
                "φ (rows: test noise, columns: training noise), mean over {} methods × {count} seeds\n\n",
                methods.len()
            ));
            markdown.push_str(&markdown_table(
                "φ",
                &levels,
                &average(&all, &|t| &t.phi),
                2,
            ));
            for &m in methods {
                let of: Vec<&NoiseTable> = tables.iter().filter(|t| t.method == m).collect();
                markdown.push_str(&format!(
                    "\n{m}: φ, and mean return, over {count} seeds\n\n"
                ));
                markdown.push_str(&markdown_table("φ", &levels, &average(&of, &|t| &t.phi), 2));
                markdown.push('\n');
                markdown.push_str(&markdown_table(
                    "return",
                    &levels,
                    &average(&of, &|t| &t.returns),
                    1,
                ));
            }
            csv.push_str("method,seed,test_noise,train_noise,return,phi\n");
            for t in &tables {
                for (i, test) in t.levels.iter().enumerate() {
                    for (j, train) in t.levels.iter().enumerate() {
                        csv.push_str(&format!(
                            "{},{},{test},{train},{},{}\n",
                            t.method, t.seed, t.returns[i][j], t.phi[i][j]
                        ));
                    }
                }
            }
            serde_json::to_string_pretty(&tables).map_err(json_err)?
        }
        Experiment::Sweep => {
            csv.push_str("method,seed,training,parameter,scale,mean_return,std_return\n");
            let mut runs = Vec::new();
            let mut means: Vec<Vec<f64>> = Vec::new();
            for &m in methods {
                for seed in seeds.clone() {
                    check()?;
                    let (trained, points) = sweep(config, m, seed)?;
                    progress(format!(
                        "{m} seed {seed}: {}",
                        points
                            .iter()
                            .map(|p| format!("×{} {:.0}", p.scale, p.mean))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ));
                    for p in &points {
                        csv.push_str(&format!(
                            "{m},{seed},{training},{:?},{},{},{}\n",
                            config.parameter, p.scale, p.mean, p.std
                        ));
                    }
                    runs.push(serde_json::json!({"trained": trained, "points": points}));
                    means.push(points.iter().map(|p| p.mean).collect::<Vec<f64>>());
                }
            }
            let columns: Vec<String> = methods.iter().map(|m| m.to_string()).collect();
            // `means` is method-major: method `mi`, seed `k` at `mi * seeds + k`.
            let per_method: Vec<&[Vec<f64>]> = means.chunks(count as usize).collect();
            let rows: Vec<(String, Vec<f64>)> = config
                .scales
                .iter()
                .enumerate()
                .map(|(k, s)| {
                    let row = per_method
                        .iter()
                        .map(|runs| mean_sd(&runs.iter().map(|r| r[k]).collect::<Vec<_>>()).0)
                        .collect();
                    (format!("×{s}"), row)
                })
                .collect();
            markdown.push_str(&format!(
                "Mean return as the pole's {:?} is scaled (training: {:?}), mean over {count} seeds\n\n",
                config.parameter, config.training
            ));
            markdown.push_str(&markdown_table("scale", &columns, &rows, 1));
            serde_json::to_string_pretty(&runs).map_err(json_err)?
        }
        Experiment::Adversary => {
            csv.push_str("method,seed,training,adversary_bound,average_return,worst_case_return\n");
            let mut runs = Vec::new();
            let mut rows = Vec::new();
            for &m in methods {
                let mut avg = Vec::new();
                let mut worst = Vec::new();
                for seed in seeds.clone() {
                    check()?;
                    let (trained, wc) = adversarial(config, m, seed)?;
                    progress(format!(
                        "{m} seed {seed}: average {:.1}, worst case {:.1}",
                        wc.average, wc.worst
                    ));
                    csv.push_str(&format!(
                        "{m},{seed},{training},{},{},{}\n",
                        config.adversary_bound, wc.average, wc.worst
                    ));
                    avg.push(wc.average);
                    worst.push(wc.worst);
                    runs.push(serde_json::json!({"trained": trained, "worst_case": wc}));
                }
                let (a, sa) = mean_sd(&avg);
                let (w, sw) = mean_sd(&worst);
                rows.push((m.to_string(), vec![a, sa, w, sw]));
            }
            markdown.push_str(&format!(
                "Average against worst-case return (adversary force ≤ {} N, training: {:?}), {count} seeds\n\n",
                config.adversary_bound, config.training
            ));
            let columns = ["average", "± sd", "worst case", "± sd"].map(String::from);
            markdown.push_str(&markdown_table("method", &columns, &rows, 1));
            serde_json::to_string_pretty(&runs).map_err(json_err)?
        }
        Experiment::Model => {
            csv.push_str("method,seed,strategy,measure,scale,value\n");
            let mut runs: Vec<ModelRun> = Vec::new();
            for seed in seeds.clone() {
                let path = log_dir.map(|d| d.join(format!("model_seed{seed}.mcap")));
                let learned = learn_model(config, seed, path.as_deref(), &mut check)?;
                let mut log = learned.log;
                for &m in methods {
                    // Each method's results reach the log as soon as they exist.
                    let found = check()
                        .map_err(Error::from)
                        .and_then(|()| {
                            model_runs(config, learned.model.as_ref(), &learned.alpha, m, seed)
                        })
                        .and_then(|found| {
                            if let Some(log) = log.as_mut() {
                                for r in &found {
                                    let value = serde_json::to_value(r).map_err(json_err)?;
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
                            run.strategy,
                            run.policy.value,
                            run.worst_case.average,
                            run.worst_case.worst
                        ));
                        let row = |measure: &str, scale: f64, value: f64| {
                            format!("{m},{seed},{},{measure},{scale},{value}\n", run.strategy)
                        };
                        csv.push_str(&row("model_value", 1.0, run.policy.value));
                        csv.push_str(&row("average", 1.0, run.worst_case.average));
                        csv.push_str(&row("worst_case", 1.0, run.worst_case.worst));
                        for p in &run.sweep {
                            csv.push_str(&row("sweep", p.scale, p.mean));
                        }
                        runs.push(run);
                    }
                }
                if let Some(log) = log {
                    finish_log(log, None)?;
                }
            }
            let strategies = &config.model.strategies;
            let of = |s: RobustStrategy| runs.iter().filter(move |r| r.strategy == s);
            let rows: Vec<(String, Vec<f64>)> = strategies
                .iter()
                .map(|&s| {
                    let value: Vec<f64> = of(s).map(|r| r.policy.value).collect();
                    let avg: Vec<f64> = of(s).map(|r| r.worst_case.average).collect();
                    let worst: Vec<f64> = of(s).map(|r| r.worst_case.worst).collect();
                    let min = worst.iter().copied().fold(f64::INFINITY, f64::min);
                    (
                        s.to_string(),
                        vec![
                            mean_sd(&value).0,
                            mean_sd(&avg).0,
                            mean_sd(&worst).0,
                            mean_sd(&worst).1,
                            min,
                        ],
                    )
                })
                .collect();
            markdown.push_str(&format!(
                "Policies searched on a learned model of the cart-pole pushed by up to {} N, judged on the true one; mean over {} methods × {count} seeds\n\n",
                config.model.bound,
                methods.len()
            ));
            let columns = [
                "model value",
                "average",
                "worst case",
                "± sd",
                "lowest worst case",
            ]
            .map(String::from);
            markdown.push_str(&markdown_table("strategy", &columns, &rows, 1));
            let sweep_rows: Vec<(String, Vec<f64>)> = config
                .scales
                .iter()
                .enumerate()
                .map(|(k, scale)| {
                    let row = strategies
                        .iter()
                        .map(|&s| mean_sd(&of(s).map(|r| r.sweep[k].mean).collect::<Vec<_>>()).0)
                        .collect();
                    (format!("×{scale}"), row)
                })
                .collect();
            markdown.push_str(&format!(
                "\nMean return without disturbance as the pole's {:?} is scaled\n\n",
                config.parameter
            ));
            let columns: Vec<String> = strategies.iter().map(|s| s.to_string()).collect();
            markdown.push_str(&markdown_table("scale", &columns, &sweep_rows, 1));
            serde_json::to_string_pretty(&runs).map_err(json_err)?
        }
    };
    Ok(Report {
        markdown,
        json,
        csv,
    })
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
