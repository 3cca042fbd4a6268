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
//! - the model is refitted on the training set and its epistemic std calibrated against
//!   out-of-sample residuals alone (a learned aleatoric std would absorb them): those of the
//!   held-out set, or, with [`CalibrationData::Forecast`], the latest episodes' transitions
//!   as the model that chose them predicted them before they joined the training set;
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
use crate::model::calibrate::calibrate;
use crate::model::{AnyModel, Model, Prediction, Samples};
use crate::plan::{Mpc, Objective, SafetyFilter, Strategy};
use crate::seed;
use crate::system::System;

mod config;
mod metrics;
mod zero_shot;

pub use self::config::{
    CalibrationData, CheckedExplorerConfig, ExplorerConfig, ExplorerSettings, ZeroShotPlanner,
};
pub use self::metrics::{EpisodeMetrics, Event};
pub use self::zero_shot::{ZeroShot, ZeroShotRun, solve_zero_shot, zero_shot_seed};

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
    /// The latest episodes' forecasts (`calibration_data = "forecast"`), oldest first.
    forecasts: std::collections::VecDeque<Forecast>,
    alpha: Vec<f64>,
    fitted: bool,
    /// Real steps taken, for the simulated clock.
    steps_taken: u64,
}

impl Explorer {
    /// An explorer of `system`; the configuration (unless it is checked already) and the
    /// evaluation sets are checked here.
    pub fn new(
        config: impl ExplorerSettings,
        system: Box<dyn System>,
        sets: Vec<EvaluationSet>,
        zero_shot: Vec<ZeroShot>,
    ) -> Result<Self> {
        let config = config.into_checked()?.into_inner();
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
        let model = config.model.for_run(config.seed).build()?;
        Ok(Explorer {
            train: Dataset::new(ds, da)?,
            holdout: Dataset::new(ds, da)?,
            forecasts: std::collections::VecDeque::new(),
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
        let steps = self.run_steps(episode, on_event)?;
        let mut event_seconds = steps.event_seconds;

        let fit_start = Instant::now();
        let (fit_loss, coverage) = self.refit()?;
        let fit_seconds = fit_start.elapsed().as_secs_f64();
        let event_start = Instant::now();
        on_event(Event::Fitted {
            episode,
            model: self.model.as_model(),
        })?;
        event_seconds += event_start.elapsed().as_secs_f64();

        let evaluation_start = Instant::now();
        let mut prediction = Prediction::default();
        // The confidence set the optimistic planners search: μ ± β α σ_ep.
        let interval: Vec<f64> = self
            .alpha
            .iter()
            .map(|a| self.config.mpc.beta * a)
            .collect();
        let mut sets = self.measure_sets(&interval, &mut prediction)?;
        let evaluation_seconds = evaluation_start.elapsed().as_secs_f64();

        let zs_start = Instant::now();
        let zero_shot =
            self.evaluate_zero_shot(episode, &interval, &mut prediction, &mut sets.model_error)?;
        Ok(EpisodeMetrics {
            episode,
            train_size: self.train.len(),
            holdout_size: self.holdout.len(),
            fit_loss,
            alpha: self.alpha.clone(),
            coverage,
            uncertainty: sets.uncertainty,
            uncertainty_normalized: sets.uncertainty_normalized,
            target_std: sets.target_std,
            model_error: sets.model_error,
            zero_shot,
            information_gain: steps.information_gain,
            violations: steps.violations,
            interventions: steps.interventions,
            plan_seconds: steps.plan_seconds,
            fit_seconds,
            zero_shot_seconds: zs_start.elapsed().as_secs_f64(),
            evaluation_seconds,
            event_seconds,
            seconds: episode_start.elapsed().as_secs_f64(),
        })
    }

    /// The episode's real steps: plan (and filter) each action, step the system, keep the
    /// transition, report it.
    fn run_steps(
        &mut self,
        episode: usize,
        on_event: &mut impl FnMut(Event<'_>) -> Result<()>,
    ) -> Result<EpisodeSteps> {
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
        let mut out = EpisodeSteps {
            plan_seconds: 0.0,
            information_gain: 0.0,
            violations: c.mpc.safety.as_ref().map(|_| 0),
            interventions: None,
            event_seconds: 0.0,
        };
        let mut visited = Prediction::default();
        let mut input = Vec::new();
        let mut rewards = vec![0.0; self.zero_shot.len()];
        // The filter needs a model: the random first episode runs unfiltered.
        let mut filter = match c.mpc.safety.as_ref().and_then(|s| s.filter.as_ref()) {
            Some(f) if self.fitted => Some(SafetyFilter::new(f.clone())?),
            _ => None,
        };
        out.interventions = filter.as_ref().map(|_| 0);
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
                (filter.as_mut(), &c.mpc.safety, out.interventions.as_mut())
            {
                let start = Instant::now();
                let projected = f.project(
                    self.model.as_model(),
                    &self.alpha,
                    &obs,
                    &decision.action,
                    &safety.constraints,
                    safety.beta,
                    &bounds,
                )?;
                if projected.intervened {
                    *count += 1;
                    decision.action = projected.action;
                }
                decision.seconds += start.elapsed().as_secs_f64();
            }
            out.plan_seconds += decision.seconds;
            let mut gain = None;
            if self.fitted {
                input.clear();
                input.extend_from_slice(&obs);
                input.extend_from_slice(&decision.action);
                self.model.predict_into(&input, &mut visited)?;
                let g = crate::plan::information_gain(&visited, 0, c.mpc.noise_floor);
                out.information_gain += g;
                gain = Some(g);
            }
            for (r, z) in rewards.iter_mut().zip(&self.zero_shot) {
                *r = z.task.reward(&obs, &decision.action)?;
            }
            let next = self.system.step(&decision.action)?;
            self.steps_taken += 1;
            if let (Some(safety), Some(count)) = (&c.mpc.safety, out.violations.as_mut())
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
            out.event_seconds += event_start.elapsed().as_secs_f64();
            obs = next.observation;
            if next.terminated {
                break;
            }
        }
        Ok(out)
    }

    /// Refits the model on the training set and recalibrates it on the held-out set; the fit's
    /// loss and the calibrated coverage (empty without two held-out transitions).
    fn refit(&mut self) -> Result<(f64, Vec<f64>)> {
        let forecast = self.config.calibration_data == CalibrationData::Forecast;
        if forecast && self.fitted {
            self.forecast_latest_episode()?;
        }
        let report = self.model.fit(Samples::from_dataset(&self.train)?)?;
        self.fitted = true;
        // The scale must make `|f* − μ| ≤ α σ_ep` hold (OpAX's well-calibration assumption):
        // calibrate the epistemic std alone against out-of-sample residuals. A learned
        // aleatoric std would otherwise absorb the residuals and drive α to its lower bound,
        // switching optimism off; observation noise in the residuals only makes α
        // conservative.
        let (prediction, targets) = if forecast {
            pooled(&self.forecasts)
        } else if self.holdout.len() >= 2 {
            let mut p = self.model.predict(self.holdout.inputs())?;
            p.aleatoric_std.fill(0.0);
            (p, self.holdout.targets().to_vec())
        } else {
            (Prediction::default(), Vec::new())
        };
        let mut coverage = Vec::new();
        if prediction.rows() >= 2 {
            let cal = calibrate(&prediction, &targets, &self.config.calibration)?;
            coverage = cal.coverage_after.clone();
            self.alpha = cal.alpha.clone();
        }
        Ok((report.loss, coverage))
    }

    /// Predicts the latest episode's training transitions with the model that chose them
    /// (not yet refitted on them) and keeps the forecast, dropping the oldest past
    /// `forecast_episodes`.
    fn forecast_latest_episode(&mut self) -> Result<()> {
        let Some(rows) = self.train.episodes().last().cloned() else {
            return Ok(());
        };
        if rows.is_empty() {
            return Ok(());
        }
        let (din, ds) = (self.train.input_dim(), self.train.observation_dim());
        let mut prediction = self
            .model
            .predict(&self.train.inputs()[rows.start * din..rows.end * din])?;
        prediction.aleatoric_std.fill(0.0);
        self.forecasts.push_back(Forecast {
            prediction,
            targets: self.train.targets()[rows.start * ds..rows.end * ds].to_vec(),
        });
        while self.forecasts.len() > self.config.forecast_episodes {
            self.forecasts.pop_front();
        }
        Ok(())
    }

    /// σ on every evaluation set, in the model's units and the reference's, and the error
    /// against the truth where the set has it.
    /// `(set, max, mean)` of `Σ_j σ_ep,j` on each evaluation set before any data, in raw units
    /// as [`EpisodeMetrics::uncertainty`]: the model as initialised
    /// ([`AnyModel::predict_before_any_data`]), the point the reference's curves start from.
    pub fn before_any_data(&self) -> Result<Vec<(String, f64, f64)>> {
        let (din, dout) = (
            self.system.observation_dim() + self.system.action_dim(),
            self.system.observation_dim(),
        );
        let mut prediction = Prediction::default();
        self.sets
            .iter()
            .map(|set| {
                self.model
                    .predict_before_any_data(din, dout, &set.inputs, &mut prediction)?;
                let (max, mean) = sigma_max_mean(&prediction);
                Ok((set.name.clone(), max, mean))
            })
            .collect()
    }

    fn measure_sets(&self, interval: &[f64], prediction: &mut Prediction) -> Result<SetMeasures> {
        let mut out = SetMeasures {
            uncertainty: Vec::new(),
            uncertainty_normalized: Vec::new(),
            target_std: column_std(self.train.targets(), self.train.observation_dim()),
            model_error: Vec::new(),
        };
        for set in &self.sets {
            self.model.predict_into(&set.inputs, prediction)?;
            let d = prediction.dim();
            let (max, mean) = sigma_max_mean(prediction);
            out.uncertainty.push((set.name.clone(), max, mean));
            let scaled: Vec<f64> = prediction
                .epistemic_std
                .chunks_exact(d)
                .map(|r| r.iter().zip(&out.target_std).map(|(s, t)| s / t).sum())
                .collect();
            out.uncertainty_normalized.push((
                set.name.clone(),
                scaled.iter().copied().fold(0.0, f64::max),
                scaled.iter().sum::<f64>() / scaled.len().max(1) as f64,
            ));
            if let Some(targets) = &set.targets {
                out.model_error
                    .push(SetError::measure(&set.name, prediction, targets, interval)?);
            }
        }
        Ok(out)
    }

    /// Solves every zero-shot task when one is due after `episode`, adding the model's error on
    /// the states each task's controller visited to `model_error`; `(task, return)` per task.
    fn evaluate_zero_shot(
        &mut self,
        episode: usize,
        interval: &[f64],
        prediction: &mut Prediction,
        model_error: &mut Vec<SetError>,
    ) -> Result<Vec<(String, f64)>> {
        let c = &self.config;
        let last = episode + 1 == c.episodes;
        let due = c.zero_shot_every > 0 && (episode.is_multiple_of(c.zero_shot_every) || last);
        let mut zero_shot = Vec::new();
        if !due {
            return Ok(zero_shot);
        }
        // The tasks are independent (each its own system, seed and planner, the model only
        // read), so they run side by side; each result is the same bits as alone.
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
                self.model.predict_into(&run.inputs, prediction)?;
                model_error.push(SetError::measure(
                    &name,
                    prediction,
                    &run.targets,
                    interval,
                )?);
            }
            zero_shot.push((name, run.value));
        }
        Ok(zero_shot)
    }
}

