//! `explore`: an exploration run on a built-in or a Python environment, without the GIL.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rfx_core::explore::{CheckedExplorerConfig, EvaluationSet, Event, ExplorerConfig, ZeroShot};
use rfx_core::{Bounds, System};
use rfx_lab::preset;
use rfx_lab::{RunResult, Testbed};
use rfx_sim::EnvKind;

use crate::simulator::Env;
use rfx_core::model::AnyModel;

use crate::model::Model;
use crate::system::{PySystem, Raised};
use crate::task::{self, PyTask};
use crate::{conv, errors, settings};

/// A finished run: the metrics and settings as JSON, the log's path and the fitted model.
#[pyclass(module = "rfx._rfx", name = "Run")]
pub struct Run {
    #[pyo3(get)]
    env: String,
    #[pyo3(get)]
    metrics_json: String,
    #[pyo3(get)]
    config_json: String,
    #[pyo3(get)]
    seconds: f64,
    #[pyo3(get)]
    log: Option<PathBuf>,
    #[pyo3(get)]
    log_seconds: f64,
    /// `[(set, max, mean)]` of `Σ_j σ_ep,j` before any data.
    #[pyo3(get)]
    before_any_data: Vec<(String, f64, f64)>,
    model: AnyModel,
    data: rfx_core::Dataset,
}

impl Run {
    fn from_result(r: &RunResult) -> PyResult<Self> {
        Ok(Run {
            env: r.env.clone(),
            metrics_json: settings::to_json("metrics", &r.episodes)?,
            config_json: settings::to_json("config", &r.config)?,
            seconds: r.seconds,
            log: r.log.clone(),
            log_seconds: r.log_seconds,
            before_any_data: r.before_any_data.clone(),
            model: r.model.clone(),
            data: r.data.clone(),
        })
    }
}

#[pymethods]
impl Run {
    /// The model as fitted after the last episode.
    fn model(&self) -> Model {
        Model {
            inner: self.model.clone(),
        }
    }

    /// The transitions collected: `(inputs (n × (d_s + d_a)), targets Δs (n × d_s))`.
    fn data<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let d = &self.data;
        Ok((
            conv::to_array(py, d.inputs().to_vec(), d.len(), d.input_dim())?,
            conv::to_array(py, d.targets().to_vec(), d.len(), d.observation_dim())?,
        ))
    }
}

/// Settings layers as Python passes them: `(source, format, text)`, see
/// [`settings::layers`].
type Layers = Vec<(String, String, String)>;

/// The explorer settings: the preset of `env` (a built-in name, or `None` for a foreign
/// system with time step `dt` and episodes of `episode_steps`) with `layers` merged over it.
#[pyfunction]
#[pyo3(signature = (env = Some("pendulum"), layers = Vec::new(), dt = 1.0, episode_steps = None))]
pub fn explorer_config(
    env: Option<&str>,
    layers: Layers,
    dt: f64,
    episode_steps: Option<usize>,
) -> PyResult<String> {
    let config = match env {
        Some(name) => builtin_config(name.parse().map_err(errors::core)?, layers)?,
        None => config_for(preset::foreign(dt, episode_steps, 0), layers)?,
    };
    settings::to_json("explorer config", &config)
}

/// A built-in system's settings: the preset the layers name (`preset = "fast"`), or the
/// default one, with the layers over it.
fn builtin_config(env: EnvKind, layers: Layers) -> PyResult<CheckedExplorerConfig> {
    preset::explorer_settings(env, settings::layers(layers)?).map_err(errors::lab)
}

fn config_for(base: ExplorerConfig, layers: Layers) -> PyResult<CheckedExplorerConfig> {
    rfx_lab::settings::explorer(&base, settings::layers(layers)?).map_err(errors::lab)
}

