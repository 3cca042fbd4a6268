//! Robustness experiments on the built-in cart-pole (balance task, linear or MLP policies),
//! behind `rfx robust`: the observation-noise table φ, parameter sweeps and the
//! average-against-worst-case return. Policies are found by
//! [`rfx_core::robust::search`] with nominal, randomised (domain randomisation) or
//! worst-fraction (EPOpt) training; the settings are one [`RobustConfig`], read from TOML.

use rfx_core::robust::{
    self, Evaluation, PolicyKind, SearchConfig, SearchMethod, SweepPoint, WorstCase,
};
use rfx_core::{Disturbable, System};
use rfx_sim::{
    CartPole, CartPoleBalance, CartPoleConfig, Multiplier, ObservationNoise, Randomization,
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
        }
    }
}

impl RobustConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.search.validate()?;
        self.adversary.validate()?;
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
}

impl std::str::FromStr for Experiment {
    type Err = rfx_core::Error;
    fn from_str(s: &str) -> rfx_core::Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "noise" => Ok(Experiment::Noise),
            "sweep" => Ok(Experiment::Sweep),
            "adversary" => Ok(Experiment::Adversary),
            _ => Err(rfx_core::Error::unknown(
                "robust experiment",
                s,
                &["noise", "sweep", "adversary"],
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

/// Runs `experiment` for every method and seeds `0..seeds`; `progress` gets a line per run.
pub fn run(
    experiment: Experiment,
    config: &RobustConfig,
    methods: &[SearchMethod],
    seeds: u64,
    mut progress: impl FnMut(String),
) -> Result<Report> {
    config.validate()?;
    if methods.is_empty() || seeds == 0 {
        return Err(rfx_core::Error::invalid(
            "robust methods/seeds",
            format!("{}/{seeds}", methods.len()),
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
                for seed in 0..seeds {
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
                "φ (rows: test noise, columns: training noise), mean over {} methods × {seeds} seeds\n\n",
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
                    "\n{m}: φ, and mean return, over {seeds} seeds\n\n"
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
                for seed in 0..seeds {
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
            let per_method: Vec<&[Vec<f64>]> = means.chunks(seeds as usize).collect();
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
                "Mean return as the pole's {:?} is scaled (training: {:?}), mean over {seeds} seeds\n\n",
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
                for seed in 0..seeds {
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
                "Average against worst-case return (adversary force ≤ {} N, training: {:?}), {seeds} seeds\n\n",
                config.adversary_bound, config.training
            ));
            let columns = ["average", "± sd", "worst case", "± sd"].map(String::from);
            markdown.push_str(&markdown_table("method", &columns, &rows, 1));
            serde_json::to_string_pretty(&runs).map_err(json_err)?
        }
    };
    Ok(Report {
        markdown,
        json,
        csv,
    })
}
