//! `rl`: `rfx rl` from Python. Training, attacks and comparisons run without the GIL; a
//! trained agent is an [`RlAgent`], callable on numpy observations.

use std::path::PathBuf;

use pyo3::prelude::*;
use rfx_lab::rl::{self, AgentFile, Algorithm, EvalSettings};
use rfx_lab::session::LogTarget;

use crate::system::Raised;
use crate::worlds::{CallWorlds, ExternalWorlds, chosen};
use crate::{conv, errors, settings};

/// Settings layers as Python passes them: `(source, format, text)`.
type Layers = Vec<(String, String, String)>;

/// A trained agent with its settings and ε's unit (an `rfx rl` agent file in memory).
#[pyclass(module = "rfx._rfx", name = "RlAgent")]
pub struct RlAgent {
    file: AgentFile,
}

fn config_for(layers: Layers) -> PyResult<rl::RlConfig> {
    rl::configure(settings::layers(layers)?).map_err(errors::lab)
}

#[pymethods]
impl RlAgent {
    /// Reads an agent file `rfx rl train --out` (or `Agent.save`) wrote.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Ok(RlAgent {
            file: AgentFile::load(&path).map_err(errors::lab)?,
        })
    }

    /// Writes the agent file.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.file.save(&path).map_err(errors::lab)
    }

    /// The settings it was trained with, as JSON text.
    fn config(&self) -> PyResult<String> {
        settings::to_json("rl config", &self.file.config)
    }

    /// Length of an observation.
    #[getter]
    fn observation_dim(&self) -> usize {
        self.file.agent.as_agent().observation_dim()
    }

    /// The number of discrete actions, or `None` for continuous ones.
    #[getter]
    fn discrete_actions(&self) -> Option<usize> {
        match self.file.agent.as_agent().space() {
            rfx_rl::env::ActionSpace::Discrete { actions } => Some(actions.len()),
            rfx_rl::env::ActionSpace::Continuous { .. } => None,
        }
    }

    /// Each observation's std under a random policy (ε's unit).
    #[getter]
    fn observation_std<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        conv::to_vector(py, self.file.observation_std.clone())
    }

    /// The deterministic actions of `observations` (`n × observation_dim`): the choice's
    /// index for a discrete agent, the mean action in [−1, 1] for a continuous one.
    fn act<'py>(
        &self,
        py: Python<'py>,
        observations: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let agent = self.file.agent.as_agent();
        let m = conv::matrix(observations, "observations", Some(agent.observation_dim()))?;
        let mut actions = agent.act(m.values()?, m.rows).map_err(errors::core)?;
        if !agent.space().is_discrete() {
            for a in &mut actions {
                *a = a.clamp(-1.0, 1.0);
            }
        }
        let cols = agent.space().policy_dim();
        conv::to_array(py, actions, m.rows, cols)
    }

    /// Attacks the agent: its unattacked returns and its returns under each attack at each
    /// ε; `evaluation` (JSON text) overrides its evaluation settings. Returns the rows as
    /// JSON text. Ctrl-C raises `KeyboardInterrupt` between two evaluations.
    /// `worlds` is the Gymnasium environment of an agent trained in one.
    #[pyo3(signature = (epsilons, evaluation = "{}".to_owned(), seed = 0, progress = true, worlds = None))]
    fn attack(
        &self,
        py: Python<'_>,
        epsilons: Vec<f64>,
        evaluation: String,
        seed: u64,
        progress: bool,
        worlds: Option<Py<ExternalWorlds>>,
    ) -> PyResult<String> {
        let eval: EvalSettings =
            settings::merged("evaluation", &self.file.config.evaluation, &evaluation)?;
        let raised = Raised::default();
        let file = &self.file;
        let external = CallWorlds::of(worlds.as_ref(), &raised);
        let outcome = raised.detach(py, || {
            let worlds = chosen(&external, &file.config.env);
            rl::attack_in(worlds, file, &eval, &epsilons, seed, None, |row| {
                if progress {
                    eprintln!(
                        "ε {:<5} {:<10} mean {:>8.1} ± {:.1}",
                        row.epsilon, row.attack, row.mean, row.std
                    );
                }
                raised.check_signals()
            })
        })?;
        settings::to_json("attack rows", &outcome.map_err(errors::lab)?)
    }

    /// The agent file's JSON text.
    fn to_json(&self) -> PyResult<String> {
        settings::to_json("agent", &self.file)
    }

    /// An agent from the JSON text of an agent file.
    #[staticmethod]
    fn from_json(text: String) -> PyResult<Self> {
        let file: AgentFile =
            serde_json::from_str(&text).map_err(|e| errors::config("agent", e))?;
        Ok(RlAgent { file })
    }

    /// Pickles as the agent file's text.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let rebuild = py.get_type::<RlAgent>().getattr("from_json")?;
        Ok((rebuild, (self.to_json()?,)))
    }
}

