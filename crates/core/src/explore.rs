//! The exploration loop: episodes of model-predictive control on a system, refitting and
//! recalibrating the model after each, and measuring what was learned.
//!
//! The reward-free strategies plan the information gain. `hucrl`, the baseline that explores
//! for one task, plans the reward of the zero-shot task named by
//! [`ExplorerConfig::exploration_task`], optimistically over η, and is then judged zero-shot
//! on every task like the others.
//!
//! Episode 0 collects data with uniform random actions for every strategy (there is no model
//! to plan with yet), so runs with the same seed share it. After each episode:
//! - every `holdout_every`-th transition goes to a held-out set, the rest to the training set;
//! - the model is refitted on the training set and its epistemic std calibrated on the
//!   held-out set, against the residuals alone (a learned aleatoric std would absorb them);
//! - the epistemic uncertainty is measured on each evaluation set: `Σ_j σ_ep,j` per point, its
//!   maximum and mean (uncalibrated, in the units of `Δs`);
//! - each zero-shot task is solved with the model alone (MPC with the task's reward on the mean
//!   model, or max-min over η: [`ZeroShotPlanner`]) on a fresh copy of the true system, and its
//!   return is recorded.

use std::time::Instant;

use rayon::prelude::*;

use crate::accuracy::SetError;
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::memory::{Footprint, Need};
use crate::model::calibrate::{CalibrationConfig, calibrate};
use crate::model::{AnyModel, Model, Prediction, Samples};
use crate::plan::{Decision, Mpc, MpcConfig, Objective, PessimisticMpc, SafetyFilter, Strategy};
use crate::seed;
use crate::system::System;
use crate::task::Task;
use crate::value_check::{ValueCheck, window_returns};

use crate::model::ModelSpec;

crate::name_enum! {
    /// How zero-shot tasks are planned.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub enum ZeroShotPlanner as "zero-shot planner" {
        /// On the mean model (what the reference does).
        #[default]
        Mean => "mean",
        /// Max over actions of min over η ∈ [−1, 1]^{d_s} of the return under the calibrated
        /// confidence set (the policy the theory guarantees), by alternating iCEM, 2 rounds.
        Pessimistic => "pessimistic",
    }
}

/// Points `(s, a)` where the model's uncertainty is measured, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct EvaluationSet {
    /// A short name (`"reference"`, `"wide"`).
    pub name: String,
    /// `n × (observation_dim + action_dim)`.
    pub inputs: Vec<f64>,
    /// The true `Δs = s' − s` of every point (`n × observation_dim`), when known: the model's
    /// error and the calibrated interval's coverage are then measured on the set too
    /// ([`EpisodeMetrics::model_error`]).
    pub targets: Option<Vec<f64>>,
}

/// A grid over two state coordinates where a picture of the uncertainty is drawn (the run
/// log's `/sigma_map`): `Σ_j σ_ep,j` at every `(x, y)`, the other inputs fixed, and, when the
/// grid's true transitions are known, the model's error `Σ_j |μ_j − Δs_j|` beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct SigmaMap {
    /// The horizontal coordinate's name (`"theta"`).
    pub x_name: String,
    /// The vertical coordinate's name (`"theta_dot"`).
    pub y_name: String,
    /// Horizontal grid values.
    pub x: Vec<f64>,
    /// Vertical grid values.
    pub y: Vec<f64>,
    /// Model inputs, row-major, `y` outer and `x` inner: `x.len() · y.len()` rows.
    pub inputs: Vec<f64>,
    /// The true `Δs` of every row of `inputs` (`rows × observation_dim`), when known.
    pub targets: Option<Vec<f64>>,
}

/// A downstream task and the true system it is solved on.
pub struct ZeroShot {
    /// The task whose reward is planned for.
    pub task: Box<dyn Task>,
    /// A fresh system in the task's start configuration.
    pub system: Box<dyn System>,
}

