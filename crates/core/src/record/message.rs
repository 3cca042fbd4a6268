//! The messages of a run log, one type per channel: the [`Recorder`](super::Recorder)
//! serialises these, and each channel's JSON Schema is derived from its type
//! ([`schemars::JsonSchema`]), so that a message and its schema cannot disagree.
//!
//! Fields are declared in alphabetical order: a struct serialises its fields in declaration
//! order, and the logs written before these types existed (built as `serde_json::Value`
//! objects, whose keys are sorted) have the keys in that order; the bytes stay the same.
//! Free-form parts (the full configuration, a result) stay [`serde_json::Value`].

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::explore;

/// The message type of one channel: its topic and the name of its schema, which is also the
/// title of the schema derived from the type.
pub trait ChannelMessage: Serialize + JsonSchema {
    /// The channel's topic.
    const TOPIC: &'static str;
    /// The schema's name.
    const SCHEMA_NAME: &'static str;
}

macro_rules! channel_messages {
    ($($ty:ty => $topic:literal, $name:literal;)*) => {
        $(impl ChannelMessage for $ty {
            const TOPIC: &'static str = $topic;
            const SCHEMA_NAME: &'static str = $name;
        })*
    };
}

channel_messages! {
    RunConfig => "/run/config", "rfx.RunConfig";
    Transition => "/trajectory", "rfx.Transition";
    Uncertainty => "/uncertainty", "rfx.Uncertainty";
    Plan => "/plan", "rfx.Plan";
    ModelFit => "/model", "rfx.ModelFit";
    EpisodeMetrics => "/metrics", "rfx.EpisodeMetrics";
    SigmaMap => "/sigma_map", "rfx.SigmaMap";
    AnalysisResult => "/results", "rfx.Result";
    RlIteration => "/rl/iteration", "rfx.RlIteration";
    RlEvaluation => "/rl/evaluation", "rfx.RlEvaluation";
    RunEnd => "/run/end", "rfx.RunEnd";
    FrameTransforms => "/tf", "foxglove.FrameTransforms";
    SceneUpdate => "/scene", "foxglove.SceneUpdate";
}

/// `/run/config` (`rfx.RunConfig`): written once, first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "rfx.RunConfig")]
pub struct RunConfig {
    /// The full [`ExplorerConfig`](crate::explore::ExplorerConfig).
    #[schemars(with = "serde_json::Map<String, Value>")]
    pub config: Value,
    /// The names of the evaluation sets, in order.
    pub evaluation_sets: Vec<String>,
    /// The model's name.
    pub model: String,
    /// The version of rfx that wrote the log.
    pub rfx_version: String,
    /// The version of the message layout ([`SCHEMA_VERSION`](super::SCHEMA_VERSION)).
    pub schema_version: u32,
    /// The run's seed.
    pub seed: u64,
    /// The exploration strategy's name.
    pub strategy: String,
    /// The explored system.
    pub system: SystemInfo,
    /// The names of the zero-shot tasks, in order.
    pub tasks: Vec<String>,
}

/// The system of a run, in [`RunConfig`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SystemInfo {
    /// Dimension of an action.
    pub action_dim: usize,
    /// Upper bounds of the actions.
    #[serde(default)]
    pub action_high: Vec<f64>,
    /// Lower bounds of the actions.
    #[serde(default)]
    pub action_low: Vec<f64>,
    /// Seconds per step.
    pub dt: f64,
    /// The system's name.
    pub name: String,
    /// Dimension of an observation.
    pub observation_dim: usize,
}

/// `/trajectory` (`rfx.Transition`): every real step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "rfx.Transition")]
pub struct Transition {
    /// The action executed.
    pub action: Vec<f64>,
    /// Episode index.
    pub episode: usize,
    /// Observation after the step.
    pub next_observation: Vec<f64>,
    /// Observation before the step.
    pub observation: Vec<f64>,
    /// Each zero-shot task's reward for this step, by task name.
    pub rewards: BTreeMap<String, f64>,
    /// Step index within the episode.
    pub step: usize,
    /// Whether the episode ended on its own with this step.
    pub terminated: bool,
    /// Simulated seconds since the start of the run, after this step.
    pub time: f64,
}