/// The `rfx rl` settings: the defaults with `layers` merged over them, as JSON text.
#[pyfunction]
#[pyo3(signature = (layers = Vec::new()))]
pub fn rl_config(layers: Layers) -> PyResult<String> {
    settings::to_json("rl config", &config_for(layers)?)
}

/// Trains the agent the settings describe; returns the agent, its iterations and its
/// unattacked evaluation (JSON text) and the run log's path. Progress lines go to stderr
/// (a tenth of the steps each); Ctrl-C raises `KeyboardInterrupt` after the current
/// iteration, the log finished as failed.
#[pyfunction]
#[pyo3(signature = (layers = Vec::new(), log = None, progress = true, worlds = None))]
pub fn rl_train(
    py: Python<'_>,
    layers: Layers,
    log: Option<PathBuf>,
    progress: bool,
    worlds: Option<Py<ExternalWorlds>>,
) -> PyResult<(RlAgent, String, String, Option<PathBuf>)> {
    let mut config = config_for(layers)?;
    if worlds.is_some() {
        config.env = rl::RlEnv::External;
    }
    let target = log.map(|p| {
        if p.is_dir() {
            LogTarget::dated(p)
        } else {
            LogTarget::file(p)
        }
    });
    let raised = Raised::default();
    let every = (config.steps / 10).max(1);
    let mut next = every;
    let external = CallWorlds::of(worlds.as_ref(), &raised);
    let outcome = raised.detach(py, || {
        let worlds = chosen(&external, &config.env);
        let show = |it: &rfx_core::record::message::RlIteration| {
            if progress && it.learner != "adversary" && it.steps >= next {
                next = it.steps + every;
                let ret = it
                    .mean_return
                    .map_or_else(|| "-".to_string(), |r| format!("{r:.1}"));
                eprintln!(
                    "{} steps {:>8}  return {:>8}  loss {:>9.4}  kl {:.4}",
                    config.algorithm, it.steps, ret, it.loss, it.kl
                );
            }
            raised.check_signals()
        };
        rl::train_attacked_in(worlds, &config, target.as_ref(), &[], show, |_| Ok(()))
            .map(|(t, _)| t)
    })?;
    let trained = outcome.map_err(errors::lab)?;
    Ok((
        RlAgent { file: trained.file },
        settings::to_json("history", &trained.history)?,
        settings::to_json("nominal", &trained.nominal)?,
        trained.log,
    ))
}

/// The SA-PPO protocol (`rfx rl compare`); returns the table, the report as JSON text and
/// the rows as CSV.
#[pyfunction]
#[pyo3(signature = (layers = Vec::new(), algorithms = vec!["ppo".to_owned(), "a-ppo".to_owned(), "dqn".to_owned(), "ddqn".to_owned()], seeds = 11, first_seed = 0, p_attack = Vec::new(), log = None, progress = true))]
#[allow(clippy::too_many_arguments)] // mirrors the Python keyword arguments
pub fn rl_compare(
    py: Python<'_>,
    layers: Layers,
    algorithms: Vec<String>,
    seeds: u64,
    first_seed: u64,
    p_attack: Vec<f64>,
    log: Option<PathBuf>,
    progress: bool,
) -> PyResult<(String, String, String)> {
    let config = config_for(layers)?;
    let algorithms = algorithms
        .iter()
        .map(|a| a.parse::<Algorithm>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(errors::core)?;
    let seeds = conv::seed_range(first_seed, seeds)?;
    let raised = Raised::default();
    let outcome = raised.detach(py, || {
        rl::compare(
            &config,
            &algorithms,
            seeds,
            &p_attack,
            log.as_deref(),
            |line, _| {
                if progress {
                    eprintln!("{line}");
                }
                Ok(())
            },
            || raised.check_signals(),
        )
    })?;
    let report = outcome.map_err(errors::lab)?;
    Ok((
        report.table(),
        settings::to_json("rl report", &report)?,
        report.csv(),
    ))
}