/// Explorer settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ExplorerConfig {
    /// Exploration episodes, including the random episode 0.
    pub episodes: usize,
    /// Steps per episode.
    pub steps: usize,
    /// The exploration strategy.
    pub strategy: Strategy,
    /// The zero-shot task (by name) whose reward a task-planning strategy (`hucrl`) explores
    /// on; `None` for the reward-free strategies, which need none.
    pub exploration_task: Option<String>,
    /// The model.
    pub model: ModelSpec,
    /// Planner settings during exploration.
    pub mpc: MpcConfig,
    /// Planner settings for the zero-shot tasks.
    pub zero_shot_mpc: MpcConfig,
    /// Steps of each zero-shot episode.
    pub zero_shot_steps: usize,
    /// How the zero-shot tasks are planned.
    pub zero_shot_planner: ZeroShotPlanner,
    /// Solve the zero-shot tasks after every `zero_shot_every`-th episode and after the last
    /// (0: never).
    pub zero_shot_every: usize,
    /// Calibration settings.
    pub calibration: CalibrationConfig,
    /// Every `holdout_every`-th transition is held out for calibration (0: none; α stays 1).
    pub holdout_every: usize,
    /// The run's seed.
    pub seed: u64,
}

impl Default for ExplorerConfig {
    fn default() -> Self {
        ExplorerConfig {
            episodes: 10,
            steps: 200,
            strategy: Strategy::Opax,
            exploration_task: None,
            model: ModelSpec::default(),
            mpc: MpcConfig::default(),
            zero_shot_mpc: MpcConfig::default(),
            zero_shot_steps: 200,
            zero_shot_planner: ZeroShotPlanner::Mean,
            zero_shot_every: 1,
            calibration: CalibrationConfig::default(),
            holdout_every: 5,
            seed: 0,
        }
    }
}

impl ExplorerConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if self.episodes == 0 {
            return Err(Error::invalid("episodes", 0, "at least 1"));
        }
        if self.steps == 0 {
            return Err(Error::invalid("steps", 0, "at least 1"));
        }
        // Which names exist is the system's business: `Explorer::new` resolves the name.
        match (&self.exploration_task, self.strategy.plans_task()) {
            (None, true) => {
                return Err(Error::invalid(
                    "exploration_task",
                    "none",
                    format!(
                        "the name of one of the system's zero-shot tasks, whose reward {} \
                         explores on",
                        self.strategy
                    ),
                ));
            }
            (Some(task), false) => {
                return Err(Error::invalid(
                    "exploration_task",
                    format!("'{task}' with strategy {}", self.strategy),
                    format!(
                        "none: {} is reward-free; only {} plans a task",
                        self.strategy,
                        task_strategies()
                    ),
                ));
            }
            _ => {}
        }
        // 1 would hold out every transition and leave the model nothing to train on.
        if self.holdout_every == 1 {
            return Err(Error::invalid(
                "holdout_every",
                1,
                "0 (hold nothing out) or at least 2 (every N-th transition held out for calibration)",
            ));
        }
        self.model.validate().map_err(|e| e.within("model"))?;
        self.mpc.validate().map_err(|e| e.within("mpc"))?;
        self.zero_shot_mpc
            .validate()
            .map_err(|e| e.within("zero_shot_mpc"))?;
        self.calibration
            .validate()
            .map_err(|e| e.within("calibration"))?;
        // The smallest system (one observation, one action, no evaluation sets or tasks):
        // sizes no system could run on this machine are refused with the settings.
        self.footprint(1, 1, 0, 0).check()?;
        Ok(())
    }

    /// The index in `tasks` (the zero-shot tasks' names, in order) of the exploration task;
    /// `None` when the strategy needs none. An unknown name is an error listing the valid ones.
    pub fn exploration_task_index(&self, tasks: &[&str]) -> Result<Option<usize>> {
        let Some(name) = &self.exploration_task else {
            return Ok(None);
        };
        match tasks.iter().position(|t| t == name) {
            Some(k) => Ok(Some(k)),
            None if tasks.is_empty() => Err(Error::invalid(
                "exploration_task",
                format!("'{name}'"),
                "a zero-shot task of the system; this one has none",
            )),
            None => Err(Error::invalid(
                "exploration_task",
                format!("'{name}'"),
                format!("one of the system's zero-shot tasks: {}", tasks.join(", ")),
            )),
        }
    }

    /// A lower bound of the memory a run holds on a system with `ds` observations and `da`
    /// actions, `evaluation_rows` rows in its largest evaluation set and `tasks` zero-shot
    /// tasks, assuming every episode runs all its steps: the transitions and per-episode
    /// metrics, the model fitted on the training rows, the prediction on an evaluation set,
    /// and the larger of the exploration and zero-shot planners with their rollout buffers.
    pub fn footprint(
        &self,
        ds: usize,
        da: usize,
        evaluation_rows: usize,
        tasks: usize,
    ) -> Footprint {
        let mut f = Footprint::default();
        f.add(Need::count(
            "episodes × steps",
            &[self.episodes, self.steps],
            "transitions",
            (2 * ds + da) * 8,
        ));
        f.add(Need::count(
            "episodes",
            &[self.episodes],
            "episode records",
            std::mem::size_of::<EpisodeMetrics>(),
        ));
        let held = match self.holdout_every {
            0 => 0,
            h => self.steps / h,
        };
        match self.episodes.checked_mul(self.steps - held) {
            Some(rows) => {
                f.extend(self.model.footprint(rows, ds + da, ds));
            }
            None => {
                f.add(Need::count(
                    "training rows: episodes × steps",
                    &[self.episodes, self.steps - held],
                    "rows",
                    1,
                ));
            }
        }
        f.add(Need::count(
            "evaluation set rows",
            &[evaluation_rows],
            "predictions",
            3 * ds * 8,
        ));
        let members = self.model.members();
        // Episode 0 builds the planner too (random actions, iCEM unused but allocated).
        let planned = self.episodes > 1 && self.strategy != Strategy::Random;
        let explore = planner_footprint(&self.mpc, self.strategy, ds, da, members, planned);
        let zero_shot = if tasks > 0 && self.zero_shot_every > 0 {
            let strategy = match self.zero_shot_planner {
                ZeroShotPlanner::Mean => Strategy::Mean,
                ZeroShotPlanner::Pessimistic => Strategy::Opax,
            };
            planner_footprint(&self.zero_shot_mpc, strategy, ds, da, members, true)
        } else {
            Footprint::default()
        };
        // The two planners never run at once.
        let larger = |p: &Footprint| p.total().map_or(u128::MAX, u128::from);
        f.extend(if larger(&zero_shot) > larger(&explore) {
            zero_shot
        } else {
            explore
        });
        if let (true, Some(filter)) = (
            self.episodes > 1,
            self.mpc.safety.as_ref().and_then(|s| s.filter.as_ref()),
        ) {
            f.add(Need::count(
                "safety filter horizon × observations × inputs",
                &[filter.horizon, ds, ds + da],
                "Jacobian entries",
                8,
            ));
        }
        f
    }
}