/// `/uncertainty` (`rfx.Uncertainty`): every step once a model exists.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "rfx.Uncertainty")]
pub struct Uncertainty {
    /// σ_al at the visited point, per output.
    pub aleatoric_std: Vec<f64>,
    /// Episode index.
    pub episode: usize,
    /// σ_ep at the visited point, per output.
    pub epistemic_std: Vec<f64>,
    /// The information-gain reward at the visited point.
    pub information_gain: f64,
    /// The predicted `Δs`.
    pub predicted_delta: Vec<f64>,
    /// The prediction error `s' − s − μ`.
    pub prediction_error: Vec<f64>,
    /// Step index within the episode.
    pub step: usize,
    /// Simulated seconds since the start of the run.
    pub time: f64,
}

/// `/plan` (`rfx.Plan`): every MPC step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "rfx.Plan")]
pub struct Plan {
    /// Candidates evaluated.
    pub candidates: usize,
    /// Episode index.
    pub episode: usize,
    /// The first step's η of the best sequence (optimised strategies), else empty.
    pub eta: Vec<f64>,
    /// iCEM iterations (0 for a random action).
    pub iterations: usize,
    /// Wall-clock seconds of planning.
    pub seconds: f64,
    /// Step index within the episode.
    pub step: usize,
    /// The strategy that chose the action (`random` before the first fit).
    pub strategy: String,
    /// Simulated seconds since the start of the run.
    pub time: f64,
    /// The best sequence's objective.
    pub value: f64,
}

/// `/model` (`rfx.ModelFit`): every episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "rfx.ModelFit")]
pub struct ModelFit {
    /// Calibration scale per output.
    pub alpha: Vec<f64>,
    /// Holdout coverage per output after calibration.
    pub coverage: Vec<f64>,
    /// Episode index.
    pub episode: usize,
    /// Wall-clock seconds of the fit.
    pub fit_seconds: f64,
    /// Transitions in the holdout set.
    pub holdout_size: usize,
    /// The fit's final loss.
    pub loss: f64,
    /// Simulated seconds of the episode's last step.
    pub time: f64,
    /// Transitions in the training set.
    pub train_size: usize,
}

impl ModelFit {
    /// The fit part of `m`, at simulated time `time`.
    pub fn new(m: &explore::EpisodeMetrics, time: f64) -> Self {
        ModelFit {
            alpha: m.alpha.clone(),
            coverage: m.coverage.clone(),
            episode: m.episode,
            fit_seconds: m.fit_seconds,
            holdout_size: m.holdout_size,
            loss: m.fit_loss,
            time,
            train_size: m.train_size,
        }
    }
}

/// `/metrics` (`rfx.EpisodeMetrics`): every episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "rfx.EpisodeMetrics")]
pub struct EpisodeMetrics {
    /// Episode index.
    pub episode: usize,
    /// Wall-clock seconds of the whole episode (absent in older logs).
    #[serde(default)]
    pub episode_seconds: f64,
    /// Wall-clock seconds measuring σ and the error on the evaluation sets (absent in older
    /// logs).
    #[serde(default)]
    pub evaluation_seconds: f64,
    /// Wall-clock seconds in the run's event handler (logging, progress) during the episode
    /// (absent in older logs).
    #[serde(default)]
    pub event_seconds: f64,
    /// The episode's summed information gain.
    pub information_gain: f64,
    /// Safety-filter interventions (`null` without safe exploration).
    pub interventions: Option<usize>,
    /// The model against the true transitions, per evaluation set that has them and per
    /// zero-shot task evaluated (on the transitions it visited); absent in older logs.
    #[serde(default)]
    pub model_error: Vec<crate::accuracy::SetError>,
    /// Wall-clock seconds of planning.
    pub plan_seconds: f64,
    /// Standard deviation of each output over the training targets (absent in older logs).
    #[serde(default)]
    pub target_std: Vec<f64>,
    /// Simulated seconds of the episode's last step.
    pub time: f64,
    /// `Σσ_ep` per evaluation set.
    pub uncertainty: Vec<SetUncertainty>,
    /// `Σ_j σ_ep,j / target_std_j` per evaluation set, the reference's units (absent in older
    /// logs).
    #[serde(default)]
    pub uncertainty_normalized: Vec<SetUncertainty>,
    /// Constraint violations (`null` without safe exploration).
    pub violations: Option<usize>,
    /// Zero-shot returns per task (empty in episodes without an evaluation).
    pub zero_shot: Vec<ZeroShotReturn>,
    /// Wall-clock seconds of the zero-shot evaluation.
    pub zero_shot_seconds: f64,
}

