//! The explorer's settings, their checks and the memory a run with them holds.

use super::metrics::EpisodeMetrics;
use crate::error::{Error, Result};
use crate::memory::{Footprint, Need};
use crate::model::ModelSpec;
use crate::model::calibrate::CalibrationConfig;
use crate::plan::{MpcConfig, Strategy};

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
    /// Every `holdout_every`-th transition is held out of training (0: none). With
    /// `calibration_data = "held-out"` these calibrate α (none: α stays 1).
    pub holdout_every: usize,
    /// The transitions the calibration scale α is fitted on.
    pub calibration_data: CalibrationData,
    /// With `calibration_data = "forecast"`: the forecasts of this many latest episodes
    /// calibrate α (older models' forecasts say little about the current one).
    pub forecast_episodes: usize,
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
            calibration_data: CalibrationData::HeldOut,
            forecast_episodes: 3,
            seed: 0,
        }
    }
}

crate::name_enum! {
    /// The transitions the calibration scale α is fitted on.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub enum CalibrationData as "calibration data" {
        /// The held-out transitions (every `holdout_every`-th), residuals of the model fitted
        /// without them. They lie where the data already is.
        #[default]
        HeldOut => "held-out",
        /// Each episode's transitions as the model that chose them predicted them, before
        /// they join the training data: out of sample, and where exploration went. Every
        /// transition then trains.
        Forecast => "forecast",
    }
}

/// Settings that passed [`ExplorerConfig::check`]: only valid settings can have this type (its
/// field is private and nothing changes it), so what takes one need not check it again. It
/// reads as the [`ExplorerConfig`] it holds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(transparent)]
pub struct CheckedExplorerConfig(ExplorerConfig);

impl CheckedExplorerConfig {
    /// The settings, to change them (and check them again).
    pub fn into_inner(self) -> ExplorerConfig {
        self.0
    }
}

impl std::ops::Deref for CheckedExplorerConfig {
    type Target = ExplorerConfig;

    fn deref(&self) -> &ExplorerConfig {
        &self.0
    }
}

/// Settings an explorer accepts: an [`ExplorerConfig`] is checked, a [`CheckedExplorerConfig`]
/// is not checked again.
pub trait ExplorerSettings {
    /// The settings as checked ones.
    fn into_checked(self) -> Result<CheckedExplorerConfig>;
}

impl ExplorerSettings for ExplorerConfig {
    fn into_checked(self) -> Result<CheckedExplorerConfig> {
        self.check()
    }
}

impl ExplorerSettings for CheckedExplorerConfig {
    fn into_checked(self) -> Result<CheckedExplorerConfig> {
        Ok(self)
    }
}

impl ExplorerConfig {
    /// The settings as a [`CheckedExplorerConfig`], or the error [`ExplorerConfig::validate`]
    /// finds.
    pub fn check(self) -> Result<CheckedExplorerConfig> {
        self.validate()?;
        Ok(CheckedExplorerConfig(self))
    }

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
        // Found here, not when the first episode plans: a comparison's other runs must not
        // be spent before it fails.
        if self.strategy.samples_members() && self.model.members() < 2 {
            return Err(Error::invalid(
                "strategy",
                self.strategy,
                format!(
                    "a model with members (an ensemble of at least 2) to sample; model.kind = \
                     '{}' has {}",
                    self.model.kind,
                    self.model.members()
                ),
            ));
        }
        // 1 would hold out every transition and leave the model nothing to train on.
        if self.holdout_every == 1 {
            return Err(Error::invalid(
                "holdout_every",
                1,
                "0 (hold nothing out) or at least 2 (every N-th transition held out for calibration)",
            ));
        }
        if self.calibration_data == CalibrationData::Forecast && self.forecast_episodes == 0 {
            return Err(Error::invalid(
                "forecast_episodes",
                0,
                "at least 1 (the episodes whose forecasts calibrate α)",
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
        if self.calibration_data == CalibrationData::Forecast {
            f.add(Need::count(
                "forecast_episodes × steps",
                &[self.forecast_episodes.min(self.episodes), self.steps],
                "forecasts",
                3 * ds * 8,
            ));
        }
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
