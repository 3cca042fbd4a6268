//! What the explorer reports: each episode's metrics and the events of a run.

use crate::accuracy::SetError;
use crate::model::{Model, Prediction};
use crate::plan::Decision;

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
        /// Each zero-shot task's reward for this step, in [`Explorer::task_names`](super::Explorer::task_names) order.
        rewards: &'a [f64],
        /// The system's bodies after the step ([`System::bodies`](crate::System::bodies)), for pictures.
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