/// The strategies that plan a task, as a list for messages.
fn task_strategies() -> String {
    let names: Vec<&str> = Strategy::ALL
        .iter()
        .filter(|s| s.plans_task())
        .map(|s| s.name())
        .collect();
    names.join(", ")
}

/// A lower bound of one planner's memory: its iCEM (over actions, and η for the optimistic
/// strategies) and, when it plans (`rollouts`), the buffers of a population's rollouts.
fn planner_footprint(
    mpc: &MpcConfig,
    strategy: Strategy,
    ds: usize,
    da: usize,
    members: usize,
    rollouts: bool,
) -> Footprint {
    let dim = da + if strategy.optimises_eta() { ds } else { 0 };
    let mut f = mpc.icem.footprint(dim);
    if !rollouts {
        return f;
    }
    // States, inputs, actions, the prediction's three arrays, the safety widths, scores.
    let row = (ds + (ds + da) + da + 3 * ds + ds + 2) * 8;
    f.add(Need::count(
        "mpc icem population × particles",
        &[mpc.icem.population, mpc.particles],
        "rollout rows",
        row,
    ));
    if strategy == Strategy::Pets {
        f.add(Need::count(
            "pets members × icem population × particles",
            &[members, mpc.icem.population, mpc.particles],
            "member predictions",
            2 * ds * 8,
        ));
    }
    f
}