/// Explores a built-in system (`env`, configured as an `rfx._rfx.Env`).
#[pyfunction]
#[pyo3(signature = (env, layers = Vec::new(), log = None, progress = true))]
pub fn explore_builtin(
    py: Python<'_>,
    env: &Env,
    layers: Layers,
    log: Option<PathBuf>,
    progress: bool,
) -> PyResult<Run> {
    let config = builtin_config(env.kind, layers)?;
    let testbed = Testbed::configured(&env.config, config.seed).map_err(errors::lab)?;
    run(py, testbed, config, log, progress, Raised::default())
}

/// Explores a Python environment with Gymnasium's `reset`/`step`. Its spaces come as bounds;
/// `eval_inputs` (`n × (d_s + d_a)`), when given, is the set the uncertainty is measured on,
/// and `eval_targets` (`n × d_s`), when given, its true `Δs`, which the model's error and the
/// coverage of its calibrated interval are measured against.
/// Its settings start from the foreign-system preset at `dt` with episodes of
/// `episode_steps` (the environment's step limit, when it has one). `tasks` are the zero-shot
/// tasks, `(name, reward, system_reward, env)`: `reward(observations, actions)` is planned on
/// the model and `env`, a separate instance, is the true system it runs on; the return is the
/// environment's own reward when `system_reward`, else the function's.
#[pyfunction]
#[pyo3(signature = (env, name, observation_bounds, action_bounds, dt, layers = Vec::new(), eval_inputs = None, eval_targets = None, log = None, progress = true, episode_steps = None, tasks = Vec::new()))]
#[allow(clippy::too_many_arguments)] // mirrors the Python keyword arguments
pub fn explore_python(
    py: Python<'_>,
    env: Py<PyAny>,
    name: String,
    observation_bounds: (Vec<f64>, Vec<f64>),
    action_bounds: (Vec<f64>, Vec<f64>),
    dt: f64,
    layers: Layers,
    eval_inputs: Option<&Bound<'_, PyAny>>,
    eval_targets: Option<&Bound<'_, PyAny>>,
    log: Option<PathBuf>,
    progress: bool,
    episode_steps: Option<usize>,
    tasks: Vec<PyTaskSpec>,
) -> PyResult<Run> {
    let config = config_for(preset::foreign(dt, episode_steps, 0), layers)?;
    let observation =
        Bounds::new(observation_bounds.0, observation_bounds.1).map_err(errors::core)?;
    let action = Bounds::new(action_bounds.0, action_bounds.1).map_err(errors::core)?;
    if action
        .low()
        .iter()
        .chain(action.high())
        .any(|v| !v.is_finite())
    {
        return Err(errors::core(rfx_core::Error::invalid(
            "action space",
            format!("{:?} to {:?}", action.low(), action.high()),
            "a bounded Box (finite low and high)",
        )));
    }
    let width = observation.dim() + action.dim();
    let sets = match (eval_inputs, eval_targets) {
        (Some(x), y) => {
            let m = conv::matrix(x, "eval_inputs", Some(width))?;
            // The true Δs of each point: the model's error is measured against them.
            let targets = match y {
                Some(y) => Some(
                    conv::matrix_paired(
                        y,
                        "eval_targets",
                        m.rows,
                        observation.dim(),
                        "eval_inputs",
                    )?
                    .values()?
                    .to_vec(),
                ),
                None => None,
            };
            vec![EvaluationSet {
                name: "eval".into(),
                inputs: m.values()?.to_vec(),
                targets,
            }]
        }
        (None, Some(_)) => {
            return Err(PyValueError::new_err(
                "eval_targets: given without eval_inputs; pass the points (n × (d_obs + d_act)) \
                 whose true Δs (n × d_obs) it holds",
            ));
        }
        (None, None) => Vec::new(),
    };
    let raised = Raised::default();
    let zero_shot = zero_shot_tasks(tasks, &name, (&observation, &action), dt, &sets, &raised)?;
    let system = PySystem::new(env, name.clone(), observation, action, dt, raised.clone());
    let testbed = Testbed {
        name,
        system: Box::new(system) as Box<dyn System>,
        sets,
        zero_shot,
        sigma_map: None,
    };
    run(py, testbed, config, log, progress, raised)
}

