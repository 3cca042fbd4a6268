//! Robustness experiments on the built-in cart-pole (balance task, linear or MLP policies),
//! behind `rfx robust`: the observation-noise table φ, parameter sweeps and the
//! average-against-worst-case return. Policies are found by
//! [`rfx_rl::robust::search`] with nominal, randomised (domain randomisation) or
//! worst-fraction (EPOpt) training; the settings are one [`RobustConfig`], read from TOML.
//! The `model` experiment learns the disturbed cart-pole instead and compares RH-UCRL with
//! its baselines as policy search on that model ([`rfx_rl::robust::search_on_model`]).

mod model;
mod report;
mod train;

use std::path::Path;

use rfx_core::plan::RobustStrategy;
use rfx_rl::robust::{ModelSearchConfig, PolicyKind, SearchConfig, SearchMethod};

pub use model::{LearnedModel, MODEL_RESULT, ModelRun, learn_model, model_runs, results_table};
pub use report::{
    AdversaryReport, AdversaryRun, ModelReport, NoiseReport, Report, SweepReport, SweepRun,
};
pub use train::{NoiseTable, Trained, adversarial, evaluate, noise_std, noise_table, sweep, train};

use crate::error::Result;
use crate::settings::{Layer, merge};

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
        self.check_footprint()?;
        Ok(())
    }

    /// Refuses sizes whose memory this machine does not have (or that overflow), before any
    /// experiment allocates: each experiment's largest buffers on the cart-pole.
    fn check_footprint(&self) -> Result<()> {
        use rfx_core::memory::{Footprint, Need};
        let (ds, da, dd) = (CARTPOLE_OBSERVATIONS, 1, 1);
        let steps = self.search.steps;
        let mut train = self.search.footprint(self.policy.params(ds, da)?);
        train.add(Need::count(
            "robust eval_episodes",
            &[self.eval_episodes],
            "returns",
            8,
        ));
        // The visited states of the noise reference: one vector per step of every episode.
        train.add(Need::count(
            "robust noise_reference_episodes × (search steps + 1)",
            &[self.noise_reference_episodes, steps.saturating_add(1)],
            "states",
            std::mem::size_of::<Vec<f64>>() + ds * 8,
        ));
        train.check()?;
        self.adversary
            .footprint(PolicyKind::Linear.params(ds, dd)?)
            .check()?;
        let mut model: Footprint = self.model.search.footprint(ds, da, dd, self.model.starts)?;
        model.add(Need::count(
            "robust model starts",
            &[self.model.starts],
            "start states",
            std::mem::size_of::<Vec<f64>>() + ds * 8,
        ));
        model.check()?;
        // The exploration the model learns from (checked again with its system's sizes).
        let explore = model::explore_config(self, 0);
        explore.validate()?;
        explore.footprint(ds, da + dd, 0, 0).check()?;
        Ok(())
    }
}

/// Observations of the cart-pole every experiment runs on.
const CARTPOLE_OBSERVATIONS: usize = 4;

/// Reads a [`RobustConfig`] from TOML over the defaults; keys it does not know are an error.
pub fn load(path: &Path) -> Result<RobustConfig> {
    configure([Layer::toml_file(path)?])
}

/// The defaults with `layers` merged over them (see [`crate::settings`]), validated.
pub fn configure(layers: impl IntoIterator<Item = Layer>) -> Result<RobustConfig> {
    let config: RobustConfig = merge(&RobustConfig::default(), layers)?;
    config.validate()?;
    Ok(config)
}

/// The settings as TOML, the format `--config` reads.
pub fn config_toml(config: &RobustConfig) -> Result<String> {
    crate::settings::to_toml(config)
}

rfx_core::name_enum! {
    /// The experiments of `rfx robust`.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Experiment as "robust experiment" {
        /// The observation-noise table φ.
        Noise => "noise",
        /// The parameter sweep.
        Sweep => "sweep",
        /// Average against worst-case return.
        Adversary => "adversary",
        /// RH-UCRL and its baselines on a learned model: worst case and sweep on the true system.
        Model => "model",
    }
}