/// What one episode taught, recorded after its refit.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeMetrics {
    /// Episode index (0: the random episode).
    pub episode: usize,
    /// Training transitions after this episode.
    pub train_size: usize,
    /// Held-out transitions after this episode.
    pub holdout_size: usize,
    /// The fit's loss.
    pub fit_loss: f64,
    /// Calibration scale per output dimension.
    pub alpha: Vec<f64>,
    /// Coverage of the calibrated intervals at the configured level on the held-out set.
    pub coverage: Vec<f64>,
    /// Per evaluation set: (name, max Σ_j σ_ep, mean Σ_j σ_ep).
    pub uncertainty: Vec<(String, f64, f64)>,
    /// The same in the reference's units: `Σ_j σ_ep,j / std_j`, where `std_j` is the standard
    /// deviation of output `j` over the training targets (as the reference's output
    /// normaliser scales them). Empty for logs written before rfx measured it.
    #[serde(default)]
    pub uncertainty_normalized: Vec<(String, f64, f64)>,
    /// `std_j` of the training targets per output, the scale of `uncertainty_normalized`.
    #[serde(default)]
    pub target_std: Vec<f64>,
    /// Per evaluation set with true transitions, then per zero-shot task evaluated this
    /// episode (on the transitions its controller visited, `set` named after the task): the
    /// model's error against the truth and the coverage of its calibrated interval at the
    /// exploration's β. Empty for logs written before rfx measured it.
    #[serde(default)]
    pub model_error: Vec<SetError>,
    /// Per zero-shot task: (name, return); empty when not evaluated this episode.
    pub zero_shot: Vec<(String, f64)>,
    /// Sum of the information-gain reward over the episode's real steps.
    pub information_gain: f64,
    /// Real steps whose observation broke a constraint of `mpc.safety` (`None` without one).
    #[serde(default)]
    pub violations: Option<usize>,
    /// Steps whose action the safety filter changed (`None` without a filter, and in the
    /// random first episode, which has no model to filter with).
    pub interventions: Option<usize>,
    /// Seconds planning the episode's actions.
    pub plan_seconds: f64,
    /// Seconds fitting and calibrating.
    pub fit_seconds: f64,
    /// Seconds of the zero-shot evaluation.
    pub zero_shot_seconds: f64,
    /// Seconds measuring σ and the error against the truth on the evaluation sets (absent,
    /// 0, in logs written before rfx measured it).
    #[serde(default)]
    pub evaluation_seconds: f64,
    /// Seconds in the run's event handler during the episode: logging and progress display.
    #[serde(default)]
    pub event_seconds: f64,
    /// Wall-clock seconds of the whole episode; what the parts above leave is the system's
    /// own steps and the per-step bookkeeping (data, information gain, task rewards).
    #[serde(default)]
    pub seconds: f64,
}

impl EpisodeMetrics {
    /// Max `Σ_j σ_ep,j` on the evaluation set `set`.
    pub fn max_sigma(&self, set: &str) -> Option<f64> {
        self.uncertainty.iter().find(|u| u.0 == set).map(|u| u.1)
    }

    /// Mean error against the truth on `set`: an evaluation set with true transitions, or a
    /// zero-shot task's visited states (named after the task).
    pub fn mean_error(&self, set: &str) -> Option<f64> {
        self.model_error
            .iter()
            .find(|e| e.set == set)
            .map(|e| e.mean)
    }

    /// The true return of zero-shot task `task`, when it was evaluated this episode.
    pub fn zero_shot_return(&self, task: &str) -> Option<f64> {
        self.zero_shot.iter().find(|z| z.0 == task).map(|z| z.1)
    }
}

/// Something the explorer did, for progress displays and logs.
pub enum Event<'a> {
    /// One real step.
    Step {
        /// Episode index.
        episode: usize,
        /// Step index.
        step: usize,
        /// Simulated seconds since the start of the run, after this step.
        time: f64,
        /// Observation before the step.
        observation: &'a [f64],
        /// The decision taken.
        decision: &'a Decision,
        /// Observation after the step.
        next: &'a [f64],
        /// Whether the episode ended on its own with this step.
        terminated: bool,
        /// The model's prediction of `Δs` at (observation, action), one row, from the model
        /// the step was planned with; `None` before the first fit.
        prediction: Option<&'a Prediction>,
        /// The information-gain reward at the visited point (`None` before the first fit).
        information_gain: Option<f64>,
        /// Each zero-shot task's reward for this step, in [`Explorer::task_names`] order.
        rewards: &'a [f64],
        /// The system's bodies after the step ([`System::bodies`]), for pictures.
        bodies: &'a [crate::system::Body],
    },
    /// The model was refitted and recalibrated after an episode (before its evaluation).
    Fitted {
        /// Episode index.
        episode: usize,
        /// The model.
        model: &'a dyn Model,
    },
    /// An episode's metrics.
    Episode(&'a EpisodeMetrics),
}

/// The exploration loop. See the module docs.
pub struct Explorer {
    config: ExplorerConfig,
    system: Box<dyn System>,
    sets: Vec<EvaluationSet>,
    zero_shot: Vec<ZeroShot>,
    /// The index in `zero_shot` of the task a task-planning strategy explores on.
    exploration_task: Option<usize>,
    model: AnyModel,
    train: Dataset,
    holdout: Dataset,
    alpha: Vec<f64>,
    fitted: bool,
    /// Real steps taken, for the simulated clock.
    steps_taken: u64,
}