impl EpisodeMetrics {
    /// The evaluation part of `m`, at simulated time `time`.
    pub fn new(m: &explore::EpisodeMetrics, time: f64) -> Self {
        EpisodeMetrics {
            episode: m.episode,
            information_gain: m.information_gain,
            interventions: m.interventions,
            model_error: m.model_error.clone(),
            plan_seconds: m.plan_seconds,
            target_std: m.target_std.clone(),
            time,
            uncertainty: sets(&m.uncertainty),
            uncertainty_normalized: sets(&m.uncertainty_normalized),
            violations: m.violations,
            zero_shot: m
                .zero_shot
                .iter()
                .map(|(task, value)| ZeroShotReturn {
                    value: *value,
                    task: task.clone(),
                })
                .collect(),
            zero_shot_seconds: m.zero_shot_seconds,
            evaluation_seconds: m.evaluation_seconds,
            event_seconds: m.event_seconds,
            episode_seconds: m.seconds,
        }
    }

    /// The explorer's metrics of an episode from its `/model` and `/metrics` messages.
    pub fn join(self, fit: ModelFit) -> explore::EpisodeMetrics {
        explore::EpisodeMetrics {
            episode: self.episode,
            train_size: fit.train_size,
            holdout_size: fit.holdout_size,
            fit_loss: fit.loss,
            alpha: fit.alpha,
            coverage: fit.coverage,
            uncertainty: self
                .uncertainty
                .into_iter()
                .map(|u| (u.set, u.max, u.mean))
                .collect(),
            uncertainty_normalized: self
                .uncertainty_normalized
                .into_iter()
                .map(|u| (u.set, u.max, u.mean))
                .collect(),
            target_std: self.target_std,
            model_error: self.model_error,
            zero_shot: self
                .zero_shot
                .into_iter()
                .map(|z| (z.task, z.value))
                .collect(),
            information_gain: self.information_gain,
            violations: self.violations,
            interventions: self.interventions,
            plan_seconds: self.plan_seconds,
            fit_seconds: fit.fit_seconds,
            zero_shot_seconds: self.zero_shot_seconds,
            evaluation_seconds: self.evaluation_seconds,
            event_seconds: self.event_seconds,
            seconds: self.episode_seconds,
        }
    }
}

fn sets(u: &[(String, f64, f64)]) -> Vec<SetUncertainty> {
    u.iter()
        .map(|(set, max, mean)| SetUncertainty {
            max: *max,
            mean: *mean,
            set: set.clone(),
        })
        .collect()
}

/// The uncertainty over one evaluation set, in [`EpisodeMetrics`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SetUncertainty {
    /// Largest `Σσ_ep` over the set.
    pub max: f64,
    /// Mean `Σσ_ep` over the set.
    pub mean: f64,
    /// The set's name.
    pub set: String,
}

/// One task's zero-shot return, in [`EpisodeMetrics`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ZeroShotReturn {
    /// The return.
    #[serde(rename = "return")]
    pub value: f64,
    /// The task's name.
    pub task: String,
}