/// Runs `experiment` for every method and every seed in `seeds`; `progress` gets a line per run.
/// With `log_dir` (the `model` experiment only), each seed's exploration and every result
/// on its model go to the run log `log_dir/model_seed{seed}.mcap`. `check` runs before each
/// method's run on each seed and at every exploration event; its error (a Ctrl-C, say) stops
/// the experiment, and a run log open at that point is finished with it.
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
            experiment.name(),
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
    if let Some(dir) = log_dir {
        // Every seed's log name is checked now, not after the seeds before it have run.
        for seed in seeds.clone() {
            let path = dir.join(format!("model_seed{seed}.mcap"));
            for taken in [path.clone(), rfx_core::record::part_path(&path)] {
                if taken.exists() {
                    return Err(rfx_core::Error::Log {
                        path: taken.display().to_string(),
                        problem: rfx_core::LogProblem::Create,
                        detail: "a file is already there; choose another --log directory or \
                                 remove it"
                            .into(),
                    }
                    .into());
                }
            }
        }
    }
    let config = config.clone();
    let methods = methods.to_vec();
    let seeds_n = usize::try_from(count).unwrap_or(usize::MAX);
    Ok(match experiment {
        Experiment::Noise => {
            let mut tables = Vec::new();
            for &m in &methods {
                for seed in seeds.clone() {
                    check()?;
                    let t = noise_table(&config, m, seed)?;
                    progress(format!("{m} seed {seed}: φ row 0 {:?}", t.phi[0]));
                    tables.push(t);
                }
            }
            Report::Noise(NoiseReport {
                config,
                methods,
                seeds: seeds_n,
                tables,
            })
        }
        Experiment::Sweep => {
            let mut runs = Vec::new();
            for &m in &methods {
                for seed in seeds.clone() {
                    check()?;
                    let (trained, points) = sweep(&config, m, seed)?;
                    progress(format!(
                        "{m} seed {seed}: {}",
                        points
                            .iter()
                            .map(|p| format!("×{} {:.0}", p.scale, p.mean))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ));
                    runs.push(SweepRun { points, trained });
                }
            }
            Report::Sweep(SweepReport {
                config,
                methods,
                seeds: seeds_n,
                runs,
            })
        }
        Experiment::Adversary => {
            let mut runs = Vec::new();
            for &m in &methods {
                for seed in seeds.clone() {
                    check()?;
                    let (trained, worst_case) = adversarial(&config, m, seed)?;
                    progress(format!(
                        "{m} seed {seed}: average {:.1}, worst case {:.1}",
                        worst_case.average, worst_case.worst
                    ));
                    runs.push(AdversaryRun {
                        trained,
                        worst_case,
                    });
                }
            }
            Report::Adversary(AdversaryReport {
                config,
                methods,
                seeds: seeds_n,
                runs,
            })
        }
        Experiment::Model => {
            let mut runs: Vec<ModelRun> = Vec::new();
            for seed in seeds {
                let path = log_dir.map(|d| d.join(format!("model_seed{seed}.mcap")));
                runs.extend(model::model_seed(
                    &config,
                    &methods,
                    seed,
                    path.as_deref(),
                    &mut progress,
                    &mut check,
                )?);
            }
            Report::Model(ModelReport {
                config,
                methods,
                seeds: seeds_n,
                runs,
            })
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Settings merge tables key by key, so a layer that switches an internally tagged enum
    /// (`training`) to another variant meets the fields of the base's variant: the switch
    /// must give the new variant, drop none of its fields and keep nothing of the old one.
    #[test]
    fn a_layer_switches_the_training_variant() -> Result<()> {
        let epopt = "[training]\nkind = \"epopt\"\nlow = 0.5\nhigh = 1.5\nfraction = 0.1\n";
        let base = configure([Layer::toml("base.toml", epopt)?])?;
        assert_eq!(
            base.training,
            Training::Epopt {
                low: 0.5,
                high: 1.5,
                fraction: 0.1
            }
        );
        let to = |text: &str| -> Result<RobustConfig> {
            configure([
                Layer::toml("base.toml", epopt)?,
                Layer::toml("over.toml", text)?,
            ])
        };
        assert_eq!(
            to("[training]\nkind = \"nominal\"\n")?.training,
            Training::Nominal
        );
        assert_eq!(
            to("[training]\nkind = \"randomised\"\nhigh = 2.0\n")?.training,
            Training::Randomised {
                low: 0.5,
                high: 2.0
            }
        );
        // From the default (nominal), the new variant's fields must all be given.
        let e = configure([Layer::toml("over.toml", "[training]\nkind = \"epopt\"\n")?])
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("training") && e.contains("low"), "{e}");
        Ok(())
    }
}