impl Explorer {
    /// An explorer of `system`; the configuration and the evaluation sets are checked here.
    pub fn new(
        config: ExplorerConfig,
        system: Box<dyn System>,
        sets: Vec<EvaluationSet>,
        zero_shot: Vec<ZeroShot>,
    ) -> Result<Self> {
        config.validate()?;
        let (ds, da) = (system.observation_dim(), system.action_dim());
        if let Some(safety) = &config.mpc.safety {
            safety.validate(Some(ds))?;
        }
        for set in &sets {
            if set.inputs.is_empty() || !set.inputs.len().is_multiple_of(ds + da) {
                return Err(Error::invalid(
                    "evaluation set",
                    format!("'{}' with {} values", set.name, set.inputs.len()),
                    format!(
                        "a non-empty multiple of observation + action dim = {}",
                        ds + da
                    ),
                ));
            }
            if let Some(targets) = &set.targets {
                let n = set.inputs.len() / (ds + da);
                if targets.len() != n * ds {
                    return Err(Error::invalid(
                        "evaluation set targets",
                        format!("'{}' with {} values", set.name, targets.len()),
                        format!("the true Δs of its {n} points: {n} × {ds} = {}", n * ds),
                    ));
                }
                crate::error::check_all_finite("evaluation set targets", targets)?;
            }
        }
        for z in &zero_shot {
            if z.task.observation_dim() != ds || z.system.observation_dim() != ds {
                return Err(Error::Dimension {
                    what: "zero-shot task/system observation",
                    expected: ds,
                    got: z.task.observation_dim(),
                });
            }
        }
        let names: Vec<&str> = zero_shot.iter().map(|z| z.task.name()).collect();
        let exploration_task = config.exploration_task_index(&names)?;
        let rows = sets
            .iter()
            .map(|s| s.inputs.len() / (ds + da))
            .max()
            .unwrap_or(0);
        config.footprint(ds, da, rows, zero_shot.len()).check()?;
        let model = config.model.build()?;
        Ok(Explorer {
            train: Dataset::new(ds, da)?,
            holdout: Dataset::new(ds, da)?,
            alpha: vec![1.0; ds],
            fitted: false,
            steps_taken: 0,
            config,
            system,
            sets,
            zero_shot,
            exploration_task,
            model,
        })
    }

    /// The zero-shot tasks' names, in the order of [`Event::Step`]'s rewards.
    pub fn task_names(&self) -> Vec<String> {
        self.zero_shot
            .iter()
            .map(|z| z.task.name().to_string())
            .collect()
    }

    /// The system explored.
    pub fn system(&self) -> &dyn System {
        self.system.as_ref()
    }

    /// The model as last fitted, as its concrete type behind `dyn Model` (so it can be
    /// downcast); [`Explorer::any_model`] gives it as an [`AnyModel`].
    pub fn model(&self) -> &dyn Model {
        self.model.as_model()
    }

    /// The model as last fitted, taking it out of the finished explorer.
    pub fn into_model(self) -> Box<dyn Model> {
        self.model.into_boxed()
    }

    /// The model as last fitted, as the built-in family it is (to save or pickle it).
    pub fn any_model(&self) -> &AnyModel {
        &self.model
    }

    /// The model as last fitted, as the built-in family it is, taking it out of the finished
    /// explorer.
    pub fn into_any_model(self) -> AnyModel {
        self.model
    }

    /// The training transitions.
    pub fn dataset(&self) -> &Dataset {
        &self.train
    }

    /// The calibration scale per dimension.
    pub fn alpha(&self) -> &[f64] {
        &self.alpha
    }