/// One episode's transitions as the model that chose them predicted them.
struct Forecast {
    prediction: Prediction,
    targets: Vec<f64>,
}

/// The forecasts as one prediction (epistemic std only, as calibration reads it) and its
/// targets, oldest first.
fn pooled(forecasts: &std::collections::VecDeque<Forecast>) -> (Prediction, Vec<f64>) {
    let rows: usize = forecasts.iter().map(|f| f.prediction.rows()).sum();
    let dim = forecasts.front().map_or(0, |f| f.prediction.dim());
    let mut out = Prediction::zeros(rows, dim);
    let mut targets = Vec::with_capacity(rows * dim);
    let mut at = 0;
    for f in forecasts {
        let n = f.prediction.rows() * dim;
        out.mean[at..at + n].copy_from_slice(&f.prediction.mean);
        out.epistemic_std[at..at + n].copy_from_slice(&f.prediction.epistemic_std);
        targets.extend_from_slice(&f.targets);
        at += n;
    }
    (out, targets)
}

/// What an episode's real steps add up to.
struct EpisodeSteps {
    plan_seconds: f64,
    information_gain: f64,
    violations: Option<usize>,
    interventions: Option<usize>,
    event_seconds: f64,
}

/// What the evaluation sets measured after an episode's refit.
struct SetMeasures {
    uncertainty: Vec<(String, f64, f64)>,
    uncertainty_normalized: Vec<(String, f64, f64)>,
    target_std: Vec<f64>,
    model_error: Vec<SetError>,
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

/// The max and the mean over rows of `Σ_j σ_ep,j`.
fn sigma_max_mean(prediction: &Prediction) -> (f64, f64) {
    let sums: Vec<f64> = prediction
        .epistemic_std
        .chunks_exact(prediction.dim())
        .map(|r| r.iter().sum())
        .collect();
    let max = sums.iter().copied().fold(0.0, f64::max);
    let mean = sums.iter().sum::<f64>() / sums.len().max(1) as f64;
    (max, mean)
}