/// A task as Python hands it over: `(name, reward, system_reward, env)`.
type PyTaskSpec = (String, Py<PyAny>, bool, Py<PyAny>);

/// The zero-shot tasks of a Python environment, each on its own instance, every function
/// called once on the first rows of the evaluation set (or the boxes' midpoint) so that a
/// wrong one fails before the run starts.
fn zero_shot_tasks(
    tasks: Vec<PyTaskSpec>,
    name: &str,
    (observation, action): (&Bounds, &Bounds),
    dt: f64,
    sets: &[EvaluationSet],
    raised: &Raised,
) -> PyResult<Vec<ZeroShot>> {
    let dims = (observation.dim(), action.dim());
    let width = dims.0 + dims.1;
    let probe_rows = match sets.first() {
        Some(set) if set.inputs.len() >= width => {
            set.inputs[..width * (set.inputs.len() / width).min(2)].to_vec()
        }
        _ => observation
            .low()
            .iter()
            .zip(observation.high())
            .chain(action.low().iter().zip(action.high()))
            .map(|(lo, hi)| match (lo.is_finite(), hi.is_finite()) {
                (true, true) => 0.5 * (lo + hi),
                (true, false) => *lo,
                (false, true) => *hi,
                (false, false) => 0.0,
            })
            .collect(),
    };
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::with_capacity(tasks.len());
    for (task_name, reward, system_reward, task_env) in tasks {
        if !seen.insert(task_name.clone()) {
            return Err(errors::core(rfx_core::Error::invalid(
                "tasks",
                format!("two tasks named '{task_name}'"),
                "one name per task (results and logs are keyed by it)",
            )));
        }
        let task = PyTask::new(
            task_name.clone(),
            reward,
            dims,
            system_reward,
            raised.clone(),
        );
        if let Err(e) = task::probe(&task, &probe_rows) {
            return Err(raised.take().unwrap_or_else(|| errors::core(e)));
        }
        let system = PySystem::new(
            task_env,
            format!("{name} ({task_name})"),
            observation.clone(),
            action.clone(),
            dt,
            raised.clone(),
        );
        out.push(ZeroShot {
            task: Box::new(task),
            system: Box::new(system),
        });
    }
    Ok(out)
}

fn run(
    py: Python<'_>,
    testbed: Testbed,
    config: CheckedExplorerConfig,
    log: Option<PathBuf>,
    progress: bool,
    raised: Raised,
) -> PyResult<Run> {
    let interrupt = raised.clone();
    let outcome: rfx_lab::Result<RunResult> = py.detach(|| {
        rfx_lab::run_testbed(
            testbed,
            config,
            log.map(rfx_lab::LogTarget::file).as_ref(),
            |event| {
                // One line per episode on stderr: a terminal's progress bar is the CLI's.
                if progress && let Event::Episode(m) = event {
                    eprintln!("{}", rfx_lab::report::episode_line(m));
                }
                // Ctrl-C lands between steps: the run stops and its log keeps what was done.
                interrupt.check_signals()
            },
        )
    });
    // A run that stopped after finishing episodes hands them to Python on the exception (as
    // `run`), whether it raised the engine's error or an exception of the caller's own.
    let partial = match &outcome {
        Err(rfx_lab::Error::Stopped { result, .. }) => Some(Run::from_result(result)?),
        _ => None,
    };
    let error = match (raised.take(), outcome) {
        (Some(original), _) => original,
        (None, Ok(r)) => return Run::from_result(&r),
        (None, Err(e)) => errors::lab(e),
    };
    if let Some(run) = partial {
        error.value(py).setattr("run", Py::new(py, run)?)?;
    }
    Err(error)
}