    /// Runs every episode, reporting each step and episode to `on_event`; an error from
    /// `on_event` (a log that cannot be written, an interrupt) stops the run and is returned.
    /// On error, the data and model collected so far stay in the explorer.
    pub fn run(
        &mut self,
        mut on_event: impl FnMut(Event<'_>) -> Result<()>,
    ) -> Result<Vec<EpisodeMetrics>> {
        let mut all = Vec::with_capacity(self.config.episodes);
        for episode in 0..self.config.episodes {
            let metrics = self.episode(episode, &mut on_event)?;
            on_event(Event::Episode(&metrics))?;
            all.push(metrics);
        }
        Ok(all)
    }

    /// The settings.
    pub fn config(&self) -> &ExplorerConfig {
        &self.config
    }

    /// The evaluation sets' names.
    pub fn set_names(&self) -> Vec<String> {
        self.sets.iter().map(|s| s.name.clone()).collect()
    }

    fn episode(
        &mut self,
        episode: usize,
        on_event: &mut impl FnMut(Event<'_>) -> Result<()>,
    ) -> Result<EpisodeMetrics> {
        let episode_start = Instant::now();
        let mut event_seconds = 0.0;
        let c = &self.config;
        let strategy = if self.fitted {
            c.strategy
        } else {
            Strategy::Random
        };
        let ep_seed = seed::derive(c.seed, 1000 + episode as u64);
        let mut mpc = Mpc::new(
            strategy,
            c.mpc.clone(),
            self.system.observation_dim(),
            self.system.action_bounds(),
            ep_seed,
        )?;
        let mut obs = self.system.reset(ep_seed)?;
        self.train.start_episode();
        self.holdout.start_episode();
        let mut plan_seconds = 0.0;
        let mut information_gain = 0.0;
        let mut prediction = Prediction::default();
        let mut visited = Prediction::default();
        let mut input = Vec::new();
        let mut rewards = vec![0.0; self.zero_shot.len()];
        let mut violations = c.mpc.safety.as_ref().map(|_| 0);
        // The filter needs a model: the random first episode runs unfiltered.
        let mut filter = match c.mpc.safety.as_ref().and_then(|s| s.filter.as_ref()) {
            Some(f) if self.fitted => Some(SafetyFilter::new(f.clone())?),
            _ => None,
        };
        let mut interventions = filter.as_ref().map(|_| 0);
        let dt = self.system.dt();
        let bounds = self.system.action_bounds();
        // H-UCRL plans its task's reward (optimistic over η); the others the information gain.
        let objective = match self.exploration_task {
            Some(k) => Objective::Task(self.zero_shot[k].task.as_ref()),
            None => Objective::InformationGain,
        };
        for step in 0..c.steps {
            let mut decision = mpc.act(self.model.as_model(), &self.alpha, &obs, objective)?;
            if let (Some(f), Some(safety), Some(count)) =
                (filter.as_mut(), &c.mpc.safety, interventions.as_mut())
            {
                let start = Instant::now();
                let out = f.project(
                    self.model.as_model(),
                    &self.alpha,
                    &obs,
                    &decision.action,
                    &safety.constraints,
                    safety.beta,
                    &bounds,
                )?;
                if out.intervened {
                    *count += 1;
                    decision.action = out.action;
                }
                decision.seconds += start.elapsed().as_secs_f64();
            }
            plan_seconds += decision.seconds;
            let mut gain = None;
            if self.fitted {
                input.clear();
                input.extend_from_slice(&obs);
                input.extend_from_slice(&decision.action);
                self.model.predict_into(&input, &mut visited)?;
                let g = crate::plan::information_gain(&visited, 0, c.mpc.noise_floor);
                information_gain += g;
                gain = Some(g);
            }
            for (r, z) in rewards.iter_mut().zip(&self.zero_shot) {
                *r = z.task.reward(&obs, &decision.action)?;
            }
            let next = self.system.step(&decision.action)?;
            self.steps_taken += 1;
            if let (Some(safety), Some(count)) = (&c.mpc.safety, violations.as_mut())
                && safety.violated(&next.observation)
            {
                *count += 1;
            }
            let held_out = c.holdout_every > 0 && (step + 1).is_multiple_of(c.holdout_every);
            let target = if held_out {
                &mut self.holdout
            } else {
                &mut self.train
            };
            target.push(&obs, &decision.action, &next.observation)?;
            let event_start = Instant::now();
            on_event(Event::Step {
                episode,
                step,
                time: self.steps_taken as f64 * dt,
                observation: &obs,
                decision: &decision,
                next: &next.observation,
                terminated: next.terminated,
                prediction: self.fitted.then_some(&visited),
                information_gain: gain,
                rewards: &rewards,
                bodies: &self.system.bodies(&next.observation),
            })?;
            event_seconds += event_start.elapsed().as_secs_f64();
            obs = next.observation;
            if next.terminated {
                break;
            }
        }

        let fit_start = Instant::now();
        let report = self.model.fit(Samples::from_dataset(&self.train)?)?;
        self.fitted = true;
        let mut coverage = Vec::new();
        if self.holdout.len() >= 2 {
            // The scale must make `|f* − μ| ≤ α σ_ep` hold (REFERENCE §1): calibrate the
            // epistemic std alone against held-out residuals. A learned aleatoric std would
            // otherwise absorb the residuals and drive α to its lower bound, switching
            // optimism off; observation noise in the residuals only makes α conservative.
            let mut p = self.model.predict(self.holdout.inputs())?;
            p.aleatoric_std.fill(0.0);
            let cal = calibrate(&p, self.holdout.targets(), &c.calibration)?;
            coverage = cal.coverage_after.clone();
            self.alpha = cal.alpha.clone();
        }
        let fit_seconds = fit_start.elapsed().as_secs_f64();
        let event_start = Instant::now();
        on_event(Event::Fitted {
            episode,
            model: self.model.as_model(),
        })?;
        event_seconds += event_start.elapsed().as_secs_f64();
        let evaluation_start = Instant::now();

        let mut uncertainty = Vec::new();
        let mut uncertainty_normalized = Vec::new();
        let target_std = column_std(self.train.targets(), self.train.observation_dim());
        let mut model_error = Vec::new();
        // The confidence set the optimistic planners search: μ ± β α σ_ep.
        let interval: Vec<f64> = self.alpha.iter().map(|a| c.mpc.beta * a).collect();
        for set in &self.sets {
            self.model.predict_into(&set.inputs, &mut prediction)?;
            let d = prediction.dim();
            let sums: Vec<f64> = prediction
                .epistemic_std
                .chunks_exact(d)
                .map(|r| r.iter().sum())
                .collect();
            let max = sums.iter().copied().fold(0.0, f64::max);
            let mean = sums.iter().sum::<f64>() / sums.len().max(1) as f64;
            uncertainty.push((set.name.clone(), max, mean));
            let scaled: Vec<f64> = prediction
                .epistemic_std
                .chunks_exact(d)
                .map(|r| r.iter().zip(&target_std).map(|(s, t)| s / t).sum())
                .collect();
            uncertainty_normalized.push((
                set.name.clone(),
                scaled.iter().copied().fold(0.0, f64::max),
                scaled.iter().sum::<f64>() / scaled.len().max(1) as f64,
            ));
            if let Some(targets) = &set.targets {
                model_error.push(SetError::measure(
                    &set.name,
                    &prediction,
                    targets,
                    &interval,
                )?);
            }
        }

        let evaluation_seconds = evaluation_start.elapsed().as_secs_f64();
        let zs_start = Instant::now();
        let last = episode + 1 == c.episodes;
        let due = c.zero_shot_every > 0 && (episode.is_multiple_of(c.zero_shot_every) || last);
        let mut zero_shot = Vec::new();
        if due {
            // The tasks are independent (each its own system, seed and planner, the model
            // only read), so they run side by side; each result is the same bits as alone.
            let model = self.model.as_model();
            let runs = self
                .zero_shot
                .par_iter_mut()
                .enumerate()
                .map(|(k, z)| {
                    solve_zero_shot(
                        model,
                        z,
                        c.zero_shot_planner,
                        &self.alpha,
                        &c.zero_shot_mpc,
                        c.zero_shot_steps,
                        zero_shot_seed(c.seed, k),
                    )
                })
                .collect::<Result<Vec<_>>>()?;
            for (z, run) in self.zero_shot.iter().zip(runs) {
                let name = z.task.name().to_string();
                // The states the task's controller reached, with what really followed them.
                if !run.targets.is_empty() {
                    self.model.predict_into(&run.inputs, &mut prediction)?;
                    model_error.push(SetError::measure(
                        &name,
                        &prediction,
                        &run.targets,
                        &interval,
                    )?);
                }
                zero_shot.push((name, run.value));
            }
        }
        Ok(EpisodeMetrics {
            episode,
            train_size: self.train.len(),
            holdout_size: self.holdout.len(),
            fit_loss: report.loss,
            alpha: self.alpha.clone(),
            coverage,
            uncertainty,
            uncertainty_normalized,
            target_std,
            model_error,
            zero_shot,
            information_gain,
            violations,
            interventions,
            plan_seconds,
            fit_seconds,
            zero_shot_seconds: zs_start.elapsed().as_secs_f64(),
            evaluation_seconds,
            event_seconds,
            seconds: episode_start.elapsed().as_secs_f64(),
        })
    }
}

/// The standard deviation (over rows, `1/n`) of each of the `d` columns of row-major `values`,
/// floored at `1e-12` so that a constant output does not divide by zero.
pub fn column_std(values: &[f64], d: usize) -> Vec<f64> {
    let n = values.len() / d.max(1);
    (0..d)
        .map(|j| {
            let column = values.iter().skip(j).step_by(d.max(1)).take(n);
            let mean = column.clone().sum::<f64>() / n.max(1) as f64;
            let var = column.map(|v| (v - mean) * (v - mean)).sum::<f64>() / n.max(1) as f64;
            var.sqrt().max(1e-12)
        })
        .collect()
}

/// The seed the explorer solves zero-shot task `k` with, for a run of seed `run_seed`: the same
/// for every episode, so that the returns of two episodes differ by their models alone.
pub fn zero_shot_seed(run_seed: u64, k: usize) -> u64 {
    seed::derive(run_seed, 5000 + k as u64)
}

/// A zero-shot episode on the true system.
#[derive(Debug, Clone, PartialEq)]
pub struct ZeroShotRun {
    /// The task's return.
    pub value: f64,
    /// The visited `(s, a)`, row-major (`steps × (observation_dim + action_dim)`).
    pub inputs: Vec<f64>,
    /// What followed each: the true `Δs = s' − s` (`steps × observation_dim`).
    pub targets: Vec<f64>,
    /// The task's reward at each step, `r(s_t, a_t)`; they sum to `value`.
    pub rewards: Vec<f64>,
    /// The value the planner predicted at each step for its plan over the next `horizon`
    /// steps ([`Decision::value`]: the mean model's return, or the pessimistic one).
    pub predicted: Vec<f64>,
    /// Each step's plan: `steps × horizon × action_dim` actions, row-major, from the state of
    /// that step (its first action is the one executed).
    pub plans: Vec<f64>,
    /// The planner's horizon.
    pub horizon: usize,
    /// Whether the episode ended by termination rather than by its step limit.
    pub terminated: bool,
}

impl ZeroShotRun {
    /// Each step's predicted value against the true return of the `horizon` steps that
    /// followed it in the episode ([`crate::value_check::window_returns`]: full windows only,
    /// or every step's when the episode terminated).
    pub fn window_check(&self) -> Result<ValueCheck> {
        let truth = window_returns(&self.rewards, self.horizon, self.terminated)?;
        ValueCheck::compare(&self.predicted[..truth.len()], &truth)
    }
}

/// Plans a task's reward with the learned model alone (`planner`; `scale` is the calibration
/// α used by the pessimistic planner) and runs it on the true system for `steps` steps (or
/// until the episode terminates); returns the return, the transitions visited and what the
/// planner predicted at each step.
pub fn solve_zero_shot(
    model: &dyn Model,
    z: &mut ZeroShot,
    planner: ZeroShotPlanner,
    scale: &[f64],
    config: &MpcConfig,
    steps: usize,
    seed: u64,
) -> Result<ZeroShotRun> {
    let ds = z.system.observation_dim();
    let bounds = z.system.action_bounds();
    enum Planner {
        Mean(Box<Mpc>),
        Pessimistic(Box<PessimisticMpc>),
    }
    let mut plan = match planner {
        ZeroShotPlanner::Mean => Planner::Mean(Box::new(Mpc::new(
            Strategy::Mean,
            config.clone(),
            ds,
            bounds,
            seed,
        )?)),
        ZeroShotPlanner::Pessimistic => Planner::Pessimistic(Box::new(PessimisticMpc::new(
            config.clone(),
            ds,
            bounds,
            2,
            seed,
        )?)),
    };
    let ones = vec![1.0; ds];
    let mut obs = z.system.reset(seed)?;
    let mut run = ZeroShotRun {
        value: 0.0,
        inputs: Vec::new(),
        targets: Vec::new(),
        rewards: Vec::new(),
        predicted: Vec::new(),
        plans: Vec::new(),
        horizon: config.icem.horizon,
        terminated: false,
    };
    for _ in 0..steps {
        let d = match &mut plan {
            Planner::Mean(m) => m.act(model, &ones, &obs, Objective::Task(z.task.as_ref()))?,
            Planner::Pessimistic(p) => p.act(model, scale, &obs, z.task.as_ref())?,
        };
        let reward = z.task.reward(&obs, &d.action)?;
        run.value += reward;
        run.rewards.push(reward);
        run.predicted.push(d.value);
        run.plans.extend(&d.plan);
        let next = z.system.step(&d.action)?;
        run.inputs.extend(&obs);
        run.inputs.extend(&d.action);
        run.targets
            .extend(next.observation.iter().zip(&obs).map(|(n, o)| n - o));
        obs = next.observation;
        if next.terminated {
            run.terminated = true;
            break;
        }
    }
    Ok(run)
}