/// `/sigma_map` (`rfx.SigmaMap`): every episode, with
/// [`Recorder::with_sigma_map`](super::Recorder::with_sigma_map).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "rfx.SigmaMap")]
pub struct SigmaMap {
    /// Episode index.
    pub episode: usize,
    /// The model's error `Σ_j |μ_j − Δs_j|` against the true transitions on the same grid, laid
    /// out as `sigma` (`null` for a grid without its truth; absent in older logs).
    pub error: Option<Vec<Vec<f64>>>,
    /// `Σσ_ep` on the grid: one row per `y`, one column per `x`.
    pub sigma: Vec<Vec<f64>>,
    /// Simulated seconds of the episode's last step.
    pub time: f64,
    /// The grid's values of the first coordinate.
    pub x: Vec<f64>,
    /// The first coordinate's name.
    pub x_name: String,
    /// The grid's values of the second coordinate.
    pub y: Vec<f64>,
    /// The second coordinate's name.
    pub y_name: String,
}

/// `/results` (`rfx.Result`): one result of an analysis of the explored model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "rfx.Result")]
pub struct AnalysisResult {
    /// Names the analysis.
    pub kind: String,
    /// The result, a JSON object.
    #[schemars(with = "serde_json::Map<String, Value>")]
    pub result: Value,
    /// Simulated seconds of the last step.
    pub time: f64,
}

/// `/rl/iteration` (`rfx.RlIteration`): one iteration of model-free training (a PPO rollout
/// and its update, or a DQN report period), of the agent or of its adversary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "rfx.RlIteration")]
pub struct RlIteration {
    /// PPO's KL coefficient (0 for the clipped objective and DQN).
    pub beta: f64,
    /// Share of PPO's samples whose ratio was clipped.
    pub clip_fraction: f64,
    /// Mean policy entropy (PPO), or DQN's ε.
    pub entropy: f64,
    /// Episodes that ended in the iteration.
    pub episodes: usize,
    /// Iterations of this learner so far.
    pub iteration: u64,
    /// Mean `KL(π_old ‖ π_new)` after PPO's update (0 for DQN).
    pub kl: f64,
    /// `agent`, `protagonist` or `adversary`.
    pub learner: String,
    /// PPO's surrogate loss, or DQN's Huber loss.
    pub loss: f64,
    /// Mean return of the episodes that ended (the adversary's is the negated reward);
    /// `null` when none did.
    pub mean_return: Option<f64>,
    /// A-PPO's maximised KL (0 without the regulariser).
    pub regularizer: f64,
    /// This learner's environment steps so far.
    pub steps: u64,
    /// The critic's loss (PPO), or DQN's mean Q.
    pub value_loss: f64,
}

/// `/rl/evaluation` (`rfx.RlEvaluation`): the per-episode returns of a trained agent under
/// one attack (`none` for the unattacked returns).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "rfx.RlEvaluation")]
pub struct RlEvaluation {
    /// The attack's name.
    pub attack: String,
    /// The ball's radius in units of each observation's std under a random policy.
    pub epsilon: f64,
    /// Mean return.
    pub mean: f64,
    /// Probability of an attack at each step.
    pub p_attack: f64,
    /// Every episode's return, in seed order.
    pub returns: Vec<f64>,
}

/// `/run/end` (`rfx.RunEnd`): written once, last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "rfx.RunEnd")]
pub struct RunEnd {
    /// Episodes completed.
    pub episodes: usize,
    /// The error that stopped the run (`null` when it completed).
    pub error: Option<String>,
    /// How the run ended.
    pub status: Status,
}

/// How a run ended, in [`RunEnd`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Every episode ran.
    Completed,
    /// The run stopped with an error.
    Failed,
}

/// `/tf` (`foxglove.FrameTransforms`): the system's bodies, every step. The fields rfx writes
/// of Foxglove's well-known schema.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "foxglove.FrameTransforms")]
pub struct FrameTransforms {
    /// One transform per body.
    pub transforms: Vec<FrameTransform>,
}

/// The pose of one body in the world frame, in [`FrameTransforms`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FrameTransform {
    /// The body's frame.
    pub child_frame_id: String,
    /// The world frame.
    pub parent_frame_id: String,
    /// The body's orientation.
    pub rotation: Quaternion,
    /// Simulated time.
    pub timestamp: Time,
    /// The body's position.
    pub translation: Vector3,
}

/// A time or a duration: whole seconds and nanoseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Time {
    /// Nanoseconds past `sec`.
    #[schemars(range(max = 999_999_999))]
    pub nsec: u32,
    /// Whole seconds.
    pub sec: u64,
}

impl Time {
    /// `nanos` nanoseconds.
    pub fn from_nanos(nanos: u64) -> Self {
        Time {
            nsec: (nanos % 1_000_000_000) as u32,
            sec: nanos / 1_000_000_000,
        }
    }
}

/// A vector in 3D.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl From<[f64; 3]> for Vector3 {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Vector3 { x, y, z }
    }
}

/// A rotation as a unit quaternion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Quaternion {
    /// w.
    pub w: f64,
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl Quaternion {
    /// A rotation by `angle` radians about the y axis (the planar systems' rotation axis).
    pub fn about_y(angle: f64) -> Self {
        Quaternion {
            w: (0.5 * angle).cos(),
            x: 0.0,
            y: (0.5 * angle).sin(),
            z: 0.0,
        }
    }
}

/// `/scene` (`foxglove.SceneUpdate`): the system's bodies as cubes, every step. The fields
/// rfx writes of Foxglove's well-known schema.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(title = "foxglove.SceneUpdate")]
pub struct SceneUpdate {
    /// Entities to delete: rfx writes none.
    pub deletions: Vec<Value>,
    /// One entity per body.
    pub entities: Vec<SceneEntity>,
}

/// One body as a cube, in [`SceneUpdate`]. The primitive lists rfx leaves empty are free-form
/// arrays here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SceneEntity {
    /// Arrows: rfx writes none.
    #[serde(default)]
    pub arrows: Vec<Value>,
    /// The body's cube.
    pub cubes: Vec<CubePrimitive>,
    /// Cylinders: rfx writes none.
    #[serde(default)]
    pub cylinders: Vec<Value>,
    /// The world frame.
    pub frame_id: String,
    /// Whether the entity moves with its frame (`false`).
    #[serde(default)]
    pub frame_locked: bool,
    /// The body's name.
    pub id: String,
    /// How long the entity is shown (zero: until replaced).
    #[serde(default)]
    pub lifetime: Time,
    /// Lines: rfx writes none.
    #[serde(default)]
    pub lines: Vec<Value>,
    /// Key-value metadata: rfx writes none.
    #[serde(default)]
    pub metadata: Vec<Value>,
    /// Models: rfx writes none.
    #[serde(default)]
    pub models: Vec<Value>,
    /// Spheres: rfx writes none.
    #[serde(default)]
    pub spheres: Vec<Value>,
    /// Texts: rfx writes none.
    #[serde(default)]
    pub texts: Vec<Value>,
    /// Simulated time.
    pub timestamp: Time,
    /// Triangles: rfx writes none.
    #[serde(default)]
    pub triangles: Vec<Value>,
}

/// A cube, in [`SceneEntity`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CubePrimitive {
    /// The cube's colour.
    pub color: Color,
    /// The cube's centre and orientation.
    pub pose: Pose,
    /// The cube's edge lengths.
    pub size: Vector3,
}

/// A position and an orientation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Pose {
    /// The orientation.
    pub orientation: Quaternion,
    /// The position.
    pub position: Vector3,
}

/// An RGBA colour, each channel in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Color {
    /// Alpha.
    pub a: f64,
    /// Blue.
    pub b: f64,
    /// Green.
    pub g: f64,
    /// Red.
    pub r: f64,
}
